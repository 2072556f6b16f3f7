"""``visforce sweep``: many independent runs of one scenario, to learn where the law works.

What runs is planned by :mod:`visforce.sweepplan` (noise seeds from ``SeedSequence.spawn``,
``--vary`` draws, ``--grid`` axes). A row replays exactly with ``visforce run SCENARIO --seed
SEED --set key=value ...`` using the row's values (written with Python's shortest round-trip
float repr, so they parse back bit for bit). The table is written as ``sweep.csv`` and
``sweep.parquet`` (:func:`visforce.tables.write_table`).
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from visforce.analysis.metrics import TABLE_METRICS
from visforce.runlog import atomic_write_text
from visforce.scenario import Scenario, ScenarioError
from visforce.sweepplan import GridAxis, Vary, grid_points, parse_grid, parse_vary, plan
from visforce.tables import write_table
from visforce.workpool import feed

__all__ = ["GridAxis", "Vary", "parse_grid", "parse_vary", "plan", "run_sweep", "TABLE_METRICS"]

#: seconds between two writes of the partial table during a sweep
STREAM_S = 5.0

#: the environment variable that turns the batched compiled path off ("0") for a process
#: (benchmarks/bench_sweep.py compares the two paths through it)
BATCH_ENV = "VISFORCE_SWEEP_BATCH"

#: what runs the batch path's ``--workers`` (more than 1): ``"processes"`` of one thread each
#: (the default: no GIL shared between the rows' Python parts; 10000 planar rows on 2 cores in
#: 64 s against 70 s with threads, the same table, measured on the 2-core development machine)
#: or ``"threads"`` of this process (benchmarks/bench_sweep.py ``new-threads``, ``new-procs``);
#: the environment variable BATCH_WORKERS_ENV overrides it for a process
BATCH_WORKERS = "processes"
BATCH_WORKERS_ENV = "VISFORCE_SWEEP_BATCH_WORKERS"


def _failed(item: dict[str, Any], status: str, message: str) -> dict[str, Any]:
    """The row of a planned item that gave no summary (refused, raised, lost on a cluster)."""
    row: dict[str, Any] = {"run": item["run"], "seed": item["seed"], **item["values"]}
    row.update({"status": status, "message": message})
    row.update({k: None for k in TABLE_METRICS})
    return row


def _one(args: tuple[dict[str, Any], dict[str, Any]]) -> dict[str, Any]:
    """Run one planned item (in a worker process or here)."""
    from visforce.experiment import run  # noqa: PLC0415

    base_values, item = args
    try:
        sc = Scenario(base_values).with_overrides(
            [*item["values"].items(), ("sim.seed", item["seed"])]
        )
    except ScenarioError as exc:
        return _failed(item, "refused", str(exc))
    try:
        _, summary = run(sc, lyapunov_terms=False)
    except Exception as exc:  # noqa: BLE001 (a failed run is a row)
        return _failed(item, f"error: {type(exc).__name__}", str(exc))
    row: dict[str, Any] = {"run": item["run"], "seed": item["seed"], **item["values"]}
    row.update({"status": summary["status"], "message": summary["message"]})
    row.update({k: summary.get(k) for k in TABLE_METRICS})
    return row


class _Bar:
    """``sweep [###---] 12/100 runs  2 failed  elapsed 5.0 s  eta 37.5 s`` on stderr."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.total, self.enabled = total, enabled
        self.start = time.perf_counter()
        self.last = 0.0
        self.tty = sys.stderr.isatty()

    def __call__(self, done: int, failed: int = 0) -> None:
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
        msg = (f"sweep [{bar}] {done}/{self.total} runs  {failed} failed  elapsed {el:5.1f} s"
               f"  eta {eta:5.1f} s")  # fmt: skip
        sys.stderr.write(("\r" + msg) if self.tty else msg + "\n")
        if done == self.total and self.tty:
            sys.stderr.write("\n")
        sys.stderr.flush()


def _serial(jobs: list, handle: Callable[[dict[str, Any]], None]) -> None:
    for job in jobs:
        handle(_one(job))


def _drive(pool: ProcessPoolExecutor, fn: Callable, jobs: list, workers: int,
           handle: Callable[[Any], None]) -> None:  # fmt: skip
    """``handle`` each result of ``fn`` over ``jobs`` in ``pool`` as it arrives, at most 4 per
    worker in flight. On any exit but the normal one (Ctrl-C included) the pending work is
    cancelled and the workers are terminated at once: nothing hangs, nothing is left running."""
    ok = False
    try:
        for result in feed(pool, fn, jobs, 4 * workers):
            handle(result)
        ok = True
    finally:
        if not ok:
            for proc in list((getattr(pool, "_processes", None) or {}).values()):
                with contextlib.suppress(Exception):
                    proc.terminate()
        pool.shutdown(wait=ok, cancel_futures=True)


def _pooled(jobs: list, workers: int, handle: Callable[[dict[str, Any]], None]) -> None:
    """Run the jobs in ``workers`` processes; ``handle`` each row as it arrives
    (:func:`_drive`)."""
    from visforce.cli_support import worker_init  # noqa: PLC0415

    pool = ProcessPoolExecutor(max_workers=workers, initializer=worker_init)
    _drive(pool, _one, jobs, workers, handle)


def _batch_pooled(base: Scenario, items: list, workers: int, handle: Callable[..., None]) -> None:
    """The batch rows (:func:`visforce.fast.batch.process_row`) in ``workers`` processes of one
    thread each; ``handle(row, path)`` each as it arrives (:func:`_drive`)."""
    from visforce.fast import batch as _batch  # noqa: PLC0415

    pool = ProcessPoolExecutor(max_workers=workers, initializer=_batch.process_init,
                               initargs=(base.values, _failed))  # fmt: skip
    _drive(pool, _batch.process_row, items, workers, lambda r: handle(*r))


def _write_table(
    out: Path,
    base: Scenario,
    total: int,
    varies: list[Vary],
    grids: list[GridAxis],
    rows: list[dict[str, Any]],
    status: str,
    path: dict[str, Any] | None = None,
) -> None:
    """sweep.csv and sweep.parquet (the rows done, in run order), then sweep.json (status,
    counts, ``path``: how the rows were run): each atomically."""
    keys = [g.key for g in grids] + [v.key for v in varies]
    cols = ["run", "seed", *keys, "status", *TABLE_METRICS, "message"]
    write_table(rows, cols, out, "sweep")
    failed = sum(r["status"] != "completed" for r in rows)
    meta = {
        "scenario": base.name,
        "status": status,
        "runs": total,
        "runs_done": len(rows),
        "failed": failed,
        "failure_rate": failed / len(rows) if rows else None,
        "base_seed": int(base.get("sim.seed")),
        "vary": [{"key": v.key, "kind": v.kind, "args": list(v.args)} for v in varies],
        "grid": [{"key": g.key, "values": list(g.values)} for g in grids],
        "status_counts": _counts(rows),
        "path": path or {},
        "replay": "visforce run scenario.toml --seed SEED --set KEY=VALUE ... (the row's values)",
    }
    atomic_write_text(out / "sweep.json", json.dumps(meta, indent=2) + "\n")


def run_sweep(
    base: Scenario,
    runs: int,
    varies: list[Vary],
    out: Path,
    workers: int = 1,
    progress: bool = True,
    figures: bool = True,
    on_row: Callable[[dict[str, Any]], None] | None = None,
    claim: Callable[..., None] | None = None,
    stream_s: float = STREAM_S,
    grids: list[GridAxis] | None = None,
    scheduler: Any = None,
    batch: bool | None = None,
) -> list[dict[str, Any]]:
    """Run the sweep; write ``sweep.csv``, ``sweep.parquet``, ``sweep.json``, ``scenario.toml``
    and figures.

    ``runs`` is the number of runs per grid point (of the whole sweep without ``grids``), so
    the sweep has ``runs * grid_points(grids)`` rows.

    The table is written as the rows arrive, every ``stream_s`` seconds (``sweep.json``
    ``"status": "running"``), so even a killed sweep keeps most of its rows. On Ctrl-C (a
    ``KeyboardInterrupt``) the pending runs are cancelled, the workers terminated, the rows done
    so far written with ``"status": "interrupted"`` and ``runs_done`` of ``runs``, and the
    ``KeyboardInterrupt`` raised again. ``claim`` (``OutDir.claim``) is called before each file
    is first written.

    ``scheduler`` (optional) runs the sweep on a Dask cluster instead of here
    (:mod:`visforce.sweep_dask`): a ``distributed.Client``, an address ``tcp://HOST:PORT`` or
    ``"local"`` (a LocalCluster of ``workers`` processes); the rows are the same.

    ``batch`` (default: True unless the environment sets ``VISFORCE_SWEEP_BATCH=0``): without a
    scheduler, run the rows through the batched compiled path (:mod:`visforce.fast.batch`) in
    ``workers`` processes of one thread each (1: this thread, serial; :data:`BATCH_WORKERS`, or
    the environment's ``VISFORCE_SWEEP_BATCH_WORKERS=threads``: ``workers`` threads) where
    it applies - the base scenario's setup runs in the compiled loop (not a baseline) - else as
    before, serial or in a pool of ``workers`` processes. The rows are the same value for
    value. ``sweep.json`` says which in ``"path"``: ``{"kind": "batch" | "serial" | "pool" |
    "dask", "workers": ..., "workers_are": "threads" | "processes" (batch), "why": the reason
    the batch did not apply, "rows_batch", "rows_run": rows of the batch path through the
    compiled loop / through ``experiment.run`` (a row's setup the loop does not cover)}``.

    Returns
    -------
    list of dict
        The rows in run order.
    """
    from visforce.cli_support import interrupted  # noqa: PLC0415

    if runs < 1:
        raise ValueError("runs must be >= 1")
    grids = list(grids or [])
    total = runs * grid_points(grids)
    claim = claim or (lambda *paths: None)
    done: dict[int, dict[str, Any]] = {}
    out.mkdir(parents=True, exist_ok=True)
    claim("scenario.toml", "sweep.csv", "sweep.parquet", "sweep.json")
    atomic_write_text(out / "scenario.toml", base.to_toml())

    path = _path(base, workers, scheduler, batch)

    def write(rows: list[dict[str, Any]], status: str) -> None:
        _write_table(out, base, total, varies, grids, rows, status, dict(path))

    write([], "running")  # a table from the start
    try:
        items = plan(base, runs, varies, grids)
    except KeyboardInterrupt:
        write([], "interrupted")
        raise
    bar = _Bar(total, progress)
    jobs = [(base.values, it) for it in items]
    last = [time.perf_counter()]
    failed = [0]

    def ordered() -> list[dict[str, Any]]:
        return [done[i] for i in sorted(done)]

    def handle(row: dict[str, Any]) -> None:
        if row["status"] == "interrupted" or interrupted():  # the run saw the Ctrl-C
            raise KeyboardInterrupt
        done[row["run"]] = row
        failed[0] += row["status"] != "completed"
        bar(len(done), failed[0])
        if on_row is not None:
            on_row(row)
        if time.perf_counter() - last[0] >= stream_s and len(done) < total:
            write(ordered(), "running")
            last[0] = time.perf_counter()

    def handle_path(row: dict[str, Any], how: str) -> None:
        handle(row)
        path[_ROWS[how]] += 1

    try:
        if scheduler is not None:
            from visforce.sweep_dask import run_on  # noqa: PLC0415

            run_on(jobs, scheduler, workers, handle, _one, _failed)
        elif path["kind"] == "batch" and path["workers_are"] == "processes":
            _batch_pooled(base, items, path["workers"], handle_path)
        elif path["kind"] == "batch":
            from visforce.fast.batch import run_rows  # noqa: PLC0415

            run_rows(jobs, path["workers"], handle_path, _failed)
        elif workers <= 1:
            _serial(jobs, handle)
        else:
            _pooled(jobs, workers, handle)
    except KeyboardInterrupt:
        write(ordered(), "interrupted")
        raise
    rows = ordered()
    write(rows, "completed")
    if figures:
        from visforce.analysis.plots import save_sweep_figures  # noqa: PLC0415

        claim("figures/*.png")
        save_sweep_figures(rows, [g.key for g in grids] + [v.key for v in varies], out / "figures")
    return rows


#: sweep.json's counters of the rows each path of the batch took (visforce.fast.batch)
_ROWS = {"batch": "rows_batch", "run": "rows_run"}


def _path(base: Scenario, workers: int, scheduler: Any, batch: bool | None) -> dict[str, Any]:
    """How the rows run (sweep.json's ``"path"``): on a scheduler (``"dask"``), in the batch
    path (``"batch"``, ``workers`` threads) where it applies
    and is not turned off, else ``"serial"`` or ``"pool"`` with the reason (``"why"``)."""
    from visforce.fast import batch as _batch  # noqa: PLC0415

    if scheduler is not None:
        return {"kind": "dask", "workers": workers}
    if batch is None:
        batch = os.environ.get(BATCH_ENV, "1") != "0"
    why = f"turned off (batch=False or {BATCH_ENV}=0)" if not batch else None
    if why is None:
        try:
            why = _batch.applies(base)
        except Exception as exc:  # noqa: BLE001 (the rows will say what fails)
            why = f"the base scenario's setup raised {type(exc).__name__}"
    if why is None:
        are = os.environ.get(BATCH_WORKERS_ENV, BATCH_WORKERS) if workers > 1 else "threads"
        if are not in ("threads", "processes"):
            are = BATCH_WORKERS
        return {"kind": "batch", "workers": max(1, workers), "workers_are": are,
                "rows_batch": 0, "rows_run": 0}  # fmt: skip
    kind = "pool" if workers > 1 else "serial"
    return {"kind": kind, "workers": workers, "why": f"batch path not used: {why}"}


def _counts(rows: list[dict[str, Any]]) -> dict[str, int]:
    c: dict[str, int] = {}
    for r in rows:
        c[r["status"]] = c.get(r["status"], 0) + 1
    return c


def runs_done(out: Path) -> int:
    """The rows an interrupted sweep wrote to ``out`` (its ``sweep.json``), 0 when unreadable."""
    try:
        return int(json.loads((out / "sweep.json").read_text())["runs_done"])
    except (OSError, ValueError, KeyError, TypeError):
        return 0
