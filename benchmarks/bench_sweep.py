"""Whole-process time of ``visforce sweep planar --runs N``: the current path and the batch path.

Usage::

    .venv/bin/python benchmarks/bench_sweep.py                 # N = 1000 and 10000
    .venv/bin/python benchmarks/bench_sweep.py --runs 200 --breakdown

For each N it runs, as separate processes (imports, JIT cache loading, planning, the table and
figures included):

- ``old``: ``VISFORCE_SWEEP_BATCH=0 visforce sweep planar --runs N`` (the current path: serial,
  the default ``--workers 1``);
- ``old-pool``: the same with ``--workers 2`` (a pool of 2 processes);
- ``new-1``: ``visforce sweep planar --runs N`` (the batch path, one thread, reduced logs);
- ``new``: the same with ``--workers 2`` (two threads: both cores; ``new-threads`` too);
- ``new-procs``: the batch path in a pool of 2 processes of one thread each
  (``VISFORCE_SWEEP_BATCH_WORKERS=processes``).

and prints the wall times and the ratios. ``--breakdown`` also prints where a batch row's time goes
(CPU time of one thread, per row, medians over 50 rows): the row's scenario, build, the loop's
preparation, the compiled loop, the monitors and the summary, with a fresh validation and build
per row and with the thread's :class:`~visforce.fast.batch.RowCache` (what the batch path
runs); and the pool's cost per row beyond the run itself (IPC, pickling). The machine's load
average is printed with each measurement: the 2-core development machine is shared, and a busy
second core shows up as a ratio near 1.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
VISFORCE = [sys.executable, "-m", "visforce.cli"]


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def whole(n: int, path: str) -> float:
    """Wall seconds of one ``visforce sweep planar --runs n`` process on ``path``."""
    env = dict(os.environ)
    extra = []
    if path.startswith("old"):
        env["VISFORCE_SWEEP_BATCH"] = "0"
    if path in ("new", "new-threads", "new-procs"):
        env["VISFORCE_SWEEP_BATCH_WORKERS"] = "processes" if path == "new-procs" else "threads"
    if path in ("old-pool", "new", "new-threads", "new-procs"):
        extra = ["--workers", "2"]
    with tempfile.TemporaryDirectory() as d:
        cmd = [*VISFORCE, "sweep", "planar", "--runs", str(n), "--out", d, "--force",
               "--quiet", *extra]  # fmt: skip
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, env=env, cwd=ROOT)
        return time.perf_counter() - t0


def _phases(runs: int, cached: bool) -> dict[str, float]:
    """Median CPU ms (one thread) of each phase of a batch row, as
    :func:`visforce.fast.batch.summary_of` runs it: with the thread's RowCache (``cached``: the
    rows of a plain ``--runs N`` sweep share one validation and build) or a fresh validation
    and build per row (the path before the cache)."""
    import statistics  # noqa: PLC0415

    from visforce.analysis.metrics import summarize  # noqa: PLC0415
    from visforce.experiment import build, judge, planned_duration  # noqa: PLC0415
    from visforce.fast import batch, loop  # noqa: PLC0415
    from visforce.scenario import Scenario, load_scenario  # noqa: PLC0415
    from visforce.sweep import plan  # noqa: PLC0415

    base = load_scenario("planar")
    names = ("scenario", "build", "prepare", "compiled loop", "monitors", "summary")
    times: dict[str, list[float]] = {k: [] for k in names}
    cache = batch.RowCache()
    clock = time.thread_time
    chunk = int(round(batch.CHUNK_S * base.get("sim.control_rate")))  # as summary_of's
    for i, it in enumerate(plan(base, runs + 3, [])):
        t = [clock()]
        if cached:
            sc = cache.scenario_of(base.values, it)
            t.append(clock())
            setup, _ = cache.setup_of(sc)
            duration, unreachable = cache.planned
            inputs = cache.inputs
        else:
            sc = Scenario(base.values).with_overrides([("sim.seed", it["seed"])])
            t.append(clock())
            setup = build(sc)
            duration, unreachable = planned_duration(setup)
            inputs = None
        t.append(clock())
        p = loop.prepare(setup, duration, chunk, columns=batch.KEPT, buffers=cache.buffers,
                         inputs=inputs)  # fmt: skip
        t.append(clock())
        loop.advance(p)
        t.append(clock())
        log = loop.finish(p, setup)
        judge(log, setup, unreachable)
        t.append(clock())
        summarize(log, setup)
        t.append(clock())
        if i >= 3:
            for k, a, b in zip(names, t[:-1], t[1:], strict=True):
                times[k].append(b - a)
    return {k: statistics.median(v) * 1e3 for k, v in times.items()}


def breakdown(runs: int = 50) -> None:
    """Per-run CPU time (ms) of each phase of a batch row, one thread: fresh and cached."""
    from visforce.fast import batch  # noqa: PLC0415
    from visforce.scenario import load_scenario  # noqa: PLC0415
    from visforce.sweep import _failed, _one, plan  # noqa: PLC0415

    for cached in (False, True):
        ph = _phases(runs, cached)
        py = sum(v for k, v in ph.items() if k != "compiled loop")
        listed = ", ".join(f"{k} {v:.2f}" for k, v in ph.items())
        print(f"batch row phases, {'cached' if cached else 'fresh '} (CPU ms, median, load "
              f"{_load()}): {listed} -> Python {py:.2f} ms")  # fmt: skip
    base = load_scenario("planar")
    items = plan(base, runs + 1, [])
    cache = batch.RowCache()
    batch.row(base.values, items[0], _failed, cache)  # warm: JIT cache
    tt = time.thread_time
    t0 = tt()
    for it in items[1:]:
        batch.row(base.values, it, _failed, cache)
    t_new = (tt() - t0) / runs
    t0 = tt()
    for it in items[1:]:
        _one((base.values, it))
    t_old = (tt() - t0) / runs
    print(f"  batch.row {1e3 * t_new:.2f} ms; the current path's _one {1e3 * t_old:.2f} ms")
    import pickle  # noqa: PLC0415

    job, row = (base.values, items[1]), _one((base.values, items[1]))
    t0 = time.perf_counter()
    for _ in range(200):
        pickle.loads(pickle.dumps(job))
        pickle.loads(pickle.dumps(row))
    ipc = (time.perf_counter() - t0) / 200
    print(f"  pool: pickling a job and its row {1e3 * ipc:.3f} ms (plus the queue round trip)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, nargs="+", default=[1000, 10000])
    ap.add_argument("--paths", default="old,old-pool,new-1,new")
    ap.add_argument("--breakdown", action="store_true")
    a = ap.parse_args()
    print(f"machine: {os.cpu_count()} cores")
    if a.breakdown:
        breakdown()
    for n in a.runs:
        times = {}
        for path in a.paths.split(","):
            times[path] = whole(n, path)
            print(f"N = {n:6d}  {path:8s} {times[path]:8.1f} s   (load after: {_load()})")
        if "new" in times:
            for path, t in times.items():
                if path != "new":
                    print(f"N = {n:6d}  {path} / new = {t / times['new']:.2f}")


if __name__ == "__main__":
    main()
