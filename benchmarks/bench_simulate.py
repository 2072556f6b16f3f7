"""visforce benchmarks: run on demand (``make bench`` or ``python benchmarks/bench_simulate.py``).

Prints, in one run, the figures of issues 5 and 9 and their ratios:

1. one 10 s ``planar`` run and one 10 s ``planar3`` run, simulation only (the Setup built once,
   outside the timing): the compiled loop (in its chunks, reporting progress, beside one
   compiled call over all samples), the Python loop
   (the same kernels called one by one from Python), and the compiled floor (the plant alone:
   the same RK4 and contact solve, constant torque, no sensors, controller or logging - the part
   no implementation can skip);
2. ``visforce run planar --no-figures``, whole process (import, compile-cache load, run, analysis,
   files);
3. ``visforce sweep planar --runs N`` (10 s each), whole process, 1 and 2 workers; and the
   batch path's phases of one row (CPU time, one thread: what a sweep's per-run Python costs
   beside the compiled loop);
4. one controller step called from Python: FastController against Cheah2010Controller, and one
   plant period: FastPlant against ConstrainedPlant.step.

Goals (issues 5, 9 and 13, this 2-core machine): (1) planar <= 20 ms and within 3x of the floor,
planar3 <= 30 ms; (2) <= 1.0 s; (3) <= 30 s for N = 1000 (issue 13: <= 60 s for N = 10000);
(4) medians <= 10 us each.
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
from visforce.core import plant as core_plant
from visforce.experiment import build
from visforce.fast import CHUNK_S, FastController, FastPlant, simulate_fast
from visforce.scenario import load_scenario
from visforce.simulate import simulate

BIN = Path(sys.executable).parent / "visforce"


@nb.njit(cache=True)
def _plant_floor(N, dt, sub, pm, pd, q, qd, tau):
    for _ in range(N):
        core_plant.step(pm, pd, q, qd, tau, dt, sub)
    return q[0] + qd[0]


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


def _batch_phases(runs: int) -> dict[str, float]:
    """Median CPU ms of each phase of a batch row (:func:`visforce.fast.batch.summary_of`'s
    steps, one thread, ``runs`` seeds of ``planar`` after 3 warm-up rows)."""
    from visforce.analysis.metrics import summarize  # noqa: PLC0415
    from visforce.experiment import judge, planned_duration  # noqa: PLC0415
    from visforce.fast.batch import CHUNK_S as BATCH_CHUNK_S  # noqa: PLC0415
    from visforce.fast.batch import KEPT  # noqa: PLC0415
    from visforce.fast.loop import advance, finish, prepare  # noqa: PLC0415

    base = load_scenario("planar")
    names = ("scenario", "build", "prepare", "compiled loop", "monitors", "summary")
    times: dict[str, list[float]] = {k: [] for k in names}
    buffers: dict = {}
    clock = time.thread_time
    for seed in range(runs + 3):
        t = [clock()]
        sc = base.with_overrides([("sim.seed", seed)])
        t.append(clock())
        setup = build(sc)
        t.append(clock())
        duration, unreachable = planned_duration(setup)
        chunk = max(1, int(round(BATCH_CHUNK_S / setup.dt)))
        p = prepare(setup, duration, chunk, columns=KEPT, buffers=buffers)
        t.append(clock())
        advance(p)
        t.append(clock())
        log = finish(p, setup)
        judge(log, setup, unreachable)
        t.append(clock())
        summarize(log, setup)
        t.append(clock())
        if seed >= 3:
            for k, a, b in zip(names, t[:-1], t[1:], strict=True):
                times[k].append(b - a)
    return {k: statistics.median(v) * 1e3 for k, v in times.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sweep-runs", type=int, default=1000)
    ap.add_argument("--skip-sweep", action="store_true")
    args = ap.parse_args()
    sc = load_scenario("planar")
    print("visforce benchmarks (planar, 10 s, 1 kHz, RK4 x 2 substeps, noise on)")

    # 1. simulation only
    for name, goal in (("planar", 20), ("planar3", 30)):
        sc = load_scenario(name)
        simulate_fast(build(sc))  # compile / load the cache
        built = build(sc)  # built once: simulate_fast resets it, each repetition is the same run
        fast = _median_time(lambda su=built: simulate_fast(su, progress=lambda t, d: None), 7)
        one_call = _median_time(lambda su=built: simulate_fast(su, chunk=10**9), 7)
        su = build(sc)
        t = time.perf_counter()
        simulate(su.plant, su.sensors, su.controller, su.reference, su.q0, su.qd0, su.duration,
                 su.dt, su.substeps)  # fmt: skip
        python = time.perf_counter() - t
        su = build(sc)
        pm, pd = core_plant.make_plant(su.plant)
        N = int(round(su.duration / su.dt))
        tau = np.linspace(6.0, 7.0, su.plant.n)

        def floor_run(su=su, pm=pm, pd=pd, N=N, tau=tau):
            return _plant_floor(N, su.dt, su.substeps, pm, pd, su.q0.copy(), su.qd0.copy(), tau)

        floor_run()
        floor = _median_time(floor_run, 7)
        print(
            f"1. {name} ({su.plant.n} links), one 10 s run, simulation only: fast "
            f"{fast * 1e3:.1f} ms ({su.duration / fast:.0f}x real time; goal <= {goal} ms)"
        )
        print(f"   (in chunks of {CHUNK_S:g} s with a progress callback; one compiled call: "
              f"{one_call * 1e3:.1f} ms)")  # fmt: skip
        print(f"   Python loop {python:.2f} s -> fast is {python / fast:.0f}x faster")
        print(f"   compiled floor (plant alone) {floor * 1e3:.1f} ms -> fast / floor = "
              f"{fast / floor:.2f} (goal <= 3)")  # fmt: skip
    sc = load_scenario("planar")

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

    phases = _batch_phases(50)
    python_ms = sum(v for k, v in phases.items() if k != "compiled loop")
    listed = ", ".join(f"{k} {v:.2f}" for k, v in phases.items())
    print(f"3. batch row phases (CPU ms, one thread): {listed} -> Python {python_ms:.1f} ms "
          f"beside the loop's {phases['compiled loop']:.1f} ms")  # fmt: skip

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
          f"(goal <= 10 us); Cheah2010Controller {slow_step:.1f} us -> "
          f"{slow_step / fast_step:.1f}x")  # fmt: skip
    fp = FastPlant(su.plant, su.q0, su.qd0, dt=su.dt, substeps=su.substeps)
    tau = np.array([6.0, 7.0])
    for _ in range(1000):
        fp.step(tau)
    fp.reset(su.q0, su.qd0)
    ts = []
    for _ in range(20000):
        t = time.perf_counter_ns()
        fp.step(tau)
        ts.append(time.perf_counter_ns() - t)
    plant_step = statistics.median(ts) / 1e3
    ts = []
    q, qd = su.q0.copy(), su.qd0.copy()
    for _ in range(2000):
        t = time.perf_counter_ns()
        q, qd = su.plant.step(q, qd, tau, su.dt, su.substeps)
        ts.append(time.perf_counter_ns() - t)
    cp_step = statistics.median(ts) / 1e3
    print(f"   plant period from Python: FastPlant.step median {plant_step:.2f} us "
          f"(goal <= 10 us); ConstrainedPlant.step {cp_step:.1f} us")  # fmt: skip


if __name__ == "__main__":
    main()
