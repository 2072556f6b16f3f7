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
- ``new``: the same with ``--workers 2`` (two threads: both cores).

and prints the wall times and the ratios. ``--breakdown`` also prints where a run's time goes
(CPU time of one thread, per run, mean over a few runs): validation, build, the loop's
preparation, the compiled loop, the monitors and summary; and the pool's cost per row beyond
the run itself (IPC, pickling). The machine's load average is printed with each measurement:
the 2-core development machine is shared, and a busy second core shows up as a ratio near 1.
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
    if path in ("old-pool", "new"):
        extra = ["--workers", "2"]
    with tempfile.TemporaryDirectory() as d:
        cmd = [*VISFORCE, "sweep", "planar", "--runs", str(n), "--out", d, "--force",
               "--quiet", *extra]  # fmt: skip
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, env=env, cwd=ROOT)
        return time.perf_counter() - t0


def breakdown(runs: int = 20) -> None:
    """Per-run CPU time (ms) of each stage, one thread."""
    from visforce.analysis import monitors  # noqa: PLC0415
    from visforce.analysis.metrics import summarize  # noqa: PLC0415
    from visforce.experiment import build  # noqa: PLC0415
    from visforce.fast import batch, loop  # noqa: PLC0415
    from visforce.scenario import Scenario, load_scenario  # noqa: PLC0415
    from visforce.sweep import _failed, _one, plan  # noqa: PLC0415

    base = load_scenario("planar")
    items = plan(base, runs + 1, [])
    batch.row(base.values, items[0], _failed, {})  # warm: JIT cache
    tt = time.thread_time
    acc = dict.fromkeys(("validate", "build", "prepare", "loop", "monitors+summary"), 0.0)
    buffers: dict = {}
    for it in items[1:]:
        t0 = tt()
        sc = Scenario(base.values).with_overrides([("sim.seed", it["seed"])])
        t1 = tt()
        setup = build(sc)
        t2 = tt()
        p = loop.prepare(setup, chunk=2000, columns=batch.KEPT, buffers=buffers)
        t3 = tt()
        loop.advance(p)
        t4 = tt()
        log = loop.finish(p, setup)
        monitors.apply(log, setup)
        summarize(log, setup)
        t5 = tt()
        for k, a, b in zip(acc, (t0, t1, t2, t3, t4), (t1, t2, t3, t4, t5), strict=True):
            acc[k] += b - a
    print(f"per run, batch path, CPU ms (load {_load()}):")
    for k, v in acc.items():
        print(f"  {k:18s} {1e3 * v / runs:7.2f}")
    print(f"  {'total':18s} {1e3 * sum(acc.values()) / runs:7.2f}")
    t0 = tt()
    for it in items[1:]:
        batch.row(base.values, it, _failed, buffers)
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
