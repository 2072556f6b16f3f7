"""A MuJoCo plant: the planar arm with one-sided soft contact and Coulomb friction.

The same arm as :class:`visforce.plant.ConstrainedPlant` (SPEC section 1: masses, centres of mass,
inertias about the COM, joint viscous friction B, gravity along -y), but the contact is MuJoCo's:
one-sided (the surface only pushes), soft (a small penetration carries the force) and with
Coulomb friction (coefficient ``friction``; 0 gives a frictionless contact, ``condim = 1``).
There is no tangential *viscous* contact friction B_t here.

Units: metres, kilograms, seconds, radians, newtons (MuJoCo's model is written in SI).
Defaults (RK4, 0.5 ms, solref (2 ms, 1), solimp d0 0.99): penetration 2.2e-9 m/N (3.4e-8 m at
15 N); free motion within 1e-12 rad of RK4 of robot.py's dynamics; a frictionless slide within
3e-7 rad of the rigid plant over 0.5 s (tests/test_mujoco_plant.py). Not thread-safe (one
MjData): one plant per thread.

Geometry (the MJCF of :func:`planar_mjcf`): the arm lies in the x-y plane, hinges about z, link k
a body at the end of link k-1 with its explicit inertial (mass m_k, COM at ``lc_k`` along the
link, ``izz = I_k``). Only the tool tip collides: a sphere of radius ``tip_radius`` whose centre
is the link end, i.e. the kinematic tool point ``h(q)``. The surface geometry is offset by
``tip_radius`` into the solid (the side ``Psi < 0``), so that the sphere touches it exactly when
``Psi(h(q)) = 0`` and a penetration is ``-Psi / |grad Psi|`` of the tool point:

* :class:`~visforce.surface.PlaneSurface`: a MuJoCo plane (exact; a half-space for collision)
  whose normal is ``d = grad Psi / |grad Psi|``.
* :class:`~visforce.surface.SineSurface`: a chain of thin boxes whose top faces are chords of the
  parallel curve at distance ``tip_radius`` on the ``Psi < 0`` side, vertices spaced
  ``SINE_CHORD`` in arc length, over the part of the curve within the arm's reach (+ 5 cm).
  The chord's sagitta is ``kappa s^2 / 8 <= 4.7e-5 m`` (s = 6 mm; for the IV-B curve the
  parallel curve's kappa <= a^2 / (1 - rho a^2) = 10.3 1/m). Measured with MuJoCo's own
  sphere-box distance, tool point on the true curve, over the reachable curve: -1.1e-6 to
  +5.0e-6 m (535 boxes).

Sign conventions as the rigid plant: the normal force is > 0 when the surface pushes the tool
along ``+d`` (into free space), like lambda; the tangential force is the component along
``t = (-d_y, d_x)`` (d turned +90 degrees about z).
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from visforce.mujoco_contact import MujocoContact
from visforce.mujoco_mjcf import (  # noqa: F401 (planar_mjcf, SINE_CHORD: re-exported)
    SINE_CHORD,
    contact_options,
    planar_mjcf,
)
from visforce.robot import PlanarArm
from visforce.surface import Surface

Array = NDArray[np.float64]


class MujocoPlant(MujocoContact):
    """The arm on a MuJoCo soft, one-sided contact (the interface of ``ConstrainedPlant``).

    Two ways to drive it:

    * functional, like the rigid plant: ``step(q, qd, tau, dt) -> (q, qd)`` resets MuJoCo to
      (q, qd) (solver warm start cleared, so the result depends on the inputs only) and advances;
    * stateful: ``reset(q, qd)``, then ``advance(tau, dt)`` repeatedly, ``state()``.

    The torque is applied as ``qfrc_applied`` (joint torques, N m), held for dt. After each
    advance the model is brought forward (``mj_forward``) at the new state with the held torque,
    so :meth:`contact_force`, :meth:`penetration` and :meth:`in_contact` describe the new state
    under the previous torque (the sensor convention of SPEC section 1).

    Parameters
    ----------
    arm : PlanarArm
    surface : PlaneSurface or SineSurface
    **contact
        ``tip_radius``, ``solref``, ``solimp``, ``friction``, ``timestep``, ``integrator``:
        :func:`~visforce.mujoco_mjcf.contact_options` (defaults, units and checks there).
    marker_rgb, marker_radius, cameras_xml
        As :func:`planar_mjcf`: a rendered marker at the tip and cameras (none by default;
        :class:`visforce.rendered_sensors.RenderedSensors` needs both).
    """

    def __init__(
        self,
        arm: PlanarArm,
        surface: Surface,
        *,
        marker_rgb: tuple[float, float, float] | None = None,
        marker_radius: float = 0.004,
        cameras_xml: str = "",
        **contact,
    ) -> None:
        self.arm = arm
        self.surface = surface
        opts = contact_options(**contact)
        self.xml = planar_mjcf(arm, surface, marker_rgb=marker_rgb, marker_radius=marker_radius,
                               cameras_xml=cameras_xml, **opts._asdict())  # fmt: skip
        self.marker_rgb = None if marker_rgb is None else tuple(float(c) for c in marker_rgb)
        self.marker_radius = float(marker_radius)
        self.tip_radius, self.solref, self.solimp, self.friction, _, self.integrator = opts
        super().__init__(self.xml, arm.n, opts.timestep)

    # ------------------------------------------------------------------ stateful API
    def advance(self, tau: ArrayLike, dt: float, substeps: int | None = None) -> None:
        """Hold the torque tau (n,) N m for dt s: ``round(dt / timestep)`` MuJoCo steps.

        ``substeps`` (optional) makes it that many steps of ``dt / substeps`` instead (the
        model's timestep is changed for the call and restored).
        """
        if substeps is None:
            super().advance(tau, dt)
            return
        m, d = self.model, self.data
        k = int(substeps)
        if k < 1:
            raise ValueError(f"substeps must be >= 1, got {substeps!r}")
        d.qfrc_applied[:] = self._vec(tau, "tau")
        h = m.opt.timestep
        m.opt.timestep = float(dt) / k
        try:
            mujoco.mj_step(m, d, k)
        finally:
            m.opt.timestep = h
        mujoco.mj_forward(m, d)

    def step(
        self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike, dt: float, substeps: int | None = None
    ) -> tuple[Array, Array]:
        """Advance (q, qd) by dt seconds under the held torque tau; returns new arrays (q, qd).

        ``reset(q, qd)`` then ``advance(tau, dt, substeps)``; the plant keeps the new state.
        """
        self.reset(q, qd)
        self.advance(tau, dt, substeps)
        return self.state()

    # ------------------------------------------------------------------ contact
    def _force(self, d: mujoco.MjData) -> tuple[float, float]:
        f = self._tip_force(d)
        dn = self.surface.normal(d.site_xpos[self._tip_site][:2])
        return float(f[:2] @ dn), float(f[0] * -dn[1] + f[1] * dn[0])

    def contact_force(
        self, q: ArrayLike | None = None, qd: ArrayLike | None = None, tau: ArrayLike | None = None
    ) -> tuple[float, float]:
        """(normal N, tangential N): the surface's force on the tool, from MuJoCo's contacts.

        Normal > 0 pushes the tool along ``+d`` (like the rigid plant's lambda); tangential is
        along ``t = (-d_y, d_x)``; both 0 without contact. No arguments: at the current state
        (after :meth:`advance`: the new state under the held torque). With (q rad, qd rad/s,
        tau N m): evaluated at that state on a separate MjData (the plant's state is untouched;
        warm start cleared).
        """
        if q is None and qd is None and tau is None:
            return self._force(self.data)
        if q is None or qd is None or tau is None:
            raise ValueError("contact_force takes no arguments or all of q, qd and tau")
        return self._force(self._probe_at(q, qd, tau))

    def tip_position(self) -> Array:
        """h(q) : (2,) m, the tool point (the tip sphere's centre) at the current state."""
        return self.data.site_xpos[self._tip_site][:2].copy()

    # ------------------------------------------------------------------ as the rigid plant
    def friction_matrix(self, q: ArrayLike) -> Array:
        """B : (n, n) N m s/rad, the viscous dissipation (no viscous contact friction here)."""
        return self.arm.joint_friction_matrix

    def energy(self, q: ArrayLike, qd: ArrayLike) -> float:
        """Mechanical energy T + U of the arm : J (the contact's elastic energy excluded)."""
        return self.arm.kinetic_energy(q, qd) + self.arm.potential_energy(q)

    def constraint_violation(self, q: ArrayLike) -> float:
        """Signed distance of the tool from the surface, ``Psi / |grad Psi|`` : m (< 0 inside)."""
        return self.surface.distance(self.arm.forward_kinematics(q))


class HarnessPlant(MujocoPlant):
    """:class:`MujocoPlant` as the planar harness's plant (``plant.kind = "mujoco"``): the rigid
    plant's interface where the Python loop and the analysis call it.

    ``contact_force(q, qd, tau)`` is the *normal* force only (N; the sensor's lambda), and
    ``contact_friction`` is zero: MuJoCo's contact has no viscous tangential friction B_t (its
    tangential force is Coulomb's, ``plant.friction``), so the analysis's V uses B_t = 0.
    """

    contact_friction = np.zeros((2, 2))

    def contact_force(self, q=None, qd=None, tau=None) -> float:  # type: ignore[override]
        """The normal force (N, > 0 pushes the tool along +d) at (q, qd) under tau."""
        return super().contact_force(q, qd, tau)[0]

    def step(self, q, qd, tau, dt, substeps=None):  # type: ignore[override]
        """:meth:`MujocoContact.step` at ``plant.timestep``: the loop's ``substeps`` (the rigid
        plant's RK4 steps, ``sim.substeps``) is not used, as on the spatial MuJoCo plant (the
        loader checks that the timestep divides the control period)."""
        return MujocoContact.step(self, q, qd, tau, dt)
