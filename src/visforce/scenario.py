"""Scenarios as data: TOML files, ``--set dotted.key=value`` overrides, and validation.

A scenario is a nested table of plain values (numbers, arrays, strings, booleans). Every key has a
:class:`Field` in :data:`SCHEMA` that states its type, shape, allowed range and unit; a scenario is
validated completely before any run, and the first problem is reported as a
:class:`ScenarioError` naming the key and what is allowed. Config text is parsed as TOML, never run.
"""

from __future__ import annotations

import copy
import difflib
import math
import tomllib
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w


class ScenarioError(ValueError):
    """A scenario value is missing, unknown or not allowed.

    Attributes
    ----------
    key : str
        The dotted key at fault.
    """

    def __init__(self, key: str, message: str) -> None:
        super().__init__(f"scenario key '{key}': {message}")
        self.key = key


# --------------------------------------------------------------------------- field kinds
@dataclass(frozen=True)
class Field:
    """One scenario key.

    Attributes
    ----------
    kind : {"float", "int", "bool", "str", "vector", "gain", "scalar_or_vector"}
    unit : str
    doc : str
    low, high : float, optional, bounds (inclusive unless ``strict``)
    strict_low : bool, low bound excluded
    choices : tuple of str, for kind "str"
    length : int or callable(values) -> int, for vectors and gains
    """

    kind: str
    unit: str = ""
    doc: str = ""
    low: float | None = None
    high: float | None = None
    strict_low: bool = False
    choices: tuple[str, ...] = ()
    length: int | Callable[[Mapping[str, Any]], int] | None = None

    def allowed(self, values: Mapping[str, Any] | None = None) -> str:
        """A short description of what is allowed."""
        rng = ""
        if self.low is not None and self.high is not None:
            rng = f" in {'(' if self.strict_low else '['}{self.low:g}, {self.high:g}]"
        elif self.low is not None:
            rng = f" {'>' if self.strict_low else '>='} {self.low:g}"
        unit = f" {self.unit}" if self.unit else ""
        n = self._length(values) if values is not None else None
        if self.kind == "float":
            return f"a finite number{rng}{unit}"
        if self.kind == "int":
            return f"an integer{rng}"
        if self.kind == "bool":
            return "true or false"
        if self.kind == "str":
            return "one of " + ", ".join(f'"{c}"' for c in self.choices)
        if self.kind == "vector":
            return f"an array of {n if n else 'N'} finite numbers{rng}{unit}"
        if self.kind == "scalar_or_vector":
            return f"a number or an array of {n if n else 'N'} numbers{rng}{unit}"
        if self.kind == "gain":
            return (
                f"a positive number (times the identity) or a symmetric positive definite "
                f"{n}x{n} matrix"
                if n
                else "a positive number or an SPD matrix"
            )
        return self.kind

    def _length(self, values: Mapping[str, Any] | None) -> int | None:
        if callable(self.length):
            return self.length(values) if values is not None else None
        return self.length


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
        except (KeyError, TypeError, ValueError):
            return -1
        return rbf_outputs * n * units
    return 2 * n


def _pos(kind: str = "float", unit: str = "", doc: str = "", **kw: Any) -> Field:
    return Field(kind, unit, doc, low=0.0, strict_low=True, **kw)


def _nonneg(kind: str = "float", unit: str = "", doc: str = "", **kw: Any) -> Field:
    return Field(kind, unit, doc, low=0.0, **kw)


MONITOR_MODES = ("stop", "warn", "off")

