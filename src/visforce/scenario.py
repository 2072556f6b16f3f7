"""Scenarios as data: TOML files, ``--set dotted.key=value`` overrides, and validation.

A scenario is a nested table of plain values (numbers, arrays, strings, booleans). Every key has a
:class:`Field` in :data:`SCHEMA` that states its type, shape, allowed range and unit; a scenario is
validated completely before any run, and the first problem is reported as a
:class:`ScenarioError` naming the key and what is allowed. Config text is parsed as TOML, never run.

The parts, re-exported here where public: :mod:`visforce.scenario_fields` (:class:`Field` and
the check of one value), :mod:`visforce.scenario_files` (built-in names and paths, encodings,
TOML), :mod:`visforce.scenario_input` (:class:`ScenarioError`, override text and arguments,
control characters, nesting, numpy values, :func:`safe_name`) and :mod:`visforce.task_checks`
(:func:`log_bytes_estimate`, the run's length and memory, cross-key consistency and the task's
path on the true surface).
"""

from __future__ import annotations

import copy
import difflib
import os
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import tomli_w

from visforce.scenario_fields import Field
from visforce.scenario_fields import check_field as _check_field
from visforce.scenario_files import builtin_scenarios, parse_toml, read_source
from visforce.scenario_input import (
    ScenarioError,
    normalise_overrides,
    parse_override,
    safe_name,
    show,
    to_plain,
)
from visforce.task_checks import check_consistency as _check_consistency
from visforce.task_checks import check_duration, log_bytes_estimate

__all__ = [
    "SCHEMA",
    "Field",
    "Scenario",
    "ScenarioError",
    "builtin_scenarios",
    "load_scenario",
    "log_bytes_estimate",
    "parse_override",
    "revalidate",
    "safe_name",
    "validate",
]


# --------------------------------------------------------------------------- the schema
def _n_joints(v: Mapping[str, Any]) -> int:
    return len(v["robot"]["link_lengths"])


def _n_params(v: Mapping[str, Any], model_key: str, rbf_outputs: int) -> int:
    """Parameter count of a structural (2n) or RBF (outputs x n x units) model."""
    n = _n_joints(v)
    model = v.get("estimates", {}).get(model_key)
    if model == "camera":
        return 0
    if model == "rbf":
        try:
            units = int(np.prod([int(c) for c in v["rbf"]["counts"]]))
        except (KeyError, TypeError, ValueError, OverflowError):
            return -1
        return rbf_outputs * n * units
    return 2 * n


def _pos(kind: str = "float", unit: str = "", doc: str = "", **kw: Any) -> Field:
    return Field(kind, unit, doc, low=0.0, strict_low=True, **kw)


def _nonneg(kind: str = "float", unit: str = "", doc: str = "", **kw: Any) -> Field:
    return Field(kind, unit, doc, low=0.0, **kw)


MONITOR_MODES = ("stop", "warn", "off")

