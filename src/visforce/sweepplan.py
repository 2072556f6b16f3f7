"""The design of a sweep: varied keys (random draws), grid axes, and the deterministic run plan.

Run i of a sweep gets its own ``numpy.random.SeedSequence`` child of ``SeedSequence(sim.seed)``
(via ``spawn``): from it come the run's noise seed (a 63-bit integer, written in its row as
``seed``) and the draws of the varied keys. Grid axes are swept exhaustively: every combination
of grid values (the first ``--grid`` varies slowest) gets ``runs`` runs, so a sweep with grid
axes of sizes n1, n2 and ``--runs R`` has ``n1 * n2 * R`` rows. Without ``--vary`` or ``--grid``
runs differ only in their noise seed, and the plan is the same as it has always been.

Text forms
----------
``--vary KEY=DIST``
    ``uniform(a, b)``, ``normal(mean, std)``, ``choice(v1, v2, ...)``. Choice values are TOML
    literals (numbers, quoted strings, booleans, arrays) or bare words (``choice(paper,
    identity)``), exactly as ``--set`` reads a value.
``--grid KEY=SPEC``
    ``a:b:n`` (n values from a to b inclusive, evenly spaced), ``a:b:n:log`` (geometrically
    spaced, a, b > 0) or ``[v1, v2, ...]`` (the given values, TOML literals or bare words). For
    an integer key the spaced values must be whole numbers.

A key may be varied or gridded once; ``sim.seed`` cannot be (each run's noise seed comes from the
sweep's ``SeedSequence``: set the root with ``--seed``).
"""

from __future__ import annotations

import itertools
import math
import re
import tomllib
from dataclasses import dataclass
from typing import Any

import numpy as np

from visforce.scenario import SCHEMA, Scenario, ScenarioError, _suggest
from visforce.scenario_input import show, show_key

#: keys a sweep sets itself: varying them would be silently overridden
RESERVED = {"sim.seed": "each run's noise seed is drawn from the sweep's SeedSequence; "
            "set the root seed with --seed"}  # fmt: skip

_VARY = re.compile(r"^\s*([A-Za-z0-9_.]+)\s*=\s*(uniform|normal|choice)\s*\((.*)\)\s*$", re.S)
_KEYED = re.compile(r"^\s*([A-Za-z0-9_.]+)\s*=(.*)$", re.S)
_BARE = re.compile(r"^[A-Za-z_][A-Za-z0-9_.\-]*$")


def _match(text: Any, option: str, pattern: re.Pattern[str], usage: str) -> re.Match[str]:
    """Match ``KEY=...`` text of ``option`` and check its key (known, not reserved)."""
    if not isinstance(text, str):
        raise ScenarioError(option, f"must be text, got {type(text).__name__}")
    m = pattern.match(text)
    if not m:
        raise ScenarioError(show_key(text), f"a {option} must read {usage}")
    key = m.group(1)
    if key not in SCHEMA:
        raise ScenarioError(key, f"unknown key in {option}" + _suggest(key))
    if key in RESERVED:
        raise ScenarioError(key, f"cannot be set by {option}: {RESERVED[key]}")
    return m


def _split_top(body: str) -> list[str]:
    """Split at commas that are outside brackets and quotes."""
    items, depth, quote, cur = [], 0, "", []
    for ch in body:
        if quote:
            cur.append(ch)
            if ch == quote:
                quote = ""
            continue
        if ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            items.append("".join(cur))
            cur = []
            continue
        cur.append(ch)
    items.append("".join(cur))
    if len(items) > 1 and not items[-1].strip():
        items.pop()  # a trailing comma, as TOML arrays allow
    return items


def _literal(key: str, raw: str) -> Any:
    """One value: a TOML literal or a bare word (a string), as ``--set`` reads it."""
    raw = raw.strip()
    try:
        return tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        if _BARE.match(raw):
            return raw
        raise ScenarioError(key, f"cannot read {show(raw)} as a value") from None


def _values(key: str, body: str) -> tuple[Any, ...]:
    """A comma-separated list of values (TOML literals or bare words)."""
    if any(ord(c) < 32 and c not in "\t" for c in body):
        raise ScenarioError(key, "the values contain control characters")
    if not body.strip():
        return ()
    return tuple(_literal(key, item) for item in _split_top(body))


@dataclass(frozen=True)
class Vary:
    """One varied key: ``key = kind(args)``, a fresh random draw per run."""

    key: str
    kind: str
    args: tuple[Any, ...]

    def draw(self, rng: np.random.Generator) -> Any:
        """One value from the distribution."""
        if self.kind == "uniform":
            return float(rng.uniform(self.args[0], self.args[1]))
        if self.kind == "normal":
            return float(rng.normal(self.args[0], self.args[1]))
        return self.args[int(rng.integers(len(self.args)))]


@dataclass(frozen=True)
class GridAxis:
    """One grid key and its values, swept exhaustively."""

    key: str
    values: tuple[Any, ...]


def _finite_numbers(args: tuple[Any, ...]) -> bool:
    return all(
        isinstance(a, int | float) and not isinstance(a, bool) and math.isfinite(a) for a in args
    )


