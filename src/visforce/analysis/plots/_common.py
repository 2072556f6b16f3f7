"""Shared helpers of the figure modules: reading a log, building a figure, saving a PNG.

A *log* is any mapping (``dict`` or :class:`numpy.lib.npyio.NpzFile`) of named numpy arrays
with one row per control sample. Every key is optional: a missing or unreadable key skips the
curve that needs it instead of raising. NaN samples are drawn as gaps.
"""

from __future__ import annotations

import io
import pathlib
from collections.abc import Mapping
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

#: Default figure size (inches).
FIGSIZE: tuple[float, float] = (7.0, 5.0)

#: Control sample period (s), used only when the log carries no ``t``.
DEFAULT_DT: float = 1e-3

#: Start-up window (s) left out of the force axes' limits: ``lambda_0 = 0`` by design (the
#: force sensor reads the force of the previous torque), so the first samples jump by the whole
#: desired force. It matches the ``t >= 0.1 s`` of the summary's lambda range.
STARTUP_S: float = 0.1

#: PNG metadata: no "Software" entry (it names the matplotlib version), so that the same figure
#: gives the same bytes whoever draws it (``visforce run`` and a later ``visforce plot``).
PNG_METADATA: dict[str, Any] = {"Software": None}

T_LABEL = "t [s]"


def get(log: Mapping[str, Any], key: str) -> np.ndarray | None:
    """Return ``log[key]`` as a float array, or ``None`` if absent or not numeric."""
    try:
        value = log[key]
    except (KeyError, IndexError, TypeError, ValueError):
        return None
    if value is None:
        return None
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return None


def series(log: Mapping[str, Any], key: str) -> np.ndarray | None:
    """Return a per-sample signal as a 2-D array ``(N, k)``, or ``None`` if unavailable."""
    arr = get(log, key)
    if arr is None:
        return None
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    elif arr.ndim == 1:
        arr = arr[:, None]
    elif arr.ndim > 2:
        arr = arr.reshape(arr.shape[0], -1)
    return arr


def scalar_series(log: Mapping[str, Any], key: str) -> np.ndarray | None:
    """Return a per-sample scalar signal as a 1-D array ``(N,)``, or ``None``."""
    arr = series(log, key)
    if arr is None:
        return None
    return arr[:, 0]


def time_axis(log: Mapping[str, Any], n: int) -> np.ndarray:
    """Return the time axis (s) for ``n`` samples; falls back to ``k * 1 ms``."""
    t = get(log, "t")
    if t is not None:
        t = t.reshape(-1)
        if t.size >= n:
            return t[:n]
    return np.arange(n, dtype=float) * DEFAULT_DT


def aligned(
    log: Mapping[str, Any], *arrays: np.ndarray | None
) -> tuple[np.ndarray, list[np.ndarray]] | None:
    """Trim signals (and ``t``) to their common sample count.

    Returns ``(t, arrays)`` or ``None`` if any array is missing.
    """
    if any(a is None for a in arrays):
        return None
    present = [a for a in arrays if a is not None]
    n = min(a.shape[0] for a in present)
    t_log = get(log, "t")
    if t_log is not None and t_log.size > 0:
        n = min(n, t_log.reshape(-1).size)
    return time_axis(log, n), [a[:n] for a in present]


#: a line with more samples than this is drawn through its per-bucket minima and maxima
ENVELOPE_ABOVE = 50_000
ENVELOPE_BUCKETS = 10_000


def envelope(t: np.ndarray, y: np.ndarray, buckets: int = ENVELOPE_BUCKETS,
             above: int = ENVELOPE_ABOVE) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """The samples of a long line that keep its look: in each of ``buckets`` equal runs of
    samples, the smallest and the largest value, in time order (every spike stays visible).

    Lines of at most ``above`` samples (a 10 s run at 1 kHz has 10,000) come back unchanged, so
    the usual figures are drawn from every sample; a 600 s run's lines are drawn from 20,000
    points instead of 600,000, which matplotlib renders in seconds rather than minutes.

    Parameters
    ----------
    t : ndarray, shape (N,)
    y : ndarray, shape (N,)
        NaN samples are kept where a bucket holds nothing else.
    """
    n = t.size
    if n <= above or y.ndim != 1 or y.size != n:
        return t, y
    edges = np.linspace(0, n, buckets + 1).astype(np.int64)
    lo = np.where(np.isnan(y), np.inf, y)
    hi = np.where(np.isnan(y), -np.inf, y)
    starts = edges[:-1]
    i_min = np.array([a + int(np.argmin(lo[a:b])) for a, b in zip(starts, edges[1:], strict=True)])
    i_max = np.array([a + int(np.argmax(hi[a:b])) for a, b in zip(starts, edges[1:], strict=True)])
    idx = np.unique(np.concatenate([i_min, i_max, [0, n - 1]]))
    return t[idx], y[idx]


