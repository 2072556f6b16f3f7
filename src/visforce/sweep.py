"""``visforce sweep``: many independent runs of one scenario, to learn where the law works.

Run i gets its own ``numpy.random.SeedSequence`` child of ``SeedSequence(sim.seed)`` (via
``spawn``): from it come the run's noise seed (a 63-bit integer, written in its row as ``seed``)
and the draws of the varied keys. Without ``--vary`` runs differ only in their noise seed. A row
replays exactly with ``visforce run SCENARIO --seed SEED --set key=value ...`` using the row's
values (written with Python's shortest round-trip float repr, so they parse back bit for bit).

Distributions for ``--vary key=...``: ``uniform(a, b)``, ``normal(mean, std)``,
``choice(v1, v2, ...)`` (TOML literals: numbers, strings, booleans, arrays).
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
import sys
import time
import tomllib
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from visforce.runlog import atomic_write_text
from visforce.scenario import SCHEMA, Scenario, ScenarioError

METRICS = (
    "t_end",
    "image_error_rms_px",
    "image_error_max_px",
    "force_error_rms_N",
    "force_error_max_N",
    "lambda_min_N",
    "constraint_violation_max_m",
    "torque_max_Nm",
    "R_angle_max_deg",
)

_VARY = re.compile(r"^\s*([A-Za-z0-9_.]+)\s*=\s*(uniform|normal|choice)\s*\((.*)\)\s*$", re.S)


@dataclass(frozen=True)
class Vary:
    """One varied key: ``key = kind(args)``."""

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


def parse_vary(text: str) -> Vary:
    """Parse ``key=uniform(a,b)``, ``key=normal(m,s)`` or ``key=choice(v1,...)``.

    Raises
    ------
    ScenarioError
        Naming the key (or the text) and what is allowed.
    """
    m = _VARY.match(text)
    if not m:
        raise ScenarioError(
            text, "a --vary must read key=uniform(a,b), key=normal(mean,std) or key=choice(...)"
        )
    key, kind, body = m.group(1), m.group(2), m.group(3)
    if key not in SCHEMA:
        raise ScenarioError(key, "unknown key")
    try:
        args = tuple(tomllib.loads(f"v = [{body}]")["v"])
    except tomllib.TOMLDecodeError:
        raise ScenarioError(key, f"cannot read the arguments {body!r}") from None
    if kind in ("uniform", "normal"):
        if len(args) != 2 or not all(
            isinstance(a, int | float) and not isinstance(a, bool) and math.isfinite(a)
            for a in args
        ):
            raise ScenarioError(key, f"{kind} takes two finite numbers")
        if kind == "uniform" and not args[0] < args[1]:
            raise ScenarioError(key, "uniform(a, b) needs a < b")
        if kind == "normal" and not args[1] > 0:
            raise ScenarioError(key, "normal(mean, std) needs std > 0")
        args = tuple(float(a) for a in args)
    elif not args:
        raise ScenarioError(key, "choice needs at least one value")
    return Vary(key, kind, args)


def plan(base: Scenario, runs: int, varies: list[Vary]) -> list[dict[str, Any]]:
    """The runs of a sweep: for each, its noise seed and varied values (deterministic)."""
    root = np.random.SeedSequence(int(base.get("sim.seed")))
    out = []
    for i, child in enumerate(root.spawn(runs)):
        seed = int(child.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))
        rng = np.random.default_rng(child.spawn(1)[0])
        values = {v.key: v.draw(rng) for v in varies}
        out.append({"run": i, "seed": seed, "values": values})
    return out


def _one(args: tuple[dict[str, Any], dict[str, Any]]) -> dict[str, Any]:
    """Run one planned item (in a worker process or here)."""
    from visforce.experiment import run  # noqa: PLC0415

    base_values, item = args
    row: dict[str, Any] = {"run": item["run"], "seed": item["seed"], **item["values"]}
    try:
        sc = Scenario(base_values).with_overrides(
            [*item["values"].items(), ("sim.seed", item["seed"])]
        )
    except ScenarioError as exc:
        row.update({"status": "refused", "message": str(exc)})
        row.update({k: None for k in METRICS})
        return row
    try:
        _, summary = run(sc, lyapunov_terms=False)
    except Exception as exc:  # noqa: BLE001 (a failed run is a row)
        row.update({"status": f"error: {type(exc).__name__}", "message": str(exc)})
        row.update({k: None for k in METRICS})
        return row
    row.update({"status": summary["status"], "message": summary["message"]})
    row.update({k: summary.get(k) for k in METRICS})
    return row


class _Bar:
    def __init__(self, total: int, enabled: bool) -> None:
        self.total, self.enabled = total, enabled
        self.start = time.perf_counter()
        self.last = 0.0
        self.tty = sys.stderr.isatty()

    def __call__(self, done: int) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if done < self.total and now - self.last < (0.2 if self.tty else 2.0):
            return
        self.last = now
        el = now - self.start
        frac = done / self.total
        eta = el / frac - el if frac > 0 else float("nan")
        bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
        msg = f"sweep [{bar}] {done}/{self.total} runs  elapsed {el:5.1f} s  eta {eta:5.1f} s"
        sys.stderr.write(("\r" + msg) if self.tty else msg + "\n")
        if done == self.total and self.tty:
            sys.stderr.write("\n")
        sys.stderr.flush()


def run_sweep(
    base: Scenario,
    runs: int,
    varies: list[Vary],
    out: Path,
    workers: int = 1,
    progress: bool = True,
    figures: bool = True,
    on_row: Callable[[dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """Run the sweep; write ``sweep.csv``, ``sweep.json``, ``scenario.toml`` and figures.

    Returns the rows in run order.
    """
    if runs < 1:
        raise ValueError("runs must be >= 1")
    items = plan(base, runs, varies)
    bar = _Bar(runs, progress)
    rows: list[dict[str, Any]] = [None] * runs  # type: ignore[list-item]
    jobs = [(base.values, it) for it in items]
    if workers <= 1:
        for i, job in enumerate(jobs):
            rows[i] = _one(job)
            bar(i + 1)
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            chunk = max(1, runs // (workers * 8))
            for i, row in enumerate(pool.map(_one, jobs, chunksize=chunk)):
                rows[i] = row
                bar(i + 1)
    out.mkdir(parents=True, exist_ok=True)
    keys = [v.key for v in varies]
    cols = ["run", "seed", *keys, "status", *METRICS, "message"]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        w.writerow([_cell(r.get(c)) for c in cols])
    atomic_write_text(out / "sweep.csv", buf.getvalue())
    atomic_write_text(out / "scenario.toml", base.to_toml())
    meta = {
        "scenario": base.name,
        "runs": runs,
        "base_seed": int(base.get("sim.seed")),
        "vary": [{"key": v.key, "kind": v.kind, "args": list(v.args)} for v in varies],
        "status_counts": _counts(rows),
        "replay": "visforce run scenario.toml --seed SEED --set KEY=VALUE ... (the row's values)",
    }
    atomic_write_text(out / "sweep.json", json.dumps(meta, indent=2) + "\n")
    if figures:
        from visforce.analysis.plots import save_sweep_figures  # noqa: PLC0415

        save_sweep_figures(rows, keys, out / "figures")
    return rows


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)  # shortest round-trip representation: replays bit for bit
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, list | tuple):
        return json.dumps(v)
    return str(v)


def _counts(rows: list[dict[str, Any]]) -> dict[str, int]:
    c: dict[str, int] = {}
    for r in rows:
        c[r["status"]] = c.get(r["status"], 0) + 1
    return c
