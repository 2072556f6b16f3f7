"""The scenario schema: every key's :class:`~visforce.scenario_fields.Field`, default included.

:data:`SCHEMA` maps each dotted key to its type, shape, range, unit, meaning and **default**.
The defaults are the paper's Sec. IV-A setting (the ``planar`` scenario; SPEC.md's choice where
the paper states none), ``name = "scenario"`` and ``description = ""``. A scenario file gives only
what differs from them (or from the scenario it ``extends``, :mod:`visforce.scenario_resolve`).

Defaults that depend on the arm's number of links are callables of the scenario's values (see
:meth:`~visforce.scenario_fields.Field.default_for`): ``robot.com_fractions`` is 0.5 per link,
``estimates.link_lengths`` is the paper's (0.4, 0.5) for two links and has no default otherwise
(give one entry per link). The gains sized to a model (``gains.L_*``) default to a scalar, which
fits any size. ``visforce show SCENARIO`` prints every key with its unit, meaning and origin.

Arms of n links (SPEC section 8): ``robot.joint_limits`` (default [-pi, pi] per joint: no limit
beyond one turn, so that ``q_span`` is 2 pi) set the range the redundancy term psi keeps the
joints in (``controller.k_psi``, ``controller.q_rest``) and that ``joints.png`` draws; the plant
does not enforce them. ``robot.start_posture`` (default 0 then 1 rad per joint, an elbow-up
bend away from the straight-arm singularity) seeds the inverse kinematics of the start for
n > 2; two-link arms use the closed form and ``robot.elbow``. ``theta_d`` has
``n_theta_d(n) = n (n + 3)`` entries (10 for two links, 18 for three), so ``gains.L_d`` is sized
to it. The RBF models and the baselines are two-link only: other arms are refused
(:func:`visforce.task_checks.check_consistency`).
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from typing import Any

from visforce.scenario_fields import Field
from visforce.scenario_fields import choice_field as _one_of
from visforce.scenario_fields import nonneg_field as _nonneg
from visforce.scenario_fields import num_field as _num
from visforce.scenario_fields import pos_field as _pos
from visforce.scenario_law_keys import LAW_KEYS, MONITOR_MODES
from visforce.scenario_sizes import (  # noqa: F401 (n_joints, theta_d_size...: re-exported)
    _bent,
    _full_turn,
    _n_params,
    _paper_estimate,
    _per_link,
    n_dynamics_units,
    n_joints,
    theta_d_size,
)

__all__ = [
    "MAX_LINKS",
    "MONITOR_MODES",
    "SCHEMA",
    "SECTIONS",
    "all_keys",
    "flatten",
    "is_spatial",
    "schema_for",
    "suggest",
    "unflatten",
]


def _vec(unit: str, doc: str, default: Any, n: Any = 2, **kw: Any) -> Field:
    return Field("vector", unit, doc, length=n, default=default, **kw)


def _posvec(unit: str, doc: str, default: Any, n: Any = 2) -> Field:
    return _vec(unit, doc, default, n, low=0.0, strict_low=True)


def _gain(doc: str, length: Any, default: float) -> Field:
    return Field(
        "gain",
        doc=doc + " (a scalar is times the identity, or an SPD matrix)",
        length=length,
        default=default,
    )


#: The most links an arm may have (theta_d grows as n (n + 3)).
MAX_LINKS = 10

SCHEMA: dict[str, Field] = {
    "name": Field(
        "name",
        doc="scenario name, the output folder out/<name> (not inherited)",
        default="scenario",
    ),
    "description": Field(
        "str_free", doc="one line describing the scenario (not inherited)", default=""
    ),
    "sim.duration": _pos("s", "simulated time", 10.0),
    "sim.control_rate": _num(
        "Hz", "control and sensor rate (torque held between samples)", 1000.0, low=1.0, high=1e6
    ),
    "sim.substeps": Field(
        "int",
        "",
        "RK4 steps per control period of the rigid plant (the "
        "MuJoCo plant steps at plant.timestep)",
        low=1,
        high=1000,
        default=2,
    ),
    "sim.seed": Field("int", "", "noise seed (numpy Generator)", low=0, high=2**63 - 1, default=0),
    "robot.link_lengths": Field(
        "vector",
        "m",
        "true link lengths (2 to 10 links)",
        low=0.0,
        strict_low=True,
        min_length=2,
        max_length=MAX_LINKS,
        default=[0.43, 0.43],
    ),
    "robot.link_masses": _posvec("kg", "true link masses", [17.4, 4.8], n_joints),
    "robot.com_fractions": _vec(
        "",
        "centre of mass / link length (0.5: uniform links)",
        _per_link(0.5),
        n_joints,
        low=0.0,
        high=1.0,
    ),
    "robot.joint_friction": Field(
        "scalar_or_vector",
        "N m s/rad",
        "viscous joint friction B (a scalar: the same on each joint)",
        low=0.0,
        length=n_joints,
        default=1.0,
    ),
    "robot.gravity": _nonneg("m/s^2", "gravity along -y; 0 = arm in a horizontal plane", 0.0),
    "robot.elbow": _one_of("start configuration: up (q2 > 0) or down", "up", "up", "down"),
    "robot.joint_limits": Field(
        "intervals",
        "rad",
        "[low, high] per joint: the range psi keeps the joints in and joints.png draws "
        "(not enforced by the plant)",
        low=-2.0 * math.pi,
        high=2.0 * math.pi,
        length=n_joints,
        default=_full_turn,
    ),
    "robot.start_posture": _vec(
        "rad",
        "seed of the start's inverse kinematics for n > 2 (2 links: closed form, robot.elbow)",
        _bent,
        n_joints,
        low=-2.0 * math.pi,
        high=2.0 * math.pi,
    ),
    "contact.friction": _nonneg("N s/m", "tangential viscous contact friction B_t", 1.0),
    "contact.baumgarte": _nonneg("1/s", "Baumgarte constraint stabilisation rate w", 50.0),
    "plant.kind": _one_of(
        "the plant: rigid (the bilateral constraint of SPEC 1, both engines) or mujoco (a "
        "one-sided soft contact with Coulomb friction, visforce.mujoco_plant; the Python loop)",
        "rigid",
        "rigid",
        "mujoco",
    ),
    "plant.solref": _vec(
        "s, -",
        "mujoco: contact time constant and damping ratio",
        [0.002, 1.0],
        low=0.0,
        strict_low=True,
    ),
    "plant.solimp": _vec(
        "-, -, m, -, -",
        "mujoco: contact impedance (d0, dwidth, width, midpoint, power; MuJoCo's solimp): "
        "0 < d0, dwidth < 1, width > 0 m, 0 < midpoint < 1, power >= 1",
        [0.99, 0.999, 0.001, 0.5, 2.0],
        5,
        low=0.0,
        strict_low=True,
    ),
    "plant.friction": _nonneg(
        "-", "mujoco: Coulomb friction coefficient mu of the tip (0: none)", 0.0
    ),
    "plant.tip_radius": _pos("m", "mujoco: radius of the tool-tip sphere", 0.005, high=0.1),
    "plant.timestep": _pos("s", "mujoco: integration step (RK4)", 5e-4, high=0.01),
    "surface.kind": _one_of(
        "plane: r_x + gamma_s r_y + c = 0; sine: sin(a r_x + b) - r_y = 0", "plane", "plane", "sine"
    ),
    "surface.gamma_s": _num("", "plane slope gamma_s", 0.0),
    "surface.c": _num("m", "plane offset c", -0.52),
    "surface.a": _num("rad/m", "sine frequency a", 3.1337),
    "surface.b": _num("rad", "sine phase b", -1.4292),
    "camera.focal_length": _pos("m", "focal length f", 0.05),
    "camera.depth": _pos("m", "distance to axis_point along the optical axis", 0.55),
    "camera.pixel_scale": _posvec("px/m", "pixel scales beta_u, beta_v", [10000.0, 10000.0]),
    "camera.principal_point": _vec("px", "image of the optical axis", [0.0, 0.0]),
    "camera.axis_point": _vec("m", "where the optical axis meets the robot plane", [0.0, 0.0]),
    "camera.tilt_deg": _num(
        "deg", "tilt of the optical axis about the plane's y axis", 0.0, low=-80.0, high=80.0
    ),
    "camera.image_size": _vec(
        "px", "sensor width, height (feature_lost outside it)", [1280.0, 1024.0], low=1
    ),
    "task.image_start": _vec(
        "px", "x_d(0); the robot starts at rest where it images there", [520.0, 199.0]
    ),
    "task.image_velocity": _vec("px/s", "dx_d/dt", [0.0, 20.0]),
    "task.image_path": _one_of(
        "x_d(t): line (start + velocity t) or surface (its image)", "line", "line", "surface"
    ),
    "task.path_check": _one_of(
        "x_d off the true surface (1e-6 m): refuse, warn, off", "refuse", "refuse", "warn", "off"
    ),
    "task.force_mean": _num("N", "lambda_d = mean + amplitude sin(frequency t)", 15.0),
    "task.force_amplitude": _nonneg("N", "amplitude of lambda_d", 5.0),
    "task.force_frequency": _nonneg("rad/s", "frequency of lambda_d", 2.0),
    "estimates.link_lengths": _posvec(
        "m", "l_hat: theta_f_hat(0) and the kinematics of r_hat", _paper_estimate, n_joints
    ),
    "estimates.focal_length": _pos("m", "f_hat", 0.04),
    "estimates.depth": _pos("m", "z_hat", 0.5),
    "estimates.pixel_scale": _posvec("px/m", "beta_hat", [8000.0, 8000.0]),
    "estimates.surface_kind": _one_of(
        "believed surface: plane (estimates.gamma_s, c) or sine (estimates.a, b)",
        "plane",
        "plane",
        "sine",
    ),
    "estimates.gamma_s": _num("", "plane slope estimate: d_hat = (1, gamma_s)/norm", 0.3),
    "estimates.c": _num("m", "plane offset estimate c_hat", -0.52),
    "estimates.a": _num("rad/m", "sine surface estimate a_hat", 3.1337),
    "estimates.b": _num("rad", "sine surface estimate b_hat", -1.4292),
    "estimates.dynamics": _one_of(
        "the dynamics model and theta_d_hat(0): zero (the structural regressor of SPEC 8 from "
        "zero), true (from the truth, handed over by the harness) or rbf (Gaussian RBF networks "
        "for M, C and g, eq. 57, weights from zero; see dynamics_rbf.*)",
        "zero",
        "zero",
        "true",
        "rbf",
    ),
    "estimates.tilt_deg": _num(
        "deg", "believed camera tilt (image_model camera, baselines)", 0.0, low=-80, high=80
    ),
    "estimates.axis_point": _vec("m", "believed optical-axis point", [0.0, 0.0]),
    "estimates.principal_point": _vec("px", "believed principal point", [0.0, 0.0]),
    "estimates.image_model": _one_of(
        "J_hat: structural (IV-A regressor), rbf or camera",
        "structural",
        "structural",
        "rbf",
        "camera",
    ),
    "estimates.normal_model": _one_of(
        "J_m^T (d - d_hat): structural (Y_md) or rbf", "structural", "structural", "rbf"
    ),
    "rbf.q1_range": _vec("rad", "RBF centres spread evenly over q1", [-1.5, 1.5]),
    "rbf.q2_range": _vec("rad", "RBF centres spread evenly over q2", [0.0, 2.5]),
    "rbf.counts": _vec("", "centres per joint axis", [8, 5], low=1, high=50),
    "rbf.width": _pos("rad", "phi = exp(-|q - c|^2 / width^2)", 1.8),
    "dynamics_rbf.counts": Field(
        "int",
        "",
        "neural dynamics (57): units per joint over q, on robot.joint_limits (Nq = counts^n)",
        low=1,
        high=9,
        default=3,
    ),
    "dynamics_rbf.width": _pos("rad", "neural dynamics: width w of exp(-|q - c|^2 / w^2)", 1.0),
    "dynamics_rbf.qd_range": _vec(
        "rad/s",
        "neural dynamics: the joint-rate range [low, high] of the (q, qd) units of C, "
        "shared by every joint",
        [-1.0, 1.0],
    ),
    "dynamics_rbf.qd_counts": Field(
        "int",
        "",
        "neural dynamics: units per joint rate (Nv = Nq qd_counts^n)",
        low=1,
        high=9,
        default=3,
    ),
    "dynamics_rbf.qd_width": _pos("rad/s", "neural dynamics: width of the units in qd", 1.0),
    "gains.alpha": _pos("1/s", "image-error gain alpha of the reference rate (19)", 0.42),
    "gains.beta": _pos("", "force-integral gain beta of the reference rate (19)", 0.0105),
    "gains.gamma": _pos("1/s", "force-integral gain gamma of the torque (31)", 15.0),
    "gains.K": _gain("image gain K", 2, 300e-6),
    "gains.L_ki": _gain(
        "adaptation gain of theta_ki", lambda v: _n_params(v, "image_model", 2), 0.002
    ),
    "gains.L_d": _gain(
        "adaptation gain of theta_d (n (n + 3) entries; the networks' weights for "
        "estimates.dynamics = rbf)",
        theta_d_size,
        0.002,
    ),
    "gains.L_f": _gain("adaptation gain of theta_f", n_joints, 0.002),
    "gains.L_md": _gain(
        "adaptation gain of theta_md", lambda v: _n_params(v, "normal_model", 1), 0.002
    ),
    "noise.enabled": Field("bool", doc="Gaussian sensor noise on or off", default=True),
    "noise.image_sigma": _nonneg("px", "per image coordinate (1 dB: variance 10^0.1)", 1.122),
    "noise.force_sigma": _nonneg("N", "force sensor noise", 1.122),
    "noise.force_bias": _num("N", "constant offset of the force sensor (a fault)", 0.0),
    "sensors.image_velocity": _one_of(
        "measured image velocity: filtered, difference or true; frames (rendered features "
        "only: the difference of successive frames, held between them)",
        "filtered",
        "filtered",
        "difference",
        "true",
        "frames",
    ),
    "sensors.image_velocity_cutoff": _pos("Hz", "low-pass cut-off of filtered", 20.0),
    "sensors.image_error_cutoff": _nonneg("Hz", "low-pass of x_meas - x_d; 0 = off", 0.0),
    "sensors.features": _one_of(
        "the image features: analytic (the projection of the tip plus the image noise) or "
        "rendered (MuJoCo's camera images, the tip marker tracked by OpenCV; plant.kind = mujoco)",
        "analytic",
        "analytic",
        "rendered",
    ),
    "sensors.frame_rate": _pos("Hz", "rendered features: camera frame rate", 100.0, high=1e4),
    "sensors.latency_frames": Field(
        "int", "", "rendered features: latency in frames", low=0, high=100, default=1
    ),
    "sensors.multisamples": Field(
        "int",
        "",
        "rendered features: anti-aliasing samples per pixel (0: none, a marker's "
        "centroid within ~0.08 px; 4: ~0.05 px at ~6x the render time)",
        low=0,
        high=16,
        default=0,
    ),
    **LAW_KEYS,  # controller, baseline, adaptation, monitors, analysis
}
#: The sections in the order of their first key in :data:`SCHEMA`.
SECTIONS = list(dict.fromkeys(k.split(".")[0] for k in SCHEMA if "." in k))


def flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested tables -> {dotted.key: value}."""
    out: dict[str, Any] = {}
    for k, v in tree.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def unflatten(flat: Mapping[str, Any]) -> dict[str, Any]:
    """{dotted.key: value} -> nested tables."""
    tree: dict[str, Any] = {}
    for key, v in flat.items():
        node = tree
        parts = key.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = v
    return tree


