"""The constrained plant of a spatial (URDF) arm: SPEC sections 1 and 8 in three dimensions.

The arm's terms come from Pinocchio (:meth:`visforce.spatial.arm.SpatialArm.terms`: M by CRBA,
``C qd + g`` by RNEA, the tool point's Jacobian and drift), the surface's from the compiled 3-D
kernels (:mod:`visforce.core.surface3`), and the KKT solve with Baumgarte stabilisation is the
one of the planar plant, :func:`visforce.core.plant.contact_accel` (one home of the constrained
dynamics, for any task dimension). Integration: classical RK4 under a held torque.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from visforce.core.plant import contact_accel
from visforce.core.surface3 import surface3_eval
from visforce.spatial.arm import SpatialArm

Array = NDArray[np.float64]


@dataclass
class SpatialPlant:
    """A URDF arm whose tool point is held on a rigid 3-D surface.

    Parameters
    ----------
    arm : SpatialArm
        The truth (with the grasped tool, if any).
    surface : a :mod:`visforce.spatial.surfaces` surface (``Plane3``, ``Sphere``, ``Cylinder``,
        ``SineField``)
    contact_friction : float or (3, 3), N s/m
        Viscous contact friction B_t (a scalar is isotropic).
    baumgarte : float, 1/s
        Baumgarte rate w of the constraint (0: none).
    """

    arm: SpatialArm
    surface: object
    contact_friction: float | Array = 1.0
    baumgarte: float = 50.0
    _w: dict = field(init=False, repr=False)

    def __post_init__(self) -> None:
        Bt = np.asarray(self.contact_friction, dtype=float)
        Bt = Bt * np.eye(3) if Bt.ndim == 0 else Bt
        if Bt.shape != (3, 3) or not np.all(np.isfinite(Bt)):
            raise ValueError("contact_friction must be a finite scalar or a (3, 3) matrix, N s/m")
        self.contact_friction = np.ascontiguousarray(Bt)
        if not (math.isfinite(self.baumgarte) and self.baumgarte >= 0.0):
            raise ValueError(f"baumgarte must be >= 0 1/s, got {self.baumgarte!r}")
        n = self.arm.n
        e = np.empty
        self._w = {"g": e(3), "H": e((3, 3)), "L": e((n, n)), "u": e(n), "v": e(n), "D": e(n),
                   "rd": e(3), "fr": e(3), "cd": e(2),
                   "B": np.ascontiguousarray(self.arm.B, dtype=float)}  # fmt: skip

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.arm.n

    def constrained_dynamics(
        self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike
    ) -> tuple[Array, float]:
        """qdd : (n,) rad/s^2 and lambda : N (along the surface normal; > 0 pushes) at (q, qd)
        under tau (n,) N m, from the KKT system of SPEC section 1."""
        q = np.ascontiguousarray(q, dtype=float)
        qd = np.ascontiguousarray(qd, dtype=float)
        tau = np.ascontiguousarray(tau, dtype=float)
        M, h, J, jd = self.arm.terms(q, qd)
        w = self._w
        r = self.arm.tool_position(q)
        psi = surface3_eval(self.surface.kind, self.surface.params, r, w["g"], w["H"])
        qdd = np.empty(self.n)
        lam = contact_accel(
            np.ascontiguousarray(M), np.ascontiguousarray(h), np.ascontiguousarray(J),
            np.ascontiguousarray(jd), w["B"], self.contact_friction, float(psi), w["g"], w["H"],
            float(self.baumgarte), qd, tau, qdd, w["L"], w["u"], w["v"], w["D"], w["rd"], w["fr"],
            w["cd"],
        )  # fmt: skip
        return qdd, float(lam)

    def contact_force(self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike) -> float:
        """lambda : N, the contact force at (q, qd) under tau."""
        return self.constrained_dynamics(q, qd, tau)[1]

    def step(
        self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike, dt: float, substeps: int = 2
    ) -> tuple[Array, Array]:
        """Advance (q, qd) by dt seconds under the held torque tau (RK4, ``substeps`` steps)."""
        q = np.array(q, dtype=float)
        qd = np.array(qd, dtype=float)
        h = dt / substeps
        f = self.constrained_dynamics
        for _ in range(substeps):
            a1, _ = f(q, qd, tau)
            a2, _ = f(q + 0.5 * h * qd, qd + 0.5 * h * a1, tau)
            v2 = qd + 0.5 * h * a1
            v3 = qd + 0.5 * h * a2
            a3, _ = f(q + 0.5 * h * v2, v3, tau)
            v4 = qd + h * a3
            a4, _ = f(q + h * v3, v4, tau)
            q = q + (h / 6.0) * (qd + 2.0 * v2 + 2.0 * v3 + v4)
            qd = qd + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        return q, qd

    def energy(self, q: ArrayLike, qd: ArrayLike) -> float:
        """Mechanical energy T + U : J (Pinocchio's kinetic and potential energy)."""
        model, data = self.arm.model, self.arm.data
        q = np.asarray(q, dtype=float)
        T = pin.computeKineticEnergy(model, data, q, np.asarray(qd, dtype=float))
        return float(T + pin.computePotentialEnergy(model, data, q))

    def constraint_violation(self, q: ArrayLike) -> float:
        """``Psi / |grad Psi|`` : m at the tool point (negative: penetration)."""
        w = self._w
        psi = surface3_eval(self.surface.kind, self.surface.params, self.arm.tool_position(q),
                            w["g"], w["H"])  # fmt: skip
        return float(psi / np.linalg.norm(w["g"]))
