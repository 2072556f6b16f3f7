"""The figure of ``visforce compare``: every controller's run, one panel per quantity.

The paper's law (``cheah2010``) is drawn last, thick and black; the others thin, in fixed
colours. Every axis takes its y-limits from ``t >= 0.1 s`` (the start-up transient of
``lambda_0 = 0`` is shaded, not hidden), and the legend sits outside the axes.
"""

from __future__ import annotations

import os
import pathlib
from collections.abc import Mapping
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from visforce.analysis.plots._common import (
    DEFAULT_DT,
    STARTUP_S,
    T_LABEL,
    late_limits,
    new_figure,
    plot_line,
    save_atomic,
    scalar_series,
    series,
)

#: The controller drawn last and thick.
PAPER_LAW = "cheah2010"

#: Moving-average window (s) of the force, lambda and torque panels (noise of 1 kHz samples).
SMOOTH_S = 0.05


def smooth(y: np.ndarray, window: int) -> np.ndarray:
    """Centred moving average of ``y`` over ``window`` samples (shorter at the ends).

    Parameters
    ----------
    y : (N,) array
    window : int, samples (``<= 1``: ``y`` unchanged)

    Returns
    -------
    (N,) array; a NaN spreads over the window it falls in.
    """
    y = np.asarray(y, dtype=float)
    if window <= 1 or y.size < 2:
        return y
    window = min(window, y.size)
    kernel = np.ones(window)
    num = np.convolve(y, kernel, mode="same")
    den = np.convolve(np.ones(y.size), kernel, mode="same")
    return num / den


def _quantities(log: Mapping[str, Any]) -> dict[str, np.ndarray] | None:
    """The per-sample quantities of one run, or ``None`` if its log lacks any of them."""
    t = scalar_series(log, "t")
    x, xd = series(log, "x"), series(log, "x_d")
    lam, lam_d = scalar_series(log, "lam"), scalar_series(log, "lam_d")
    tau = series(log, "tau")
    if any(a is None for a in (t, x, xd, lam, lam_d, tau)) or t is None or t.size == 0:
        return None
    n = min(a.shape[0] for a in (t, x, xd, lam, lam_d, tau))  # type: ignore[union-attr]
    t = t[:n]
    dt = float(np.median(np.diff(t))) if n > 1 else DEFAULT_DT
    w = max(1, round(SMOOTH_S / dt)) if dt > 0 else 1
    return {
        "t": t,
        "image": np.linalg.norm(x[:n, :2] - xd[:n, :2], axis=1),  # type: ignore[index]
        "force": np.sqrt(smooth((lam[:n] - lam_d[:n]) ** 2, w)),  # type: ignore[index]
        "lam": smooth(lam[:n], w),  # type: ignore[index]
        "lam_d": lam_d[:n],  # type: ignore[index]
        "torque": smooth(np.linalg.norm(tau[:n], axis=1), w),  # type: ignore[index]
    }


# (quantity, title, y label, log axis)
_PANELS: tuple[tuple[str, str, str, bool], ...] = (
    ("image", r"image error $|x - x_d|$ (true)", "image error [px]", True),
    (
        "force",
        rf"force error $|\lambda - \lambda_d|$, {SMOOTH_S * 1e3:g} ms moving RMS",
        "force error [N]",
        True,
    ),  # fmt: skip
    (
        "lam",
        rf"contact force $\lambda$, {SMOOTH_S * 1e3:g} ms moving average",
        "force [N]",
        False,
    ),  # fmt: skip
    ("torque", rf"torque $|\tau|$, {SMOOTH_S * 1e3:g} ms moving average", "torque [N m]", False),
)


def _draw_order(names: list[str]) -> list[str]:
    """The paper's law last, so that it is drawn on top."""
    return [n for n in names if n != PAPER_LAW] + [n for n in names if n == PAPER_LAW]


