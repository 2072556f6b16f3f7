"""The adaptive vision and force tracking controller of Cheah et al. (2010), eqs. (19)-(38).

The law itself - one control period, as corrected in SPEC sections 4 and 8 - lives in one place,
:func:`visforce.core.law_planar.law_step` (read :mod:`visforce.core.law`'s docstring for the
equations). This module holds what a user configures - :class:`Gains`,
:class:`ControllerOptions` (including the redundancy term psi of (23)),
:class:`InitialEstimates` - and :class:`Cheah2010Controller`, the object the simulator steps: a
thin wrapper that packs them once into the law's immutable model (:func:`law_model`) and its
state (:class:`~visforce.core.law.LawData`), and calls the compiled law at each
:meth:`Cheah2010Controller.step`. The controller never reads the plant's truth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from visforce.control.base import Measurement, Reference
from visforce.core import law as _law
from visforce.core.jit import entry
from visforce.core.law_planar import law_step
from visforce.core.planar import n_theta_d
from visforce.estimators.kinematics import (
    CameraImageJacobian,
    PlanarImageKinematics,
    StructuralImageJacobian,
    StructuralNormalError,
)
from visforce.estimators.rbf import RBFImageJacobian, RBFNormalError
from visforce.surface import Surface

Array = NDArray[np.float64]

ROTATIONS = ("paper", "identity")
QR_DDOT_METHODS = ("directional", "difference", "none")
SAFEGUARDS = ("none", "projection", "sigma", "deadzone")


@dataclass(frozen=True)
class Gains:
    """Controller gains (SPEC section 6 gives the paper's values).

    Attributes
    ----------
    alpha : float, 1/s
        Image position error gain in the reference velocity (19).
    beta : float
        Force integral gain in (19) (px s/(N s) per unit of JI R d_hat).
    gamma : float, 1/s
        Force integral gain in (31).
    K : (m, m) N m s/px^2 ... (the image feedback gain of (31))
    L_ki, L_d, L_f, L_md : square matrices, adaptation gains of (32)-(35).
    """

    alpha: float
    beta: float
    gamma: float
    K: Array
    L_ki: Array
    L_d: Array
    L_f: Array
    L_md: Array


@dataclass(frozen=True)
class ControllerOptions:
    """Choices the paper leaves open.

    Attributes
    ----------
    rotation : {"paper", "identity"}
        ``"paper"``: R of (36)-(38); ``"identity"``: R = I (gives up (36)).
    qr_ddot : {"directional", "difference", "none"}
        How (24) is evaluated: the directional derivative along the known rates (qd, estimate
        rates, xdd_d, measured dx_dot and dlam, with a backward difference for R d_hat); a backward
        difference of qr_dot; or left out.
    adapt : bool
        False freezes every estimate (the same law with fixed estimates).
    gravity : float, m/s^2
        The gravity the dynamic regressor assumes (along -y).
    jacobian_inverse : {"exact", "dls"}
        J_hat^{-1} in (19)/(23), or the damped least-squares inverse
        ``(J^T J + mu^2 I)^{-1} J^T`` of Remark 2 (``dls_damping`` = mu, px/rad).
    safeguard : {"none", "projection", "sigma", "deadzone"}
        Robustness modifications of the update laws (32)-(35), off by default (the paper's law):
        projection of each estimate onto the ball ``|theta - theta(0)| <= radius`` (``radii``
        for d, f, md, ki); sigma-modification ``theta' += -sigma (theta - theta(0))``; or a
        dead-zone (no adaptation while ``|x - x_d| < deadzone_px``). Each gives up part of the
        Lyapunov argument (46) in exchange for bounded estimates under disturbances.
    rotation_safeguard_deg : float, deg
        0 (off, the paper's law). Otherwise R = I whenever R d_hat would be more than this angle
        from d_hat: a guard against the flip of R near ``s_bar || d_hat`` (SPEC section 7). Where
        it acts, (36) does not hold and the paper's proof does not apply.
    k_psi : float, 1/s
        Gain of the redundancy term of (23), ``psi = -k_psi grad c(q)`` with
        ``c = 1/2 sum_i ((q_i - q_rest_i) / q_span_i)^2`` (SPEC 8): it moves the joints towards
        ``q_rest`` in the null space of J_hat. 0 (default) leaves it out; it has no effect when
        n = 2 (no null space).
    q_rest : (n,) rad or None
        The posture psi pulls towards (None: zeros).
    q_span : (n,) rad or None
        The scale of each joint in c(q), normally ``q_max - q_min`` (None: ones).
    """

    rotation: str = "paper"
    qr_ddot: str = "directional"
    adapt: bool = True
    gravity: float = 0.0
    rotation_safeguard_deg: float = 0.0
    jacobian_inverse: str = "exact"
    dls_damping: float = 1.0
    safeguard: str = "none"
    sigma: float = 0.1
    deadzone_px: float = 1.0
    radii: tuple[float, float, float, float] = (100.0, 0.2, 0.5, 300.0)
    k_psi: float = 0.0
    q_rest: tuple[float, ...] | None = None
    q_span: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.rotation not in ROTATIONS:
            raise ValueError(f"rotation must be one of {ROTATIONS}, got {self.rotation!r}")
        if self.qr_ddot not in QR_DDOT_METHODS:
            raise ValueError(f"qr_ddot must be one of {QR_DDOT_METHODS}, got {self.qr_ddot!r}")
        if self.safeguard not in SAFEGUARDS:
            raise ValueError(f"safeguard must be one of {SAFEGUARDS}, got {self.safeguard!r}")
        if self.jacobian_inverse not in ("exact", "dls"):
            raise ValueError("jacobian_inverse must be 'exact' or 'dls'")
        if not (math.isfinite(self.k_psi) and self.k_psi >= 0.0):
            raise ValueError(f"k_psi must be a finite number >= 0, got {self.k_psi!r}")


@dataclass(frozen=True)
class InitialEstimates:
    """The controller's beliefs at t = 0.

    Attributes
    ----------
    theta_ki : (2n,) px, image-kinematic parameters
    theta_f : (n,) m, link lengths in J_m_hat
    theta_md : (2n,) m, lumped normal-error parameters
    theta_d : (p,) dynamic parameters, p = ``visforce.core.planar.n_theta_d(n)`` (10 for n = 2)
    link_lengths : (n,) m, the fixed link lengths for ``r_hat = h(q; l_hat)``
    surface : Surface, the estimated surface giving ``d_hat(r_hat)``
    image_model : the image-Jacobian model, linear in theta_ki (structural, or an RBF network)
    normal_model : the model of ``J_m^T (d - d_hat)``, linear in theta_md (structural or RBF)
    dynamics_model : None for the structural Y_d of SPEC 8, or an
        :class:`~visforce.estimators.neural_dynamics.RBFDynamics` (eq. 57): theta_d is then its
        weights (``dynamics_model.n_params``)
    """

    theta_ki: Array
    theta_f: Array
    theta_md: Array
    theta_d: Array
    link_lengths: Array
    surface: Surface
    image_model: Any = None  # StructuralImageJacobian, RBFImageJacobian, ...
    normal_model: Any = None  # StructuralNormalError, RBFNormalError, ...
    dynamics_model: Any = None  # None: the structural Y_d; or an RBFDynamics (eq. 57)


@dataclass
class Cheah2010Controller:
    """The paper's adaptive vision/force law for an n-link planar arm (task and image m = 2).

    Parameters
    ----------
    gains : Gains
    estimates : InitialEstimates
    dt : float, s
        Control period (the explicit Euler step of the update laws).
    options : ControllerOptions

    After each :meth:`step` the attributes ``s`` (n,) rad/s, ``qr_dot`` (n,) rad/s,
    ``R_angle`` (rad, signed angle from d_hat to R d_hat), ``Rd`` and ``d_hat`` (2,) describe
    the sample just computed; ``theta_*`` and ``dF`` hold the state for the next one (reading
    one gives a copy; assigning one sets the law's state).
    """

    gains: Gains
    estimates: InitialEstimates
    dt: float
    options: ControllerOptions = field(default_factory=ControllerOptions)

    def __post_init__(self) -> None:
        n = len(self.estimates.theta_f)
        if n < 2:
            raise ValueError(f"the planar law needs n >= 2 joints, got n = {n}")
        self.n = n
        self.kin = PlanarImageKinematics(n)
        self.image_model = self.estimates.image_model or StructuralImageJacobian(n)
        self.normal_model = self.estimates.normal_model or StructuralNormalError(n)
        if len(self.estimates.theta_ki) != self.image_model.n_params:
            raise ValueError("theta_ki does not match the image model's parameter count")
        if len(self.estimates.theta_md) != self.normal_model.n_params:
            raise ValueError("theta_md does not match the normal-error model's parameter count")
        dm = self.estimates.dynamics_model
        p_d = n_theta_d(n) if dm is None else dm.n_params
        if len(self.estimates.theta_d) != p_d:
            raise ValueError(f"theta_d has {len(self.estimates.theta_d)} entries; the dynamics "
                             f"model needs {p_d}")  # fmt: skip
        self.model = law_model(self)
        self.data = _law.new_data(self.model)
        self._tau = np.zeros(n)
        self._call = law_entry(self.model, self.data)

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state.pop("_call", None)  # a compiled entry point does not pickle: rebuilt on load
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._call = law_entry(self.model, self.data)

    def reset(self) -> None:
        """Back to the initial estimates, ``dF = 0`` and no history."""
        _law.law_reset(self.model, self.data)

    # ------------------------------------------------------------------ state and diagnostics
    def _get(name):  # noqa: N805 - a property factory, not a method
        def get(self) -> Array:
            return getattr(self.data, name).copy()

        def put(self, value: ArrayLike) -> None:
            getattr(self.data, name)[:] = value

        return property(get, put)

    theta_ki = _get("th_ki")
    theta_f = _get("th_f")
    theta_md = _get("th_md")
    theta_d = _get("th_d")
    s = _get("s")
    qr_dot = _get("qr_dot")
    Rd = _get("Rd")
    d_hat = _get("d_hat")
    del _get

    @property
    def dF(self) -> float:
        """The force-error integral Delta F : N s."""
        return float(self.data.cs[0])

    @dF.setter
    def dF(self, value: float) -> None:
        self.data.cs[0] = value

    @property
    def R_angle(self) -> float:
        """Signed angle from d_hat to R d_hat of the last sample : rad."""
        return float(self.data.R_angle[0])

    # ------------------------------------------------------------------
    def rotated_normal(self, s_bar: Array, d_hat: Array) -> Array:
        """R d_hat : (2,), the unit normal rotated to be orthogonal to s_bar (36)."""
        m = self.model
        r = _law.rotate_normal(
            float(s_bar[0]), float(s_bar[1]), float(d_hat[0]), float(d_hat[1]),
            m.rot_identity, m.guard_cos,
        )  # fmt: skip
        return np.array(r)

    def step(self, meas: Measurement, ref: Reference) -> Array:
        """Torque tau : (n,) N m for this sample (31); then the update laws (32)-(35).

        Parameters
        ----------
        meas : Measurement
            q (rad), qd (rad/s), x (px), xdot (px/s, measured), lam (N, measured).
        ref : Reference
            x_d (px), xd_d (px/s), xdd_d (px/s^2), lam_d (N).

        Raises
        ------
        numpy.linalg.LinAlgError
            When ``J_hat J_hat^T + mu^2 I`` or ``J_m_hat J_hat^+`` is exactly singular.
        """
        tau = self._tau
        code = self._call(
            self.model, self.data, _vec(meas.q), _vec(meas.qd), _vec(meas.x), _vec(meas.xdot),
            float(meas.lam), _vec(ref.x_d), _vec(ref.xd_d), _vec(ref.xdd_d), float(ref.lam_d),
            tau,
        )  # fmt: skip
        if code == _law.SINGULAR:
            raise np.linalg.LinAlgError("J_hat or J_m_hat J_hat^+ is singular")
        return tau.copy()


def law_entry(model: _law.LawModel, data: _law.LawData):
    """The law's compiled entry point for this model's argument types (see
    :func:`visforce.core.jit.entry`)."""
    z2, zn = np.zeros(2), np.zeros(model.n)
    return entry(law_step, (model, data, zn, zn, z2, z2, 0.0, z2, z2, z2, 0.0, zn))


def _vec(a: ArrayLike) -> Array:
    return np.ascontiguousarray(a, dtype=float)


def law_model(c: Cheah2010Controller) -> _law.LawModel:
    """Pack a controller's gains, options and initial estimates into the law's model."""
    g, o, e = c.gains, c.options, c.estimates
    n = c.n
    im, nm = c.image_model, c.normal_model
    img_centres, img_width = np.zeros((0, n)), 1.0
    cam, cam_l = np.zeros(10), np.zeros(n)
    if isinstance(im, StructuralImageJacobian):
        image_kind = _law.IMAGE_STRUCTURAL
    elif isinstance(im, RBFImageJacobian):
        image_kind = _law.IMAGE_RBF
        img_centres, img_width = im.net.centres, im.net.width
    elif isinstance(im, CameraImageJacobian):
        image_kind = _law.IMAGE_CAMERA
        cam, cam_l = im.camera.params, im.lengths
    else:
        raise ValueError(f"unknown image model {type(im).__name__}")
    nrm_centres, nrm_width = np.zeros((0, n)), 1.0
    if isinstance(nm, StructuralNormalError):
        normal_kind = _law.NORMAL_STRUCTURAL
    elif isinstance(nm, RBFNormalError):
        normal_kind = _law.NORMAL_RBF
        nrm_centres, nrm_width = nm.net.centres, nm.net.width
    else:
        raise ValueError(f"unknown normal-error model {type(nm).__name__}")
    guard = o.rotation_safeguard_deg
    surf = e.surface
    dm = e.dynamics_model
    if dm is None:
        dyn = (0, np.zeros((1, n)), 1.0, np.zeros((1, 2 * n)), np.ones(2))
    else:
        dyn = (1, dm.centres_q, float(dm.width_q), dm.centres_v, dm.widths_v)

    def arr(a, shape=None):
        a = np.ascontiguousarray(a, dtype=float)
        return a.reshape(shape) if shape is not None else a

    q_rest = np.zeros(n) if o.q_rest is None else arr(o.q_rest)
    q_span = np.ones(n) if o.q_span is None else arr(o.q_span)
    if q_rest.shape != (n,) or q_span.shape != (n,):
        raise ValueError(f"q_rest and q_span need n = {n} entries")
    return _law.LawModel(
        n=n, m=2, kappa=2, dt=float(c.dt), alpha=float(g.alpha), beta=float(g.beta),
        gamma=float(g.gamma),
        K=arr(g.K), L_ki=arr(g.L_ki), L_d=arr(g.L_d), L_f=arr(g.L_f), L_md=arr(g.L_md),
        rot_identity=1 if o.rotation == "identity" else 0, rot_eps=0.0,
        qrdd={"directional": 0, "difference": 1, "none": 2}[o.qr_ddot], qrdd_a=1.0,
        adapt=1 if o.adapt else 0, gravity=float(o.gravity),
        guard_cos=math.cos(math.radians(guard)) if guard > 0.0 else -2.0,
        mu=float(o.dls_damping) if o.jacobian_inverse == "dls" else 0.0,
        safeguard={"none": 0, "projection": 1, "sigma": 2, "deadzone": 3}[o.safeguard],
        sigma=float(o.sigma), deadzone_px=float(o.deadzone_px), radii=arr(o.radii),
        th0_ki=arr(e.theta_ki), th0_f=arr(e.theta_f), th0_md=arr(e.theta_md),
        th0_d=arr(e.theta_d), lhat=arr(e.link_lengths), skind=int(surf.kind),
        spar=arr(surf.params), image_kind=image_kind, img_centres=arr(img_centres),
        img_width=float(img_width), cam=arr(cam), cam_l=arr(cam_l), normal_kind=normal_kind,
        nrm_centres=arr(nrm_centres), nrm_width=float(nrm_width), k_psi=float(o.k_psi),
        q_rest=q_rest, q_span=q_span, psi_tangent=0, reg_k=np.zeros(1), reg_rho2=np.zeros(1),
        K_s=np.zeros((n, n)), dyn_kind=dyn[0], dyn_cq=arr(dyn[1]), dyn_wq=dyn[2],
        dyn_cv=arr(dyn[3]), dyn_wv=arr(dyn[4]),
    )  # fmt: skip


def as_gain_matrix(value: ArrayLike, size: int) -> Array:
    """A gain given as a scalar (times the identity) or a (size, size) matrix."""
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        return float(a) * np.eye(size)
    return a.copy()
