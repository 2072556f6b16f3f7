"""The search space and constraints of ``visforce tune``: ``--param`` and ``--constraint`` text.

Search space (``--param KEY=DIST``, each key of :data:`visforce.scenario.SCHEMA` at most once)
    ``uniform(a, b)`` (a < b), ``log(a, b)`` (log-uniform, 0 < a < b), ``int(a, b)`` (integers a
    <= k <= b, a < b) and ``choice(v1, v2, ...)`` (TOML literals, bare words as strings, as
    ``--set`` reads them). Both ends of a range and every choice are validated as values of the
    key (against the base scenario) before the study starts. ``sim.seed`` cannot be searched: the
    noise seed is the same in every trial.

Constraints (``--constraint 'KEY>V'``, also ``>=``, ``<``, ``<=``)
    :meth:`Constraint.violation` is Optuna's constraint value, <= 0 feasible: ``V - x`` for
    ``x > V`` and ``x >= V``, ``x - V`` for ``x < V`` and ``x <= V``; a strict inequality met
    with equality gives the smallest positive float (infeasible); a ``None`` or non-finite ``x``
    gives ``+inf``.
"""

from __future__ import annotations

import difflib
import json
import math
import re
import tomllib
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from visforce.scenario import SCHEMA, Scenario, ScenarioError, parse_override

if TYPE_CHECKING:
    import optuna


KINDS = ("uniform", "log", "int", "choice")
#: keys that cannot be searched, and why
NOT_PARAMS = {"sim.seed": "the noise seed is the same in every trial; set it with --set sim.seed=N",
              "name": "not a number"}  # fmt: skip
_PARAM = re.compile(r"^\s*([A-Za-z0-9_.]+)\s*=\s*([a-z]+)\s*\((.*)\)\s*$", re.S)
_CONSTRAINT = re.compile(r"^\s*([A-Za-z0-9_]+)\s*(>=|<=|>|<)\s*(\S+)\s*$")
_BARE = re.compile(r"^[A-Za-z_][A-Za-z0-9_.\-]*$")


class TuneError(ValueError):
    """A ``visforce tune`` option is not allowed (the CLI exits 2 with this message)."""

    def __init__(self, option: str, message: str) -> None:
        super().__init__(f"{option}: {message}")
        self.option = option


def suggest_key(key: str, known: list[str]) -> str:
    """`` (did you mean 'x'?)`` for the closest of ``known`` (difflib), or ``""``."""
    close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


