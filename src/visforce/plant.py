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

The mathematics is the compiled core's (:mod:`visforce.core.plant`, any n); this class is its
readable front: it builds the kernels' model once (cached on the instance) and wraps
:func:`~visforce.core.plant.accel`, :func:`~visforce.core.plant.contact_force` and
:func:`~visforce.core.plant.step`. For a fast loop of one's own use
:class:`~visforce.fast.FastPlant`.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from visforce.core import plant as _core
from visforce.core.plant import PlantData, PlantModel, make_data, make_plant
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

    def _kernels(self) -> tuple[PlantModel, PlantData]:
        """The compiled model (built once, cached on the instance) and this thread's work arrays."""
        core = self.__dict__.get("_core")
        if core is None:
            model, data = make_plant(self)
            core = (model, threading.local())
            core[1].data = data
            object.__setattr__(self, "_core", core)
        model, local = core
        data = getattr(local, "data", None)
        if data is None:
            data = local.data = make_data(model)
        return model, data

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state.pop("_core", None)  # rebuilt on demand (a thread-local does not pickle)
        return state

    def _vec(self, x: ArrayLike, name: str) -> Array:
        v = np.array(x, dtype=np.float64).reshape(-1)
        if v.size != self.arm.n:
            raise ValueError(f"{name} must have {self.arm.n} entries, got {v.size}")
        return v

    def constrained_dynamics(
        self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike
    ) -> tuple[Array, float]:
        """Solve the KKT system for the joint accelerations and the contact force.

        A wrapper over :func:`visforce.core.plant.accel`.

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
        model, data = self._kernels()
        qdd = np.empty(self.arm.n)
        lam = _core.accel(
            model, data, self._vec(q, "q"), self._vec(qd, "qd"), self._vec(tau, "tau"), qdd
        )
        return qdd, float(lam)

    def contact_force(self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike) -> float:
        """lambda : N, the contact force for the state (q, qd) under torque tau."""
        model, data = self._kernels()
        return float(
            _core.contact_force(
                model, data, self._vec(q, "q"), self._vec(qd, "qd"), self._vec(tau, "tau")
            )
        )

    def step(
        self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike, dt: float, substeps: int = 2
    ) -> tuple[Array, Array]:
        """Advance (q, qd) by dt seconds under the held torque tau (RK4, ``substeps`` steps).

        A wrapper over :func:`visforce.core.plant.step`; returns new arrays (q, qd).
        """
        model, data = self._kernels()
        q = self._vec(q, "q")
        qd = self._vec(qd, "qd")
        _core.step(model, data, q, qd, self._vec(tau, "tau"), float(dt), int(substeps))
        return q, qd

    def energy(self, q: ArrayLike, qd: ArrayLike) -> float:
        """Mechanical energy T + U : J."""
        return self.arm.kinetic_energy(q, qd) + self.arm.potential_energy(q)

    def constraint_violation(self, q: ArrayLike) -> float:
        """Signed distance of the tool from the surface, ``Psi / |grad Psi|`` : m."""
        return self.surface.distance(self.arm.forward_kinematics(q))
