"""``visforce sweep``: many independent runs of one scenario (noise seeds, varied keys, grids).

The command's parser (:func:`add_parser`, registered by :func:`visforce.cli.build_parser`) and
its body (:func:`cmd_sweep`); the runs themselves are :func:`visforce.sweep.run_sweep`. Exit codes
as for every command (:mod:`visforce.cli`).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Any

import numpy as np

from visforce import cli_support as cs
from visforce.cli_support import EXIT_BAD_INPUT, EXIT_INTERRUPTED, EXIT_OK, EXIT_STOPPED
from visforce.scenario import ScenarioError, load_scenario, require_planar


def add_parser(sub: Any, force_help: str) -> argparse.ArgumentParser:
    """Register ``sweep`` on the ``visforce`` subparsers (``force_help``: the --force help)."""
    w = sub.add_parser(
        "sweep",
        help="many independent runs (noise seeds, varied keys); write sweep.csv and plots",
    )
    w.add_argument("scenario", help="a built-in scenario name or a path to a .toml file")
    w.add_argument(
        "--runs",
        type=int,
        help="number of runs (with --grid: runs per grid point, default 1)",
    )
    w.add_argument(
        "--vary",
        action="append",
        metavar="KEY=DIST",
        help="vary a key per run: KEY=uniform(a,b) | normal(mean,std) | choice(v1,v2,...)",
    )
    w.add_argument(
        "--grid",
        action="append",
        metavar="KEY=SPEC",
        help="sweep a key over every value: KEY=a:b:n (linear), KEY=a:b:n:log or KEY=[v1,v2,...]; "
        "several --grid give every combination",
    )
    w.add_argument("--set", action="append", metavar="KEY=VALUE", help="as for run")
    w.add_argument("--out", metavar="DIR", help="output folder (default out/sweep-<name>)")
    w.add_argument("--force", action="store_true", help=force_help)
    w.add_argument("--seed", type=int, help="root seed of the SeedSequence (sim.seed)")
    w.add_argument("--duration", type=float, help="simulated seconds per run")
    ncpu = os.cpu_count() or 1
    w.add_argument("--workers", type=int, default=ncpu,
                   help=f"worker processes (default: every CPU, here {ncpu})")  # fmt: skip
    w.add_argument(
        "--scheduler",
        metavar="ADDR",
        help="run on a Dask cluster: tcp://HOST:PORT (an existing scheduler; --workers unused) "
        "or 'local' (a LocalCluster of --workers processes)",
    )
    w.add_argument("--no-figures", action="store_true", help="skip the summary plots")
    w.add_argument("--quiet", action="store_true", help="print nothing but errors")
    w.set_defaults(func=cmd_sweep)
    return w


def cmd_sweep(args: argparse.Namespace) -> int:
    """``visforce sweep``."""
    from visforce.outdir import open_out  # noqa: PLC0415
    from visforce.sweep import run_sweep, runs_done  # noqa: PLC0415
    from visforce.sweepplan import check_design, grid_points, parse_grid, parse_vary  # noqa: PLC0415

    if args.runs is None and not args.grid:
        print("visforce: error: --runs: required without --grid", file=sys.stderr)
        return EXIT_BAD_INPUT
    runs = 1 if args.runs is None else args.runs
    for why in (cs.check_runs(runs), cs.check_workers(args.workers)):
        if why:
            print(f"visforce: error: {why}", file=sys.stderr)
            return EXIT_BAD_INPUT
    try:
        varies = [parse_vary(v) for v in args.vary or []]
        grids = [parse_grid(g) for g in args.grid or []]
        check_design(varies, grids)
        total_why = cs.check_runs(runs * grid_points(grids))
        scenario = require_planar(
            load_scenario(args.scenario, cs.scenario_overrides(args)), "sweep"
        )
    except ScenarioError as exc:
        print(f"visforce: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if total_why:
        print(f"visforce: error: --grid x --runs gives too many runs: {total_why}", file=sys.stderr)
        return EXIT_BAD_INPUT
    from visforce.sweep_dask import SchedulerError, dask_client  # noqa: PLC0415

    try:
        with (
            dask_client(args.scheduler, args.workers) as client,
            open_out(args, "sweep", scenario.name) as od,
        ):
            out = od.path
            t0 = time.perf_counter()
            try:
                rows = run_sweep(
                    scenario,
                    runs,
                    varies,
                    out,
                    workers=args.workers,
                    progress=not args.quiet,
                    figures=not args.no_figures,
                    claim=od.claim,
                    grids=grids,
                    scheduler=client,
                )
            except KeyboardInterrupt:
                cs.mark_interrupted()
                od.status = "interrupted"
                n_done = runs_done(out)
                total = runs * grid_points(grids)
                print(f"visforce: sweep interrupted: {n_done}/{total} runs done, written to {out}",
                      file=sys.stderr)  # fmt: skip
                return EXIT_INTERRUPTED
            done = sum(r["status"] == "completed" for r in rows)
            if not args.quiet:
                img = [r["image_error_rms_px"] for r in rows if r["status"] == "completed"]
                failed = len(rows) - done
                print(f"visforce sweep '{scenario.name}': {done}/{len(rows)} completed in "
                      f"{time.perf_counter() - t0:.1f} s; failure rate {failed / len(rows):.1%} "
                      f"({failed} not completed)")  # fmt: skip
                if img and all(v is not None for v in img):
                    q = np.percentile(img, [5, 50, 95])
                    print(
                        f"  image error RMS (completed) 5/50/95 %: {q[0]:.4g} / {q[1]:.4g} / "
                        f"{q[2]:.4g} px"
                    )
                where = f", plots in {out / 'figures'}" if not args.no_figures else ""
                print(f"  table {out / 'sweep.csv'} (and sweep.parquet){where}")
            od.status = "completed" if done else "stopped"
            return EXIT_OK if done else EXIT_STOPPED
    except SchedulerError as exc:  # before any run
        return cs.refuse(exc)
