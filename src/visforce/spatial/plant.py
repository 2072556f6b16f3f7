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

from visforce.core.jit import entry, jit
from visforce.core.plant import contact_accel
from visforce.core.surface3 import surface3_eval
from visforce.spatial.arm import SpatialArm

Array = NDArray[np.float64]


#: rows of the integrator state X (8, n) of :func:`_kkt_stage`
_Q0, _V0, _QS, _VS = 0, 1, 2, 3  # the substep's start (q, qd); the stage's evaluation state
_A = 4  # rows 4-7: the stage accelerations a1..a4


@jit
def _kkt_stage(stage, hs, kind, par, Mu, hb, J6, jd, r, B, Bt, w, tau, X, MM, V, S3, H, J, cd):
    """One KKT evaluation at the state (X[2], X[3]) from Pinocchio's raw terms, and one RK4
    stage. Returns lambda : N.

    ``Mu`` (n, n) (upper triangle read), ``hb`` (n,) ``C qd + g``, ``J6`` (6, n) (rows 0-2
    read), ``jd`` (3,), ``r`` (3,): :meth:`SpatialArm.terms_views` at (X[2], X[3]). The mass
    matrix is symmetrised into MM[0] (the lower triangle from the upper one, as
    :func:`~visforce.spatial.arm.symmetrise_upper`), then :func:`surface3_eval` and
    :func:`contact_accel` (L = MM[1]; V rows nv, u, v, D, qdd; S3 rows g, rd, fr).

    ``stage`` -1: evaluation only (qdd in V[4]). 0-3: qdd is the stage's a_{stage+1} (X[4 +
    stage]) and X[2], X[3] become the next stage's state, exactly the arithmetic of classical
    RK4 with step ``hs``; after stage 3 X[0], X[1] are the advanced (q, qd) and X[2], X[3] a
    copy of them (the next substep's first stage).
    """
    n = X.shape[1]
    M = MM[0]
    for i in range(n):
        for j in range(i, n):
            x = Mu[i, j]
            M[i, j] = x
            M[j, i] = x
    for a in range(n):
        V[0, a] = hb[a]
        for k in range(3):
            J[k, a] = J6[k, a]
    g = S3[0]
    psi = surface3_eval(kind, par, r, g, H)
    qdd = V[4] if stage < 0 else X[_A + stage]
    lam = contact_accel(M, V[0], J, jd, B, Bt, psi, g, H, w, X[_VS], tau, qdd, MM[1], V[1],
                        V[2], V[3], S3[1], S3[2], cd)  # fmt: skip
    if stage < 0:
        return lam
    q, qd = X[_Q0], X[_V0]
    half = 0.5 * hs
    for a in range(n):
        if stage == 0:  # a2 at (q + h/2 qd, qd + h/2 a1)
            X[_QS, a] = q[a] + half * qd[a]
            X[_VS, a] = qd[a] + half * X[_A, a]
        elif stage == 1:  # a3 at (q + h/2 v2, v3)
            v2 = qd[a] + half * X[_A, a]
            X[_QS, a] = q[a] + half * v2
            X[_VS, a] = qd[a] + half * X[_A + 1, a]
        elif stage == 2:  # a4 at (q + h v3, v4)
            v3 = qd[a] + half * X[_A + 1, a]
            X[_QS, a] = q[a] + hs * v3
            X[_VS, a] = qd[a] + hs * X[_A + 2, a]
        else:
            a1, a2, a3, a4 = X[_A, a], X[_A + 1, a], X[_A + 2, a], X[_A + 3, a]
            v2 = qd[a] + half * a1
            v3 = qd[a] + half * a2
            v4 = qd[a] + hs * a3
            h6 = hs / 6.0
            qn = q[a] + h6 * (qd[a] + 2.0 * v2 + 2.0 * v3 + v4)
            vn = qd[a] + h6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            X[_Q0, a] = qn
            X[_V0, a] = vn
            X[_QS, a] = qn
            X[_VS, a] = vn
    return lam


