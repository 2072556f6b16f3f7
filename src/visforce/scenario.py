"""Scenarios as data: TOML files, ``--set dotted.key=value`` overrides, and validation.

A scenario is a nested table of plain values (numbers, arrays, strings, booleans). Every key has a
:class:`Field` in :data:`SCHEMA` that states its type, shape, allowed range, unit and default; a
scenario gives only the keys that differ from the defaults (or from the scenario it ``extends``),
is validated completely before any run, and the first problem is reported as a
:class:`ScenarioError` naming the key and what is allowed. Config text is parsed as TOML, never run.

The parts, re-exported here where public: :mod:`visforce.scenario_schema` (:data:`SCHEMA`, the
defaults), :mod:`visforce.scenario_fields` (:class:`Field` and the check of one value),
:mod:`visforce.scenario_resolve` (``extends``, the chain, each key's origin),
:mod:`visforce.scenario_files` (built-in names and paths, encodings, TOML),
:mod:`visforce.scenario_input` (:class:`ScenarioError`, override text and arguments, control
characters, nesting, numpy values, :func:`safe_name`) and :mod:`visforce.task_checks`
(:func:`log_bytes_estimate`, the run's length and memory, cross-key consistency and the task's
path on the true surface).
"""

from __future__ import annotations

import copy
import os
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import tomli_w

from visforce.log_budget import check_duration, log_bytes_estimate
from visforce.scenario_fields import Field
from visforce.scenario_fields import check_field as _check_field
from visforce.scenario_files import builtin_scenarios
from visforce.scenario_input import (
    ScenarioError,
    normalise_overrides,
    parse_override,
    safe_name,
    show,
    to_plain,
)
from visforce.scenario_resolve import DEFAULT, OVERRIDE, resolve_source
from visforce.scenario_schema import (
    SCHEMA,
    SECTIONS,
    flatten,
    is_spatial,
    schema_for,
    suggest,
    unflatten,
)
from visforce.task_checks import check_consistency as _check_consistency

__all__ = [
    "SCHEMA",
    "Field",
    "Scenario",
    "ScenarioError",
    "builtin_scenarios",
    "SECTIONS",
    "load_scenario",
    "log_bytes_estimate",
    "parse_override",
    "resolve_scenario",
    "revalidate",
    "safe_name",
    "validate",
]


_suggest = suggest  # the name other modules import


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
        schema = schema_for(flat)
        for key, value in pairs:
            if key not in schema:
                raise ScenarioError(key, "unknown key" + _suggest(key, schema))
            flat[key] = value
        return validate(unflatten(flat))

    def to_toml(self) -> str:
        """The fully resolved scenario as TOML text (re-runnable as it is)."""
        return tomli_w.dumps(self.values)


def validate(tree: Mapping[str, Any]) -> Scenario:
    """Check every key of a nested scenario table; a key it omits takes its default.

    Every field is checked (type, shape, range; values nested at most 3 levels; numpy values
    taken as plain ones), defaults included, then the run's length
    (:func:`visforce.log_budget.check_duration`: at least one control period, a log within the
    memory budget), then the cross-key consistency, the task's path included
    (:func:`visforce.task_checks.check_path`). Any other error raised while checking a value is
    reported as a ScenarioError on its key.

    Raises
    ------
    ScenarioError
        For the first unknown or bad key, or one with no default for this arm (a default sized
        to the number of links, such as ``estimates.link_lengths``, exists for two links only).
    """
    if not isinstance(tree, Mapping):
        raise ScenarioError("scenario", f"must be a table of values, got {type(tree).__name__}")
    try:
        flat = flatten(tree)
    except RecursionError:
        raise ScenarioError("scenario", "tables nested too deeply") from None
    if is_spatial(flat):
        return _validate_spatial(flat)
    for key in flat:
        if key not in SCHEMA:
            raise ScenarioError(key, "unknown key" + _suggest(key, SCHEMA) + _other_kind(key))
    flat = {key: _guard(key, to_plain, key, value) for key, value in flat.items()}
    for key, f in SCHEMA.items():  # defaults; those sized to the arm once its links are known
        if key not in flat and not callable(f.default):
            flat[key] = f.default_for(flat)
    # lengths depend on robot.link_lengths: check it first
    order = ["robot.link_lengths"] + [k for k in SCHEMA if k != "robot.link_lengths"]
    checked: dict[str, Any] = {}
    context = unflatten(flat)  # what sizes depend on (link count, model kinds, RBF counts)
    for key in order:
        if key not in flat:
            flat[key] = _guard(key, SCHEMA[key].default_for, context)
            if flat[key] is None:
                n = len(context["robot"]["link_lengths"])
                raise ScenarioError(key, f"missing: it has no default for {n} links; give {n}")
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


