"""The constrained plant as one compiled call per period, for a user's own loop."""

from __future__ import annotations

import numpy as np

from visforce.core.jit import entry
from visforce.core.plant import accel, make_plant, step_force


class FastPlant:
    """The compiled constrained plant for a user's own control loop.

    ::

        fp = FastPlant(plant, q0, qd0, dt=1e-3, substeps=2)
        q, qd = fp.step(tau)      # one period under the held torque tau
        fp.lam                    # contact force at the new state under that torque

    Parameters
    ----------
    plant : visforce.plant.ConstrainedPlant
    q0 : (n,) rad
    qd0 : (n,) rad/s
    dt : float, s
        The period of one :meth:`step`.
    substeps : int
        RK4 steps per period.

    Attributes
    ----------
    q : (n,) rad
        The current joint angles (the plant's own array: copy it to keep it).
    qd : (n,) rad/s
    qdd : (n,) rad/s^2
        Accelerations at the current state under the last torque.
    lam : float, N
        Contact force at the current state under the last torque (0 torque before the first
        step), the force a sensor reads at this sample (SPEC section 1).
    t : float, s
        Time since the start or the last :meth:`reset`.
    """

    def __init__(self, plant, q0, qd0, dt: float = 1e-3, substeps: int = 2) -> None:
        self.model, self.data = make_plant(plant)
        self.n = int(self.model.lengths.size)
        self.dt = float(dt)
        self.substeps = int(substeps)
        if self.substeps < 1 or not self.dt > 0.0:
            raise ValueError("dt must be > 0 and substeps >= 1")
        self.q = np.empty(self.n)
        self.qd = np.empty(self.n)
        self.qdd = np.empty(self.n)
        self._tau = np.zeros(self.n)
        self._call = entry(
            step_force,
            (self.model, self.data, self.q, self.qd, self._tau, self.dt, self.substeps, self.qdd),
        )
        self.reset(q0, qd0)

    def reset(self, q0, qd0) -> None:
        """Restart at (q0, qd0), t = 0, with zero torque."""
        self.q[:] = np.asarray(q0, dtype=np.float64).reshape(self.n)
        self.qd[:] = np.asarray(qd0, dtype=np.float64).reshape(self.n)
        self._tau[:] = 0.0
        self.t = 0.0
        self.lam = float(accel(self.model, self.data, self.q, self.qd, self._tau, self.qdd))

    def step(self, tau):
        """Integrate one period under the held torque tau : (n,) N m.

        Returns
        -------
        q : (n,) rad
        qd : (n,) rad/s
            The new state: the plant's own arrays (:attr:`q`, :attr:`qd`), updated in place by the
            next step; copy them to keep them.
        """
        t = self._tau
        t[:] = tau
        self.lam = self._call(
            self.model, self.data, self.q, self.qd, t, self.dt, self.substeps, self.qdd
        )
        self.t += self.dt
        return self.q, self.qd
