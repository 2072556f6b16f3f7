"""Dask overhead (issue 13): ``visforce sweep planar --runs N --workers 2`` on the process pool
against the same sweep with ``--scheduler local`` (a LocalCluster of 2 worker processes, one
thread each, started and closed by the command), whole process each time.

Goal (issue 13, this 2-core machine): the Dask time within 1.3x of the pool's for N = 1000.
The pool run sets ``VISFORCE_SWEEP_BATCH=0`` (a sweep's default path is now the batched threads).
The two are run alternately ``--repeat`` times (median reported), and their tables compared
byte for byte.

    .venv/bin/python benchmarks/bench_dask.py [--runs 1000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BIN = Path(sys.executable).parent / "visforce"


#: the process pool, not the batched threads that a sweep takes by default (visforce.fast.batch)
POOL_ENV = dict(os.environ, VISFORCE_SWEEP_BATCH="0")


def _time(cmd: list[str], env: dict | None = None) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, env=env)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    n, w = args.runs, args.workers
    base = [str(BIN), "sweep", "planar", "--runs", str(n), "--workers", str(w), "--quiet",
            "--no-figures", "--force"]  # fmt: skip
    times: dict[str, list[float]] = {"pool": [], "dask": []}
    with tempfile.TemporaryDirectory() as d:
        subprocess.run([*base[:4], "4", "--quiet", "--no-figures", "--out", f"{d}/warm"],
                       check=True)  # fmt: skip
        for _ in range(args.repeat):
            times["pool"].append(_time([*base, "--out", f"{d}/pool"], POOL_ENV))
            times["dask"].append(_time([*base, "--scheduler", "local", "--out", f"{d}/dask"]))
        same = Path(f"{d}/pool/sweep.csv").read_bytes() == Path(f"{d}/dask/sweep.csv").read_bytes()
    pool, dask = statistics.median(times["pool"]), statistics.median(times["dask"])
    runs = ", ".join(f"{t:.1f}" for t in times["pool"])
    druns = ", ".join(f"{t:.1f}" for t in times["dask"])
    print(f"visforce sweep planar --runs {n} --workers {w} (process pool): {pool:.1f} s "
          f"(median of {runs})")  # fmt: skip
    print(f"visforce sweep planar --runs {n} --workers {w} --scheduler local (Dask): {dask:.1f} s "
          f"(median of {druns})")  # fmt: skip
    print(f"ratio Dask / pool: {dask / pool:.2f}x (goal <= 1.3x); tables identical: {same}")


if __name__ == "__main__":
    main()
