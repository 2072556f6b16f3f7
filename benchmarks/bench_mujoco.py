"""visforce benchmark: the MuJoCo plant and rendered features against the rigid plant (issue 11).

Run on demand: ``python benchmarks/bench_mujoco.py [--scenario planar-mujoco] [--duration 10]
[--repeat 1] [--no-process]``. It prints, for the scenario's three plants (the rows of
``visforce compare SCENARIO --plants``: the rigid plant, MuJoCo with analytic features, MuJoCo
with rendered features), the in-process wall seconds of one run (the best of ``--repeat``, after
a 0.05 s warm-up run of each that loads the compiled kernels and opens the renderer), the wall
seconds per simulated second, and the image and force RMS; then the whole process
``visforce run SCENARIO --no-figures --quiet`` (start-up, scenario checks, the run, the log),
and the time of one rendered frame and one tracked marker.

Goal (issue 11): a 10 s ``planar-mujoco`` run with rendered features (100 Hz) within 30 s of
wall time on the 2-core development machine. The numbers depend on the machine's load: run it
on a quiet machine and say so where they are quoted.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time

from visforce.plantcompare import PLANTS, plant_overrides
from visforce.scenario import load_scenario
from visforce.scenario_schema import is_spatial

GOAL_S = 30.0  # s of wall time for 10 s of planar-mujoco


def _runner(sc):
    if is_spatial(sc.flat()):
        from visforce.spatial.run import run_spatial

        return run_spatial
    from visforce.experiment import run

    return run


def time_run(sc, repeat: int) -> tuple[float, dict]:
    """Best wall seconds of ``repeat`` in-process runs of ``sc``, and the last summary."""
    run = _runner(sc)
    best, summary = float("inf"), {}
    for _ in range(repeat):
        t0 = time.perf_counter()
        _, summary = run(sc)
        best = min(best, time.perf_counter() - t0)
    return best, summary


def frame_cost(sc, frames: int = 50) -> float:
    """Seconds per rendered and tracked frame of the scenario's camera (the planar MuJoCo
    plant's scene at the start posture: one render, one marker tracked)."""
    from visforce.experiment import build

    setup = build(sc)
    sens = setup.sensors
    q, qd = setup.q0, setup.qd0
    try:
        sens.render_sample(0.0, q, qd)  # the renderer's first frame opens its context
        t0 = time.perf_counter()
        for k in range(1, frames + 1):
            sens.render_sample(k * 0.01, q, qd)
        return (time.perf_counter() - t0) / frames
    finally:
        close = getattr(sens, "close", None)
        if close is not None:
            close()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="planar-mujoco")
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--no-process", action="store_true", help="skip the whole-process timing")
    a = ap.parse_args(argv)
    base = load_scenario(a.scenario, [("sim.duration", a.duration)])
    print(f"visforce benchmark: {a.scenario} on three plants, {a.duration:g} s simulated")
    for name in PLANTS:
        sc = base.with_overrides(plant_overrides(name, base))
        time_run(sc.with_overrides([("sim.duration", 0.05)]), 1)  # compile, open the renderer
        wall, s = time_run(sc, a.repeat)
        print(f"  {name:16s} {wall:7.2f} s wall ({wall / a.duration:.3f} s per simulated s)  "
              f"image RMS {s.get('image_error_rms_px')!s:.6} px  force RMS "
              f"{s.get('force_error_rms_N')!s:.6} N  status {s.get('status')}")  # fmt: skip
        if name == "mujoco-rendered" and a.scenario == "planar-mujoco":
            ratio = wall / (GOAL_S * a.duration / 10.0)
            print(f"    goal <= {GOAL_S:g} s per 10 s: {ratio:.2f} of the goal")
    if not a.no_process:
        cmd = [sys.executable, "-m", "visforce.cli", "run", a.scenario, "--duration",
               str(a.duration), "--no-figures", "--quiet", "--force", "--out",
               "out/bench-mujoco"]  # fmt: skip
        t0 = time.perf_counter()
        rc = subprocess.run(cmd, check=False).returncode
        print(
            f"  whole process `visforce run {a.scenario} --duration {a.duration:g} "
            f"--no-figures`: {time.perf_counter() - t0:.2f} s (exit {rc})"
        )
    if not is_spatial(base.flat()) and base.get("sensors.features") == "rendered":
        per = frame_cost(base)
        print(f"  one rendered and tracked frame: {per * 1e3:.1f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
