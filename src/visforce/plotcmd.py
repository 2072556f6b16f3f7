"""``visforce plot DIR [--animate] [--out FIGDIR]``: redraw a saved run's figures.

A *run folder* (``visforce run``) holds ``log.npz`` and ``scenario.toml``; every figure of
:func:`visforce.analysis.plots.save_figures` is redrawn from them into ``DIR/figures`` (or
``--out``), byte for byte what ``visforce run`` drew, and ``--animate`` adds
``animation.gif``. A *compare folder* (``visforce compare``) holds ``compare.json`` and one run
folder per controller; ``compare.png`` is redrawn from the per-controller logs into ``DIR`` (or
``--out``).

A ``scenario.toml`` written by an older visforce may miss keys added since; it is then read as
it stands (a note on stderr), since the figures need only a few of its values.

Exit codes: 0 the figures were written; 2 the folder is not a run or compare folder, or its
files cannot be read (one line naming what is wrong).
"""

from __future__ import annotations

import argparse
import json
import sys
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from visforce.cli_support import EXIT_BAD_INPUT, EXIT_OK


class PlotError(Exception):
    """A folder or file that ``visforce plot`` cannot draw from (exit code 2)."""


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Register ``plot`` on the ``visforce`` subparsers."""
    p = sub.add_parser(
        "plot",
        help="redraw the figures of a saved run (log.npz, scenario.toml) or compare folder",
        description="Redraw every figure of a folder written by `visforce run` (into "
        "DIR/figures) or `visforce compare` (compare.png, into DIR), identical to what the "
        "command drew.",
    )
    p.add_argument("dir", metavar="DIR", help="a run folder or a compare folder")
    p.add_argument("--animate", action="store_true", help="also write animation.gif (run folder)")
    p.add_argument(
        "--out", metavar="FIGDIR", help="where to write (default DIR/figures; DIR for compare)"
    )
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.set_defaults(func=cmd_plot)
    return p


def read_scenario(path: Path) -> tuple[Any, str | None]:
    """The scenario of a run folder, and a note when it had to be read without validation.

    Returns
    -------
    (scenario, note)
        A validated :class:`visforce.scenario.Scenario` and ``None``; or, for a file that is
        valid TOML but does not validate with this version (e.g. written before a key was
        added), its nested values as they stand and a note saying why.

    Raises
    ------
    PlotError
        When the file is missing or not valid TOML.
    """
    from visforce.scenario import ScenarioError, load_scenario  # noqa: PLC0415

    if not path.is_file():
        raise PlotError(f"{path.parent}: no scenario.toml (not a folder written by visforce run)")
    try:
        return load_scenario(path), None
    except ScenarioError as exc:
        try:
            values = tomllib.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc2:
            raise PlotError(f"{path}: not a readable scenario ({exc2})") from None
        return values, f"{path} does not validate ({exc}); drawing from its values as written"


def _load_log(path: Path) -> dict[str, Any]:
    """The log's arrays, and for a spatial run (one whose metadata holds its figures' meta)
    that meta under ``"meta"``."""
    from visforce.runlog import RunLog  # noqa: PLC0415

    if not path.is_file():
        raise PlotError(f"{path.parent}: no log.npz (not a folder written by visforce run)")
    try:
        log = RunLog.load(path)
    except (OSError, ValueError, KeyError, EOFError) as exc:
        raise PlotError(f"{path}: not a readable log ({type(exc).__name__}: {exc})") from None
    if isinstance(log.meta.get("figures"), dict):
        return {**log.data, "meta": log.meta["figures"]}
    return log.data


def plot_run(run_dir: Path, fig_dir: Path, animate: bool = False) -> tuple[list[Path], list[str]]:
    """Redraw a run folder's figures (and optionally its animation) into ``fig_dir``.

    Returns
    -------
    (paths written, notes for stderr)

    Raises
    ------
    PlotError
        For a missing or unreadable ``log.npz`` / ``scenario.toml``, or an animation that the
        scenario's values cannot draw.
    """
    from visforce.analysis.plots import save_figures  # noqa: PLC0415

    data = _load_log(run_dir / "log.npz")
    scenario, note = read_scenario(run_dir / "scenario.toml")
    notes = [note] if note else []
    t = data.get("t")
    if t is None or len(t) == 0:
        raise PlotError(f"{run_dir / 'log.npz'}: the log has no samples")
    if "meta" in data:  # a spatial run
        from visforce.analysis.plots.spatial import save_spatial_figures  # noqa: PLC0415

        if animate:
            raise PlotError(f"{run_dir}: --animate draws planar runs only")
        return save_spatial_figures(data, fig_dir), notes
    written = save_figures(data, fig_dir, scenario=scenario)
    if animate:
        from visforce.analysis.animation import save_animation  # noqa: PLC0415

        try:
            written.append(save_animation(data, scenario, fig_dir / "animation.gif"))
        except (KeyError, TypeError, ValueError) as exc:
            raise PlotError(f"{run_dir}: cannot animate ({type(exc).__name__}: {exc})") from None
    return written, notes


def plot_compare(cmp_dir: Path, out_dir: Path) -> Path:
    """Redraw ``compare.png`` of a compare folder from its per-controller logs.

    The controllers are taken in the order of ``compare.json``; those without a ``log.npz``
    (a run that raised) are left out, as ``visforce compare`` leaves them out.

    Raises
    ------
    PlotError
        For an unreadable ``compare.json`` or log, or a folder without any log.
    """
    from visforce.analysis.plots import save_compare_figure  # noqa: PLC0415

    try:
        rows = json.loads((cmp_dir / "compare.json").read_text(encoding="utf-8"))
        names = [str(r["name"]) for r in rows]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise PlotError(f"{cmp_dir / 'compare.json'}: not readable ({exc})") from None
    logs: dict[str, Mapping[str, Any]] = {}
    for name in names:
        if (cmp_dir / name / "log.npz").is_file():
            logs[name] = _load_log(cmp_dir / name / "log.npz")
    if not logs:
        raise PlotError(f"{cmp_dir}: compare.json names no controller with a log.npz")
    return save_compare_figure(logs, out_dir / "compare.png")


def cmd_plot(args: argparse.Namespace) -> int:
    """``visforce plot``: see the module docstring."""
    from visforce.outdir import OutDirError, adopting  # noqa: PLC0415

    folder = Path(args.dir)
    try:
        if not folder.is_dir():
            raise PlotError(f"{folder}: no such folder")
        # the redrawn files join the run's manifest: its next rerun replaces them as its own
        with adopting(folder) as add:
            if (folder / "compare.json").is_file() and not (folder / "log.npz").is_file():
                out = Path(args.out) if args.out else folder
                written = [plot_compare(folder, out)]
                notes = ["--animate: a compare folder has no single run; animate DIR/<controller>"
                         ] if args.animate else []  # fmt: skip
            else:
                out = Path(args.out) if args.out else folder / "figures"
                written, notes = plot_run(folder, out, animate=args.animate)
            add(written)
    except (PlotError, OutDirError) as exc:
        print(f"visforce: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    for note in notes:
        print(f"visforce plot: note: {note}", file=sys.stderr)
    if not args.quiet:
        print(f"visforce plot: {len(written)} files in {out}")
        for p in written:
            print(f"  {p.name}")
    return EXIT_OK