#: The key whose presence makes a scenario a spatial (URDF) one.
SPATIAL_KEY = "robot.urdf"


def is_spatial(flat: Mapping[str, Any]) -> bool:
    """Whether a flat {dotted.key: value} scenario is a spatial (URDF-arm) one: it sets
    ``robot.urdf``."""
    return SPATIAL_KEY in flat


def _spatial_schema() -> dict[str, Field]:
    from visforce.spatial.schema import SPATIAL_SCHEMA  # noqa: PLC0415 (pinocchio-free, lazy)

    return SPATIAL_SCHEMA


def schema_for(flat: Mapping[str, Any]) -> dict[str, Field]:
    """The schema of a flat scenario: :data:`SCHEMA` for planar arms, the spatial one
    (:data:`visforce.spatial.schema.SPATIAL_SCHEMA`) when ``robot.urdf`` is set."""
    return _spatial_schema() if is_spatial(flat) else SCHEMA


def all_keys() -> set[str]:
    """Every key of either schema (what a file in an ``extends`` chain may hold before the
    chain's kind is known)."""
    return set(SCHEMA) | set(_spatial_schema())


def suggest(key: str, schema: Mapping[str, Field] | None = None) -> str:
    """`` (did you mean 'k'?)`` for the key of ``schema`` (default: both) closest to ``key``,
    or ``""``."""
    if not isinstance(key, str) or len(key) > 100:  # no key is that long: no suggestion
        return ""
    keys = sorted(all_keys()) if schema is None else list(schema)
    close = difflib.get_close_matches(key, keys, n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""