def parse_vary(text: str) -> Vary:
    """Parse ``key=uniform(a,b)``, ``key=normal(m,s)`` or ``key=choice(v1,...)``.

    Raises
    ------
    ScenarioError
        Naming the key (or the text) and what is allowed.
    """
    usage = "key=uniform(a,b), key=normal(mean,std) or key=choice(v1,v2,...)"
    m = _match(text, "--vary", _VARY, usage)
    key, kind, body = m.group(1), m.group(2), m.group(3)
    args = _values(key, body)
    if kind in ("uniform", "normal"):
        if len(args) != 2 or not _finite_numbers(args):
            raise ScenarioError(key, f"{kind} takes two finite numbers")
        if kind == "uniform" and not args[0] < args[1]:
            raise ScenarioError(key, "uniform(a, b) needs a < b")
        if kind == "normal" and not args[1] > 0:
            raise ScenarioError(key, "normal(mean, std) needs std > 0")
        args = tuple(float(a) for a in args)
    elif not args:
        raise ScenarioError(key, "choice needs at least one value")
    return Vary(key, kind, args)


MAX_GRID_POINTS = 10**6


def parse_grid(text: str) -> GridAxis:
    """Parse ``key=a:b:n``, ``key=a:b:n:log`` or ``key=[v1, v2, ...]``.

    Raises
    ------
    ScenarioError
        Naming the key (or the text) and what is allowed.
    """
    m = _match(text, "--grid", _KEYED, "key=a:b:n, key=a:b:n:log or key=[v1,...]")
    key, spec = m.group(1), m.group(2).strip()
    if spec.startswith("[") and spec.endswith("]"):
        values = _values(key, spec[1:-1])
        if not values:
            raise ScenarioError(key, "a --grid list needs at least one value")
        if len(values) != len({repr(v) for v in values}):
            raise ScenarioError(key, "a --grid list holds the same value twice")
        return GridAxis(key, values)
    parts = [p.strip() for p in spec.split(":")]
    log = len(parts) == 4 and parts[3] == "log"
    if len(parts) not in (3, 4) or (len(parts) == 4 and not log):
        raise ScenarioError(
            key, f"a --grid must read a:b:n, a:b:n:log or [v1,...], got {show(spec)}"
        )
    try:
        a, b = float(parts[0]), float(parts[1])
        n = int(parts[2])
    except ValueError:
        raise ScenarioError(
            key, f"a:b:n needs two numbers and a whole count, got {show(spec)}"
        ) from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise ScenarioError(key, "grid bounds must be finite numbers")
    if not 1 <= n <= 10_000:
        raise ScenarioError(key, f"the grid count n must be in [1, 10000], got {n}")
    if n > 1 and a == b:
        raise ScenarioError(key, "a:b:n with n > 1 needs a != b")
    if log:
        if not (a > 0 and b > 0):
            raise ScenarioError(key, "a:b:n:log needs a > 0 and b > 0")
        arr = np.geomspace(a, b, n)
    else:
        arr = np.linspace(a, b, n)
    values: tuple[Any, ...] = tuple(float(x) for x in arr)
    if SCHEMA[key].kind == "int":
        if not all(float(x).is_integer() for x in values):
            raise ScenarioError(
                key, f"is an integer key: a:b:n must give whole numbers, got {values}"
            )
        values = tuple(int(x) for x in values)
    return GridAxis(key, values)


def check_design(varies: list[Vary], grids: list[GridAxis]) -> None:
    """Refuse a key varied or gridded twice, and grids too large to plan.

    Raises
    ------
    ScenarioError
        Naming the repeated key.
    """
    seen: dict[str, str] = {}
    for opt, key in [("--vary", v.key) for v in varies] + [("--grid", g.key) for g in grids]:
        if key in seen:
            raise ScenarioError(
                key, f"is set by {seen[key]} and again by {opt}: give each key once"
            )
        seen[key] = opt
    points = math.prod(len(g.values) for g in grids)
    if points > MAX_GRID_POINTS:
        raise ScenarioError(
            grids[-1].key, f"the grid has {points} points, more than {MAX_GRID_POINTS}"
        )


def grid_points(grids: list[GridAxis]) -> int:
    """Number of grid combinations (1 without a grid)."""
    return math.prod(len(g.values) for g in grids)


def plan(
    base: Scenario, runs: int, varies: list[Vary], grids: list[GridAxis] | None = None
) -> list[dict[str, Any]]:
    """The runs of a sweep: for each, its noise seed and its set values (deterministic).

    Parameters
    ----------
    base : Scenario
    runs : int
        Runs per grid point (the whole sweep without a grid).
    varies : list of Vary
        Keys drawn afresh for each run.
    grids : list of GridAxis, optional
        Keys swept over every combination; the first varies slowest.

    Returns
    -------
    list of dict
        ``{"run": i, "seed": int, "values": {key: value}}`` in run order; the grid values come
        first in ``values``, then the draws.
    """
    grids = list(grids or [])
    check_design(varies, grids)
    combos = list(itertools.product(*(g.values for g in grids))) if grids else [()]
    total = runs * len(combos)
    root = np.random.SeedSequence(int(base.get("sim.seed")))
    out = []
    for i, child in enumerate(root.spawn(total)):
        seed = int(child.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))
        rng = np.random.default_rng(child.spawn(1)[0])
        values = {g.key: v for g, v in zip(grids, combos[i // runs], strict=True)}
        values.update({v.key: v.draw(rng) for v in varies})
        out.append({"run": i, "seed": seed, "values": values})
    return out
