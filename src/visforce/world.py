"""The scenario's world as objects: the truth (arm, surface, camera), the belief's fixed models
(the estimated camera and surface), the desired image path, and the types of one built run.

These factories read a scenario's plain values (``Scenario.values``, a nested mapping) and import
nothing of the harness or the analysis, so that every module may build from a scenario without an
import circle: the harness (:mod:`visforce.experiment`), the scenario's consistency checks
(:mod:`visforce.task_checks`), the figures and the analysis. Which world a factory belongs to is
in its name: ``true_*`` for the simulator and the analysis only, ``estimated_*`` for the
controller (built from ``estimates`` alone).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from visforce.camera import Camera
from visforce.core.planar import true_theta_d
from visforce.estimators.kinematics import PlanarImageKinematics
from visforce.estimators.neural_dynamics import RBFDynamics
from visforce.estimators.rbf import RBFNetwork
from visforce.plant import ConstrainedPlant
from visforce.robot import PlanarArm
from visforce.sensors import Sensors
from visforce.surface import PlaneSurface, SineSurface, Surface
from visforce.trajectory import LinearImagePath, SurfaceImagePath, TaskReference

Array = NDArray[np.float64]


# --------------------------------------------------------------------------- truth
def true_surface(v: Mapping[str, Any]) -> Surface:
    """The true constraint surface of a scenario."""
    s = v["surface"]
    if s["kind"] == "plane":
        return PlaneSurface(gamma_s=s["gamma_s"], c=s["c"])
    if s["kind"] == "sine":
        return SineSurface(a=s["a"], b=s["b"])
    raise ValueError(f"unknown surface kind {s['kind']!r}")


def _camera(c: Mapping[str, Any]) -> Camera:
    """A camera from a section holding its keys (``camera`` for the truth, ``estimates`` for
    the belief: both use the same key names)."""
    return Camera(
        focal_length=c["focal_length"],
        depth=c["depth"],
        pixel_scale=tuple(c["pixel_scale"]),
        principal_point=tuple(c["principal_point"]),
        axis_point=tuple(c["axis_point"]),
        tilt_deg=c["tilt_deg"],
    )


def true_camera(v: Mapping[str, Any]) -> Camera:
    """The true camera of a scenario."""
    return _camera(v["camera"])


def true_arm(v: Mapping[str, Any]) -> PlanarArm:
    """The true arm of a scenario."""
    r = v["robot"]
    return PlanarArm(
        link_lengths=np.array(r["link_lengths"]),
        link_masses=np.array(r["link_masses"]),
        com_fractions=np.array(r["com_fractions"]),
        joint_friction=r["joint_friction"],
        gravity=r["gravity"],
    )


#: The start's inverse kinematics must reach the back-projected start point to this, m.
IK_TOLERANCE = 1e-12


def true_start_posture(
    arm: PlanarArm, r0: ArrayLike, seed: ArrayLike, tol: float = IK_TOLERANCE, iters: int = 200
) -> Array:
    """The true start posture q0 of an n-link arm: damped Newton from ``seed`` onto h(q) = r0.

    Least-norm steps ``dq = J^T (J J^T + mu^2 I)^{-1} (r0 - h(q))`` with the true kinematics
    (q0 belongs to the simulator's world), ``mu^2 = min(1e-4 m^2, |r0 - h(q)|^2)`` (damped far
    from the solution and near singular postures, plain Newton close to it), each step capped at
    0.5 rad. Among the self-motion's postures it finds the one its steps reach from the seed
    (least-norm steps move the joints as little as they can).

    Parameters
    ----------
    arm : PlanarArm, the true arm
    r0 : (2,) m, the start point (the back-projected image start)
    seed : (n,) rad, ``robot.start_posture``
    tol : float, m, required |h(q0) - r0|
    iters : int, Newton steps at most

    Returns
    -------
    q0 : (n,) rad

    Raises
    ------
    ValueError
        When ``|h(q) - r0|`` is still above ``tol`` after ``iters`` steps (out of reach, or a
        seed whose steps stall at a singular posture).
    """
    r0 = np.asarray(r0, float)
    q = np.array(seed, dtype=float)
    err = np.inf
    for _ in range(iters):
        e = r0 - arm.forward_kinematics(q)
        err = float(np.hypot(e[0], e[1]))
        if err <= tol:
            return q
        J = arm.jacobian(q)
        mu2 = min(1e-4, err * err)
        dq = J.T @ np.linalg.solve(J @ J.T + mu2 * np.eye(2), e)
        step = float(np.linalg.norm(dq))
        q = q + (dq if step <= 0.5 else dq * (0.5 / step))
    raise ValueError(
        f"the start's inverse kinematics from robot.start_posture did not converge: "
        f"|h(q) - r0| = {err:.3g} m after {iters} steps (tolerance {tol:g} m)"
    )


def estimated_camera(v: Mapping[str, Any]) -> Camera:
    """The camera the controller believes in (``estimates.*``)."""
    return _camera(v["estimates"])


def estimated_surface(v: Mapping[str, Any]) -> Surface:
    """The controller's fixed surface estimate (it gives d_hat), from ``estimates`` alone:
    ``estimates.surface_kind`` with ``gamma_s``, ``c`` (plane) or ``a``, ``b`` (sine)."""
    est = v["estimates"]
    if est["surface_kind"] == "plane":
        return PlaneSurface(gamma_s=est["gamma_s"], c=est["c"])
    if est["surface_kind"] == "sine":
        return SineSurface(a=est["a"], b=est["b"])
    raise ValueError(f"unknown surface kind {est['surface_kind']!r}")


def joint_rest(v: Mapping[str, Any]) -> tuple[list[float], list[float]]:
    """``(q_rest, q_span)`` rad, (n,) each, of psi's cost ``c(q) = 1/2 sum ((q - q_rest) /
    q_span)^2`` (SPEC section 8): ``q_span = high - low`` of ``robot.joint_limits``;
    ``q_rest`` is ``controller.q_rest``, ``"mid"`` the middle of the limits.

    The limits are the arm's specification, known to the controller by design; the plant does
    not enforce them (they are not part of the truth the controller must not read).
    """
    limits = v["robot"]["joint_limits"]
    span = [hi - lo for lo, hi in limits]
    rest = v["controller"]["q_rest"]
    if rest == "mid":
        rest = [0.5 * (lo + hi) for lo, hi in limits]
    return [float(r) for r in rest], [float(s) for s in span]


def image_path(v: Mapping[str, Any], cam: Camera) -> LinearImagePath | SurfaceImagePath:
    """The desired image path of a scenario.

    ``task.image_path = "line"``: ``x_d = image_start + image_velocity t``. ``"surface"``: the
    image of the true surface (any kind, planes included) from ``image_start``, driven along image
    x at ``image_velocity[0]`` px/s, or along image y at ``image_velocity[1]`` where
    ``image_velocity[0] = 0`` or the surface's image is vertical (see
    :class:`~visforce.trajectory.SurfaceImagePath`).

    Parameters
    ----------
    v : mapping, the scenario's values
    cam : Camera, the true camera

    Raises
    ------
    ValueError
        When a ``"surface"`` path can be driven along neither image axis at the start.
    """
    task = v["task"]
    if task["image_path"] == "line":
        return LinearImagePath(tuple(task["image_start"]), tuple(task["image_velocity"]))
    return SurfaceImagePath(
        cam, true_surface(v), tuple(task["image_start"]), tuple(task["image_velocity"])
    )


def rbf_network(v: Mapping[str, Any]) -> RBFNetwork:
    """The Gaussian RBF layout of the scenario's ``rbf`` section."""
    r = v["rbf"]
    lows = [r["q1_range"][0], r["q2_range"][0]]
    highs = [r["q1_range"][1], r["q2_range"][1]]
    return RBFNetwork.grid(lows, highs, [int(c) for c in r["counts"]], r["width"])