def require_planar(scenario: Scenario, command: str) -> Scenario:
    """``scenario`` when it is a planar one; a ScenarioError on ``robot.urdf`` for a spatial
    scenario, which ``command`` does not run yet (``run`` and ``compare`` do)."""
    if is_spatial(scenario.flat()):
        raise ScenarioError(
            "robot.urdf",
            f"'visforce {command}' runs planar arms only so far; a spatial (URDF-arm) scenario "
            "runs with 'visforce run' and 'visforce compare'",
        )
    return scenario


def _other_kind(key: str) -> str:
    """A hint for a key of the other schema."""
    from visforce.spatial.schema import SPATIAL_SCHEMA  # noqa: PLC0415

    if key in SPATIAL_SCHEMA and key not in SCHEMA:
        return "; it belongs to spatial (URDF-arm) scenarios, which set robot.urdf"
    if key in SCHEMA and key not in SPATIAL_SCHEMA:
        return "; it belongs to planar scenarios (robot.urdf not set)"
    return ""


def _validate_spatial(flat: dict[str, Any]) -> Scenario:
    """:func:`validate` for a spatial scenario (``robot.urdf`` set): every key of
    :data:`visforce.spatial.schema.SPATIAL_SCHEMA`, defaults included, then
    :func:`visforce.spatial.checks.check_world` (the URDF first: a bad one is an error on
    ``robot.urdf`` before anything else)."""
    from visforce.spatial.checks import check_world  # noqa: PLC0415 (pinocchio: lazy)
    from visforce.spatial.schema import SPATIAL_SCHEMA, arm_info  # noqa: PLC0415

    for key in flat:
        if key not in SPATIAL_SCHEMA:
            raise ScenarioError(
                key, "unknown key" + _suggest(key, SPATIAL_SCHEMA) + _other_kind(key)
            )
    flat = {key: _guard(key, to_plain, key, value) for key, value in flat.items()}
    for key, f in SPATIAL_SCHEMA.items():
        if key not in flat and not callable(f.default):
            flat[key] = f.default_for(flat)
    context = unflatten(flat)
    checked: dict[str, Any] = {}
    for key, f in SPATIAL_SCHEMA.items():
        if key not in flat:
            flat[key] = _guard(key, f.default_for, context)
            if flat[key] is None:
                raise ScenarioError(key, "missing: it has no default here; give it")
        checked[key] = _guard(key, _check_field, key, f, flat[key], context)
    values = unflatten(checked)
    _guard("scenario", arm_info, values)
    _guard("scenario", check_world, values)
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


def resolve_scenario(
    source: str | os.PathLike[str],
    overrides: str | Mapping[str, Any] | Iterable[str | tuple[str, Any]] = (),
) -> tuple[Scenario, dict[str, str], list[str]]:
    """:func:`load_scenario`, and where each key's value came from.

    Returns
    -------
    (scenario, origins, chain)
        ``origins`` maps every key of :data:`SCHEMA` to ``"default"``, ``"file LABEL"`` (the
        source itself), ``"extends LABEL"`` (the parent that gave it) or ``"--set"``; ``chain``
        lists the labels (built-in names or paths), the source first, then its parents.

    Raises
    ------
    ScenarioError
        As :func:`load_scenario`.
    """
    resolved = resolve_source(source)
    pairs = normalise_overrides(overrides)
    schema = schema_for(resolved.flat)
    for key, _ in pairs:
        if key not in schema:
            raise ScenarioError(key, "unknown key" + _suggest(key, schema) + _other_kind(key))
    flat, origins = dict(resolved.flat), dict(resolved.origins)
    for key, value in pairs:
        flat[key] = value
        origins[key] = OVERRIDE
    scenario = validate(unflatten(flat))
    return scenario, {key: origins.get(key, DEFAULT) for key in schema}, list(resolved.chain)


def load_scenario(
    source: str | os.PathLike[str],
    overrides: str | Mapping[str, Any] | Iterable[str | tuple[str, Any]] = (),
) -> Scenario:
    """Load a built-in scenario by name, or a TOML file by path, then apply overrides.

    Keys the file omits take those of the scenario it ``extends`` (a built-in name or a path,
    relative to the file's folder; see :mod:`visforce.scenario_resolve`), then their defaults.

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
        TOML, a bad ``extends`` (key ``"extends"``), a malformed override (key
        ``"overrides"``), or any bad key. Never another error.
    """
    return resolve_scenario(source, overrides)[0]