SCHEMA: dict[str, Field] = {
    "name": Field("str_free", doc="scenario name"),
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
    "monitors.singular": Field("str", choices=MONITOR_MODES),
    "monitors.singular_image_min": _nonneg(unit="px/rad", doc="min singular value of J_hat"),
    "monitors.singular_task_min": _nonneg(unit="m/rad", doc="min singular value of J_m_hat"),
    "monitors.feature_lost": Field("str", choices=MONITOR_MODES),
    "monitors.unreachable": Field("str", choices=MONITOR_MODES),
    "monitors.rotation_singular": Field("str", choices=MONITOR_MODES),
    "monitors.rotation_jump_deg": Field("float", "deg", "flip: angle change per sample", 0, 180),
    "monitors.rotation_max_deg": Field("float", "deg", "R d_hat this far from d_hat", 0, 180),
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
    close = difflib.get_close_matches(key, list(SCHEMA), n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


def _is_number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def parse_override(text: str) -> tuple[str, Any]:
    """Parse ``dotted.key=value``; the value is a TOML literal, a bare word is a string.

    Raises
    ------
    ScenarioError
        When the text has no ``=`` or the key is empty.
    """
    if "=" not in text:
        raise ScenarioError(text, "an override must read dotted.key=value")
    key, _, raw = text.partition("=")
    key = key.strip()
    raw = raw.strip()
    if not key:
        raise ScenarioError(text, "an override must read dotted.key=value")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        if raw and all(c.isalnum() or c in "-_." for c in raw) and not raw[0].isdigit():
            value = raw  # a bare word is a string
        else:
            raise ScenarioError(key, f"cannot read {raw!r} as a TOML value") from None
    return key, value


def _check_field(key: str, f: Field, v: Any, values: Mapping[str, Any]) -> Any:
    """Validate one value; return it normalised (floats as float, arrays as lists)."""

    def bad(msg: str | None = None) -> ScenarioError:
        return ScenarioError(key, msg or f"must be {f.allowed(values)}, got {v!r}")

    def in_range(x: float) -> bool:
        if not math.isfinite(x):
            return False
        if f.low is not None and (x <= f.low if f.strict_low else x < f.low):
            return False
        return not (f.high is not None and x > f.high)

    k = f.kind
    if k == "str_free":
        if not isinstance(v, str):
            raise bad("must be a string")
        return v
    if k == "bool":
        if not isinstance(v, bool):
            raise bad()
        return v
    if k == "str":
        if isinstance(v, bool) and str(v).lower() in f.choices:
            v = str(v).lower()  # --set estimates.dynamics=true reads as a TOML boolean
        if not isinstance(v, str) or v not in f.choices:
            raise bad()
        return v
    if k == "int":
        if isinstance(v, bool) or not isinstance(v, int) or not in_range(v):
            raise bad()
        return int(v)
    if k == "float":
        if not _is_number(v) or not in_range(float(v)):
            raise bad()
        return float(v)
    n = f._length(values)
    if k in ("vector", "scalar_or_vector"):
        if k == "scalar_or_vector" and _is_number(v):
            if not in_range(float(v)):
                raise bad()
            return float(v)
        if not isinstance(v, list) or not all(_is_number(x) for x in v):
            raise bad()
        if n is not None and len(v) != n:
            raise bad(f"must have {n} entries, got {len(v)}")
        if not all(in_range(float(x)) for x in v):
            raise bad()
        return [float(x) for x in v]
    if k == "gain":
        if n == 0 and not _is_number(v):
            raise bad("must be a positive number (the model has no parameters to adapt)")
        if _is_number(v):
            if not (math.isfinite(float(v)) and float(v) > 0):
                raise bad()
            return float(v)
        if (
            not isinstance(v, list)
            or len(v) != n
            or not all(isinstance(r, list) and len(r) == n for r in v)
            or not all(_is_number(x) for r in v for x in r)
        ):
            raise bad()
        A = np.array(v, dtype=float)
        if not np.all(np.isfinite(A)):
            raise bad()
        if not np.allclose(A, A.T, rtol=1e-12, atol=0.0):
            raise bad(f"the {n}x{n} matrix is not symmetric")
        if np.linalg.eigvalsh(A).min() <= 0.0:
            raise bad(f"the {n}x{n} matrix is not positive definite")
        return [[float(x) for x in r] for r in v]
    raise AssertionError(f"unknown field kind {k}")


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

    def with_overrides(self, overrides: Iterable[tuple[str, Any]]) -> Scenario:
        """A new validated scenario with the given (dotted key, value) pairs applied."""
        flat = self.flat()
        for key, value in overrides:
            if key not in SCHEMA:
                raise ScenarioError(key, "unknown key" + _suggest(key))
            flat[key] = value
        return validate(unflatten(flat))

    def to_toml(self) -> str:
        """The fully resolved scenario as TOML text (re-runnable as it is)."""
        return tomli_w.dumps(self.values)


def validate(tree: Mapping[str, Any]) -> Scenario:
    """Check every key of a nested scenario table.

    Raises
    ------
    ScenarioError
        For the first unknown, missing or bad key.
    """
    flat = flatten(tree)
    for key in flat:
        if key not in SCHEMA:
            raise ScenarioError(key, "unknown key" + _suggest(key))
    for key in SCHEMA:
        if key not in flat and key not in ("name", "description"):
            raise ScenarioError(key, "missing")
    # lengths depend on robot.link_lengths: check it first
    order = ["robot.link_lengths"] + [k for k in SCHEMA if k != "robot.link_lengths"]
    checked: dict[str, Any] = {}
    context = unflatten(flat)  # what sizes depend on (link count, model kinds, RBF counts)
    for key in order:
        if key not in flat:
            continue
        checked[key] = _check_field(key, SCHEMA[key], flat[key], context)
        if key == "robot.link_lengths":
            context["robot"]["link_lengths"] = checked[key]
    values = unflatten(checked)
    counts = values["rbf"]["counts"]
    if any(c != int(c) for c in counts):
        raise ScenarioError("rbf.counts", f"must be whole numbers, got {counts}")
    _check_consistency(values)
    return Scenario(values)


def _check_consistency(v: Mapping[str, Any]) -> None:
    """Cross-key checks: masses per link, reachability, start on the surface, camera."""
    from visforce.experiment import true_camera, true_surface  # noqa: PLC0415 (no cycle at import)

    n = len(v["robot"]["link_lengths"])
    if len(v["robot"]["link_masses"]) != n:
        raise ScenarioError("robot.link_masses", f"must have {n} entries (one per link)")
    cam = true_camera(v)
    est_f, est_z = v["estimates"]["focal_length"], v["estimates"]["depth"]
    if est_z <= est_f:
        raise ScenarioError("estimates.depth", "must exceed estimates.focal_length")
    if v["camera"]["depth"] <= v["camera"]["focal_length"]:
        raise ScenarioError("camera.depth", "must exceed camera.focal_length")
    try:
        r0 = cam.back_project(v["task"]["image_start"])
    except ZeroDivisionError:
        raise ScenarioError("task.image_start", "has no point of the robot plane") from None
    if not np.all(np.isfinite(r0)) or cam.lens_distance(r0) <= 0:
        raise ScenarioError("task.image_start", "is not in front of the camera")
    W, H = v["camera"]["image_size"]
    u0, v0 = v["task"]["image_start"]
    if not (0.0 <= u0 <= W and 0.0 <= v0 <= H):
        raise ScenarioError(
            "task.image_start",
            f"({u0:g}, {v0:g}) px is outside the {W:g} x {H:g} image (camera.image_size)",
        )
    reach = sum(v["robot"]["link_lengths"])
    if math.hypot(*r0) > reach or (
        n == 2
        and math.hypot(*r0) < abs(v["robot"]["link_lengths"][0] - v["robot"]["link_lengths"][1])
    ):
        raise ScenarioError(
            "task.image_start",
            f"back-projects to r = ({r0[0]:.4g}, {r0[1]:.4g}) m, outside the arm's reach",
        )
    if v["task"]["image_path"] == "surface" and v["surface"]["kind"] != "sine":
        raise ScenarioError("task.image_path", '"surface" needs surface.kind = "sine"')
    dist = true_surface(v).distance(r0)
    if abs(dist) > 1e-6:
        raise ScenarioError(
            "task.image_start",
            f"back-projects to r = ({r0[0]:.4g}, {r0[1]:.4g}) m, {dist:.3g} m off the surface "
            "(the start point must lie on it; check surface.* and camera.*)",
        )


def builtin_scenarios() -> list[str]:
    """Names of the scenarios shipped with visforce."""
    folder = resources.files("visforce") / "scenarios"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def load_scenario(source: str | Path, overrides: Iterable[str | tuple[str, Any]] = ()) -> Scenario:
    """Load a built-in scenario by name, or a TOML file by path, then apply overrides.

    Parameters
    ----------
    source : str or Path
        A built-in name (see :func:`builtin_scenarios`) or a path to a ``.toml`` file.
    overrides : iterable of "dotted.key=value" strings or (key, value) pairs

    Raises
    ------
    ScenarioError
        For an unknown scenario, unreadable TOML, or any bad key.
    """
    path = Path(source)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise ScenarioError("scenario", f"no such file: {path}")
        text = path.read_text(encoding="utf-8")
    else:
        name = str(source)
        if name not in builtin_scenarios():
            raise ScenarioError(
                "scenario", f"unknown scenario {name!r}; built in: {', '.join(builtin_scenarios())}"
            )
        text = (resources.files("visforce") / "scenarios" / f"{name}.toml").read_text("utf-8")
    try:
        tree = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError("scenario", f"not valid TOML: {exc}") from None
    pairs = [parse_override(o) if isinstance(o, str) else o for o in overrides]
    for key, _ in pairs:
        if key not in SCHEMA:
            raise ScenarioError(key, "unknown key" + _suggest(key))
    flat = flatten(tree)
    for key, value in pairs:
        flat[key] = value
    return validate(unflatten(flat))