SCHEMA: dict[str, Field] = {
    "name": Field("name", doc="scenario name: 1-64 of [A-Za-z0-9._-], not starting '.' or '-'"),
    "description": Field("str_free", doc="one line describing the scenario"),
    "sim.duration": _pos(unit="s", doc="simulated time"),
    "sim.control_rate": Field("float", "Hz", "control/sensor rate", low=1.0, high=1e6),
    "sim.substeps": Field("int", "", "RK4 steps per control period", low=1, high=1000),
    "sim.seed": Field("int", "", "noise seed", low=0, high=2**63 - 1),
    "robot.link_lengths": Field("vector", "m", "link lengths", low=0, strict_low=True, length=2),
    "robot.link_masses": Field("vector", "kg", "link masses", low=0, strict_low=True, length=2),
    "robot.com_fractions": Field(
        "vector", "", "centre of mass / link length", low=0.0, high=1.0, length=_n_joints
    ),
    "robot.joint_friction": Field(
        "scalar_or_vector", "N m s/rad", "viscous joint friction B", low=0.0, length=_n_joints
    ),
    "robot.gravity": _nonneg(unit="m/s^2", doc="gravity along -y"),
    "robot.elbow": Field("str", doc="start configuration", choices=("up", "down")),
    "contact.friction": _nonneg(unit="N s/m", doc="tangential contact friction B_t"),
    "contact.baumgarte": _nonneg(unit="1/s", doc="Baumgarte rate w"),
    "surface.kind": Field("str", doc="surface type", choices=("plane", "sine")),
    "surface.gamma_s": Field("float", "", "plane: Psi = r_x + gamma_s r_y + c"),
    "surface.c": Field("float", "m", "plane offset"),
    "surface.a": Field("float", "rad/m", "sine: Psi = sin(a r_x + b) - r_y"),
    "surface.b": Field("float", "rad", "sine phase"),
    "camera.focal_length": _pos(unit="m"),
    "camera.depth": _pos(unit="m", doc="distance to axis_point along the optical axis"),
    "camera.pixel_scale": Field("vector", "px/m", low=0, strict_low=True, length=2),
    "camera.principal_point": Field("vector", "px", length=2),
    "camera.axis_point": Field("vector", "m", length=2),
    "camera.tilt_deg": Field("float", "deg", low=-80.0, high=80.0),
    "camera.image_size": Field("vector", "px", "sensor width, height", low=1, length=2),
    "task.image_start": Field("vector", "px", "x_d(0)", length=2),
    "task.image_velocity": Field("vector", "px/s", "dx_d/dt", length=2),
    "task.image_path": Field("str", doc="x_d(t) shape", choices=("line", "surface")),
    "task.path_check": Field(
        "str", doc="x_d off the true surface: refuse, warn, off", choices=("refuse", "warn", "off")
    ),
    "task.force_mean": Field("float", "N"),
    "task.force_amplitude": _nonneg(unit="N"),
    "task.force_frequency": _nonneg(unit="rad/s"),
    "estimates.link_lengths": Field("vector", "m", low=0, strict_low=True, length=_n_joints),
    "estimates.focal_length": _pos(unit="m"),
    "estimates.depth": _pos(unit="m"),
    "estimates.pixel_scale": Field("vector", "px/m", low=0, strict_low=True, length=2),
    "estimates.gamma_s": Field("float", "", "estimated plane slope (gives d_hat)"),
    "estimates.a": Field("float", "rad/m", "sine surface estimate a_hat"),
    "estimates.b": Field("float", "rad", "sine surface estimate b_hat"),
    "estimates.dynamics": Field("str", doc="theta_d_hat(0)", choices=("zero", "true")),
    "estimates.tilt_deg": Field("float", "deg", "believed camera tilt (model-based)", -80, 80),
    "estimates.axis_point": Field("vector", "m", "believed optical-axis point", length=2),
    "estimates.principal_point": Field("vector", "px", "believed principal point", length=2),
    "estimates.image_model": Field(
        "str", doc="J_hat model", choices=("structural", "rbf", "camera")
    ),
    "estimates.normal_model": Field(
        "str", doc="J_m^T (d - d_hat) model", choices=("structural", "rbf")
    ),
    "rbf.q1_range": Field("vector", "rad", "centre span over q1", length=2),
    "rbf.q2_range": Field("vector", "rad", "centre span over q2", length=2),
    "rbf.counts": Field("vector", "", "centres per joint axis", low=1, high=50, length=2),
    "rbf.width": _pos(unit="rad", doc="phi = exp(-|q - c|^2 / width^2)"),
    "gains.alpha": _pos(unit="1/s"),
    "gains.beta": _pos(),
    "gains.gamma": _pos(unit="1/s"),
    "gains.K": Field("gain", length=2),
    "gains.L_ki": Field("gain", length=lambda v: _n_params(v, "image_model", 2)),
    "gains.L_d": Field("gain", length=10),
    "gains.L_f": Field("gain", length=_n_joints),
    "gains.L_md": Field("gain", length=lambda v: _n_params(v, "normal_model", 1)),
    "noise.enabled": Field("bool"),
    "noise.image_sigma": _nonneg(unit="px"),
    "noise.force_sigma": _nonneg(unit="N"),
    "noise.force_bias": Field("float", "N", "constant offset of the force sensor (a fault)"),
    "sensors.image_velocity": Field("str", choices=("filtered", "difference", "true")),
    "sensors.image_velocity_cutoff": _pos(unit="Hz"),
    "sensors.image_error_cutoff": _nonneg(unit="Hz", doc="low-pass of x_meas - x_d; 0 = off"),
    "controller.kind": Field(
        "str", doc="control law", choices=("cheah2010", "arimoto", "naive-image", "hybrid-known")
    ),
    "controller.rotation": Field("str", choices=("paper", "identity")),
    "controller.qr_ddot": Field("str", choices=("directional", "difference", "none")),
    "controller.adapt": Field("bool"),
    "baseline.alpha": _pos(unit="1/s", doc="arimoto, naive-image: position error gain"),
    "baseline.K_s": _pos(unit="N m s/rad", doc="arimoto, naive-image: sliding-vector gain"),
    "baseline.force_integral": _nonneg(unit="1/s", doc="baselines: force-integral gain"),
    "baseline.kp": _pos(unit="1/s^2", doc="hybrid-known: position gain"),
    "baseline.kv": _pos(unit="1/s", doc="hybrid-known: velocity gain"),
    "controller.jacobian_inverse": Field(
        "str",
        doc="J_hat^{-1} in (23): exact, or damped least squares (Remark 2)",
        choices=("exact", "dls"),
    ),
    "controller.dls_damping": _pos(unit="px/rad", doc="damping mu of (J^T J + mu^2 I)^-1 J^T"),
    "adaptation.safeguard": Field(
        "str", doc="off by default", choices=("none", "projection", "sigma", "deadzone")
    ),
    "adaptation.radius_d": _pos(doc="projection: max |theta_d - theta_d(0)|"),
    "adaptation.radius_f": _pos(unit="m", doc="projection: max |theta_f - theta_f(0)|"),
    "adaptation.radius_md": _pos(unit="m", doc="projection: max |theta_md - theta_md(0)|"),
    "adaptation.radius_ki": _pos(unit="px", doc="projection: max |theta_ki - theta_ki(0)|"),
    "adaptation.sigma": _pos(unit="1/s", doc="sigma-modification leakage toward theta(0)"),
    "adaptation.deadzone_px": _nonneg(unit="px", doc="dead-zone: no adaptation while |dx| < it"),
    "monitors.diverged": Field("str", choices=MONITOR_MODES),
    "monitors.diverged_qd_max": _pos(unit="rad/s", doc="diverged beyond this joint speed"),
    "monitors.diverged_tau_max": _pos(unit="N m", doc="diverged beyond this torque"),
    "monitors.contact_lost": Field("str", choices=MONITOR_MODES),
    "monitors.contact_lambda_min": Field("float", "N", "contact lost below this force"),
    "monitors.contact_lost_time": _nonneg(unit="s", doc="for longer than this"),
    "monitors.surface_pulls": Field("str", choices=MONITOR_MODES),
    "monitors.surface_pulls_time": _nonneg(unit="s", doc="cumulative time with lambda < 0"),
    "monitors.singular": Field("str", choices=MONITOR_MODES),
    "monitors.singular_image_min": _nonneg(unit="px/rad", doc="min singular value of J_hat"),
    "monitors.singular_task_min": _nonneg(unit="m/rad", doc="min singular value of J_m_hat"),
    "monitors.feature_lost": Field("str", choices=MONITOR_MODES),
    "monitors.unreachable": Field("str", choices=MONITOR_MODES),
    "monitors.rotation_singular": Field("str", choices=MONITOR_MODES),
    "monitors.rotation_jump_deg": Field("float", "deg", "flip: angle change per sample", 0, 180),
    "monitors.rotation_max_deg": Field("float", "deg", "R d_hat this far from d_hat", 0, 180),
    "analysis.image_band_px": _pos(unit="px", doc="settling band of |x - x_d| (summary)"),
    "analysis.force_band_N": _pos(unit="N", doc="settling band of |lambda - lambda_d| (summary)"),
    "controller.rotation_safeguard_deg": Field(
        "float", "deg", "R = I when R d_hat is beyond this angle from d_hat; 0 = off", 0.0, 90.0
    ),
}
SECTIONS = sorted({k.split(".")[0] for k in SCHEMA if "." in k})