def toml_literal(value: Any) -> str:
    """The ``--set`` text of a value: a TOML literal (bare word for a simple string)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        plain = _BARE.match(value) and value not in ("true", "false", "inf", "nan")
        return value if plain else json.dumps(value)
    if isinstance(value, float):
        return repr(value)  # shortest round trip: the run sees the same float
    if isinstance(value, int):
        return str(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(toml_literal(v) for v in value) + "]"
    raise TypeError(f"no TOML literal for {value!r}")


def _split_top(body: str) -> list[str]:
    """Split at commas outside brackets and quotes."""
    parts, depth, quote, cur = [], 0, "", ""
    for ch in body:
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch == "[":
            depth += 1
        elif ch == "]":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append(cur)
            cur = ""
            continue
        cur += ch
    parts.append(cur)
    return [p.strip() for p in parts]


@dataclass(frozen=True)
class Param:
    """One searched key: ``key = kind(args)``; ``text`` is the option as given."""

    key: str
    kind: str
    args: tuple[Any, ...]
    text: str

    def distribution(self) -> optuna.distributions.BaseDistribution:
        """The Optuna distribution (a choice of arrays is offered as their TOML texts)."""
        from optuna.distributions import (  # noqa: PLC0415
            CategoricalDistribution,
            FloatDistribution,
            IntDistribution,
        )

        if self.kind == "uniform":
            return FloatDistribution(self.args[0], self.args[1])
        if self.kind == "log":
            return FloatDistribution(self.args[0], self.args[1], log=True)
        if self.kind == "int":
            return IntDistribution(self.args[0], self.args[1])
        return CategoricalDistribution(self._choices())

    def _choices(self) -> list[Any]:
        scalar = all(isinstance(v, str | int | float) for v in self.args)
        return list(self.args) if scalar else [toml_literal(v) for v in self.args]

    def value(self, optuna_value: Any) -> Any:
        """The scenario value of a sampled Optuna value."""
        if self.kind != "choice":
            return optuna_value
        return self.args[self._choices().index(optuna_value)]


def parse_param(text: str, base: Scenario | None = None) -> Param:
    """Parse ``KEY=uniform(a,b)``, ``log(a,b)``, ``int(a,b)`` or ``choice(v1,...)``.

    With ``base``, both ends of a range and every choice are checked as values of the key.

    Raises
    ------
    ScenarioError
        Naming the key and what is allowed.
    """
    m = _PARAM.match(text)
    if not m:
        raise ScenarioError(
            text.partition("=")[0].strip() or text,
            "a --param must read KEY=uniform(a,b), KEY=log(a,b), KEY=int(a,b) or "
            f"KEY=choice(v1,v2,...); got {text!r}",
        )
    key, kind, body = m.group(1), m.group(2), m.group(3)
    if key not in SCHEMA:
        raise ScenarioError(key, "unknown key in --param" + suggest_key(key, list(SCHEMA)))
    if key in NOT_PARAMS:
        raise ScenarioError(key, f"cannot be a --param: {NOT_PARAMS[key]}")
    if kind not in KINDS:
        raise ScenarioError(
            key, f"unknown distribution {kind!r}; allowed: uniform(a,b), log(a,b), int(a,b), "
            "choice(v1,v2,...)" + suggest_key(kind, list(KINDS)),
        )  # fmt: skip
    if kind == "choice":
        if not body.strip():
            raise ScenarioError(key, "choice needs at least one value")
        try:
            args = tuple(parse_override(f"{key}={tok}")[1] for tok in _split_top(body))
        except ScenarioError:
            raise ScenarioError(key, f"cannot read the choices {body!r}") from None
        texts = [toml_literal(v) for v in args]
        if len(set(texts)) != len(texts):
            raise ScenarioError(key, f"choice values must differ, got {body!r}")
    else:
        try:
            args = tuple(tomllib.loads(f"v = [{body}]")["v"])
        except tomllib.TOMLDecodeError:
            raise ScenarioError(key, f"cannot read the arguments {body!r}") from None
        nums = all(isinstance(a, int | float) and not isinstance(a, bool) for a in args)
        if len(args) != 2 or not nums or not all(math.isfinite(a) for a in args):
            raise ScenarioError(key, f"{kind}(a, b) takes two finite numbers, got {body!r}")
        a, b = args
        if not a < b:
            raise ScenarioError(key, f"{kind}(a, b) needs a < b, got {body!r}")
        if kind == "log" and not a > 0:
            raise ScenarioError(key, f"log(a, b) needs 0 < a < b, got {body!r}")
        if kind == "int":
            if not all(isinstance(x, int) for x in args):
                raise ScenarioError(key, f"int(a, b) takes two integers, got {body!r}")
        else:
            args = (float(a), float(b))
    param = Param(key, kind, args, text.strip())
    if base is not None:
        for v in args:
            try:
                base.with_overrides([(key, v)])
            except ScenarioError as exc:
                raise ScenarioError(key, f"--param {param.text!r} reaches a value the key "
                                    f"refuses: {exc}") from None  # fmt: skip
    return param


def parse_params(texts: list[str], base: Scenario | None = None) -> list[Param]:
    """Parse every ``--param``; refuse none at all and a key given twice."""
    if not texts:
        raise TuneError("--param", "give at least one KEY=DIST to search")
    params: list[Param] = []
    for t in texts:
        p = parse_param(t, base)
        if any(q.key == p.key for q in params):
            raise ScenarioError(p.key, "given twice in --param (each key at most once)")
        params.append(p)
    return params


@dataclass(frozen=True)
class Constraint:
    """``key op bound`` over a summary value; :meth:`violation` <= 0 is feasible."""

    key: str
    op: str
    bound: float
    text: str

    def violation(self, x: Any) -> float:
        """Optuna's constraint value of summary value ``x`` (see the module docstring)."""
        if x is None or isinstance(x, bool) or not math.isfinite(float(x)):
            return math.inf
        c = self.bound - float(x) if self.op in (">", ">=") else float(x) - self.bound
        if c == 0.0 and self.op in (">", "<"):
            return math.ulp(0.0)
        return c


def parse_constraint(text: str) -> Constraint:
    """Parse ``KEY>V``, ``KEY>=V``, ``KEY<V`` or ``KEY<=V`` (V a finite number)."""
    m = _CONSTRAINT.match(text)
    if not m:
        raise TuneError("--constraint", f"must read KEY>V, KEY>=V, KEY<V or KEY<=V; got {text!r}")
    try:
        bound = float(m.group(3))
    except ValueError:
        bound = math.nan
    if not math.isfinite(bound):
        raise TuneError("--constraint", f"the bound in {text!r} must be a finite number")
    return Constraint(m.group(1), m.group(2), bound, f"{m.group(1)}{m.group(2)}{m.group(3)}")
