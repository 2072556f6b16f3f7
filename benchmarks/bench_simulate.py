"""visforce benchmarks: run on demand (``make bench`` or ``python benchmarks/bench_simulate.py``).

Prints, in one run, the figures of issue 5 and their ratio to the readable implementation:

1. one 10 s ``planar`` run, simulation only: the compiled loop (in its chunks, reporting
   progress, beside one compiled call over all samples), the readable loop, and the
   compiled floor (the plant alone: the same RK4 and contact solve, constant torque, no sensors,
   controller or logging - the part no implementation can skip);
2. ``visforce run planar --no-figures``, whole process (import, compile-cache load, run, analysis,
   files);
3. ``visforce sweep planar --runs N`` (10 s each), whole process, 1 and 2 workers;
4. one controller step called from Python: FastController against Cheah2010Controller.

Goals (issue 5, this 2-core machine): (1) <= 20 ms and within 3x of the floor; (2) <= 1.0 s;
(3) <= 30 s for N = 1000; (4) median <= 10 us.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba as nb
import numpy as np

from visforce.control.base import Measurement
from visforce.experiment import build
from visforce.fast import (
    CHUNK_S,
    FastController,
    _plant_tuple,
    _rk4,
    _surface_code,
    simulate_fast,
)
from visforce.scenario import load_scenario
from visforce.simulate import simulate

BIN = Path(sys.executable).parent / "visforce"


@nb.njit(cache=True)
def _plant_floor(N, dt, sub, pl, skind, sp1, sp2, q1, q2, w1, w2, t1, t2):
    for _ in range(N):
        q1, q2, w1, w2 = _rk4(pl, skind, sp1, sp2, q1, q2, w1, w2, t1, t2, dt, sub)
    return q1 + q2 + w1 + w2


def _median_time(f, repeat: int) -> float:
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def _process(cmd: list[str], repeat: int) -> float:
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sweep-runs", type=int, default=1000)
    ap.add_argument("--skip-sweep", action="store_true")
    args = ap.parse_args()
    sc = load_scenario("planar")
    print("visforce benchmarks (planar, 10 s, 1 kHz, RK4 x 2 substeps, noise on)")

    # 1. simulation only
    simulate_fast(build(sc))  # compile / load the cache
    fast = _median_time(lambda: simulate_fast(build(sc), progress=lambda t, d: None), 7)
    one_call = _median_time(lambda: simulate_fast(build(sc), chunk=10**9), 7)
    su = build(sc)
    t = time.perf_counter()
    simulate(su.plant, su.sensors, su.controller, su.reference, su.q0, su.qd0, su.duration,
             su.dt, su.substeps)  # fmt: skip
    readable = time.perf_counter() - t
    su = build(sc)
    pl = _plant_tuple(su.plant)
    kind, p1, p2 = _surface_code(su.plant.surface)
    N = int(round(su.duration / su.dt))
    args_floor = (N, su.dt, su.substeps, pl, kind, p1, p2, *su.q0, 0.0, 0.0, 6.0, 7.0)
    _plant_floor(*args_floor)
    floor = _median_time(lambda: _plant_floor(*args_floor), 7)
    print(f"1. one 10 s run, simulation only: fast {fast * 1e3:.1f} ms "
          f"({su.duration / fast:.0f}x real time; goal <= 20 ms)")  # fmt: skip
    print(f"   (in chunks of {CHUNK_S:g} s with a progress callback; one compiled call: "
          f"{one_call * 1e3:.1f} ms)")  # fmt: skip
    print(f"   readable {readable:.2f} s -> fast is {readable / fast:.0f}x faster")
    print(f"   compiled floor (plant alone) {floor * 1e3:.1f} ms -> fast / floor = "
          f"{fast / floor:.2f} (goal <= 3)")  # fmt: skip

    # 2. whole process
    with tempfile.TemporaryDirectory() as d:
        cmd = [str(BIN), "run", "planar", "--no-figures", "--quiet", "--out", d]
        subprocess.run(cmd, check=True)  # warm the compile cache
        whole = _process(cmd, 5)
        print(f"2. visforce run planar --no-figures, whole process: {whole:.2f} s (goal <= 1.0 s)")

    # 3. sweep
    if not args.skip_sweep:
        n = args.sweep_runs
        for workers in (1, 2):
            with tempfile.TemporaryDirectory() as d:
                cmd = [str(BIN), "sweep", "planar", "--runs", str(n), "--workers", str(workers),
                       "--quiet", "--out", d]  # fmt: skip
                tw = _process(cmd, 1)
            print(f"3. visforce sweep planar --runs {n} --workers {workers}: {tw:.1f} s "
                  f"({tw / n * 1e3:.1f} ms a run; goal <= 30 s for 1000)")  # fmt: skip

    # 4. controller step
    su = build(sc)
    fc = FastController(su.controller)
    ref = su.reference(0.0)
    q, qd = su.q0.copy(), np.array([0.01, -0.02])
    x, xdot = np.array([520.3, 199.2]), np.array([0.1, 19.0])
    for _ in range(1000):
        fc.step(q, qd, x, xdot, 15.0, ref.x_d, ref.xd_d, ref.xdd_d, ref.lam_d)
    ts = []
    for _ in range(20000):
        t = time.perf_counter_ns()
        fc.step(q, qd, x, xdot, 15.0, ref.x_d, ref.xd_d, ref.xdd_d, ref.lam_d)
        ts.append(time.perf_counter_ns() - t)
    fast_step = statistics.median(ts) / 1e3
    meas = Measurement(0.0, q, qd, x, xdot, 15.0)
    ts = []
    for _ in range(2000):
        t = time.perf_counter_ns()
        su.controller.step(meas, ref)
        ts.append(time.perf_counter_ns() - t)
    slow_step = statistics.median(ts) / 1e3
    print(f"4. controller step from Python: FastController median {fast_step:.2f} us "
          f"(goal <= 10 us); Cheah2010Controller {slow_step:.0f} us -> "
          f"{slow_step / fast_step:.0f}x")  # fmt: skip


if __name__ == "__main__":
    main()
