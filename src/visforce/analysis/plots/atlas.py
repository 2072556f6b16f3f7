"""Figures of ``visforce atlas``: settling and failure maps over pairs of keys, and overviews.

Every axis of a varied key is its *factor* of the nominal value (1 = the scenario's value, marked
with a star), on a log axis for the log-uniform gains. A run's outcome (:mod:`visforce.atlas`):
settled (image settling time, s), completed but never settled, or stopped (status not
``completed``). Bins are equal in width on the key's axis (linear or log); a bin without runs is
left white.

- ``map_<key1>__<key2>.png`` (one per pair): four binned maps, each cell annotated: the median
  image settling time (never-settled runs count as later than any; a grey cell is a bin whose
  median run never settles), the failure fraction (not settled or stopped), the stopped fraction
  and the median image error RMS of the completed runs.
- ``overview.png``: per varied key (most influential first), against its factor: every run's
  settling time (never-settled and stopped runs on their own rows above the time axis) with the
  binned median, the image error RMS of the completed runs with its binned median, and the
  binned failure and stopped fractions.
"""

from __future__ import annotations

import math
import os
import pathlib
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import LogNorm
from matplotlib.patheffects import withStroke
from matplotlib.ticker import FixedLocator, NullLocator

from visforce.analysis.plots._common import new_figure, save_atomic

MAP_BINS = (3, 8)  # fewest, most bins per axis of a map (about 25 runs per cell in between)
CURVE_BINS = 8  # bins of a key's factor in the overviews


def _unit(key: str) -> str:
    try:
        from visforce.scenario_schema import SCHEMA  # noqa: PLC0415

        return SCHEMA[key].unit
    except (ImportError, KeyError, AttributeError):
        return ""


def _nominal_text(value: Any) -> str:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        return f"{float(arr):.4g}"
    if arr.ndim == 1 and arr.size <= 3:
        return "[" + ", ".join(f"{x:.4g}" for x in arr) + "]"
    return f"{arr.shape[0]}x{arr.shape[1]} matrix" if arr.ndim == 2 else "array"


def axis_label(v: Any) -> str:
    """``KEY factor (nominal VALUE UNIT)`` for a varied key (an :class:`~visforce.atlas.Scaled`)."""
    unit = _unit(v.key)
    return f"{v.key} factor (nominal {_nominal_text(v.nominal)}{' ' + unit if unit else ''})"


def edges(v: Any, n: int) -> np.ndarray:
    """``n + 1`` bin edges over the key's factor range (geometric for ``loguniform``)."""
    lo, hi = float(v.args[0]), float(v.args[1])
    return np.geomspace(lo, hi, n + 1) if v.kind == "loguniform" else np.linspace(lo, hi, n + 1)


def factor_axis(ax: Axes, v: Any, e: np.ndarray, which: str = "x") -> None:
    """The factor range of ``v`` on an axis: log for ``loguniform`` with plain tick labels."""
    axis = ax.xaxis if which == "x" else ax.yaxis
    (ax.set_xlim if which == "x" else ax.set_ylim)(e[0], e[-1])
    if v.kind != "loguniform":
        return
    (ax.set_xscale if which == "x" else ax.set_yscale)("log")
    ticks = [t for t in (0.1, 0.2, 0.32, 0.5, 1.0, 2.0, 3.2, 5.0, 10.0) if e[0] <= t * 1.01 and
             t <= e[-1] * 1.01]  # fmt: skip
    axis.set_major_locator(FixedLocator(ticks))
    axis.set_major_formatter(lambda t, _pos: f"{t:g}")
    axis.set_minor_locator(NullLocator())


def _centres(e: np.ndarray) -> np.ndarray:
    """Bin centres: geometric where the edges span more than a factor 5 (a log axis)."""
    if e[0] > 0 and e[-1] / e[0] > 5:
        return np.sqrt(e[:-1] * e[1:])
    return 0.5 * (e[:-1] + e[1:])


