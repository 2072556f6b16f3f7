"""Baseline controllers the paper argues against, to compare with its adaptive law.

Each is stepped like :class:`~visforce.control.cheah2010.Cheah2010Controller` (measurement in,
torque out) and implements the same :class:`~visforce.control.base.Controller` protocol, the
logged attributes (``theta_*``, ``dF``, ``s``, ``R_angle``) included, so that the simulator logs
it alike (:class:`_Base` documents their values for the baselines). What a baseline believes is
handed in explicitly as a :class:`ModelBelief`; the model-based ones (``arimoto``,
``hybrid-known``) are given the truth by the harness (``visforce compare``), which records it in
the run's resolved scenario.

Dynamics ``M qdd + C qd + B qd + g + J_m^T B_t J_m qd = tau + D^T lambda``, ``D = d^T J_m``; all
terms ``M a + C(q, qd) v + ...`` are evaluated through the 2-link regressor ``Y_d(q, qd, v, a)
theta_d`` with the believed ``theta_d``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from visforce.control.base import Measurement, Reference
from visforce.estimators.dynamics import two_link_Y_d
from visforce.estimators.kinematics import PlanarImageKinematics

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ModelBelief:
    """The models a baseline uses (the truth, for the model-based baselines).

    Attributes
    ----------
    link_lengths : (2,) m
    theta_d : (10,) dynamic parameters of ``Y_d``
    surface : Surface, believed constraint surface (gives d and its Hessian)
    camera : Camera, believed camera (projection, image Jacobian, back-projection)
    gravity : float, m/s^2 (along -y)
    """

    link_lengths: Array
    theta_d: Array
    surface: object
    camera: object
    gravity: float = 0.0


@dataclass(frozen=True)
class BaselineGains:
    """Gains of the baselines (docstrings of each class say which it uses).

    Attributes
    ----------
    alpha : float, 1/s, position error gain in the reference velocity (eqs. 11, 12)
    K_s : float, N m s/rad, sliding-vector feedback gain
    force_integral : float, 1/s, gain on the force-error integral dF
    kp : float, 1/s^2, task-space position gain (hybrid-known)
    kv : float, 1/s, task-space velocity gain (hybrid-known)
    """

    alpha: float = 10.0
    K_s: float = 20.0
    force_integral: float = 5.0
    kp: float = 400.0
    kv: float = 40.0


def _central(f, x: Array, direction: Array, h: float = 1e-6) -> Array:
    """Directional derivative of f at x along ``direction`` by a central difference."""
    nrm = float(np.linalg.norm(direction))
    if nrm == 0.0:
        return np.zeros_like(f(x))
    step = h / nrm
    return (f(x + step * direction) - f(x - step * direction)) / (2.0 * step)


@dataclass
class _Base:
    """What every baseline shares: its belief, gains, period, and the logged attributes.

    The :class:`~visforce.control.base.Controller` protocol's logged attributes, one
    implementation for all baselines (:meth:`reset` sets them, :meth:`step` keeps them current):

    - ``theta_d`` (10,): the believed dynamic parameters ``belief.theta_d``, constant (the
      baselines do not adapt; the log shows the model they use);
    - ``theta_f`` (2,): the believed link lengths ``belief.link_lengths``, constant (the
      ``singular`` monitor reads J_m_hat from them);
    - ``theta_md``, ``theta_ki`` (0,): empty - no baseline estimates the normal's moment term or
      an image Jacobian (``naive-image`` holds its fixed J_hat as ``theta_ki_hat``);
    - ``dF`` N s: the force-error integral ``sum dt (lambda - lambda_d)`` (every baseline has one);
    - ``s`` (2,) rad/s: the sliding vector of the law where it has one (``arimoto``: eq. 11,
      ``naive-image``: eq. 12; zeros before the first step), NaN where it has none
      (``hybrid``: :attr:`HAS_SLIDING_VECTOR` is False);
    - ``R_angle`` rad: 0 - the baselines push along the believed normal itself (``R = I``).
    """

    belief: ModelBelief
    gains: BaselineGains
    dt: float
    kin: PlanarImageKinematics = field(init=False)

    #: whether the law has a sliding vector ``s`` (else the logged ``s`` is NaN)
    HAS_SLIDING_VECTOR = True

    def __post_init__(self) -> None:
        self.kin = PlanarImageKinematics(2)
        self.reset()

    def reset(self) -> None:
        """Zero force integral, no history; the logged attributes at their initial values."""
        self.dF = 0.0
        self.s = np.zeros(2) if self.HAS_SLIDING_VECTOR else np.full(2, np.nan)
        self.R_angle = 0.0
        self.theta_d = np.array(self.belief.theta_d, float)
        self.theta_f = np.array(self.belief.link_lengths, float)
        self.theta_md = np.zeros(0)
        self.theta_ki = np.zeros(0)
        self._prev_qr_dot: Array | None = None

    def _advance(self, meas: Measurement, ref: Reference, s: Array | None = None) -> None:
        """End of a step: the force integral, and the sliding vector where the law has one."""
        if s is not None:
            self.s = s
        self.dF += self.dt * (meas.lam - ref.lam_d)

    # the believed constraint in joint space
    def _normal(self, q: Array) -> tuple[Array, Array, Array]:
        l = self.belief.link_lengths
        r = self.kin.forward_kinematics(q, l)
        Jm = self.kin.task_jacobian(q, l)
        d = self.belief.surface.normal(r)
        return r, Jm, d

    def _projection(self, q: Array) -> Array:
        """Q(q) = I - D^T D / |D|^2 (eq. 11)."""
        _, Jm, d = self._normal(q)
        D = d @ Jm
        return np.eye(2) - np.outer(D, D) / (D @ D)

    def _desired_joint_path(self, ref: Reference) -> tuple[Array, Array, Array]:
        """q_d, qd_d, qdd_d from the believed camera and exact inverse kinematics."""
        cam = self.belief.camera
        l = self.belief.link_lengths
        r_d = cam.back_project(ref.x_d)
        JI = cam.jacobian(r_d)
        rd_d = np.linalg.solve(JI, ref.xd_d)
        JI_dot = _central(cam.jacobian, r_d, rd_d)
        rdd_d = np.linalg.solve(JI, ref.xdd_d - JI_dot @ rd_d)
        q_d = _two_link_ik(r_d, l)
        Jm = self.kin.task_jacobian(q_d, l)
        qd_d = np.linalg.solve(Jm, rd_d)
        qdd_d = np.linalg.solve(Jm, rdd_d - self.kin.task_jacobian_dot(q_d, qd_d, l) @ qd_d)
        return q_d, qd_d, qdd_d


def _two_link_ik(r: Array, l: Array) -> Array:
    l1, l2 = l
    c2 = (r[0] ** 2 + r[1] ** 2 - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    q2 = math.acos(max(-1.0, min(1.0, c2)))  # elbow up, as the scenarios start
    q1 = math.atan2(r[1], r[0]) - math.atan2(l2 * math.sin(q2), l1 + l2 * math.cos(q2))
    return np.array([q1, q2])


class ArimotoController(_Base):
    """Joint-space projection method, eq. (11) (Sec. II; Arimoto [26]), exact models.

    ``s = qd - Q(q) (qd_d - alpha dq)``, ``dq = q - q_d``, ``Q = I - D^T D / |D|^2``, with q_d from
    the exact inverse kinematics of the back-projected image path, and::

        tau = Y_d(q, qd, qr_dot, qr_ddot) theta_d - K_s s - D^T (lambda_d - force_integral dF)

    ``qr_dot = Q (qd_d - alpha dq)``; ``qr_ddot = Qdot (qd_d - alpha dq) + Q (qdd_d - alpha (qd -
    qd_d))`` (Qdot by a central difference along qd). With D s = 0 the closed loop is
    ``M sdot + (C + B + J^T B_t J + K_s) s = D^T (lambda - lambda_d + force_integral dF)``.
    Gains: ``alpha``, ``K_s``, ``force_integral``.
    """

    def step(self, meas: Measurement, ref: Reference) -> Array:
        g = self.gains
        q, qd = meas.q, meas.qd
        q_d, qd_d, qdd_d = self._desired_joint_path(ref)
        v = qd_d - g.alpha * (q - q_d)
        Q = self._projection(q)
        qr_dot = Q @ v
        Q_dot = _central(self._projection, q, qd)
        qr_ddot = Q_dot @ v + Q @ (qdd_d - g.alpha * (qd - qd_d))
        s = qd - qr_dot
        _, Jm, d = self._normal(q)
        D = d @ Jm
        Y = two_link_Y_d(q, qd, qr_dot, qr_ddot, self.belief.gravity)
        tau = Y @ self.theta_d - g.K_s * s - D * (ref.lam_d - g.force_integral * self.dF)
        self._advance(meas, ref, s)
        return tau


class NaiveImageController(_Base):
    """The image-space sliding vector of eq. (12) with the estimated projection (Sec. II).

    ``s = qd - Q_hat(q) J_hat^{-1} (xd_d - alpha dx)``, ``Q_hat = I - D_hat^T D_hat / |D_hat|^2``,
    ``D_hat = d_hat^T J_m_hat``, all from the scenario's *initial estimates* (no adaptation)::

        tau = Y_d(q, qd, qr_dot, qr_ddot) theta_d_hat - K_s s
              - D_hat^T (lambda_d - force_integral dF)

    with qr_ddot the backward difference of qr_dot. The paper's point (13): ``s^T D_hat^T =
    qd^T D_hat^T`` is not zero, so motion and force stay coupled. Gains: ``alpha``, ``K_s``,
    ``force_integral``.
    """

    def __init__(self, belief: ModelBelief, gains: BaselineGains, dt: float, theta_ki: Array):
        self.theta_ki_hat = np.asarray(theta_ki, float)
        super().__init__(belief, gains, dt)

    def step(self, meas: Measurement, ref: Reference) -> Array:
        g = self.gains
        q, qd = meas.q, meas.qd
        Jh = self.kin.image_jacobian(q, self.theta_ki_hat)
        Q = self._projection(q)
        qr_dot = Q @ np.linalg.solve(Jh, ref.xd_d - g.alpha * (meas.x - ref.x_d))
        prev = self._prev_qr_dot
        qr_ddot = np.zeros(2) if prev is None else (qr_dot - prev) / self.dt
        self._prev_qr_dot = qr_dot
        s = qd - qr_dot
        _, Jm, d = self._normal(q)
        D = d @ Jm
        Y = two_link_Y_d(q, qd, qr_dot, qr_ddot, self.belief.gravity)
        tau = Y @ self.theta_d - g.K_s * s - D * (ref.lam_d - g.force_integral * self.dF)
        self._advance(meas, ref, s)
        return tau


class HybridKnownController(_Base):
    """Computed-torque hybrid vision/force control with exact models (in the spirit of [16]).

    The image error is mapped to the task space through the exact camera,
    ``e_r = J_I(r)^{-1} (x_d - x)``; the commanded tool acceleration is tangential PD plus the
    feed-forward of the back-projected path, and the normal acceleration the constraint demands::

        a = t t^T (rdd_d + kv (rd_d - rd) + kp e_r) - d (rd^T H rd) / |grad Psi|
        qdd_cmd = J_m^{-1} (a - Jdot_m qd),  lambda_cmd = lambda_d - force_integral dF
        tau = M qdd_cmd + n(q, qd) - D^T lambda_cmd     (= Y_d(q, qd, qd, qdd_cmd) theta_d - ...)

    With exact models the rigid contact then gives ``qdd = qdd_cmd`` and ``lambda = lambda_cmd``.
    Gains: ``kp``, ``kv``, ``force_integral``. The law has no sliding vector: the logged ``s``
    is NaN.
    """

    HAS_SLIDING_VECTOR = False

    def step(self, meas: Measurement, ref: Reference) -> Array:
        g = self.gains
        cam = self.belief.camera
        q, qd = meas.q, meas.qd
        r, Jm, d = self._normal(q)
        rd = Jm @ qd
        r_d = cam.back_project(ref.x_d)
        JI_d = cam.jacobian(r_d)
        rd_d = np.linalg.solve(JI_d, ref.xd_d)
        rdd_d = np.linalg.solve(JI_d, ref.xdd_d - _central(cam.jacobian, r_d, rd_d) @ rd_d)
        e_r = np.linalg.solve(cam.jacobian(r), ref.x_d - meas.x)
        t = np.array([-d[1], d[0]])
        a_task = rdd_d + g.kv * (rd_d - rd) + g.kp * e_r
        grad = self.belief.surface.gradient(r)
        H = self.belief.surface.hessian(r)
        a = t * (t @ a_task) - d * (rd @ H @ rd) / math.hypot(grad[0], grad[1])
        Jm_dot = self.kin.task_jacobian_dot(q, qd, self.belief.link_lengths)
        qdd_cmd = np.linalg.solve(Jm, a - Jm_dot @ qd)
        lam_cmd = ref.lam_d - g.force_integral * self.dF
        D = d @ Jm
        Y = two_link_Y_d(q, qd, qd, qdd_cmd, self.belief.gravity)
        tau = Y @ self.theta_d - D * lam_cmd
        self._advance(meas, ref)  # no sliding vector: s stays NaN
        return tau
