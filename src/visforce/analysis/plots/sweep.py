"""Summary figures of ``visforce sweep``: error distributions, outcomes, error per varied key."""

from __future__ import annotations

import os
import pathlib
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from visforce.analysis.plots._common import finish, new_figure, no_data, save_atomic


def _numeric(rows: Sequence[Mapping[str, Any]], key: str) -> np.ndarray:
    return np.array(
        [float(r[key]) if isinstance(r.get(key), int | float) else np.nan for r in rows]
    )


def save_sweep_figures(
    rows: Sequence[Mapping[str, Any]],
    varied: Sequence[str],
    out_dir: str | os.PathLike[str],
    dpi: int = 110,
) -> list[pathlib.Path]:
    """Summary plots of a sweep: error distributions, outcome counts, error against each varied
    key (completed runs as dots, the others as crosses at the top). Returns the paths written."""
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    ok = np.array([r.get("status") == "completed" for r in rows])
    img = _numeric(rows, "image_error_rms_px")
    frc = _numeric(rows, "force_error_rms_N")
    # distributions
    fig = new_figure(f"{ok.sum()} of {len(rows)} runs completed", nrows=1, ncols=2)
    a, b = fig.axes
    for ax, data, label in ((a, img, "image error RMS [px]"), (b, frc, "force error RMS [N]")):
        d = data[ok & np.isfinite(data)]
        if d.size:
            ax.hist(d, bins=min(40, max(5, d.size // 5)), color="C0", alpha=0.8)
        else:
            no_data(ax, "completed run")
        ax.set_xlabel(label)
        ax.set_ylabel("runs")
    path = out / "distributions.png"
    save_atomic(fig, path, dpi)
    written.append(path)
    # outcomes
    counts: dict[str, int] = {}
    for r in rows:
        counts[str(r.get("status"))] = counts.get(str(r.get("status")), 0) + 1
    fig = new_figure(f"failure rate {1 - ok.mean():.1%}")
    (ax,) = fig.axes
    names = sorted(counts, key=lambda k: (k != "completed", k))
    ax.bar(range(len(names)), [counts[k] for k in names], color="C1")
    ax.set_xticks(range(len(names)), names, rotation=20, ha="right")
    ax.set_ylabel("runs")
    path = out / "outcomes.png"
    save_atomic(fig, path, dpi)
    written.append(path)
    # error against each varied key
    for key in varied:
        xv = _numeric(rows, key)
        if not np.any(np.isfinite(xv)):
            continue
        fig = new_figure(None, nrows=2, sharex=True)
        top, bottom = fig.axes
        for ax, data, label in ((top, img, "image error RMS [px]"), (bottom, frc, "force RMS [N]")):
            ax.plot(xv[ok], data[ok], "o", markersize=3, alpha=0.6, label="completed")
            bad = ~ok & np.isfinite(xv)
            if bad.any():
                top_y = np.nanmax(data[ok]) if np.any(ok & np.isfinite(data)) else 1.0
                ax.plot(xv[bad], np.full(bad.sum(), top_y), "x", color="C3", label="failed")
            finish(ax, None, label)
        bottom.set_xlabel(key)
        path = out / f"vs_{key.replace('.', '_')}.png"
        save_atomic(fig, path, dpi)
        written.append(path)
    return written
