"""The constrained plant: a planar arm whose tool is held on a rigid surface (SPEC section 1).

Dynamics (9)::

    M(q) qdd + C(q, qd) qd + B qd + g(q) + J_m^T B_t J_m qd = tau + D^T lambda,  D = d^T J_m

with the contact a bilateral rigid constraint ``Psi(h(q)) = 0``. ``qdd`` and the multiplier
``lambda`` come from one KKT solve; the constraint's acceleration equation carries Baumgarte
stabilisation ``Psi_ddot + 2 w Psi_dot + w^2 Psi = 0``, normalised by ``|grad Psi|``::

    [[M, -D^T], [D, 0]] [qdd; lambda] =
        [tau - n(q, qd);
         -(rd^T H rd + grad Psi^T Jdot_m qd + 2 w Psi_dot + w^2 Psi) / |grad Psi|].

Integration: classical RK4 with the torque held (zero-order hold) over each control period.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from visforce.robot import PlanarArm
from visforce.surface import Surface

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ConstrainedPlant:
    """Arm + rigid contact surface.

    Parameters
    ----------
    arm : PlanarArm
    surface : Surface
    contact_friction : float or (2, 2), N s/m
        Tangential viscous contact friction B_t (a scalar means isotropic ``bt I``).
    baumgarte : float, 1/s
        Baumgarte stabilisation rate w (0 disables it).
    """

    arm: PlanarArm
    surface: Surface
    contact_friction: float | Array = 1.0
    baumgarte: float = 50.0

    def __post_init__(self) -> None:
        Bt = np.asarray(self.contact_friction, float)
        Bt = Bt * np.eye(2) if Bt.ndim == 0 else Bt
        object.__setattr__(self, "contact_friction", Bt)

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.arm.n

    def friction_matrix(self, q: ArrayLike) -> Array:
        """B + J_m^T B_t J_m : (n, n) N m s/rad, the total dissipation of eq. (46)."""
        Jm = self.arm.jacobian(q)
        return self.arm.joint_friction_matrix + Jm.T @ self.contact_friction @ Jm

    def constrained_dynamics(
        self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike
    ) -> tuple[Array, float]:
        """Solve the KKT system for the joint accelerations and the contact force.

        Parameters
        ----------
        q : (n,) rad
        qd : (n,) rad/s
        tau : (n,) N m

        Returns
        -------
        qdd : (n,) rad/s^2
        lam : float, N
            Contact force magnitude along the unit normal d (positive: the surface pushes).
        """
        arm = self.arm
        n = arm.n
        Jm = arm.jacobian(q)
        r = arm.forward_kinematics(q)
        rd = Jm @ qd
        M = arm.mass_matrix(q)
        nvec = (
            arm.coriolis_vector(q, qd)
            + arm.joint_friction_matrix @ qd
            + arm.gravity_torque(q)
            + Jm.T @ (self.contact_friction @ rd)
        )
        grad = self.surface.gradient(r)
        gnorm = math.hypot(grad[0], grad[1])
        H = self.surface.hessian(r)
        psi = self.surface.value(r)
        psid = grad @ rd
        w = self.baumgarte
        D = (grad / gnorm) @ Jm
        rhs_c = -(rd @ H @ rd + grad @ arm.jacobian_dot_qd(q, qd) + 2 * w * psid + w * w * psi)
        A = np.empty((n + 1, n + 1))
        A[:n, :n] = M
        A[:n, n] = -D
        A[n, :n] = D
        A[n, n] = 0.0
        b = np.empty(n + 1)
        b[:n] = np.asarray(tau, float) - nvec
        b[n] = rhs_c / gnorm
        sol = np.linalg.solve(A, b)
        return sol[:n], float(sol[n])

    def contact_force(self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike) -> float:
        """lambda : N, the contact force for the state (q, qd) under torque tau."""
        return self.constrained_dynamics(q, qd, tau)[1]

    def step(
        self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike, dt: float, substeps: int = 2
    ) -> tuple[Array, Array]:
        """Advance (q, qd) by dt seconds under the held torque tau (RK4, ``substeps`` steps)."""
        q = np.asarray(q, float)
        qd = np.asarray(qd, float)
        h = dt / substeps
        f = self.constrained_dynamics
        for _ in range(substeps):
            a1, _ = f(q, qd, tau)
            q2 = q + 0.5 * h * qd
            v2 = qd + 0.5 * h * a1
            a2, _ = f(q2, v2, tau)
            q3 = q + 0.5 * h * v2
            v3 = qd + 0.5 * h * a2
            a3, _ = f(q3, v3, tau)
            q4 = q + h * v3
            v4 = qd + h * a3
            a4, _ = f(q4, v4, tau)
            q = q + (h / 6.0) * (qd + 2 * v2 + 2 * v3 + v4)
            qd = qd + (h / 6.0) * (a1 + 2 * a2 + 2 * a3 + a4)
        return q, qd

    def energy(self, q: ArrayLike, qd: ArrayLike) -> float:
        """Mechanical energy T + U : J."""
        return self.arm.kinetic_energy(q, qd) + self.arm.potential_energy(q)

    def constraint_violation(self, q: ArrayLike) -> float:
        """Signed distance of the tool from the surface, ``Psi / |grad Psi|`` : m."""
        return self.surface.distance(self.arm.forward_kinematics(q))


class TwoLinkKernel:
    """Closed-form scalar KKT solve for 2-link arms: the simulator's fast path.

    Numerically the same model as :meth:`ConstrainedPlant.constrained_dynamics` (tests compare
    the two at random states to 1e-10 relative) but written in plain floats: ~9 us a call against
    ~370 us for the small-array NumPy path at n = 2 (measured on the 2-core development machine).
    The KKT system is solved by its Schur complement:
    ``lambda = (c - D M^{-1} b) / (D M^{-1} D^T)``, ``qdd = M^{-1} (b + D^T lambda)``.
    """

    def __init__(self, plant: ConstrainedPlant) -> None:
        arm = plant.arm
        if arm.n != 2:
            raise ValueError("TwoLinkKernel needs a 2-link arm")
        l1, l2 = (float(v) for v in arm.link_lengths)
        m1, m2 = (float(v) for v in arm.link_masses)
        lc1, lc2 = (float(v) for v in arm.com_fractions * arm.link_lengths)
        I1, I2 = (float(v) for v in arm.inertias)
        self.l1, self.l2 = l1, l2
        self.a1 = I1 + m1 * lc1**2 + I2 + m2 * (l1**2 + lc2**2)
        self.a2 = I2 + m2 * lc2**2
        self.a3 = m2 * l1 * lc2
        self.ga4 = arm.gravity * (m1 * lc1 + m2 * l1)
        self.ga5 = arm.gravity * m2 * lc2
        B = arm.joint_friction_matrix
        self.B = (float(B[0, 0]), float(B[0, 1]), float(B[1, 0]), float(B[1, 1]))
        Bt = plant.contact_friction
        self.Bt = (float(Bt[0, 0]), float(Bt[0, 1]), float(Bt[1, 0]), float(Bt[1, 1]))
        self.w = float(plant.baumgarte)
        self.terms = plant.surface.terms

    def accel(
        self, q1: float, q2: float, w1: float, w2: float, t1: float, t2: float
    ) -> tuple[float, float, float]:
        """(qdd_1, qdd_2, lambda) for the state (q, qd) = ((q1, q2), (w1, w2)) and torque."""
        l1, l2, a3 = self.l1, self.l2, self.a3
        c1, s1 = math.cos(q1), math.sin(q1)
        c12, s12 = math.cos(q1 + q2), math.sin(q1 + q2)
        c2, s2 = math.cos(q2), math.sin(q2)
        J00 = -l1 * s1 - l2 * s12
        J01 = -l2 * s12
        J10 = l1 * c1 + l2 * c12
        J11 = l2 * c12
        rx = l1 * c1 + l2 * c12
        ry = l1 * s1 + l2 * s12
        rdx = J00 * w1 + J01 * w2
        rdy = J10 * w1 + J11 * w2
        M11 = self.a1 + 2.0 * a3 * c2
        M12 = self.a2 + a3 * c2
        M22 = self.a2
        h = -a3 * s2
        B00, B01, B10, B11 = self.B
        T00, T01, T10, T11 = self.Bt
        fx = T00 * rdx + T01 * rdy
        fy = T10 * rdx + T11 * rdy
        n1 = h * (2.0 * w1 * w2 + w2 * w2) + B00 * w1 + B01 * w2 + J00 * fx + J10 * fy
        n2 = -h * w1 * w1 + B10 * w1 + B11 * w2 + J01 * fx + J11 * fy
        if self.ga4 != 0.0 or self.ga5 != 0.0:
            n1 += self.ga4 * c1 + self.ga5 * c12
            n2 += self.ga5 * c12
        psi, gx, gy, hxx, hxy, hyy = self.terms(rx, ry)
        gn = math.hypot(gx, gy)
        W1 = w1
        W12 = w1 + w2
        jdx = -(l1 * W1 * W1 * c1 + l2 * W12 * W12 * c12)
        jdy = -(l1 * W1 * W1 * s1 + l2 * W12 * W12 * s12)
        psid = gx * rdx + gy * rdy
        w = self.w
        c = (
            -(
                rdx * (hxx * rdx + hxy * rdy)
                + rdy * (hxy * rdx + hyy * rdy)
                + gx * jdx
                + gy * jdy
                + 2.0 * w * psid
                + w * w * psi
            )
            / gn
        )
        dx_, dy_ = gx / gn, gy / gn
        D1 = dx_ * J00 + dy_ * J10
        D2 = dx_ * J01 + dy_ * J11
        b1 = t1 - n1
        b2 = t2 - n2
        det = M11 * M22 - M12 * M12
        # M^{-1} b and M^{-1} D^T
        mb1 = (M22 * b1 - M12 * b2) / det
        mb2 = (M11 * b2 - M12 * b1) / det
        md1 = (M22 * D1 - M12 * D2) / det
        md2 = (M11 * D2 - M12 * D1) / det
        lam = (c - (D1 * mb1 + D2 * mb2)) / (D1 * md1 + D2 * md2)
        return mb1 + md1 * lam, mb2 + md2 * lam, lam

    def step(
        self, q1: float, q2: float, w1: float, w2: float, t1: float, t2: float, dt: float, sub: int
    ) -> tuple[float, float, float, float]:
        """RK4 over dt with ``sub`` substeps under the held torque; returns (q1, q2, w1, w2)."""
        h = dt / sub
        hh = 0.5 * h
        f = self.accel
        for _ in range(sub):
            a1, b1, _ = f(q1, q2, w1, w2, t1, t2)
            v1, u1 = w1 + hh * a1, w2 + hh * b1
            a2, b2, _ = f(q1 + hh * w1, q2 + hh * w2, v1, u1, t1, t2)
            v2, u2 = w1 + hh * a2, w2 + hh * b2
            a3, b3, _ = f(q1 + hh * v1, q2 + hh * u1, v2, u2, t1, t2)
            v3, u3 = w1 + h * a3, w2 + h * b3
            a4, b4, _ = f(q1 + h * v2, q2 + h * u2, v3, u3, t1, t2)
            q1 += (h / 6.0) * (w1 + 2.0 * v1 + 2.0 * v2 + v3)
            q2 += (h / 6.0) * (w2 + 2.0 * u1 + 2.0 * u2 + u3)
            w1 += (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            w2 += (h / 6.0) * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
        return q1, q2, w1, w2
