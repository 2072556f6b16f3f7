"""The schema of spatial-arm scenarios (a URDF arm: ``robot.urdf`` set), and their checks.

:data:`SPATIAL_SCHEMA` maps every dotted key of a spatial scenario to its
:class:`~visforce.scenario_fields.Field` (type, shape, range, unit, meaning, default). The
defaults are the ``panda-table`` scenario, SPEC section 9's Panda setting (gains alpha = 2,
beta = 0.01, gamma = 10, K = 2e-4, L = 1/500, k_psi = 2; 10 s at 1 kHz). Keys shared with planar
scenarios keep planar's names where the meaning is the same (``sim.*``, ``noise.*``,
``sensors.*``, ``gains.*``, ``controller.rotation``, ``controller.qr_ddot``, ``controller.k_psi``,
``controller.q_rest``, ``task.force_*``, ``contact.*``, ``estimates.normal_model``).

Sizes that depend on the arm (``robot.start_posture``, ``robot.joint_limits``, ...) are read from
the URDF, loaded once per file and cached (:func:`arm_info`); a URDF that cannot be loaded is a
ScenarioError on ``robot.urdf`` whichever key asked first. The truth is ``robot.*``,
``surface.*``, ``contact.*``, ``plant.*``, ``camera.*`` and ``markers.offsets``; what the
controller believes is ``estimates.*`` only (see :func:`visforce.spatial.world.build_world`).

This module imports no Pinocchio at import time (the planar code imports it for hints).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from visforce.scenario_fields import Field
from visforce.scenario_fields import choice_field as _one_of
from visforce.scenario_fields import nonneg_field as _nonneg
from visforce.scenario_fields import num_field as _num
from visforce.scenario_fields import pos_field as _pos
from visforce.scenario_input import ScenarioError

__all__ = ["SPATIAL_SCHEMA", "READY_POSTURES", "arm_info"]

#: The usual ready posture of the shipped arms, rad (the IK seed by default).
READY_POSTURES = {
    "panda": [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785],
    "ur5": [0.0, -1.571, 1.571, -1.571, -1.571, 0.0],
}
#: The most cameras, and the tolerance the start's IK must reach, m.
MAX_CAMERAS = 4
IK_TOL = 1e-10


@functools.lru_cache(maxsize=16)
def _arm_info_cached(urdf: str) -> dict[str, Any]:
    from visforce.spatial.urdf import load_arm, resolve_urdf  # noqa: PLC0415 (pinocchio: lazy)

    name, _path, flange, _lock = resolve_urdf(urdf)
    kw = {} if flange is not None else {"flange": _first_body(urdf)}
    arm = load_arm(urdf, **kw)
    return {
        "name": name,
        "n": arm.n,
        "flange": flange,
        "lower": arm.lower.tolist(),
        "upper": arm.upper.tolist(),
        "damping": arm.damping.tolist(),
        "frames": [f.name for f in arm.model.frames],
    }


def _first_body(urdf: str) -> str:
    import pinocchio as pin  # noqa: PLC0415

    model = pin.buildModelFromUrdf(str(urdf))
    bodies = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
    return bodies[-1]


def arm_info(values: Mapping[str, Any]) -> dict[str, Any]:
    """What the schema needs of the scenario's URDF: ``n`` joints, default ``flange`` (None for
    a path), joint limits ``lower``/``upper`` (rad), URDF ``damping`` (N m s/rad), ``frames``.

    Raises
    ------
    ScenarioError
        On ``robot.urdf`` when the URDF is missing or cannot be loaded.
    """
    urdf = values.get("robot", {}).get("urdf", "panda")
    if not isinstance(urdf, str):
        raise ScenarioError("robot.urdf", "must be a string")
    try:
        return _arm_info_cached(urdf)
    except (FileNotFoundError, ValueError, RuntimeError, OSError, IndexError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ScenarioError(
            "robot.urdf", f'cannot load the arm: {msg[:160]} (give "panda", "ur5" or a URDF path)'
        ) from None


def _n(v: Mapping[str, Any]) -> int:
    return int(arm_info(v)["n"])


def _count(v: Mapping[str, Any]) -> int:
    c = v.get("camera", {}).get("count", 1)
    return c if isinstance(c, int) and not isinstance(c, bool) and 1 <= c <= MAX_CAMERAS else 1


def _n_markers(v: Mapping[str, Any]) -> int:
    """Extra markers (beyond the tip) the raw ``markers.offsets`` lists."""
    m = v.get("markers", {}).get("offsets", [])
    return len(m) if isinstance(m, list) else 0


def _kappa(v: Mapping[str, Any]) -> int:
    return 2 * (1 + _n_markers(v)) * _count(v)


def _one_camera(value: list[float]) -> Any:
    """A default for one camera; with more cameras the key must be given."""
    return lambda v: [list(value)] if _count(v) == 1 else None


def _ready(v: Mapping[str, Any]) -> list[float]:
    info = arm_info(v)
    if info["name"] in READY_POSTURES:
        return list(READY_POSTURES[info["name"]])
    lo, hi = np.clip(info["lower"], -math.pi, math.pi), np.clip(info["upper"], -math.pi, math.pi)
    return ((lo + hi) / 2).tolist()


def _limits(v: Mapping[str, Any]) -> list[list[float]]:
    info = arm_info(v)
    return [[lo, hi] for lo, hi in zip(info["lower"], info["upper"], strict=True)]


def _marker_names(v: Mapping[str, Any]) -> list[str]:
    return [("shaft" if k == 0 else f"marker{k + 1}") for k in range(_n_markers(v))]


def _believed_markers(v: Mapping[str, Any]) -> list[list[float]] | None:
    """No default beside an empty list: believed markers must be stated."""
    return [] if _n_markers(v) == 0 else None


def _v3(unit: str, doc: str, default: Any, **kw: Any) -> Field:
    return Field("vector", unit, doc, length=3, default=default, **kw)


def _pts(unit: str, doc: str, default: Any, length: Any, **kw: Any) -> Field:
    return Field("points3", unit, doc, length=length, default=default, **kw)


_TEN_DEG = [math.sin(math.radians(10.0)), 0.0, math.cos(math.radians(10.0))]

SPATIAL_SCHEMA: dict[str, Field] = {
    "name": Field("name", doc="scenario name, the output folder out/<name> (not inherited)",
                  default="scenario"),
    "description": Field(
        "str_free", doc="one line describing the scenario (not inherited)", default=""
    ),
    # ---------------------------------------------------------------- robot (truth)
    "robot.urdf": Field(
        "str_free", doc='the arm: "panda", "ur5" (shipped URDFs) or the path of a URDF',
        default="panda",
    ),
    "robot.flange": Field(
        "str_free", doc="frame the tool is fixed to (default panda_link8 / tool0; needed for a "
        "URDF path)", default=lambda v: arm_info(v)["flange"],
    ),
    "robot.tool_offset": _v3(
        "m", "TRUE tool tip in the flange frame (row 0 of the markers)", [0.01, -0.005, 0.15],
        low=-2.0, high=2.0,
    ),
    "robot.tool_mass": _nonneg("kg", "mass of the grasped tool (truth only)", 0.4, high=50.0),
    "robot.tool_com": Field(
        "word_or_vector", "m", 'tool centre of mass in the flange frame; "half": '
        "tool_offset / 2 (a shaft)", choices=("half",), length=3, low=-2.0, high=2.0,
        default="half",
    ),
    "robot.gravity": _nonneg("m/s^2", "gravity along world -z (known to the belief too)", 9.81,
                             high=100.0),
    "robot.joint_friction": Field(
        "scalar_or_vector", "N m s/rad", "TRUE viscous joint friction (a scalar: each joint); "
        "default the URDF's (0.003 on the Panda, 0 on the UR5)", low=0.0, length=_n,
        default=lambda v: arm_info(v)["damping"],
    ),
    "robot.start_tip": _v3(
        "m", "where the tip starts (world); projected onto the TRUE surface", [0.42, -0.12, 0.2],
        low=-5.0, high=5.0,
    ),
    "robot.tool_direction": _v3(
        "", "tool axis (flange z) at the start, world; normalised (straight down for a table)",
        [0.0, 0.0, -1.0], low=-1e3, high=1e3,
    ),
    "robot.start_posture": Field(
        "vector", "rad", "IK seed of the start (default the arm's ready posture)", length=_n,
        low=-4 * math.pi, high=4 * math.pi, default=_ready,
    ),
    "robot.joint_limits": Field(
        "intervals", "rad", "[low, high] per joint for psi and the figures (default the "
        "URDF's; not enforced by the plant)", low=-4 * math.pi, high=4 * math.pi, length=_n,
        default=_limits,
    ),
    # ---------------------------------------------------------------- surface (truth)
    "surface.kind": _one_of(
        "true surface: plane (normal, point), sphere (centre, radius), cylinder (point, axis, "
        "radius) or sine (z = z0 + amplitude sin(kx x + ky y + phase))",
        "plane", "plane", "sphere", "cylinder", "sine",
    ),
    "surface.normal": _v3("", "plane normal into free space (normalised)", [0.0, 0.0, 1.0],
                          low=-1e3, high=1e3),
    "surface.point": _v3("m", "a point of the plane / of the cylinder's axis", [0.0, 0.0, 0.2],
                         low=-10.0, high=10.0),
    "surface.centre": _v3("m", "sphere centre", [0.45, 0.1, -0.15], low=-10.0, high=10.0),
    "surface.radius": _pos("m", "sphere / cylinder radius", 0.3, high=10.0),
    "surface.axis": _v3("", "cylinder axis direction (normalised)", [0.0, 1.0, 0.0],
                        low=-1e3, high=1e3),
    "surface.z0": _num("m", "sine: mean height", 0.2, low=-10.0, high=10.0),
    "surface.amplitude": _num("m", "sine: amplitude", 0.01, low=-1.0, high=1.0),
    "surface.kx": _num("rad/m", "sine: wave number along x", 0.0, low=-1e3, high=1e3),
    "surface.ky": _num("rad/m", "sine: wave number along y", 10.0, low=-1e3, high=1e3),
    "surface.phase": _num("rad", "sine: phase", 0.0, low=-1e3, high=1e3),
    "contact.friction": _nonneg("N s/m", "tangential viscous contact friction B_t", 1.0),
    "contact.baumgarte": _nonneg("1/s", "Baumgarte constraint stabilisation rate w", 50.0),
    "plant.kind": _one_of(
        "the plant: rigid (the bilateral constraint of SPEC 1) or mujoco (a one-sided soft "
        "contact with Coulomb friction, visforce.spatial.mujoco_plant; plane and sphere "
        "surfaces)", "rigid", "rigid", "mujoco",
    ),
    "plant.solref": Field("vector", "s, -", "mujoco: contact time constant and damping ratio",
                          length=2, low=0.0, strict_low=True, default=[0.002, 1.0]),
    "plant.solimp": Field("vector", "-, -, m, -, -", "mujoco: contact impedance (d0, dwidth, "
                          "width, midpoint, power; MuJoCo's solimp): 0 < d0, dwidth < 1, width "
                          "> 0 m, 0 < midpoint < 1, power >= 1", length=5, low=0.0,
                          strict_low=True, default=[0.99, 0.999, 0.001, 0.5, 2.0]),
    "plant.friction": _nonneg("-", "mujoco: Coulomb friction coefficient mu of the tip (0: "
                              "none)", 0.0),
    "plant.tip_radius": _pos("m", "mujoco: radius of the tool-tip sphere", 0.005, high=0.1),
    "plant.timestep": _pos("s", "mujoco: integration step (RK4)", 5e-4, high=0.01),
    # ---------------------------------------------------------------- cameras (truth)
    "camera.model": _one_of(
        "true cameras: pinhole, or affine (each pinhole linearised at the true start tip)",
        "pinhole", "pinhole", "affine",
    ),
    "camera.count": Field("int", "", "number of cameras C", low=1, high=MAX_CAMERAS, default=1),
    "camera.positions": _pts("m", "camera centres (world), one per camera", _one_camera(
        [1.25, -0.5, 0.9]), _count, low=-20.0, high=20.0),
    "camera.look_at": _pts("m", "a point on each optical axis (world)", _one_camera(
        [0.42, 0.0, 0.2]), _count, low=-20.0, high=20.0),
    "camera.up": _v3("", "world direction that is up in the images (image v points down)",
                     [0.0, 0.0, 1.0], low=-1e3, high=1e3),
    "camera.fx": Field("scalar_or_vector", "px", "focal length in pixels, u (per camera)",
                       low=0.0, strict_low=True, length=_count, default=800.0),
    "camera.fy": Field("scalar_or_vector", "px", "focal length in pixels, v (per camera)",
                       low=0.0, strict_low=True, length=_count, default=800.0),
    "camera.cx": Field("scalar_or_vector", "px", "principal point u (per camera)",
                       length=_count, default=640.0),
    "camera.cy": Field("scalar_or_vector", "px", "principal point v (per camera)",
                       length=_count, default=480.0),
    "camera.image_size": Field("vector", "px", "sensor width, height (every camera)",
                               length=2, low=1.0, high=1e5, default=[1280.0, 960.0]),
    # ---------------------------------------------------------------- markers (truth)
    "markers.offsets": _pts("m", "TRUE extra markers in the flange frame (the tip is row 0; "
                            "may be empty)", [[0.0, 0.0, 0.05]], None, low=-2.0, high=2.0),
    "markers.names": Field("names", doc="names of the extra markers, one per offset (the tip "
                           "is 'tip'; default shaft, marker2, ...)", default=_marker_names),
    "markers.mode": _one_of(
        "path: each extra marker tracks its own recorded desired image path; region: it is "
        "held in a disc of radius region.rho about that path (V-C, (60)-(61))",
        "path", "path", "region",
    ),
    "region.rho": _pos("px", "disc radius rho of f = |x_a - x_a0|^2 - rho^2", 10.0, high=1e4),
    "region.k": _pos("1/px^2", "k_i of (61), dxi_a = k max(0, f) df/d(dx_a); 1 / (4 rho^2) "
                     "makes dxi_a about the distance outside the disc just beyond it", 0.0025),
    # ---------------------------------------------------------------- task
    "task.path": _one_of(
        "tip path p(t) on the true surface: line (plane, sine: xy line lifted onto the field; "
        "cylinder: along its axis) or arc (sphere: great circle; cylinder: circle about the axis)",
        "line", "line", "arc",
    ),
    "task.direction": _v3("", "initial direction of the path (projected onto the tangent plane)",
                          [0.0, 1.0, 0.0], low=-1e3, high=1e3),
    "task.speed": _nonneg("m/s", "tip speed along the path (sine: speed of its xy part)", 0.025,
                          high=10.0),
    "task.force_mean": _num("N", "lambda_d = mean + amplitude sin(frequency t)", 10.0,
                            low=-1e4, high=1e4),
    "task.force_amplitude": _nonneg("N", "amplitude of lambda_d", 5.0, high=1e4),
    "task.force_frequency": _nonneg("rad/s", "frequency of lambda_d", 2.0, high=1e4),
    # ---------------------------------------------------------------- estimates (the belief)
    "estimates.tool_offset": _v3("m", "believed tip in the flange frame (theta_f_hat(0))",
                                 [0.0, 0.0, 0.13], low=-2.0, high=2.0),
    "estimates.marker_offsets": _pts("m", "believed extra markers in the flange frame, one per "
                                     "markers.offsets", _believed_markers, None,
                                     low=-2.0, high=2.0),
    "estimates.axes": Field("vector", "", "uncertain flange axes of the tip offset (0 x, 1 y, "
                            "2 z): theta_f's entries", min_length=1, max_length=3, low=0,
                            high=2, default=[0, 1, 2]),
    "estimates.camera_fx": Field("scalar_or_vector", "px", "believed fx (per camera; 12 % "
                                 "below panda-table's 800)", low=0.0, strict_low=True,
                                 length=_count, default=704.0),
    "estimates.camera_fy": Field("scalar_or_vector", "px", "believed fy (per camera)", low=0.0,
                                 strict_low=True, length=_count, default=704.0),
    "estimates.camera_cx": Field("scalar_or_vector", "px", "believed principal point u",
                                 length=_count, default=640.0),
    "estimates.camera_cy": Field("scalar_or_vector", "px", "believed principal point v",
                                 length=_count, default=480.0),
    "estimates.camera_positions": _pts("m", "believed camera centres (world)", _one_camera(
        [1.26, -0.52, 0.9]), _count, low=-20.0, high=20.0),
    "estimates.camera_look_at": _pts("m", "believed point on each optical axis (world)",
                                     _one_camera([0.38, 0.05, 0.2]), _count, low=-20.0,
                                     high=20.0),
    "estimates.camera_roll_deg": Field("scalar_or_vector", "deg", "believed roll about the "
                                       "optical axis beyond look_at / camera.up (per camera)",
                                       low=-180.0, high=180.0, length=_count, default=-4.0),
    "estimates.surface_kind": _one_of(
        "believed surface shape: plane (estimates.normal, surface_point), sphere "
        "(surface_centre, surface_radius) or cylinder (surface_point, surface_axis, "
        "surface_radius)", "plane", "plane", "sphere", "cylinder",
    ),
    "estimates.normal": _v3("", "believed plane normal d_hat (normalised; 10 deg off +z)",
                            _TEN_DEG, low=-1e3, high=1e3),
    "estimates.surface_point": _v3("m", "believed point of the plane / the cylinder's axis",
                                   [0.0, 0.0, 0.2], low=-10.0, high=10.0),
    "estimates.surface_centre": _v3("m", "believed sphere centre", [0.47, 0.12, -0.12],
                                    low=-10.0, high=10.0),
    "estimates.surface_radius": _pos("m", "believed sphere / cylinder radius", 0.32, high=10.0),
    "estimates.surface_axis": _v3("", "believed cylinder axis", [0.0, 1.0, 0.0],
                                  low=-1e3, high=1e3),
    "estimates.normal_model": _one_of(
        "J_m^T (d - d_hat): structural (Y_md, exact for a believed plane) or rbf (a Gaussian "
        "network over r_hat)", "structural", "structural", "rbf",
    ),
    "estimates.joint_friction": Field("scalar_or_vector", "N m s/rad", "believed joint "
                                      "friction (theta_d_hat(0))", low=0.0, length=_n,
                                      default=0.0),
    "estimates.contact_friction": _nonneg("N s/m", "believed contact friction b_t_hat(0)", 0.0),
    "estimates.dynamics": _one_of(
        "theta_d_hat(0): nominal (the URDF's inertias without the grasped tool, the believed "
        "friction) or true (the truth's, handed over by the harness: visforce compare's exact "
        "and hybrid-known)", "nominal", "nominal", "true",
    ),
    "rbf.count": Field("int", "", "RBF centres, evenly along the believed path", low=1,
                       high=500, default=11),
    "rbf.width": _pos("m", "phi = exp(-|r_hat - c|^2 / (2 width^2))", 0.05, high=10.0),
    # ---------------------------------------------------------------- controller
    "gains.alpha": _pos("1/s", "image-error gain alpha of the reference rate (19)", 2.0),
    "gains.beta": _pos("", "force-integral gain beta of (19)", 0.01),
    "gains.gamma": _pos("1/s", "force-integral gain gamma of the torque (31)", 10.0),
    "gains.K": Field("scalar_or_vector", "", "image gain K (a scalar: times I; or one entry per "
                     "feature, kappa)", low=0.0, strict_low=True, length=_kappa, default=2e-4),
    "gains.L_ki": _pos("", "adaptation gain of theta_ki (times I)", 0.002),
    "gains.L_d": _pos("", "adaptation gain of theta_d (times I)", 0.002),
    "gains.L_f": _pos("", "adaptation gain of theta_f (times I)", 0.002),
    "gains.L_md": _pos("", "adaptation gain of theta_md / the RBF weights (times I)", 0.002),
    "gains.K_s": Field(
        "scalar_or_vector", "N m s/rad", "joint damping -K_s s added to the torque (31): not "
        "the paper's (0 = the paper's law); it adds -s^T K_s s to (46), so the proof holds, and "
        "damps the null-space directions of J_hat that the joint friction alone barely damps "
        "(n > kappa)", low=0.0, length=_n, default=0.0,
    ),
    "controller.kind": _one_of(
        "the paper's law, or hybrid-known (computed-torque hybrid control with exact models; "
        "visforce compare hands it the truth)",
        "cheah2010", "cheah2010", "hybrid-known",
    ),
    "controller.adapt": Field("bool", doc="run the update laws (32)-(35); false freezes the "
                              "initial estimates", default=True),
    "baseline.kp": _pos("1/s^2", "hybrid-known: task-space position gain", 400.0),
    "baseline.kv": _pos("1/s", "hybrid-known: task-space (and null-space) velocity gain", 40.0),
    "baseline.force_integral": _nonneg("1/s", "hybrid-known: force-integral gain", 10.0),
    "controller.rotation": _one_of(
        "R of (36)-(38): paper (the smallest rotation of d_hat orthogonal to s_bar), identity "
        "(R = I: no proof), or regularised (the paper's where |s_bar| >> rotation_eps, R = I as "
        "s_bar -> 0, continuous between: not the paper's; (36) then holds up to ~eps/2)",
        "paper", "paper", "identity", "regularised",
    ),
    "controller.rotation_eps": _pos(
        "N m/s", "the |s_bar| scale of rotation = regularised: w = |s_bar|^2 / (|s_bar|^2 + "
        "eps^2) of the paper's rotation", 0.01, high=1e6,
    ),
    "controller.qr_ddot": _one_of(
        "qr_ddot of (24): difference (backward difference of qr_dot), filtered (that "
        "difference low-passed at controller.qr_ddot_cutoff: the measured image noise, "
        "differenced, is what the rigid contact turns into force noise; not the paper's) or "
        "none", "difference", "difference", "filtered", "none",
    ),
    "controller.qr_ddot_cutoff": _pos("Hz", "low-pass cut-off of qr_ddot = filtered", 50.0,
                                      high=1e5),
    "controller.tau_init": _one_of(
        "tau_{-1}: zero (the unpowered arm rests on the surface: 43 N on the Panda) or gravity "
        "(g_hat(q0) of the belief: lambda_0 near 0)", "gravity", "zero", "gravity",
    ),
    "controller.k_psi": _nonneg("1/s", "redundancy gain: psi = -k_psi grad c(q) in (23)", 2.0),
    "controller.psi": _one_of(
        "the redundancy term psi of (23): joint-limits (-k_psi grad c(q), SPEC 8) or tangent "
        "(the same plus the null-space motion that keeps the believed tip velocity of the image "
        "motion in the believed tangent plane: not the paper's choice, psi is free in (23); "
        "it removes the depth motion a single camera leaves to the least-norm J_hat^+)",
        "joint-limits", "joint-limits", "tangent",
    ),
    "controller.q_rest": Field(
        "word_or_vector", "rad", "rest posture of c(q): mid (of robot.joint_limits) or one "
        "angle per joint", choices=("mid",), length=_n, low=-4 * math.pi, high=4 * math.pi,
        default="mid",
    ),
    "controller.dls_damping": _nonneg("px/rad", "damping mu of J_hat^+ (0: the exact "
                                      "pseudo-inverse; Remark 2)", 0.0),
    "controller.rotation_safeguard_deg": _num("deg", "R = I when R d_hat is beyond this angle "
                                              "from d_hat; 0 = off", 0.0, low=0.0, high=90.0),
    # ---------------------------------------------------------------- simulation, sensors
    "sim.duration": _pos("s", "simulated time", 10.0, high=1e5),
    "sim.control_rate": _num("Hz", "control and sensor rate (torque held between samples)",
                             1000.0, low=1.0, high=1e6),
    "sim.substeps": Field("int", "", "RK4 steps per control period of the rigid plant (the "
                          "MuJoCo plant steps at plant.timestep)", low=1, high=1000, default=2),
    "sim.seed": Field("int", "", "noise seed (numpy Generator)", low=0, high=2**63 - 1, default=0),
    "noise.enabled": Field("bool", doc="Gaussian sensor noise on or off", default=True),
    "noise.image_sigma": _nonneg("px", "image noise per coordinate", 1.0),
    "noise.force_sigma": _nonneg("N", "force sensor noise", 0.5),
    "noise.force_bias": _num("N", "constant offset of the force sensor (a fault)", 0.0),
    "sensors.image_velocity": _one_of(
        "measured image velocity: filtered, difference or true; frames (rendered features "
        "only: the difference of successive frames, held between them)", "filtered",
        "filtered", "difference", "true", "frames",
    ),
    "sensors.image_velocity_cutoff": _pos("Hz", "low-pass cut-off of filtered", 20.0),
    "sensors.image_error_cutoff": _nonneg("Hz", "low-pass of x_meas - x_d; 0 = off", 0.0),
    "sensors.features": _one_of(
        "the image features: analytic (the projection of the markers plus the image noise) or "
        "rendered (MuJoCo's camera images, the markers tracked by OpenCV; plant.kind = mujoco)",
        "analytic", "analytic", "rendered",
    ),
    "sensors.frame_rate": _pos("Hz", "rendered features: camera frame rate", 100.0, high=1e4),
    "sensors.latency_frames": Field("int", "", "rendered features: latency in frames", low=0,
                                    high=100, default=1),
    "sensors.multisamples": Field(
        "int", "", "rendered features: anti-aliasing samples per pixel (0: none, a marker's "
        "centroid within ~0.08 px; 4: ~0.05 px at ~6x the render time)", low=0, high=16, default=0
    ),
}  # fmt: skip
