"""Command-line interface: ``visforce run SCENARIO [--set key=value ...]``.

Exit codes: 0 the run completed; 2 the scenario or the command line was refused before the run;
3 the run started but stopped early (its status names why; outputs are still written).
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from visforce import __version__
from visforce.runlog import atomic_write_text
from visforce.scenario import ScenarioError, builtin_scenarios, load_scenario

EXIT_OK = 0
EXIT_BAD_INPUT = 2
EXIT_STOPPED = 3
EXIT_INTERRUPTED = 130


class _Progress:
    """A one-line progress indicator on stderr for runs that take more than ~2 s."""

    def __init__(self, label: str, enabled: bool = True) -> None:
        self.label = label
        self.enabled = enabled
        self.start = time.perf_counter()
        self.shown = False
        self.last = 0.0
        self.tty = sys.stderr.isatty()

    def __call__(self, t: float, duration: float) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        elapsed = now - self.start
        if elapsed < 2.0 and t < duration:
            return
        if not self.shown and t >= duration:
            return  # finished quickly: nothing to show
        min_gap = 0.2 if self.tty else 2.0
        if now - self.last < min_gap and t < duration:
            return
        self.last = now
        frac = min(1.0, t / duration) if duration > 0 else 1.0
        eta = elapsed / frac - elapsed if frac > 0 else float("nan")
        bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
        msg = f"\r{self.label} [{bar}] {100 * frac:5.1f}%  t = {t:6.2f} / {duration:.2f} s"
        msg += f"  elapsed {elapsed:5.1f} s  eta {eta:4.1f} s"
        sys.stderr.write(msg if self.tty else msg[1:] + "\n")
        sys.stderr.flush()
        self.shown = True
        if t >= duration and self.tty:
            sys.stderr.write("\n")


def _fmt(v: Any) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, float):
        return f"{v:.4g}" if math.isfinite(v) else str(v)
    return str(v)


def print_summary(summary: dict[str, Any], out: Path) -> None:
    """The terminal's short summary table."""
    rows = [
        ("status", summary["status"], ""),
        ("t_end", summary["t_end"], "s"),
        ("image error RMS (last half)", summary["image_error_rms_px"], "px"),
        ("image error max (last half)", summary["image_error_max_px"], "px"),
        ("force error RMS (t >= 1 s)", summary["force_error_rms_N"], "N"),
        ("force error max (t >= 1 s)", summary["force_error_max_N"], "N"),
        ("lambda min (t >= 0.1 s)", summary["lambda_min_N"], "N"),
        ("constraint violation max", summary["constraint_violation_max_m"], "m"),
        ("peak |tau|", summary["torque_max_Nm"], "N m"),
        ("peak |R angle|", summary["R_angle_max_deg"], "deg"),
    ]
    if not summary.get("noise_enabled", True):
        rows.append(("Lyapunov |Vdot - (46)| ratio", summary.get("lyapunov_ratio"), ""))
    w = max(len(r[0]) for r in rows)
    print(f"visforce {__version__}: scenario '{summary['scenario']}'")
    for name, val, unit in rows:
        print(f"  {name:<{w}}  {_fmt(val):>12} {unit}")
    if summary.get("message"):
        print(f"  {summary['message']}")
    for w in summary.get("warnings", []):
        print(f"  warning: {w['monitor']} from t = {w['t']:.4f} s: {w['message']}")
    print(f"  outputs in {out}")


