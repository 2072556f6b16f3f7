"""Command-line interface: ``visforce run|compare|sweep SCENARIO [--set key=value ...]``.

Exit codes (every command):

- 0: done. For ``compare`` and ``sweep``: at least one run ``completed`` (the others' statuses are
  in the table);
- 1: a bug (an unexpected exception): one line ``visforce: internal error: ...``; rerun with
  ``VISFORCE_DEBUG=1`` for the traceback, and please report it;
- 2: refused before any work: a bad scenario key, a bad option (``--runs`` outside 1..10**7,
  ``--workers`` outside 1..the CPU count, a bad ``--controllers`` list), argparse usage errors,
  or an ``--out`` folder that cannot be used (see :mod:`visforce.outdir`: not a folder, not
  writable, in use by another command, or holding another command's or foreign files without
  ``--force``);
- 3: ``run``: the run stopped early with a named status (outputs written; when and why in
  ``summary.json``); ``compare``/``sweep``: every run failed (none ``completed``);
- 130: interrupted (Ctrl-C or SIGTERM): what was done is written, marked ``interrupted``. This
  wins over 3.

``run`` and ``compare`` are here; ``sweep`` is :mod:`visforce.sweepcmd`, ``tune``
:mod:`visforce.tunecmd`, ``plot`` :mod:`visforce.plotcmd`, ``show``/``init``
:mod:`visforce.scenariocmd`.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
import traceback
from pathlib import Path
from typing import Any

import numpy as np

from visforce import __version__, sweepcmd
from visforce import cli_support as cs
from visforce.cli_support import EXIT_BAD_INPUT, EXIT_INTERRUPTED, EXIT_OK, EXIT_STOPPED
from visforce.outdir import OutDir, OutDirError, open_out
from visforce.runlog import atomic_write_text
from visforce.scenario import ScenarioError, builtin_scenarios, load_scenario
from visforce.scenario_schema import is_spatial
from visforce.sweepcmd import cmd_sweep  # noqa: F401 (re-exported: visforce.cli.cmd_sweep)


def print_summary(summary: dict[str, Any], out: Path) -> None:
    """The terminal's short summary table (a settling time of None reads "never")."""

    def settled(label: str, key: str) -> tuple[str, Any, str]:
        if key in summary and summary[key] is None:
            return (label, "never", "")
        return (label, summary.get(key), "s")

    longest = summary.get("lambda_negative_longest_s")
    neg_unit = f"(longest {cs.fmt_value(longest)} s)" if longest else ""
    img_settle = f"image settling (band {cs.fmt_value(summary.get('image_band_px'))} px)"
    frc_settle = f"force settling (band {cs.fmt_value(summary.get('force_band_N'))} N)"
    rows = [
        ("status", summary["status"], ""),
        ("t_end", summary["t_end"], "s"),
        ("image error RMS (last half)", summary["image_error_rms_px"], "px"),
        ("image error max (last half)", summary["image_error_max_px"], "px"),
        ("image error final", summary.get("image_error_final_px"), "px"),
        settled(img_settle, "image_settling_time_s"),
        ("force error RMS (t >= 1 s)", summary["force_error_rms_N"], "N"),
        ("force error max (t >= 1 s)", summary["force_error_max_N"], "N"),
        ("force error final", summary.get("force_error_final_N"), "N"),
        settled(frc_settle, "force_settling_time_s"),
        ("lambda min (t >= 0.1 s)", summary["lambda_min_N"], "N"),
        ("lambda < 0 (fraction of samples)", summary.get("lambda_negative_fraction"), neg_unit),
        ("constraint violation max", summary["constraint_violation_max_m"], "m"),
        ("peak |tau|", summary["torque_max_Nm"], "N m"),
        ("peak |R angle|", summary["R_angle_max_deg"], "deg"),
    ]
    if "marker_errors" in summary:  # a spatial run: per marker image, no settling figures
        rows = [r for r in rows if "settling" not in r[0] and "final" not in r[0]
                and "fraction" not in r[0]]  # fmt: skip
        rows[2:4] = [
            (
                "tip image error RMS / max (last half, camera 1)",
                _pair(summary["image_error_rms_px"], summary["image_error_max_px"]),
                "px",
            )
        ]
        for e in summary["marker_errors"][1:]:
            what = "outside its region" if e["region"] else "error"
            rows.insert(3, (f"{e['marker']} {what} RMS / max (camera {e['camera']})",
                            _pair(e["rms_px"], e["max_px"]), "px"))  # fmt: skip
        rows.insert(-3, ("lambda max (t >= 0.1 s)", summary.get("lambda_max_N"), "N"))
    if not summary.get("noise_enabled", True):
        rows.append(("Lyapunov |Vdot - (46)| ratio", summary.get("lyapunov_ratio"), ""))
        if summary.get("lyapunov_increases") is not None:
            rows.append(("V increases (steps)", summary["lyapunov_increases"], ""))
        if summary.get("lyapunov_ratio_36") is not None:
            rows.append(("ratio with (36)'s residual s_bar.Rd", summary["lyapunov_ratio_36"], ""))
    w = max(len(r[0]) for r in rows)
    print(f"visforce {__version__}: scenario '{summary['scenario']}'")
    for name, val, unit in rows:
        print(f"  {name:<{w}}  {cs.fmt_value(val):>12} {unit}")
    if summary.get("message"):
        print(f"  {summary['message']}")
    for w in summary.get("warnings", []):
        print(f"  warning: {w['monitor']} from t = {w['t']:.4f} s: {w['message']}")
    print(f"  outputs in {out}")