@dataclass(frozen=True)
class Truth:
    """The true parameter vectors, for analysis only (NaN where no constant vector exists)."""

    theta_d: Array
    theta_f: Array
    theta_md: Array
    theta_ki: Array


@dataclass
class Setup:
    """Everything one run needs, built from a scenario."""

    scenario: Any  # visforce.scenario.Scenario
    plant: ConstrainedPlant
    camera: Camera
    sensors: Sensors
    controller: Any  # Cheah2010Controller or a baseline from visforce.control.baselines
    reference: TaskReference
    q0: Array
    qd0: Array
    duration: float
    dt: float
    substeps: int
    truth: Truth

    def reset(self, seed: int | None = None) -> None:
        """Back to the state it was built in: the controller's initial estimates and integrator,
        the sensors' filters and their noise generator re-seeded with ``seed`` (default: the
        scenario's ``sim.seed``). Both engines call it before they run, so running one Setup
        twice, on either engine, gives the same log bit for bit."""
        if seed is None:
            seed = self.scenario.get("sim.seed") if self.scenario is not None else None
        self.sensors.reset(seed)
        self.controller.reset()


# --------------------------------------------------------------------------- the truth
def true_plant(v: Mapping[str, Any], arm: PlanarArm) -> Any:
    """The plant of ``plant.kind``: the rigid :class:`~visforce.plant.ConstrainedPlant`, or the
    MuJoCo plant (:class:`visforce.mujoco_plant.HarnessPlant`: the same arm and surface, a
    one-sided soft contact with ``plant.*``'s options)."""
    p = v["plant"]
    if p["kind"] == "mujoco":
        from visforce.mujoco_plant import HarnessPlant  # noqa: PLC0415 (mujoco: on request)

        extra: dict[str, Any] = {}
        if v["sensors"]["features"] == "rendered":  # the camera and the tip marker in the scene
            from visforce.rendered_sensors import render_options  # noqa: PLC0415

            extra = render_options(true_camera(v), v["camera"]["image_size"])

        return HarnessPlant(arm, true_surface(v), tip_radius=p["tip_radius"],
                            solref=tuple(p["solref"]), solimp=tuple(p["solimp"]),
                            friction=p["friction"],
                            timestep=p["timestep"], **extra)  # fmt: skip
    return ConstrainedPlant(
        arm,
        true_surface(v),
        contact_friction=v["contact"]["friction"],
        baumgarte=v["contact"]["baumgarte"],
    )