def fig_compare(logs: Mapping[str, Mapping[str, Any]], title: str | None = None) -> Figure:
    """Overlay of several runs of one scenario, one panel per quantity.

    Parameters
    ----------
    logs : mapping of controller name -> log
        Each log with ``t`` (s), ``x`` and ``x_d`` (px, ``(N, 2)``), ``lam`` and ``lam_d``
        (N, ``(N,)``) and ``tau`` (N m, ``(N, n)``): the true signals. A log missing any of
        them is left out.
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        A 2 x 2 grid against time (s): the image error norm (px, log axis), the force error as
        a 50 ms moving RMS (N, log axis), lambda as a 50 ms moving average with lambda_d dotted
        (N) and the torque norm as a 50 ms moving average (N m). y-limits come from
        ``t >= 0.1 s``, the start-up window is shaded, the legend is outside the axes, and
        ``cheah2010`` is drawn last, black and thick.
    """
    fig = new_figure(title, 2, 2, figsize=(11.0, 7.0), sharex=True)
    axes: list[Axes] = list(fig.axes)
    names = list(logs)
    colours = {n: f"C{i}" for i, n in enumerate(n for n in names if n != PAPER_LAW)}
    data = {n: q for n in names if (q := _quantities(logs[n])) is not None}
    handles: list[Any] = []
    for name in _draw_order([n for n in names if n in data]):
        q = data[name]
        paper = name == PAPER_LAW
        kw = {"color": "k", "linewidth": 2.2, "zorder": 10} if paper else {
            "color": colours[name], "linewidth": 0.9, "alpha": 0.85, "zorder": 3}  # fmt: skip
        for ax, (key, _, _, log_axis) in zip(axes, _PANELS, strict=True):
            y = np.maximum(q[key], 1e-9) if log_axis else q[key]
            plot_line(ax, q["t"], y, label=name, **kw)
        line = Line2D([], [], label=name, **{k: v for k, v in kw.items() if k != "zorder"})
        handles.insert(0 if paper else len(handles), line)  # the paper's law first
    ref = data.get(PAPER_LAW) or next(iter(data.values()), None)
    if ref is not None:
        plot_line(axes[2], ref["t"], ref["lam_d"], color="0.4", linestyle=":", linewidth=1.4,
                     zorder=11)  # fmt: skip
        handles.append(Line2D([], [], color="0.4", linestyle=":", linewidth=1.4,
                              label=r"$\lambda_d$"))  # fmt: skip
    t_end = max((float(q["t"][-1]) for q in data.values()), default=0.0)
    clipped = False
    for ax, (key, ttl, ylabel, log_axis) in zip(axes, _PANELS, strict=True):
        if log_axis:
            ax.set_yscale("log")
        ax.set_title(ttl, fontsize="medium")
        ax.set_ylabel(ylabel)
        pairs = [(q["t"], q[key]) for q in data.values()]
        if key == "lam" and ref is not None:
            pairs.append((ref["t"], ref["lam_d"]))
        lims = [late_limits(t, [y], STARTUP_S, log=log_axis) for t, y in pairs]
        lims = [lim for lim in lims if lim is not None]
        if lims:
            ax.set_ylim(min(lo for lo, _ in lims), max(hi for _, hi in lims))
            ax.axvspan(0.0, STARTUP_S, color="0.85", alpha=0.7, zorder=0, linewidth=0)
            clipped = True
        if t_end > 0:
            ax.set_xlim(0.0, t_end)
    for ax in axes[2:]:
        ax.set_xlabel(T_LABEL)
    if clipped:
        handles.append(
            Patch(color="0.85", label=f"start-up, t < {STARTUP_S:g} s\n(not in y-limits)")
        )
    if not data:
        axes[0].text(0.5, 0.5, "no complete log", transform=axes[0].transAxes, ha="center",
                     color="0.5")  # fmt: skip
    if handles:
        fig.legend(handles=handles, loc="outside right upper", fontsize="small",
                   title="controller", title_fontsize="small")  # fmt: skip
    return fig


def save_compare_figure(
    logs: Mapping[str, Mapping[str, Any]], path: str | os.PathLike[str], dpi: int = 120
) -> pathlib.Path:
    """Write :func:`fig_compare` as a PNG (atomically) and return its path."""
    p = pathlib.Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    save_atomic(fig_compare(logs), p, dpi)
    return p