def _pair(a: Any, b: Any) -> str:
    """``"a / b"`` of two figures (n/a for a missing one)."""
    return f"{cs.fmt_value(a).strip()} / {cs.fmt_value(b).strip()}"


def _versions() -> dict[str, str]:
    return {"visforce": __version__, "python": platform.python_version(), "numpy": np.__version__}


def _save_run_figures(data: dict, folder: Path, quiet: bool, scenario: Any = None) -> None:
    """``save_figures`` with a ``figures n/N written`` line on stderr when it takes > 2 s."""
    from visforce.analysis import plots  # noqa: PLC0415

    q = data.get("q")
    total = len(plots.figure_names(q.shape[1] if q is not None and q.ndim == 2 else 2))
    with cs.FileProgress("figures", folder, total, enabled=not quiet):
        plots.save_figures(data, folder, scenario=scenario)  # image border, noise caveat


def _save_spatial_figures(log: Any, folder: Path, quiet: bool) -> None:
    """The spatial figures (:mod:`visforce.analysis.plots.spatial`) with their progress line."""
    from visforce.analysis.plots.spatial import (  # noqa: PLC0415
        SPATIAL_FIGURE_NAMES,
        save_spatial_figures,
    )

    with cs.FileProgress("figures", folder, len(SPATIAL_FIGURE_NAMES), enabled=not quiet):
        save_spatial_figures({**log.data, "meta": log.meta["figures"]}, folder)


