"""Long-run benchmark (issue 14: a 600 s run shows progress and stays under ~1 GB).

Run on demand: ``python benchmarks/bench_long_run.py [--duration 600] [--figures]``. Prints:

1. the phases of one run in this process (``planar``, noise on, ``--duration`` s at 1 kHz, the
   path slowed to 0.5 px/s so that it stays in the workspace for the whole run: the paper's
   20 px/s leaves it at 24.3 s, status ``unreachable``): seconds each and the peak resident
   memory after each (``ru_maxrss``, monotone);
2. ``visforce run planar --duration D --no-figures`` as a whole process, once with the slow path
   (the full D seconds) and once as typed (stops at 24.3 s): wall time, peak RSS of the child,
   the progress lines it printed on stderr (non-terminal: one every ~2 s once 2 s have passed);
3. with ``--figures``: the time ``save_figures`` takes on the long log (``analysis/plots.py``).

Goal: peak RSS <= 1 GB for D = 600 (1 kHz: 600,000 rows).
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BIN = Path(sys.executable).parent / "visforce"
SLOW_PATH = "task.image_velocity=[0.0, 0.5]"


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def in_process(duration: float, figures: bool) -> None:
    marks = [time.perf_counter()]

    def mark(name: str) -> None:
        now = time.perf_counter()
        print(f"   {name:<26} {now - marks[0]:6.2f} s   peak RSS {_rss_mb():6.0f} MB", flush=True)
        marks[0] = now

    from visforce.analysis import monitors  # noqa: PLC0415
    from visforce.analysis.metrics import lyapunov, summarize  # noqa: PLC0415
    from visforce.experiment import build  # noqa: PLC0415
    from visforce.fast import simulate_fast  # noqa: PLC0415
    from visforce.scenario import load_scenario  # noqa: PLC0415

    print(f"1. one {duration:g} s planar run in this process (path 0.5 px/s), phase by phase")
    mark("import")
    su = build(load_scenario("planar", [f"sim.duration={duration}", SLOW_PATH]))
    mark("build")
    monitors.unreachable_time(su)
    mark("unreachable pre-check")
    calls = []
    log = simulate_fast(su, progress=lambda t, d: calls.append(t))
    mark(f"simulate ({len(calls)} progress calls)")
    monitors.apply(log, su)
    mark("monitors")
    V, rhs = lyapunov(log, su)
    log.data["V"], log.data["V_rhs"] = V, rhs
    mark("Lyapunov terms")
    summarize(log, su)
    mark("summary")
    with tempfile.TemporaryDirectory() as d:
        log.save(Path(d) / "log.npz")
        mark(f"save log.npz ({(Path(d) / 'log.npz').stat().st_size / 1e6:.0f} MB)")
        if figures:
            from visforce.analysis.plots import save_figures  # noqa: PLC0415

            save_figures(log.data, Path(d) / "figures")
            mark("save_figures")


def whole_process(duration: float, slow: bool) -> None:
    with tempfile.TemporaryDirectory() as d:
        cmd = [str(BIN), "run", "planar", "--duration", str(duration), "--no-figures",
               "--out", d]  # fmt: skip
        if slow:
            cmd += ["--set", SLOW_PATH]
        before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
        t = time.perf_counter()
        p = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        wall = time.perf_counter() - t
        rss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
        # the simulation bar ("planar [###"), the step lines ("planar: writing ..."), figures
        lines = [ln for ln in p.stderr.splitlines() if ln.startswith(("planar [", "planar: "))]
        label = "path 0.5 px/s" if slow else "as typed"
        peak = f"{rss / 1024:.0f} MB" if rss > before else f"<= {before / 1024:.0f} MB"
        print(f"2. visforce run planar --duration {duration:g} --no-figures ({label}): "
              f"exit {p.returncode}, {wall:.2f} s, peak RSS {peak}, "
              f"{len(lines)} progress lines")  # fmt: skip
        for ln in lines:
            print(f"     {ln}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=600.0)
    ap.add_argument("--figures", action="store_true", help="also time save_figures")
    args = ap.parse_args()
    whole_process(args.duration, slow=True)  # first: the child's peak is not yet shadowed
    whole_process(args.duration, slow=False)
    in_process(args.duration, args.figures)


if __name__ == "__main__":
    main()
