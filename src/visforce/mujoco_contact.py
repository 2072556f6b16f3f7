"""What the planar and the spatial MuJoCo plants share: one home for MuJoCo's state, stepping and
the tool tip's contact.

:class:`MujocoContact` holds a compiled MJCF (``model``), its state (``data``) and a second
MjData for functional evaluations (``_probe``), and knows the tool tip's sphere geom and site
(both named ``"tip"`` by :func:`visforce.mujoco_mjcf.planar_mjcf` and
:func:`visforce.spatial.mujoco_mjcf.spatial_mjcf`). It steps under a held joint torque
(``qfrc_applied``, N m) and reads the surface's force on the tip as a world vector; the planar
plant (:class:`visforce.mujoco_plant.MujocoPlant`) and the spatial one
(:class:`visforce.spatial.mujoco_plant.SpatialMujocoPlant`) split it into normal and tangential
parts along their own surface's normal. Units: SI (m, kg, s, rad, N).
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


class MujocoContact:
    """A MuJoCo model with a tool-tip contact, driven by joint torques.

    Parameters
    ----------
    xml : str
        The MJCF, with a geom and a site named ``"tip"`` (the tool point).
    n : int
        Number of joints (``nq = nv = n``).
    timestep : float, s
        The model's step (as written in the MJCF).
    """

    def __init__(self, xml: str, n: int, timestep: float) -> None:
        self.xml = xml
        self._n = int(n)
        self.timestep = float(timestep)
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        self._probe = mujoco.MjData(self.model)  # for the functional force at (q, qd, tau)
        self._tip_geom = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "tip")
        self._tip_site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, "tip")
        if self._tip_geom < 0 or self._tip_site < 0:
            raise ValueError('xml: the MJCF needs a geom and a site named "tip"')
        self._f6 = np.zeros(6)
        mujoco.mj_forward(self.model, self.data)

    @property
    def n(self) -> int:
        """Number of joints."""
        return self._n

    def _vec(self, x: ArrayLike, name: str) -> Array:
        v = np.array(x, dtype=np.float64).reshape(-1)
        if v.size != self._n or not np.all(np.isfinite(v)):
            raise ValueError(f"{name} must have {self._n} finite entries, got {v}")
        return v

    def _steps(self, dt: float) -> int:
        dt = float(dt)
        steps = round(dt / self.timestep) if math.isfinite(dt) else 0
        if steps < 1:
            raise ValueError(f"dt must be >= the timestep {self.timestep} s, got {dt!r}")
        return steps

    # ------------------------------------------------------------------ state
    def reset(self, q: ArrayLike, qd: ArrayLike) -> None:
        """Set MuJoCo's state to (q rad, qd rad/s), zero torque, time 0, warm start cleared."""
        q, qd = self._vec(q, "q"), self._vec(qd, "qd")
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:], self.data.qvel[:] = q, qd
        mujoco.mj_forward(self.model, self.data)

    def advance(self, tau: ArrayLike, dt: float) -> None:
        """Hold tau (n,) N m for dt s: ``round(dt / timestep)`` MuJoCo steps, then
        ``mj_forward`` at the new state under the held torque (ValueError when dt is below one
        timestep)."""
        steps = self._steps(dt)
        self.data.qfrc_applied[:] = self._vec(tau, "tau")
        mujoco.mj_step(self.model, self.data, steps)
        mujoco.mj_forward(self.model, self.data)

    def state(self) -> tuple[Array, Array]:
        """(q (n,) rad, qd (n,) rad/s), copies of MuJoCo's state."""
        return self.data.qpos.copy(), self.data.qvel.copy()

    def step(
        self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike, dt: float, substeps: int | None = None
    ) -> tuple[Array, Array]:
        """Advance (q, qd) by dt seconds under the held tau; returns new arrays (q, qd).

        ``reset(q, qd)`` then ``advance(tau, dt)`` (the result depends on the inputs only; the
        plant keeps the new state). ``substeps`` (the rigid plant's RK4 count, which the run
        loops pass) is accepted and not used: the step is ``timestep``.
        """
        self.reset(q, qd)
        self.advance(tau, dt)
        return self.state()

    @property
    def time(self) -> float:
        """Simulated time since the last reset, s."""
        return float(self.data.time)

    # ------------------------------------------------------------------ contact
    def _tip_contacts(self, d: mujoco.MjData) -> Iterator[tuple[int, object]]:
        for i in range(d.ncon):
            c = d.contact[i]
            if c.efc_address >= 0 and self._tip_geom in (c.geom1, c.geom2):
                yield i, c

    def _tip_force(self, d: mujoco.MjData) -> Array:
        """(3,) N, world frame: the surface's force on the tool tip in ``d`` (0 without
        contact)."""
        f = np.zeros(3)
        for i, c in self._tip_contacts(d):
            mujoco.mj_contactForce(self.model, d, i, self._f6)
            fw = c.frame.reshape(3, 3).T @ self._f6[:3]  # on geom2, world frame
            f += fw if c.geom2 == self._tip_geom else -fw
        return f

    def _probe_at(self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike) -> mujoco.MjData:
        """The probe MjData brought forward at (q, qd) under tau (warm start cleared; the
        plant's own state untouched)."""
        d = self._probe
        mujoco.mj_resetData(self.model, d)
        d.qpos[:], d.qvel[:] = self._vec(q, "q"), self._vec(qd, "qd")
        d.qfrc_applied[:] = self._vec(tau, "tau")
        mujoco.mj_forward(self.model, d)
        return d

    def penetration(self) -> float:
        """Deepest penetration of the tip sphere into the surface geometry at the current
        state, m (> 0 inside; MuJoCo's contact distance; 0 without contact)."""
        return max((-float(c.dist) for _, c in self._tip_contacts(self.data)), default=0.0)

    def in_contact(self) -> bool:
        """Whether MuJoCo has an active contact on the tip at the current state."""
        return any(True for _ in self._tip_contacts(self.data))