def cmd_run(args: argparse.Namespace) -> int:
    """``visforce run``."""
    try:
        scenario = load_scenario(args.scenario, cs.scenario_overrides(args))
    except ScenarioError as exc:
        print(f"visforce: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    spatial = is_spatial(scenario.flat())
    bad_video = cs.check_video_args(args, scenario.values, spatial)
    if bad_video:
        return cs.refuse(bad_video)
    if spatial:
        from visforce.spatial.run import run_spatial as run  # noqa: PLC0415 (pinocchio)
    else:
        from visforce.experiment import run  # noqa: PLC0415 (keep --help fast)

    with open_out(args, "run", scenario.name) as od:
        out = od.path
        bar = cs.Progress(f"{scenario.name}", enabled=not args.quiet)
        phase = cs.Phase(scenario.name, enabled=not args.quiet, delay=2.5)  # after the bar
        # before the bar's first report: the first run after an install compiles the kernels
        simulating = "simulating (the first run after an install compiles the kernels: ~1 min)"
        phase.quiet = lambda: phase.text == simulating and bar.shown  # the bar speaks

        def progress(t: float, duration: float) -> None:
            bar(t, duration)
            if t >= duration:
                phase.set("analysing the run (monitors, metrics, Lyapunov terms)")

        t0 = time.perf_counter()
        with phase:  # until the log is written; the figures have their own progress
            phase.set(simulating)
            try:
                log, summary = run(scenario, progress=progress)
            except KeyboardInterrupt:  # escaped the engine: no log to keep, but say so
                return _interrupted_without_log(od, scenario, time.perf_counter() - t0)
            interrupted = cs.interrupted() or log.status == "interrupted"
            summary["interrupted"] = interrupted
            summary["wall_time_s"] = time.perf_counter() - t0
            summary["versions"] = _versions()
            od.claim("log.npz", "scenario.toml", "summary.json")  # data first, summary last
            phase.set(f"writing log.npz ({len(log.t)} samples)")
            log.save(out / "log.npz")
            atomic_write_text(out / "scenario.toml", scenario.to_toml())
            atomic_write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
        if not args.no_figures and len(log.t) > 0 and not interrupted:
            od.claim("figures/*.png")
            if spatial:
                _save_spatial_figures(log, out / "figures", args.quiet)
            else:
                _save_run_figures(log.data, out / "figures", args.quiet, scenario)
        if getattr(args, "animate", False) and spatial:
            print("visforce: note: --animate draws planar runs only; none for a spatial run",
                  file=sys.stderr)  # fmt: skip
        elif getattr(args, "animate", False) and len(log.t) > 0 and not interrupted:
            from visforce.analysis.animation import save_animation  # noqa: PLC0415

            od.claim("figures/animation.gif")
            save_animation(log.data, scenario, out / "figures" / "animation.gif")
        video_line = ""
        if getattr(args, "video", False) and len(log.t) > 0 and not interrupted:
            try:
                vphase = cs.Phase(scenario.name, enabled=not args.quiet)
                video_line = cs.write_video(args, od, scenario.values, log, spatial, vphase)
            except KeyboardInterrupt:  # the partial video is closed: keep it, say so
                cs.mark_interrupted()
                interrupted = True
        if not args.quiet:
            print_summary(summary, out)
            if video_line:
                print(f"  {video_line}")
        if interrupted:  # 130 wins over a stop status
            od.status = "interrupted"
            return EXIT_INTERRUPTED
        od.status = "completed" if log.completed else "stopped"
        return EXIT_OK if log.completed else EXIT_STOPPED


def _interrupted_without_log(od: OutDir, scenario: Any, wall_s: float) -> int:
    """Ctrl-C before the engine returned a log: the scenario and a summary saying so; 130."""
    cs.mark_interrupted()
    od.claim("scenario.toml", "summary.json")
    summary = {
        "scenario": scenario.name,
        "status": "interrupted",
        "message": "interrupted (Ctrl-C or SIGTERM) before the engine returned its log; "
        "no log kept",
        "complete": False,
        "interrupted": True,
        "samples": 0,
        "t_end": None,
        "wall_time_s": wall_s,
        "versions": _versions(),
    }
    atomic_write_text(od.path / "scenario.toml", scenario.to_toml())
    atomic_write_text(od.path / "summary.json", json.dumps(summary, indent=2) + "\n")
    od.status = "interrupted"
    print(f"visforce: interrupted; summary in {od.path}", file=sys.stderr)
    return EXIT_INTERRUPTED


def cmd_compare(args: argparse.Namespace) -> int:
    """``visforce compare`` (``--plants``: :func:`visforce.plantcompare.cmd_compare_plants`)."""
    if getattr(args, "plants", False):  # the scenario on the rigid plant and on MuJoCo
        from visforce.plantcompare import cmd_compare_plants  # noqa: PLC0415

        return cmd_compare_plants(args)
    from visforce.compare import CONTROLLERS, SPATIAL_CONTROLLERS, run_compare  # noqa: PLC0415

    names, why = cs.parse_controllers(args.controllers, CONTROLLERS)
    if why:
        print(f"visforce: error: {why}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        scenario = load_scenario(args.scenario, cs.scenario_overrides(args))
    except ScenarioError as exc:
        print(f"visforce: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if is_spatial(scenario.flat()):  # the controllers that exist for a URDF arm
        names, why = cs.parse_controllers(args.controllers, SPATIAL_CONTROLLERS)
    if why:
        print(f"visforce: error: {why}", file=sys.stderr)
        return EXIT_BAD_INPUT
    with open_out(args, "compare", scenario.name) as od:
        rows = run_compare(scenario, names, od.path, figures=not args.no_figures,
                           on_start=cs.start_printer(args.quiet), claim=od.claim)  # fmt: skip
        return cs.finish_compare(rows, od.path, od, args.quiet, "controllers")


FORCE_HELP = (
    "use an --out folder that holds another command's outputs or files visforce did not write: "
    "visforce's own previous outputs are removed, foreign files stay (a warning names them). "
    "Without it such a folder is refused (exit 2); a folder of the same command's outputs is "
    "always reused after removing its previous outputs, and a folder in use by another command "
    "is always refused"
)
EPILOG = (
    "exit codes: 0 done (compare/sweep: at least one run completed); 1 a bug (please report; "
    "VISFORCE_DEBUG=1 shows the traceback); 2 refused before any work; 3 a run stopped early "
    "(compare/sweep: every run failed); 130 interrupted (Ctrl-C, SIGTERM), what was done is "
    "written and marked interrupted"
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``visforce`` command."""
    p = argparse.ArgumentParser(
        prog="visforce",
        description="Adaptive vision and force tracking control (Cheah et al. 2010): simulate, "
        "analyse, plot.",
        epilog=EPILOG,
    )
    p.add_argument("--version", action="version", version=f"visforce {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser(
        "run",
        help="simulate one scenario and write summary.json, log.npz, scenario.toml, figures/",
        description="Simulate one scenario. Built-in scenarios: " + ", ".join(builtin_scenarios()),
    )
    r.add_argument("scenario", help="a built-in scenario name or a path to a .toml file")
    r.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override a scenario key (repeatable); VALUE is a TOML literal, a bare word a string",
    )
    r.add_argument("--out", metavar="DIR", help="output folder (default out/<scenario name>)")
    r.add_argument("--force", action="store_true", help=FORCE_HELP)
    r.add_argument("--seed", type=int, help="noise seed (same as --set sim.seed=N)")
    r.add_argument("--duration", type=float, help="simulated seconds (--set sim.duration=S)")
    r.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    r.add_argument("--animate", action="store_true", help="also write figures/animation.gif")
    r.add_argument("--video", action="store_true", help="also write video.mp4, the camera view")
    r.add_argument("--video-fps", type=float, default=25.0, help="video frames/s (default 25)")
    r.add_argument("--video-speed", type=float, default=1.0,
                   help="simulated seconds per video second (default 1, real time)")  # fmt: skip
    r.add_argument("--quiet", action="store_true", help="print nothing but errors")
    r.set_defaults(func=cmd_run)
    c = sub.add_parser(
        "compare",
        help="run the paper's law beside baselines and ablations; write compare.json, .md, .png",
    )
    c.add_argument("scenario", help="a built-in scenario name or a path to a .toml file")
    c.add_argument(
        "--controllers",
        metavar="A,B,...",
        help="comma-separated subset of: cheah2010, exact, fixed, no-rotation, arimoto, "
        "naive-image, hybrid-known (default: all)",
    )
    c.add_argument(
        "--plants",
        action="store_true",
        help="compare plants instead: the scenario on the rigid plant, on MuJoCo with "
        "analytic features and on MuJoCo with rendered features, contact.friction = 0 on each; "
        "also writes compare.csv (default out/compare-plants-<name>)",
    )
    c.add_argument("--set", action="append", metavar="KEY=VALUE", help="as for run")
    c.add_argument("--out", metavar="DIR", help="output folder (default out/compare-<name>)")
    c.add_argument("--force", action="store_true", help=FORCE_HELP)
    c.add_argument("--seed", type=int, help="noise seed, the same for every controller")
    c.add_argument("--duration", type=float, help="simulated seconds")
    c.add_argument("--no-figures", action="store_true", help="skip the overlay figure")
    c.add_argument("--quiet", action="store_true", help="print nothing but errors")
    c.set_defaults(func=cmd_compare)
    sweepcmd.add_parser(sub, FORCE_HELP)  # visforce sweep
    __import__("visforce.atlascmd", fromlist=["x"]).add_parser(sub, FORCE_HELP)  # visforce atlas
    __import__("visforce.tunecmd", fromlist=["add_parser"]).add_parser(sub)  # visforce tune
    __import__("visforce.plotcmd", fromlist=["add_parser"]).add_parser(sub)  # visforce plot
    __import__("visforce.scenariocmd", fromlist=["x"]).add_show_parser(sub)  # visforce show
    __import__("visforce.scenariocmd", fromlist=["x"]).add_init_parser(sub)  # visforce init
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``visforce`` command (returns the exit code; see the module doc)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse exits 2 on bad usage, 0 on --help
        return int(exc.code) if isinstance(exc.code, int) else EXIT_BAD_INPUT
    with cs.signals():
        try:
            return int(args.func(args))
        except OutDirError as exc:
            print(f"visforce: error: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
        except KeyboardInterrupt:
            print("visforce: interrupted", file=sys.stderr)
            return EXIT_INTERRUPTED
        except Exception as exc:  # noqa: BLE001 (a bug: one line, the traceback on request)
            if os.environ.get("VISFORCE_DEBUG"):
                traceback.print_exc()
            msg = str(exc).splitlines()[0][:300] if str(exc) else ""
            print(
                f"visforce: internal error: {type(exc).__name__}: {msg} (a bug: please report "
                "it; rerun with VISFORCE_DEBUG=1 for the traceback)",
                file=sys.stderr,
            )
            return 1


if __name__ == "__main__":
    sys.exit(main())
