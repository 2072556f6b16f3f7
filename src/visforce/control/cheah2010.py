"""The adaptive vision and force tracking controller of Cheah et al. (2010), eqs. (19)-(38).

One control period, as corrected in SPEC section 4 (all measured quantities; the controller never
reads the plant's truth):

1. ``Jh = J(q; theta_ki_hat)``, ``Jmh = J_m(q; theta_f_hat)``, ``JI = Jh Jmh^{-1}``.
2. ``dx = x - x_d``, ``dxh_dot = Jh qd - xd_d``, ``dx_dot = xdot - xd_d``, ``dlam = lam - lam_d``.
3. ``e = dxh_dot + alpha dx``; ``s_m = Jmh (qd - Jh^{-1} (xd_d - alpha dx))``.
4. ``s_bar = beta dF JI^T K e + (dlam + gamma dF) s_m``                                  (37)
5. ``R d_hat = +-(-s_bar_y, s_bar_x) / |s_bar|``, the sign with ``(R d_hat).d_hat >= 0``,
   so that ``s_bar^T R d_hat = 0`` (36); ``R = I`` when ``s_bar = 0``.
6. ``xr_dot = xd_d - alpha dx + beta JI R d_hat dF`` (19), ``qr_dot = Jh^{-1} xr_dot`` (23),
   ``s = qd - qr_dot`` (25).
7. ``qr_ddot`` (24), the time derivative of qr_dot along the motion.
8. ``tau = -Jh^T K e + Y_d theta_d_hat - Y_md theta_md_hat lam - Jmh^T d_hat lam
   + Jmh^T R d_hat (dlam + gamma dF)``                                                     (31)
9. Updates (32)-(35), then ``dF += dt dlam``, all explicit Euler after tau::

       theta_d_hat'  = -L_d Y_d^T s            theta_f_hat' = L_f Y_f^T s lam
       theta_md_hat' = L_md Y_md^T s lam       theta_ki_hat' = 2 L_ki Y_ki^T K (dx_dot + alpha dx)

``d_hat`` is a unit vector evaluated at ``r_hat = h(q; l_hat)`` with the controller's fixed
initial link-length estimates and its own (fixed) surface estimate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from visforce.control.base import Measurement, Reference
from visforce.estimators.dynamics import two_link_Y_d
from visforce.estimators.kinematics import (
    PlanarImageKinematics,
    StructuralImageJacobian,
    StructuralNormalError,
)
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

    def __post_init__(self) -> None:
        if self.rotation not in ROTATIONS:
            raise ValueError(f"rotation must be one of {ROTATIONS}, got {self.rotation!r}")
        if self.qr_ddot not in QR_DDOT_METHODS:
            raise ValueError(f"qr_ddot must be one of {QR_DDOT_METHODS}, got {self.qr_ddot!r}")
        if self.safeguard not in SAFEGUARDS:
            raise ValueError(f"safeguard must be one of {SAFEGUARDS}, got {self.safeguard!r}")
        if self.jacobian_inverse not in ("exact", "dls"):
            raise ValueError("jacobian_inverse must be 'exact' or 'dls'")


@dataclass(frozen=True)
class InitialEstimates:
    """The controller's beliefs at t = 0.

    Attributes
    ----------
    theta_ki : (2n,) px, image-kinematic parameters
    theta_f : (n,) m, link lengths in J_m_hat
    theta_md : (2n,) m, lumped normal-error parameters
    theta_d : (10,) dynamic parameters
    link_lengths : (n,) m, the fixed link lengths for ``r_hat = h(q; l_hat)``
    surface : Surface, the estimated surface giving ``d_hat(r_hat)``
    image_model : the image-Jacobian model, linear in theta_ki (structural, or an RBF network)
    normal_model : the model of ``J_m^T (d - d_hat)``, linear in theta_md (structural or RBF)
    """

    theta_ki: Array
    theta_f: Array
    theta_md: Array
    theta_d: Array
    link_lengths: Array
    surface: Surface
    image_model: Any = None  # StructuralImageJacobian, RBFImageJacobian, ...
    normal_model: Any = None  # StructuralNormalError, RBFNormalError, ...


@dataclass
class Cheah2010Controller:
    """The paper's adaptive vision/force law for a 2-link planar arm (m = n = 2).

    Parameters
    ----------
    gains : Gains
    estimates : InitialEstimates
    dt : float, s
        Control period (the explicit Euler step of the update laws).
    options : ControllerOptions

    After each :meth:`step` the attributes ``s`` (rad/s), ``R_angle`` (rad, signed angle from
    d_hat to R d_hat), ``Rd`` and ``d_hat`` describe the sample just computed; ``theta_*`` and
    ``dF`` hold the state for the next one.
    """

    gains: Gains
    estimates: InitialEstimates
    dt: float
    options: ControllerOptions = field(default_factory=ControllerOptions)

    def __post_init__(self) -> None:
        n = len(self.estimates.theta_f)
        if n != 2:
            raise ValueError("Cheah2010Controller implements the 2-link planar case (n = m = 2)")
        self.kin = PlanarImageKinematics(n)
        guard = self.options.rotation_safeguard_deg
        self._guard_cos = math.cos(math.radians(guard)) if guard > 0.0 else None
        self.image_model = self.estimates.image_model or StructuralImageJacobian(n)
        self.normal_model = self.estimates.normal_model or StructuralNormalError(n)
        if len(self.estimates.theta_ki) != self.image_model.n_params:
            raise ValueError("theta_ki does not match the image model's parameter count")
        if len(self.estimates.theta_md) != self.normal_model.n_params:
            raise ValueError("theta_md does not match the normal-error model's parameter count")
        self.reset()

    def reset(self) -> None:
        """Back to the initial estimates, ``dF = 0`` and no history."""
        est = self.estimates
        self.theta_ki = np.array(est.theta_ki, dtype=float)
        self.theta_f = np.array(est.theta_f, dtype=float)
        self.theta_md = np.array(est.theta_md, dtype=float)
        self.theta_d = np.array(est.theta_d, dtype=float)
        self.dF = 0.0
        self.s = np.zeros(2)
        self.qr_dot = np.zeros(2)
        self.R_angle = 0.0
        self.Rd = np.zeros(2)
        self.d_hat = np.zeros(2)
        self._prev_Rd: Array | None = None
        self._prev_qr_dot: Array | None = None

    # ------------------------------------------------------------------
    def rotated_normal(self, s_bar: Array, d_hat: Array) -> Array:
        """R d_hat : (2,), the unit normal rotated to be orthogonal to s_bar (36)."""
        if self.options.rotation == "identity":
            return d_hat
        ns = math.hypot(s_bar[0], s_bar[1])
        if ns == 0.0 or not math.isfinite(ns):
            return d_hat
        Rd = np.array([-s_bar[1], s_bar[0]]) / ns
        cos_angle = Rd @ d_hat
        if cos_angle < 0.0:
            Rd = -Rd
            cos_angle = -cos_angle
        if self._guard_cos is not None and cos_angle < self._guard_cos:
            return d_hat
        return Rd

    def step(self, meas: Measurement, ref: Reference) -> Array:
        """Torque tau : (2,) N m for this sample (31); then the update laws (32)-(35).

        Parameters
        ----------
        meas : Measurement
            q (rad), qd (rad/s), x (px), xdot (px/s, measured), lam (N, measured).
        ref : Reference
            x_d (px), xd_d (px/s), xdd_d (px/s^2), lam_d (N).
        """
        g = self.gains
        kin = self.kin
        dt = self.dt
        q, qd, lam = meas.q, meas.qd, meas.lam
        alpha, beta, gamma, K = g.alpha, g.beta, g.gamma, g.K
        # 1. estimated Jacobians
        im = self.image_model
        Jh = im.jacobian(q, self.theta_ki)
        Jmh = kin.task_jacobian(q, self.theta_f)
        if self.options.jacobian_inverse == "dls":
            mu = self.options.dls_damping
            Jh_inv = np.linalg.solve(Jh.T @ Jh + mu * mu * np.eye(Jh.shape[1]), Jh.T)
        else:
            Jh_inv = np.linalg.inv(Jh)
        Jmh_inv = np.linalg.inv(Jmh)
        JI = Jh @ Jmh_inv
        # d_hat at r_hat = h(q; l_hat)
        r_hat = kin.forward_kinematics(q, self.estimates.link_lengths)
        d_hat = self.estimates.surface.normal(r_hat)
        # 2. errors
        dx = meas.x - ref.x_d
        dx_dot = meas.xdot - ref.xd_d
        dlam = lam - ref.lam_d
        dF = self.dF
        v = ref.xd_d - alpha * dx
        e = Jh @ qd - ref.xd_d + alpha * dx
        # 3.-5. rotation
        Jv = Jh_inv @ v
        s_m = Jmh @ (qd - Jv)
        force_term = dlam + gamma * dF
        s_bar = beta * dF * (JI.T @ (K @ e)) + force_term * s_m
        Rd = self.rotated_normal(s_bar, d_hat)
        # 6. reference velocity and sliding vector: qr_dot = Jh^{-1} v + beta Jmh^{-1} Rd dF
        w = Jmh_inv @ Rd
        qr_dot = Jv + beta * dF * w
        s = qd - qr_dot
        # update-law rates (needed by the directional qr_ddot)
        Y_f = kin.Y_f(q, d_hat)
        Y_md = self.normal_model.Y(q)
        Y_ki = im.Y(q, qd)
        o = self.options
        adapt = o.adapt and not (
            o.safeguard == "deadzone" and math.hypot(dx[0], dx[1]) < o.deadzone_px
        )
        est0 = self.estimates
        if adapt:
            th_f_dot = g.L_f @ (Y_f.T @ s) * lam
            th_md_dot = g.L_md @ (Y_md.T @ s) * lam
            th_ki_dot = 2.0 * (g.L_ki @ (Y_ki.T @ (K @ (dx_dot + alpha * dx))))
            if o.safeguard == "sigma":
                th_f_dot = th_f_dot - o.sigma * (self.theta_f - est0.theta_f)
                th_md_dot = th_md_dot - o.sigma * (self.theta_md - est0.theta_md)
                th_ki_dot = th_ki_dot - o.sigma * (self.theta_ki - est0.theta_ki)
        # 7. qr_ddot
        method = self.options.qr_ddot
        if method == "directional":
            Rd_dot = np.zeros(2) if self._prev_Rd is None else (Rd - self._prev_Rd) / dt
            Jh_dot = im.jacobian_dot(q, qd, self.theta_ki)
            Jmh_dot = kin.task_jacobian_dot(q, qd, self.theta_f)
            if adapt:
                Jh_dot = Jh_dot + im.jacobian(q, th_ki_dot)
                Jmh_dot = Jmh_dot + kin.task_jacobian(q, th_f_dot)
            v_dot = ref.xdd_d - alpha * dx_dot
            qr_ddot = Jh_inv @ (v_dot - Jh_dot @ Jv) + beta * (
                Jmh_inv @ (Rd_dot * dF + Rd * dlam - Jmh_dot @ (w * dF))
            )
        elif method == "difference":
            qr_ddot = (
                np.zeros(2) if self._prev_qr_dot is None else (qr_dot - self._prev_qr_dot) / dt
            )
        else:
            qr_ddot = np.zeros(2)
        # 8. torque (31)
        Y_d = two_link_Y_d(q, qd, qr_dot, qr_ddot, self.options.gravity)
        tau = (
            -Jh.T @ (K @ e)
            + Y_d @ self.theta_d
            - (Y_md @ self.theta_md) * lam
            - (Jmh.T @ d_hat) * lam
            + (Jmh.T @ Rd) * force_term
        )
        # diagnostics of this sample
        self.s = s
        self.qr_dot = qr_dot
        self.Rd = Rd
        self.d_hat = d_hat
        self.R_angle = math.atan2(d_hat[0] * Rd[1] - d_hat[1] * Rd[0], d_hat @ Rd)
        self._prev_Rd = Rd
        self._prev_qr_dot = qr_dot
        # 9. updates, explicit Euler after tau
        if adapt:
            th_d_dot = -(g.L_d @ (Y_d.T @ s))
            if o.safeguard == "sigma":
                th_d_dot = th_d_dot - o.sigma * (self.theta_d - est0.theta_d)
            self.theta_d = self.theta_d + dt * th_d_dot
            self.theta_f = self.theta_f + dt * th_f_dot
            self.theta_md = self.theta_md + dt * th_md_dot
            self.theta_ki = self.theta_ki + dt * th_ki_dot
            if o.safeguard == "projection":
                self.theta_d = _project_ball(self.theta_d, est0.theta_d, o.radii[0])
                self.theta_f = _project_ball(self.theta_f, est0.theta_f, o.radii[1])
                self.theta_md = _project_ball(self.theta_md, est0.theta_md, o.radii[2])
                self.theta_ki = _project_ball(self.theta_ki, est0.theta_ki, o.radii[3])
        self.dF = dF + dt * dlam
        return tau


def _project_ball(theta: Array, centre: Array, radius: float) -> Array:
    """The point of the ball ``|theta - centre| <= radius`` closest to theta."""
    d = theta - centre
    n = float(np.linalg.norm(d))
    return theta if n <= radius else centre + d * (radius / n)


def as_gain_matrix(value: ArrayLike, size: int) -> Array:
    """A gain given as a scalar (times the identity) or a (size, size) matrix."""
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        return float(a) * np.eye(size)
    return a.copy()