def cmd_run(args: argparse.Namespace) -> int:
    """``visforce run``."""
    try:
        scenario = load_scenario(args.scenario, _overrides(args))
    except ScenarioError as exc:
        print(f"visforce: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    from visforce.experiment import run  # noqa: PLC0415 (keep --help fast)

    out = Path(args.out) if args.out else Path("out") / scenario.name
    out.mkdir(parents=True, exist_ok=True)
    progress = _Progress(f"{scenario.name}", enabled=not args.quiet)
    t0 = time.perf_counter()
    log, summary = run(scenario, progress=progress)
    summary["wall_time_s"] = time.perf_counter() - t0
    summary["versions"] = {
        "visforce": __version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
    }
    log.save(out / "log.npz")
    atomic_write_text(out / "scenario.toml", scenario.to_toml())
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    if not args.no_figures and len(log.t) > 0:
        from visforce.analysis.plots import save_figures  # noqa: PLC0415

        save_figures(log.data, out / "figures")
    if not args.quiet:
        print_summary(summary, out)
    if log.status == "interrupted":
        return EXIT_INTERRUPTED
    return EXIT_OK if log.completed else EXIT_STOPPED


def _overrides(args: argparse.Namespace) -> list[str]:
    overrides: list[str] = list(args.set or [])
    if args.seed is not None:
        overrides.append(f"sim.seed={args.seed}")
    if args.duration is not None:
        overrides.append(f"sim.duration={args.duration}")
    return overrides


def cmd_compare(args: argparse.Namespace) -> int:
    """``visforce compare``."""
    from visforce.compare import CONTROLLERS, run_compare  # noqa: PLC0415

    names = [c.strip() for c in args.controllers.split(",")] if args.controllers else None
    names = names or list(CONTROLLERS)
    unknown = [c for c in names if c not in CONTROLLERS]
    if unknown:
        print(
            f"visforce: error: --controllers: unknown {', '.join(unknown)}; "
            f"known: {', '.join(CONTROLLERS)}",
            file=sys.stderr,
        )
        return EXIT_BAD_INPUT
    try:
        scenario = load_scenario(args.scenario, _overrides(args))
    except ScenarioError as exc:
        print(f"visforce: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    out = Path(args.out) if args.out else Path("out") / f"compare-{scenario.name}"
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()

    def on_start(name: str, i: int, n: int) -> None:
        if not args.quiet:
            el = time.perf_counter() - t0
            print(f"[{i + 1}/{n}] {name} (elapsed {el:.1f} s)", file=sys.stderr, flush=True)

    run_compare(scenario, names, out, figures=not args.no_figures, on_start=on_start)
    if not args.quiet:
        print((out / "compare.md").read_text(), end="")
        print(f"outputs in {out}")
    return EXIT_OK


def cmd_sweep(args: argparse.Namespace) -> int:
    """``visforce sweep``."""
    from visforce.sweep import parse_vary, run_sweep  # noqa: PLC0415

    if args.runs < 1:
        print("visforce: error: --runs: must be an integer >= 1", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.workers < 1:
        print("visforce: error: --workers: must be an integer >= 1", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        scenario = load_scenario(args.scenario, _overrides(args))
        varies = [parse_vary(v) for v in args.vary or []]
    except ScenarioError as exc:
        print(f"visforce: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    out = Path(args.out) if args.out else Path("out") / f"sweep-{scenario.name}"
    t0 = time.perf_counter()
    rows = run_sweep(
        scenario,
        args.runs,
        varies,
        out,
        workers=args.workers,
        progress=not args.quiet,
        figures=not args.no_figures,
    )
    if not args.quiet:
        done = sum(r["status"] == "completed" for r in rows)
        img = [r["image_error_rms_px"] for r in rows if r["status"] == "completed"]
        print(f"visforce sweep '{scenario.name}': {done}/{len(rows)} completed in "
              f"{time.perf_counter() - t0:.1f} s")  # fmt: skip
        if img:
            q = np.percentile(img, [5, 50, 95])
            print(
                f"  image error RMS (completed) 5/50/95 %: {q[0]:.4g} / {q[1]:.4g} / {q[2]:.4g} px"
            )
        print(f"  table {out / 'sweep.csv'}, plots in {out / 'figures'}")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``visforce`` command."""
    p = argparse.ArgumentParser(
        prog="visforce",
        description="Adaptive vision and force tracking control (Cheah et al. 2010): simulate, "
        "analyse, plot.",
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
    r.add_argument("--seed", type=int, help="noise seed (same as --set sim.seed=N)")
    r.add_argument("--duration", type=float, help="simulated seconds (--set sim.duration=S)")
    r.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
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
    c.add_argument("--set", action="append", metavar="KEY=VALUE", help="as for run")
    c.add_argument("--out", metavar="DIR", help="output folder (default out/compare-<name>)")
    c.add_argument("--seed", type=int, help="noise seed, the same for every controller")
    c.add_argument("--duration", type=float, help="simulated seconds")
    c.add_argument("--no-figures", action="store_true", help="skip the overlay figure")
    c.add_argument("--quiet", action="store_true", help="print nothing but errors")
    c.set_defaults(func=cmd_compare)
    w = sub.add_parser(
        "sweep",
        help="many independent runs (noise seeds, varied keys); write sweep.csv and plots",
    )
    w.add_argument("scenario", help="a built-in scenario name or a path to a .toml file")
    w.add_argument("--runs", type=int, required=True, help="number of runs")
    w.add_argument(
        "--vary",
        action="append",
        metavar="KEY=DIST",
        help="vary a key per run: KEY=uniform(a,b) | normal(mean,std) | choice(v1,v2,...)",
    )
    w.add_argument("--set", action="append", metavar="KEY=VALUE", help="as for run")
    w.add_argument("--out", metavar="DIR", help="output folder (default out/sweep-<name>)")
    w.add_argument("--seed", type=int, help="root seed of the SeedSequence (sim.seed)")
    w.add_argument("--duration", type=float, help="simulated seconds per run")
    w.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    w.add_argument("--no-figures", action="store_true", help="skip the summary plots")
    w.add_argument("--quiet", action="store_true", help="print nothing but errors")
    w.set_defaults(func=cmd_sweep)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``visforce`` command."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse exits 2 on bad usage, 0 on --help
        return int(exc.code) if exc.code is not None else 0
    try:
        return int(args.func(args))
    except KeyboardInterrupt:
        print("visforce: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