def arm_energy(arm: SpatialArm, q: ArrayLike, qd: ArrayLike) -> float:
    """Mechanical energy T + U of ``arm`` at (q rad, qd rad/s) : J (Pinocchio's kinetic and
    potential energy; a contact's excluded)."""
    model, data = arm.model, arm.data
    q = np.asarray(q, dtype=float)
    T = pin.computeKineticEnergy(model, data, q, np.asarray(qd, dtype=float))
    return float(T + pin.computePotentialEnergy(model, data, q))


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
        self._w = {"g": e(3), "H": e((3, 3)), "X": np.zeros((8, n)), "MM": np.zeros((2, n, n)),
                   "V": np.zeros((5, n)), "S3": np.zeros((3, 3)), "J": np.zeros((3, n)),
                   "cd": e(2), "B": np.ascontiguousarray(self.arm.B, dtype=float),
                   "par": np.ascontiguousarray(self.surface.params, dtype=float),
                   "kind": int(self.surface.kind), "entry": None}  # fmt: skip

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_w"] = {**self._w, "entry": None}  # the compiled entry point is rebuilt
        return state

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.arm.n

    def _kkt(self, stage: int, hs: float, tau: Array) -> float:
        """One KKT evaluation at the state in X[2], X[3] (and the RK4 stage ``stage``, see
        :func:`_kkt_stage`): Pinocchio's pass, then one compiled call. Returns lambda : N."""
        w = self._w
        X = w["X"]
        Mu, hb, J6, jd, r = self.arm.terms_views(X[_QS], X[_VS])
        args = (stage, hs, w["kind"], w["par"], Mu, hb, J6, jd, r, w["B"],
                self.contact_friction, float(self.baumgarte), tau, X, w["MM"], w["V"], w["S3"],
                w["H"], w["J"], w["cd"])  # fmt: skip
        k = w["entry"]
        if k is None:  # compiled once per plant for exactly these argument types
            k = w["entry"] = entry(_kkt_stage, args)
        return k(*args)

    def constrained_dynamics(
        self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike
    ) -> tuple[Array, float]:
        """qdd : (n,) rad/s^2 and lambda : N (along the surface normal; > 0 pushes) at (q, qd)
        under tau (n,) N m, from the KKT system of SPEC section 1."""
        X = self._w["X"]
        X[_QS] = q
        X[_VS] = qd
        lam = self._kkt(-1, 0.0, np.ascontiguousarray(tau, dtype=float))
        return self._w["V"][4].copy(), float(lam)

    def contact_force(self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike) -> float:
        """lambda : N, the contact force at (q, qd) under tau."""
        X = self._w["X"]
        X[_QS] = q
        X[_VS] = qd
        return float(self._kkt(-1, 0.0, np.ascontiguousarray(tau, dtype=float)))

    def step(
        self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike, dt: float, substeps: int = 2
    ) -> tuple[Array, Array]:
        """Advance (q, qd) by dt seconds under the held torque tau (RK4, ``substeps`` steps)."""
        X = self._w["X"]
        X[_Q0] = q
        X[_V0] = qd
        X[_QS] = X[_Q0]
        X[_VS] = X[_V0]
        tau = np.ascontiguousarray(tau, dtype=float)
        hs = dt / substeps
        kkt = self._kkt
        for _ in range(substeps):
            kkt(0, hs, tau)
            kkt(1, hs, tau)
            kkt(2, hs, tau)
            kkt(3, hs, tau)
        return X[_Q0].copy(), X[_V0].copy()

    def energy(self, q: ArrayLike, qd: ArrayLike) -> float:
        """Mechanical energy T + U : J (Pinocchio's kinetic and potential energy)."""
        return arm_energy(self.arm, q, qd)

    def constraint_violation(self, q: ArrayLike) -> float:
        """``Psi / |grad Psi|`` : m at the tool point (negative: penetration)."""
        w = self._w
        g = w["g"]
        psi = surface3_eval(w["kind"], w["par"], self.arm.tool_position(q), g, w["H"])
        return float(psi / math.sqrt(g @ g))