# --------------------------------------------------------------------------- helpers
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


def _suggest(key: str) -> str:
    if not isinstance(key, str) or len(key) > 100:  # no key is that long: no suggestion
        return ""
    close = difflib.get_close_matches(key, list(SCHEMA), n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


# --------------------------------------------------------------------------- Scenario
@dataclass(frozen=True)
class Scenario:
    """A validated scenario: nested plain values, read with :meth:`get`.

    Build one with :func:`load_scenario`; it is never mutated (``with_overrides`` returns a new
    one).
    """

    values: dict[str, Any]

    @property
    def name(self) -> str:
        """The scenario's name."""
        return str(self.values.get("name", "scenario"))

    def get(self, key: str) -> Any:
        """The value at a dotted key (raises KeyError when absent)."""
        node: Any = self.values
        for p in key.split("."):
            node = node[p]
        return copy.deepcopy(node)

    def flat(self) -> dict[str, Any]:
        """All values as {dotted.key: value}."""
        return flatten(self.values)

    def with_overrides(
        self, overrides: str | Mapping[str, Any] | Iterable[str | tuple[str, Any]]
    ) -> Scenario:
        """A new validated scenario with the overrides applied.

        Parameters
        ----------
        overrides : str, dict or iterable
            As for :func:`load_scenario`: one ``"key=value"`` string, a dict ``{key: value}``,
            or an iterable of ``"key=value"`` strings and ``(key, value)`` pairs; numpy scalars
            and arrays are taken as plain numbers and lists.

        Raises
        ------
        ScenarioError
            Naming the key (or ``"overrides"`` for a malformed argument).
        """
        pairs = normalise_overrides(overrides)
        flat = self.flat()
        for key, value in pairs:
            if key not in SCHEMA:
                raise ScenarioError(key, "unknown key" + _suggest(key))
            flat[key] = value
        return validate(unflatten(flat))

    def to_toml(self) -> str:
        """The fully resolved scenario as TOML text (re-runnable as it is)."""
        return tomli_w.dumps(self.values)


def validate(tree: Mapping[str, Any]) -> Scenario:
    """Check every key of a nested scenario table.

    Every field is checked (type, shape, range; values nested at most 3 levels; numpy values
    taken as plain ones), then the run's length (:func:`visforce.task_checks.check_duration`:
    at least one control period, a log within the memory budget), then the cross-key
    consistency, the task's path included (:func:`visforce.task_checks.check_path`). Any other
    error raised while checking a value is reported as a ScenarioError on its key.

    Raises
    ------
    ScenarioError
        For the first unknown, missing or bad key.
    """
    if not isinstance(tree, Mapping):
        raise ScenarioError("scenario", f"must be a table of values, got {type(tree).__name__}")
    try:
        flat = flatten(tree)
    except RecursionError:
        raise ScenarioError("scenario", "tables nested too deeply") from None
    for key in flat:
        if key not in SCHEMA:
            raise ScenarioError(key, "unknown key" + _suggest(key))
    for key in SCHEMA:
        if key not in flat and key not in ("name", "description"):
            raise ScenarioError(key, "missing")
    flat = {key: _guard(key, to_plain, key, value) for key, value in flat.items()}
    # lengths depend on robot.link_lengths: check it first
    order = ["robot.link_lengths"] + [k for k in SCHEMA if k != "robot.link_lengths"]
    checked: dict[str, Any] = {}
    context = unflatten(flat)  # what sizes depend on (link count, model kinds, RBF counts)
    for key in order:
        if key not in flat:
            continue
        checked[key] = _guard(key, _check_field, key, SCHEMA[key], flat[key], context)
        if key == "robot.link_lengths":
            context["robot"]["link_lengths"] = checked[key]
    values = unflatten(checked)
    counts = values["rbf"]["counts"]
    if any(c != int(c) for c in counts):
        raise ScenarioError("rbf.counts", f"must be whole numbers, got {counts}")
    _guard("sim.duration", check_duration, values)
    _guard("scenario", _check_consistency, values)
    return Scenario(values)


def _guard(key: str, fn: Callable[..., Any], *args: Any) -> Any:
    """Call ``fn``; an error other than ScenarioError becomes one on ``key`` (never a
    traceback from a value, however odd)."""
    try:
        return fn(*args)
    except ScenarioError:
        raise
    except (ArithmeticError, TypeError, ValueError, RecursionError, KeyError) as exc:
        raise ScenarioError(
            key, f"cannot be checked ({type(exc).__name__}: {show(str(exc))})"
        ) from None


def revalidate(scenario: Scenario | Mapping[str, Any]) -> Scenario:
    """Validate again a Scenario (its ``values`` may have been changed after loading) or a
    plain nested dict; return the validated Scenario.

    Raises
    ------
    ScenarioError
        As :func:`validate`; on key ``"scenario"`` for anything that is neither.
    """
    if isinstance(scenario, Scenario):
        return validate(scenario.values)
    if isinstance(scenario, Mapping):
        return validate(scenario)
    raise ScenarioError(
        "scenario", f"must be a Scenario or a dict of values, got {type(scenario).__name__}"
    )


def load_scenario(
    source: str | os.PathLike[str],
    overrides: str | Mapping[str, Any] | Iterable[str | tuple[str, Any]] = (),
) -> Scenario:
    """Load a built-in scenario by name, or a TOML file by path, then apply overrides.

    Parameters
    ----------
    source : str or os.PathLike
        A bare word is a built-in name (see :func:`builtin_scenarios`), even when a file of that
        name exists here; a ``Path``, or text that holds a path separator or ends in ``.toml``,
        is a path. The file must be UTF-8 text (a BOM is accepted).
    overrides : str, dict or iterable
        One ``"dotted.key=value"`` string, a dict ``{key: value}``, or an iterable of such
        strings and ``(key, value)`` pairs; numpy scalars and arrays are taken as plain numbers
        and lists (see :func:`visforce.scenario_input.normalise_overrides`).

    Raises
    ------
    ScenarioError
        For an unknown scenario, a file that is missing, a directory, not UTF-8 text or not
        TOML, a malformed override (key ``"overrides"``), or any bad key. Never another error.
    """
    tree = parse_toml(read_source(source))
    pairs = normalise_overrides(overrides)
    for key, _ in pairs:
        if key not in SCHEMA:
            raise ScenarioError(key, "unknown key" + _suggest(key))
    flat = flatten(tree)
    for key, value in pairs:
        flat[key] = value
    return validate(unflatten(flat))