def neural_dynamics(v: Mapping[str, Any]) -> RBFDynamics:
    """The RBF networks of eq. (57) for ``estimates.dynamics = "rbf"``: Nq units per
    ``dynamics_rbf.counts`` on ``robot.joint_limits`` (known by design, as for psi) and the (q, qd)
    units over ``dynamics_rbf.qd_range``."""
    d = v["dynamics_rbf"]
    n = len(v["robot"]["link_lengths"])
    return RBFDynamics(n, v["robot"]["joint_limits"], d["counts"], d["width"], d["qd_range"],
                       d["qd_counts"], d["qd_width"])  # fmt: skip


def true_parameters(v: Mapping[str, Any], arm: PlanarArm, cam: Camera) -> Truth:
    """The true theta vectors the estimates are compared with (analysis only).

    ``theta_md`` is constant only for a plane believed a plane (constant normals); ``theta_ki``
    only for an untilted camera (constant gain). Otherwise those entries are NaN. ``theta_d`` is
    :func:`visforce.core.planar.true_theta_d` (for two links ``arm.dynamic_parameters``, the
    same values, kept so that the paper's scenarios stay bit-identical).
    """
    n = arm.n
    bt = v["contact"]["friction"]
    theta_d = arm.dynamic_parameters(bt) if n == 2 else true_theta_d(arm, bt)
    theta_f = arm.link_lengths.copy()
    surf = true_surface(v)
    est = v["estimates"]
    exact_normal = surf == estimated_surface(v) and np.array_equal(
        est["link_lengths"], arm.link_lengths
    )
    if exact_normal:  # d_hat(r_hat) = d(r) everywhere: the normal error is zero
        theta_md = np.zeros(2 * n)
    elif isinstance(surf, PlaneSurface) and isinstance(estimated_surface(v), PlaneSurface):
        e = surf.normal(np.zeros(2)) - estimated_surface(v).normal(np.zeros(2))
        theta_md = PlanarImageKinematics.theta_md_from(arm.link_lengths, e)
    else:
        theta_md = np.full(2 * n, np.nan)
    if cam.tilt_deg == 0.0:
        theta_ki = PlanarImageKinematics.theta_ki_from(cam.scale(), arm.link_lengths)
    else:
        theta_ki = np.full(2 * n, np.nan)
    if est["image_model"] == "camera":  # a known camera model has no parameters
        theta_ki = np.zeros(0)
    units = int(np.prod([int(c) for c in v["rbf"]["counts"]]))
    if est["image_model"] == "rbf":  # a network has no true weight vector
        theta_ki = np.full(2 * n * units, np.nan)
    if est["normal_model"] == "rbf":
        theta_md = np.full(n * units, np.nan)
    if est["dynamics"] == "rbf":  # the networks approximate M, C, g: no true weights
        theta_d = np.full(neural_dynamics(v).n_params, np.nan)
    return Truth(theta_d, theta_f, theta_md, theta_ki)