def plot_line(ax: Axes, t: np.ndarray, y: np.ndarray, *args: Any, **kw: Any) -> Any:
    """``ax.plot(t, y, ...)`` through :func:`envelope` (long logs stay quick to draw)."""
    tt, yy = envelope(np.asarray(t), np.asarray(y))
    return ax.plot(tt, yy, *args, **kw)


def style(n: int) -> dict[str, Any]:
    """Line style keywords; a lone sample gets a marker so that it stays visible."""
    return {"marker": "o", "markersize": 4} if n == 1 else {}


def new_figure(
    title: str | None,
    nrows: int = 1,
    ncols: int = 1,
    figsize: tuple[float, float] = FIGSIZE,
    **kw: Any,
) -> Figure:
    """A constrained-layout figure with a grid of axes (grid lines on) and an optional title."""
    fig = Figure(figsize=figsize, layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False, **kw)
    for ax in axes.flat:
        ax.grid(True, alpha=0.4)
    if title:
        fig.suptitle(title)
    return fig


def no_data(ax: Axes, what: str) -> None:
    """Write a grey "no ... in log" note in the middle of an axis."""
    ax.text(
        0.5,
        0.5,
        f"no {what} in log",
        transform=ax.transAxes,
        ha="center",
        va="center",
        color="0.5",
    )


def finish(ax: Axes, xlabel: str | None, ylabel: str, **legend_kw: Any) -> None:
    """Label an axis and add a legend when it holds more than one labelled artist."""
    if xlabel:
        ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    handles, labels = ax.get_legend_handles_labels()
    if len(handles) > 1:
        legend_kw.setdefault("fontsize", "small")
        ax.legend(handles, labels, **legend_kw)


def late_limits(
    t: np.ndarray, ys: list[np.ndarray], t_from: float, pad: float = 0.08, log: bool = False
) -> tuple[float, float] | None:
    """y-limits covering every finite value of ``ys`` at ``t >= t_from``, padded.

    Parameters
    ----------
    t : (N,) s
    ys : list of (N,) or (N, k) arrays sampled at ``t``
    t_from : s, start of the part that sets the limits
    pad : fraction of the range added on each side (a decade fraction on a log axis)
    log : limits for a logarithmic axis (positive values only)

    Returns
    -------
    (low, high) or ``None`` when no finite value is left (or none before ``t_from``, so that
    nothing would be clipped).
    """
    late = t >= t_from
    if not late.any() or late.all():
        return None
    vals = [np.asarray(y)[late].ravel() for y in ys]
    v = np.concatenate(vals) if vals else np.empty(0)
    v = v[np.isfinite(v)]
    if log:
        v = v[v > 0]
    if v.size == 0:
        return None
    lo, hi = float(v.min()), float(v.max())
    if log:
        llo, lhi = np.log10(lo), np.log10(hi)
        span = max(lhi - llo, 0.5)
        return 10 ** (llo - pad * span), 10 ** (lhi + pad * span)
    span = hi - lo if hi > lo else max(abs(hi), 1e-9)
    return lo - pad * span, hi + pad * span


def png_bytes(fig: Figure, dpi: int) -> bytes:
    """Render a figure as PNG bytes (Agg; deterministic metadata)."""
    buf = io.BytesIO()
    fig.savefig(buf, dpi=dpi, format="png", metadata=PNG_METADATA)
    return buf.getvalue()


def save_atomic(fig: Figure, path: pathlib.Path, dpi: int) -> None:
    """Write ``fig`` as PNG to ``path`` atomically (``runlog.atomic_write_bytes``)."""
    from visforce.runlog import atomic_write_bytes  # noqa: PLC0415

    atomic_write_bytes(path, png_bytes(fig, dpi))


def scenario_values(scenario: Any) -> Mapping[str, Any] | None:
    """The nested values of a :class:`visforce.scenario.Scenario`, a plain mapping, or ``None``."""
    if scenario is None:
        return None
    if isinstance(scenario, Mapping):
        return scenario
    values = getattr(scenario, "values", None)
    return values if isinstance(values, Mapping) else None


def lookup(values: Mapping[str, Any] | None, dotted: str) -> Any:
    """``values[a][b]...`` for ``"a.b..."``, or ``None`` when any part is missing."""
    node: Any = values
    for part in dotted.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return None
        node = node[part]
    return node
