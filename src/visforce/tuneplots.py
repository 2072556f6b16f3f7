"""Figures of ``visforce tune``: the objective against each parameter, and against the trial.

Both take the study's table rows (:func:`visforce.tunecmd.trial_rows`): feasible trials are blue
dots, infeasible ones (constraint violated, run stopped, objective unusable) red crosses, the
best feasible trial a black star. An infeasible trial whose objective is infinite is drawn at
the top edge of the axis (its value cannot be plotted), and the count of those is in the legend.
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from visforce.runlog import atomic_write_bytes


def _save(fig: Figure, path: Path, dpi: int) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, dpi=dpi, format="png", metadata={"Software": None})
    atomic_write_bytes(path, buf.getvalue())


def _values(rows: Sequence[Mapping[str, Any]], key: str) -> np.ndarray:
    out = []
    for r in rows:
        v = r.get(key)
        ok = isinstance(v, int | float) and not isinstance(v, bool)
        out.append(float(v) if ok else np.nan)
    return np.array(out, dtype=float)


def _y_top(y: np.ndarray) -> float:
    fin = y[np.isfinite(y)]
    if not fin.size:
        return 1.0
    lo, hi = float(fin.min()), float(fin.max())
    return hi + 0.05 * (hi - lo if hi > lo else abs(hi) or 1.0)


def _scatter(
    ax: Any, x: np.ndarray, y: np.ndarray, feas: np.ndarray, best: int | None, cap: float | None
) -> None:
    """Feasible dots, infeasible crosses (infinite ones on the top edge), the best a star, and
    a dotted line at ``cap``, the value given to runs whose error never settled."""
    top = _y_top(y)
    if cap is not None:
        ax.axhline(cap, color="0.5", ls=":", lw=1, label="never settled (= the duration)")
    ok = feas & np.isfinite(y)
    ax.plot(x[ok], y[ok], "o", color="C0", ms=4, alpha=0.75, label=f"feasible ({ok.sum()})")
    bad = ~feas & np.isfinite(y)
    if bad.any():
        ax.plot(x[bad], y[bad], "x", color="C3", ms=5, label=f"infeasible ({bad.sum()})")
    inf = ~np.isfinite(y) & ~np.isnan(x)
    if inf.any():
        ax.plot(x[inf], np.full(inf.sum(), top), "v", color="C3", ms=5, alpha=0.6,
                label=f"infeasible, no objective ({inf.sum()}, at the top)")  # fmt: skip
    if best is not None and math.isfinite(y[best]):
        ax.plot([x[best]], [y[best]], "*", color="k", ms=14, label="best feasible", zorder=5)


def save_tune_figures(
    rows: Sequence[Mapping[str, Any]],
    params: Sequence[Any],
    objective: str,
    out_dir: Path,
    best_number: int | None,
    direction: str = "minimize",
    dpi: int = 110,
) -> list[Path]:
    """Write ``objective_vs_<key with '.' -> '_'>.png`` per parameter and ``history.png``.

    Parameters
    ----------
    rows : table rows of the finished trials (``number``, the parameter keys, ``objective``,
        ``feasible``)
    params : the :class:`visforce.tune.Param` searched (a ``log`` one gets a log x axis, a
        ``choice`` one a categorical axis)
    objective : the summary key optimised (the y label)
    best_number : the trial number of the best feasible trial, or None
    direction : "minimize" or "maximize" (for the best-so-far line)

    Returns
    -------
    list of Path, the figures written.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = [r for r in rows if r.get("state") == "COMPLETE"]
    y = _values(rows, "objective")
    feas = np.array([bool(r.get("feasible")) for r in rows], dtype=bool)
    numbers = [int(r["number"]) for r in rows]
    best = numbers.index(best_number) if best_number in numbers else None
    capped = [float(r["objective"]) for r in rows if r.get("objective_capped")]
    cap = capped[0] if capped else None
    written = []
    for p in params:
        fig = Figure(figsize=(7.0, 4.5), layout="constrained")
        ax = fig.subplots()
        ax.grid(True, alpha=0.4)
        if p.kind == "choice":
            labels = [str(v) for v in p.args]
            texts = [str(r.get(p.key)) for r in rows]
            x = np.array([labels.index(t) if t in labels else np.nan for t in texts], dtype=float)
            ax.set_xticks(range(len(labels)), labels)
        else:
            x = _values(rows, p.key)
            if p.kind == "log":
                ax.set_xscale("log")
        _scatter(ax, x, y, feas, best, cap)
        ax.set_xlabel(p.key)
        ax.set_ylabel(objective)
        ax.set_title(f"{objective} against {p.key}  ({p.text})", fontsize="medium")
        if rows:
            ax.legend(fontsize="small")
        path = out_dir / f"objective_vs_{p.key.replace('.', '_')}.png"
        _save(fig, path, dpi)
        written.append(path)
    fig = Figure(figsize=(7.0, 4.5), layout="constrained")
    ax = fig.subplots()
    ax.grid(True, alpha=0.4)
    n = np.array(numbers, dtype=float)
    _scatter(ax, n, y, feas, best, cap)
    sign = -1.0 if direction == "maximize" else 1.0
    run_best, cur = [], math.inf
    for yi, fi in zip(y, feas, strict=True):
        if fi and math.isfinite(yi):
            cur = min(cur, sign * yi)
        run_best.append(sign * cur if math.isfinite(cur) else np.nan)
    if np.any(np.isfinite(run_best)):
        ax.step(n, run_best, where="post", color="k", lw=1.2, label="best feasible so far")
    ax.set_xlabel("trial")
    ax.set_ylabel(objective)
    ax.set_title(f"{objective} per trial", fontsize="medium")
    if rows:
        ax.legend(fontsize="small")
    path = out_dir / "history.png"
    _save(fig, path, dpi)
    written.append(path)
    return written
