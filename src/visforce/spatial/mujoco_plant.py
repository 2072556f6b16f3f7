"""A MuJoCo plant for URDF arms: the spatial run loop's plant on a one-sided soft contact.

The same arm as :class:`visforce.spatial.plant.SpatialPlant` (the MJCF of
:func:`~visforce.spatial.mujoco_mjcf.spatial_mjcf` shares Pinocchio's masses, inertias, joint
axes, placements, joint friction B and gravity), but the contact is MuJoCo's: one-sided (the
surface only pushes), soft (a small penetration carries the force, ``plant.solref``) and with
Coulomb friction (``plant.friction``; 0: frictionless). There is no viscous tangential contact
friction B_t (``contact_friction`` is zero), and no Baumgarte term.

Units: metres, kilograms, seconds, radians, newtons. Integration: MuJoCo's RK4 at ``timestep``
(default 0.5 ms: two steps per 1 ms control period, as the rigid plant's ``sim.substeps = 2``);
the run loop's ``substeps`` argument is not used (``plant.timestep`` sets the step). Not
thread-safe (one MjData each for the state and the functional force): one plant per thread.

Sign conventions as the rigid plant: the normal force is > 0 when the surface pushes the tool
along the unit normal d into free space (lambda); the tangential force is the rest of the
surface's force on the tool, a (3,) world vector orthogonal to d.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from visforce.mujoco_contact import MujocoContact
from visforce.mujoco_mjcf import contact_options
from visforce.spatial.arm import SpatialArm
from visforce.spatial.mujoco_mjcf import spatial_mjcf
from visforce.spatial.plant import arm_energy

Array = NDArray[np.float64]


class SpatialMujocoPlant(MujocoContact):
    """A URDF arm whose tool tip presses on a surface through MuJoCo's contact.

    The run loop's interface (as :class:`~visforce.spatial.plant.SpatialPlant`):
    ``contact_force(q, qd, tau) -> float``, ``step(q, qd, tau, dt, substeps) -> (q, qd)``,
    ``constraint_violation(q)``, ``energy(q, qd)``, ``contact_friction`` (3, 3) zeros. ``step``
    resets MuJoCo to (q, qd) (warm start cleared: the result depends on the inputs only) and
    holds tau (``qfrc_applied``, N m) for ``round(dt / timestep)`` steps, then brings the model
    forward (``mj_forward``) at the new state under the held torque, so that
    :meth:`contact_forces`, :meth:`penetration` and :meth:`in_contact` without arguments
    describe the new state (the sensor convention of SPEC section 1).

    Parameters
    ----------
    arm : SpatialArm
        The truth (with the grasped tool).
    surface : Plane3 or Sphere
    markers : (P, 3) m, optional
        Flange-frame marker offsets, row 0 the tool point (sites ``marker<k>``).
    marker_colors, marker_radius, cameras_xml
        As :func:`~visforce.spatial.mujoco_mjcf.spatial_mjcf`.
    **contact
        ``tip_radius``, ``solref``, ``solimp``, ``friction``, ``timestep``, ``integrator``:
        :func:`~visforce.mujoco_mjcf.contact_options` (defaults, units and checks there).
    """

    def __init__(
        self,
        arm: SpatialArm,
        surface,
        *,
        markers: ArrayLike | None = None,
        marker_colors: ArrayLike | None = None,
        marker_radius: float = 0.004,
        cameras_xml: str = "",
        **contact,
    ) -> None:
        self.arm, self.surface = arm, surface
        opts = contact_options(**contact)
        self.xml = spatial_mjcf(
            arm, surface, markers=markers, marker_colors=marker_colors,
            marker_radius=marker_radius, cameras_xml=cameras_xml, **opts._asdict(),
        )  # fmt: skip
        self.tip_radius, self.solref, self.solimp, self.friction, timestep, _ = opts
        self.marker_colors = None if marker_colors is None else np.asarray(marker_colors, float)
        self.marker_radius = float(marker_radius)
        self.contact_friction = np.zeros((3, 3))  # no viscous B_t on MuJoCo's contact
        super().__init__(self.xml, arm.n, timestep)
        obj = mujoco.mjtObj
        self.marker_sites: list[int] = []  # site ids of marker0, marker1, ...
        while (k := mujoco.mj_name2id(self.model, obj.mjOBJ_SITE,
                                      f"marker{len(self.marker_sites)}")) >= 0:  # fmt: skip
            self.marker_sites.append(k)

    # ------------------------------------------------------------------ contact
    def _forces(self, d: mujoco.MjData) -> tuple[float, Array]:
        f = self._tip_force(d)
        dn = self.surface.normal(d.site_xpos[self._tip_site])
        fn = float(f @ dn)
        return fn, f - fn * dn

    def contact_forces(
        self, q: ArrayLike | None = None, qd: ArrayLike | None = None, tau: ArrayLike | None = None
    ) -> tuple[float, Array]:
        """(normal N, tangential (3,) N): the surface's force on the tool, from MuJoCo.

        Normal > 0 pushes the tool along the surface normal at the tip (lambda); tangential is
        the rest (world frame, orthogonal to the normal); both 0 without contact. No arguments:
        at the current state. With (q rad, qd rad/s, tau N m): at that state on a separate
        MjData (the plant's state untouched; warm start cleared).
        """
        if q is None and qd is None and tau is None:
            return self._forces(self.data)
        if q is None or qd is None or tau is None:
            raise ValueError("contact_forces takes no arguments or all of q, qd and tau")
        return self._forces(self._probe_at(q, qd, tau))

    def contact_force(self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike) -> float:
        """lambda : N, MuJoCo's normal force at (q, qd) under tau (the run loop's sensor)."""
        return self.contact_forces(q, qd, tau)[0]

    def tip_position(self) -> Array:
        """h(q) : (3,) m, the tool point (the tip sphere's centre) at the current state."""
        return self.data.site_xpos[self._tip_site].copy()

    # ------------------------------------------------------------------ as the rigid plant
    def energy(self, q: ArrayLike, qd: ArrayLike) -> float:
        """Mechanical energy T + U of the arm : J (Pinocchio's; the contact's excluded)."""
        return arm_energy(self.arm, q, qd)

    def constraint_violation(self, q: ArrayLike) -> float:
        """Signed distance ``Psi / |grad Psi|`` : m of the tool point (< 0: penetration)."""
        r = self.arm.tool_position(np.asarray(q, dtype=float))
        return float(self.surface.value(r) / np.linalg.norm(self.surface.gradient(r)))


def world_plant(
    v, arm: SpatialArm, surface, pinholes: list, markers: ArrayLike
) -> SpatialMujocoPlant:
    """The MuJoCo plant of a validated spatial scenario (``plant.kind = "mujoco"``): the true
    arm and surface, the ``markers`` ((P, 3) m flange-frame offsets, row 0 the tool point:
    :func:`visforce.spatial.world.true_marker_offsets`) as sites and,
    for ``sensors.features = "rendered"``, as emissive spheres seen by a camera ``camera<c>``
    per true pinhole (``camera.image_size``). Keys checked by
    :func:`~visforce.spatial.plant_keys.check_plant_keys`."""
    from visforce.render import camera_to_mjcf  # noqa: PLC0415
    from visforce.scenario_input import ScenarioError  # noqa: PLC0415
    from visforce.spatial.mujoco_mjcf import MARKER_COLORS  # noqa: PLC0415

    p = v["plant"]
    extra: dict = {}
    if v["sensors"]["features"] == "rendered":
        if markers.shape[0] > len(MARKER_COLORS):
            raise ScenarioError("markers.offsets", f"rendered features tell at most "
                                f"{len(MARKER_COLORS)} markers apart")  # fmt: skip
        W, H = (int(s) for s in v["camera"]["image_size"])
        xml = "".join(camera_to_mjcf(c.K, c.R, c.t, W, H, name=f"camera{i}")
                      for i, c in enumerate(pinholes))  # fmt: skip
        extra = dict(marker_colors=MARKER_COLORS[: markers.shape[0]], cameras_xml=xml)
    return SpatialMujocoPlant(arm, surface, markers=markers, tip_radius=p["tip_radius"],
                              solref=tuple(p["solref"]), solimp=tuple(p["solimp"]),
                              friction=p["friction"],
                              timestep=p["timestep"], **extra)  # fmt: skip