def _bin(f: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Bin index of each factor (-1 outside or NaN)."""
    i = np.searchsorted(e, f, side="right") - 1
    i[f == e[-1]] = len(e) - 2
    i[~np.isfinite(f) | (f < e[0]) | (f > e[-1])] = -1
    return i


def map_bins(runs: int) -> int:
    """Bins per axis of a map for ``runs`` runs: about 25 runs per cell, within MAP_BINS."""
    return int(min(max(round(math.sqrt(runs / 25.0)), MAP_BINS[0]), MAP_BINS[1]))


def _outcomes(rows: Sequence[Mapping[str, Any]]) -> tuple[np.ndarray, ...]:
    """(settling time s, NaN when never/stopped; completed; stopped; image RMS px) per row."""
    from visforce.atlas import SETTLING_KEY  # noqa: PLC0415

    def num(r: Mapping[str, Any], k: str) -> float:
        v = r.get(k)
        return float(v) if isinstance(v, int | float) else math.nan

    done = np.array([r.get("status") == "completed" for r in rows])
    ts = np.array([num(r, SETTLING_KEY) for r in rows])
    ts[~done] = math.nan
    rms = np.array([num(r, "image_error_rms_px") for r in rows])
    rms[~done] = math.nan
    return ts, done, ~done, rms


def _grid(ia: np.ndarray, ib: np.ndarray, n: int, fn: Any, *cols: np.ndarray) -> np.ndarray:
    """(n, n) array [b, a] of ``fn(*cols[in bin])`` (NaN for an empty bin)."""
    out = np.full((n, n), np.nan)
    for a in range(n):
        for b in range(n):
            sel = (ia == a) & (ib == b)
            if sel.any():
                out[b, a] = fn(*(c[sel] for c in cols))
    return out


def _median_settle(ts: np.ndarray) -> float:
    """The median with never-settled (NaN) as later than any: NaN when the median never settles."""
    t = np.where(np.isnan(ts), np.inf, ts)
    m = float(np.median(t))
    return m if math.isfinite(m) else math.nan


def _panel(ax: Axes, fig: Any, ea: np.ndarray, eb: np.ndarray, z: np.ndarray, count: np.ndarray,
           cmap: str, label: str, fmt: str, **kw: Any) -> None:  # fmt: skip
    """One binned map: grey where a bin has runs but no value, white where it has no run."""
    has = np.where(count > 0, 1.0, np.nan)
    ax.pcolormesh(ea, eb, np.ma.masked_invalid(has), cmap="Greys", vmin=0, vmax=4)
    mesh = ax.pcolormesh(ea, eb, np.ma.masked_invalid(z), cmap=cmap, **kw)
    fig.colorbar(mesh, ax=ax, label=label)
    n = len(ea) - 1
    if n <= 8:
        ca, cb = _centres(ea), _centres(eb)
        halo = [withStroke(linewidth=2.2, foreground="white")]
        for a in range(n):
            for b in range(n):
                if count[b, a] > 0:
                    txt = "never" if not np.isfinite(z[b, a]) else fmt.format(z[b, a])
                    ax.text(ca[a], cb[b], txt, ha="center", va="center", fontsize=7,
                            color="0.05", path_effects=halo)  # fmt: skip
    ax.plot([1.0], [1.0], marker="*", markersize=13, color="white", markeredgecolor="black",
            linestyle="none", label="nominal")  # fmt: skip
    ax.grid(False)


def fig_pair_map(rows: Sequence[Mapping[str, Any]], va: Any, vb: Any, name: str,
                 duration: float, band: Any = None) -> Any:  # fmt: skip
    """The four binned maps of one pair of varied keys (see the module docstring)."""
    ts, done, stopped, rms = _outcomes(rows)
    fa = np.array([va.factor(r.get(va.key)) for r in rows])
    fb = np.array([vb.factor(r.get(vb.key)) for r in rows])
    n = map_bins(len(rows))
    ea, eb = edges(va, n), edges(vb, n)
    ia, ib = _bin(fa, ea), _bin(fb, eb)
    ok = (ia >= 0) & (ib >= 0)
    ia, ib = np.where(ok, ia, -1), np.where(ok, ib, -1)
    count = _grid(ia, ib, n, len, ts)
    count = np.nan_to_num(count)
    fail = np.isnan(ts).astype(float)
    med = _grid(ia, ib, n, _median_settle, ts)
    frac_fail = 100.0 * _grid(ia, ib, n, np.mean, fail)
    frac_stop = 100.0 * _grid(ia, ib, n, np.mean, stopped.astype(float))
    rms_med = _grid(ia, ib, n, lambda x: np.nanmedian(x) if np.isfinite(x).any() else np.nan, rms)
    band_txt = f"{band:g} px" if isinstance(band, int | float) else "the band"
    fig = new_figure(f"{name}: {va.key} x {vb.key}  ({len(rows)} runs, {n} x {n} bins; "
                     "star = nominal)", nrows=2, ncols=2, figsize=(12.0, 9.0))  # fmt: skip
    (a1, a2), (a3, a4) = np.asarray(fig.axes).reshape(2, 2)
    _panel(a1, fig, ea, eb, med, count, "viridis", "median image settling time [s]", "{:.2g}",
           vmin=0.0, vmax=max(duration, 1e-9))  # fmt: skip
    a1.set_title(f"settling within {band_txt} (grey: median run never settles)", fontsize=10)
    _panel(a2, fig, ea, eb, frac_fail, count, "Reds", "failure [% of runs in bin]", "{:.0f}",
           vmin=0.0, vmax=100.0)  # fmt: skip
    a2.set_title("failure: not settled or stopped", fontsize=10)
    top = max(10.0, float(np.nanmax(frac_stop)) if np.isfinite(frac_stop).any() else 10.0)
    _panel(a3, fig, ea, eb, frac_stop, count, "Reds", "stopped [% of runs in bin]", "{:.0f}",
           vmin=0.0, vmax=top)  # fmt: skip
    a3.set_title("stopped early (diverged, surface pulls, ...)", fontsize=10)
    pos = rms_med[np.isfinite(rms_med) & (rms_med > 0)]
    norm = LogNorm(vmin=pos.min(), vmax=max(pos.max(), pos.min() * 1.01)) if pos.size else None
    _panel(a4, fig, ea, eb, rms_med, count, "magma_r", "median image error RMS [px]", "{:.2g}",
           norm=norm)  # fmt: skip
    a4.set_title("image error RMS, last half (completed runs)", fontsize=10)
    for ax in (a1, a2, a3, a4):
        factor_axis(ax, va, ea, "x")
        factor_axis(ax, vb, eb, "y")
        ax.set_xlabel(axis_label(va), fontsize=8.5)
        ax.set_ylabel(axis_label(vb), fontsize=8.5)
    return fig


def _curve(f: np.ndarray, y: np.ndarray, e: np.ndarray, fn: Any) -> tuple[np.ndarray, np.ndarray]:
    """Bin centres and ``fn`` of ``y`` per bin (NaN where a bin is empty)."""
    i = _bin(f, e)
    c = _centres(e)
    v = np.array([fn(y[i == k]) if np.any(i == k) else np.nan for k in range(len(e) - 1)])
    return c, v


def fig_overview(rows: Sequence[Mapping[str, Any]], varies: Sequence[Any], name: str,
                 duration: float, sens: Mapping[str, Any] | None = None) -> Any:  # fmt: skip
    """Per varied key, three stacked axes against its factor: the settling time (never-settled
    and stopped runs on their own rows), the image error RMS (completed runs) and the failure and
    stopped fractions, each with its binned median or fraction (see the module docstring)."""
    from matplotlib.figure import Figure  # noqa: PLC0415

    ts, done, stopped, rms = _outcomes(rows)
    y_never, y_stop = 1.1 * duration, 1.22 * duration
    y = np.where(np.isfinite(ts), ts, np.where(stopped, y_stop, y_never))
    fail = np.isnan(ts).astype(float)
    ncols = 4 if len(varies) > 6 else min(3, max(len(varies), 1))
    nrows = max(1, math.ceil(len(varies) / ncols))
    fig = Figure(figsize=(4.3 * ncols, 4.6 * nrows), layout="constrained")
    fig.suptitle(f"{name}: outcome against each uncertainty ({len(rows)} runs; most influential "
                 "first; dotted line: nominal)")  # fmt: skip
    cells = np.asarray(fig.subfigures(nrows, ncols, squeeze=False)).ravel()
    jitter = np.random.default_rng(0).uniform(-0.025, 0.025, len(rows)) * duration
    handles: list[Any] = []
    for k, sub in enumerate(cells):
        if k >= len(varies):
            continue
        v = varies[k]
        top, mid, bot = sub.subplots(3, 1, sharex=True, height_ratios=[1.3, 1.1, 0.9])
        f = np.array([v.factor(r.get(v.key)) for r in rows])
        e = edges(v, CURVE_BINS)
        settled = np.isfinite(ts)
        never = ~settled & ~stopped
        top.plot(f[settled], ts[settled], ".", ms=3, alpha=0.5, color="C0", label="settled")
        top.plot(f[never], y_never + jitter[never], ".", ms=2, alpha=0.2, color="0.5",
                 label="never settled")  # fmt: skip
        top.plot(f[stopped], np.full(stopped.sum(), y_stop), "x", ms=4, color="C3",
                 label="stopped")  # fmt: skip
        c, m = _curve(f, y, e, np.median)
        top.plot(c, m, "-o", color="k", ms=3, lw=1.5, label="binned median")
        top.set_ylim(-0.04 * duration, 1.3 * duration)
        ticks = [0.0, 0.5 * duration, duration]
        top.set_yticks([*ticks, y_never, y_stop], [f"{t:g}" for t in ticks] + ["never", "stop"])
        top.set_ylabel("settling [s]", fontsize=8)
        ok = np.isfinite(rms) & (rms > 0)
        mid.plot(f[ok], rms[ok], ".", ms=2.5, alpha=0.35, color="C2", label="image RMS")
        c, m = _curve(f[ok], rms[ok], e, np.median)
        mid.plot(c, m, "-o", color="k", ms=3, lw=1.5)
        if ok.any():
            mid.set_yscale("log")
        mid.set_ylabel("image RMS [px]", fontsize=8)
        c, pf = _curve(f, fail, e, np.mean)
        _, ps = _curve(f, stopped.astype(float), e, np.mean)
        bot.step(c, 100 * pf, where="mid", color="C3", lw=1.4, label="failure %")
        bot.step(c, 100 * ps, where="mid", color="C1", lw=1.4, ls="--", label="stopped %")
        bot.set_ylim(-4, 104)
        bot.set_ylabel("runs [%]", fontsize=8)
        for ax in (top, mid, bot):
            ax.grid(True, alpha=0.4)
            ax.axvline(1.0, color="0.3", lw=0.8, ls=":")
            ax.tick_params(labelsize=7.5)
        factor_axis(bot, v, e)
        bot.set_xlabel(axis_label(v), fontsize=7.5)
        infl = (sens or {}).get(v.key, {}).get("influence")
        top.set_title(v.key + (f"  (influence {infl:.3f})" if infl is not None else ""),
                      fontsize=9)  # fmt: skip
        if k == 0:
            handles = [*top.get_legend_handles_labels()[0], *bot.get_legend_handles_labels()[0]]
    if handles:
        fig.legend(handles, [h.get_label() for h in handles], loc="outside lower center",
                   ncols=len(handles), fontsize="small")  # fmt: skip
    return fig


def pair_file(a: str, b: str) -> str:
    """``map_<a>__<b>.png`` with the dots of the keys as underscores."""
    return f"map_{a.replace('.', '_')}__{b.replace('.', '_')}.png"


def save_atlas_figures(
    rows: Sequence[Mapping[str, Any]],
    varies: Sequence[Any],
    pairs: Sequence[tuple[str, str]],
    out_dir: str | os.PathLike[str],
    name: str,
    duration: float,
    sens: Mapping[str, Any] | None = None,
    band: Any = None,
    dpi: int = 110,
) -> list[pathlib.Path]:
    """Write the atlas figures: a map per pair and ``overview.png``.

    Parameters
    ----------
    rows : the sweep's rows (run order), with the varied keys' values
    varies : the varied keys (:class:`visforce.atlas.Scaled`), in the overviews' order unless
        ``sens`` ranks them (most influential first)
    pairs : (key1, key2) to map, each a varied key
    duration : s, the scheduled run length (the overview's time axis)
    sens : :func:`visforce.atlas.sensitivity` of the rows, optional
    band : px, the settling band (titles only)

    Returns
    -------
    list of pathlib.Path, the files written
    """
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    by_key = {v.key: v for v in varies}
    order = list(varies)
    if sens:
        order.sort(key=lambda v: -((sens.get(v.key) or {}).get("influence") or 0.0))
    written = []
    for a, b in pairs:
        path = out / pair_file(a, b)
        save_atomic(fig_pair_map(rows, by_key[a], by_key[b], name, duration, band), path, dpi)
        written.append(path)
    save_atomic(fig_overview(rows, order, name, duration, sens), out / "overview.png", dpi)
    written.append(out / "overview.png")
    return written
