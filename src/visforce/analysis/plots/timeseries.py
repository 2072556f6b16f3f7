"""The paper's time-series figures (Figs. 4-6), the rotation angle and the Lyapunov function.

Every function takes a log (see :mod:`visforce.analysis.plots._common`) and returns a
:class:`matplotlib.figure.Figure` built without :mod:`matplotlib.pyplot`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from visforce.analysis.plots._common import (
    STARTUP_S,
    T_LABEL,
    aligned,
    finish,
    late_limits,
    new_figure,
    no_data,
    plot_line,
    scalar_series,
    series,
    style,
)

#: Rotation angle (deg) beyond which the image-to-Cartesian rotation estimate is hazardous.
HAZARD_BOUND_DEG: float = 85.0

#: The caveat drawn on the Lyapunov figure of a run with noise on.
NOISE_CAVEAT = "noise on: V and (46) are meaningful noise-free only"

#: A start-up transient is clipped when drawing it would stretch an axis by more than this.
_CLIP_FACTOR = 2.0

#: ``max V / min V`` above which the Lyapunov figure draws V itself on a log axis.
_LOG_SPAN = 1e3


def _plot_xy_error(
    ax: Axes, log: Mapping[str, Any], key: str, ref_key: str, what: str, unit: str, sym: str
) -> None:
    pair = aligned(log, series(log, key), series(log, ref_key))
    if pair is None:
        no_data(ax, f"{key}/{ref_key}")
    else:
        t, (val, ref) = pair
        err = val - ref
        for k, name in enumerate(("x", "y")[: err.shape[1]]):
            plot_line(ax, t, err[:, k], label=name, **style(t.size))
    ax.axhline(0.0, color="k", linewidth=0.6, alpha=0.5)
    ax.set_title(f"{what} error {sym}", fontsize="medium")
    finish(ax, None, f"{what} error [{unit}]")


def fig_image_errors(log: Mapping[str, Any], title: str | None = None) -> Figure:
    """Image-space tracking errors (paper Fig. 4).

    Parameters
    ----------
    log : Mapping[str, numpy.ndarray]
        Simulation log. Uses ``t`` (s), the true image position ``x`` and its desired value
        ``x_d`` (px, shape ``(N, 2)``), and the true image velocity ``xdot`` and desired
        velocity ``xdot_d`` (px/s, shape ``(N, 2)``).
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        Two stacked axes: top, position error ``x - x_d`` (px) of both image coordinates
        against time (s); bottom, velocity error ``xdot - xdot_d`` (px/s).
    """
    fig = new_figure(title, 2, 1, sharex=True)
    top, bottom = fig.axes
    _plot_xy_error(top, log, "x", "x_d", "position", "px", r"$x - x_d$")
    _plot_xy_error(bottom, log, "xdot", "xdot_d", "velocity", "px/s", r"$\dot{x} - \dot{x}_d$")
    bottom.set_xlabel(T_LABEL)
    return fig


def _clip_startup(
    ax: Axes,
    t: np.ndarray,
    ys: list[np.ndarray],
    startup: float,
    always: list[np.ndarray] = (),  # type: ignore[assignment]
) -> str | None:
    """Set ``ax``'s y-limits from ``ys`` at ``t >= startup`` and shade the start-up window.

    Clips only a transient that would stretch the axis to more than :data:`_CLIP_FACTOR` times
    the span of the later samples.

    ``always`` are signals kept whole within the limits (e.g. the smooth desired force).

    Leaves 30 % head room for the label and the legend. Returns the label drawn in the
    shaded span (``"start-up transient, clipped: min ... N"``), or ``None`` when nothing
    before ``startup`` falls outside the limits (then nothing is clipped or shaded).
    """
    lim = late_limits(t, ys, startup)
    if lim is None:
        return None
    lo, hi = lim
    kept = np.concatenate([np.ravel(a) for a in always]) if len(always) else np.empty(0)
    kept = kept[np.isfinite(kept)]
    if kept.size:
        lo, hi = min(lo, float(kept.min())), max(hi, float(kept.max()))
    hi_room = hi + 0.3 * (hi - lo)
    early = t < startup
    v = np.concatenate([np.asarray(y)[early].ravel() for y in ys])
    v = v[np.isfinite(v)]
    if v.size == 0 or (v.min() >= lo and v.max() <= hi_room):
        return None
    if max(hi_room, v.max()) - min(lo, v.min()) <= _CLIP_FACTOR * (hi_room - lo):
        return None  # a mild start (e.g. a smooth convergence) is drawn whole
    parts = []
    if v.min() < lo:
        parts.append(f"min {v.min():.1f} N")
    if v.max() > hi_room:
        parts.append(f"max {v.max():.1f} N")
    label = f"start-up transient, clipped: {', '.join(parts)} (t < {startup:g} s, shaded)"
    ax.set_ylim(lo, hi_room)
    ax.axvspan(0.0, startup, color="0.8", alpha=0.6, zorder=0, linewidth=0)
    ax.text(
        0.01,
        0.96,
        label,
        transform=ax.transAxes,
        ha="left",
        va="top",
        fontsize="small",
        color="0.2",
        bbox={"boxstyle": "round,pad=0.25", "facecolor": "white", "alpha": 0.9,
              "edgecolor": "0.6"},
    )  # fmt: skip
    return label


def fig_force_error(
    log: Mapping[str, Any], title: str | None = None, *, startup: float = STARTUP_S
) -> Figure:
    """Contact force tracking (paper Fig. 5), its start-up transient clipped and marked.

    The force sensor reads the force of the previous torque, so ``lam_0 = 0`` and the first
    samples jump by the whole desired force (about -15 N in ``planar``); drawn to scale, that
    spike flattens the steady error (0.04-0.2 N). Each axis therefore takes its y-limits from
    ``t >= startup`` and shades ``[0, startup]`` with a note naming the clipped extremes.

    Parameters
    ----------
    log : Mapping[str, numpy.ndarray]
        Simulation log. Uses ``t`` (s), the true contact force ``lam`` and the desired force
        ``lam_d`` (N, shape ``(N,)``).
    title : str, optional
        Figure title.
    startup : float, s
        Length of the start-up window left out of the y-limits (default 0.1 s). Nothing is
        clipped when the log ends before it or the window stays within the later range.

    Returns
    -------
    matplotlib.figure.Figure
        Two stacked axes: top, force error ``lam - lam_d`` (N) against time (s); bottom,
        ``lam`` and ``lam_d`` themselves (N).
    """
    fig = new_figure(title, 2, 1, sharex=True)
    top, bottom = fig.axes
    lam = scalar_series(log, "lam")
    lam_d = scalar_series(log, "lam_d")

    pair = aligned(log, lam, lam_d)
    if pair is None:
        no_data(top, "lam/lam_d")
    else:
        t, (a, b) = pair
        plot_line(top, t, a - b, color="C3", label=r"$\lambda - \lambda_d$", **style(t.size))
        _clip_startup(top, t, [a - b], startup)
    top.axhline(0.0, color="k", linewidth=0.6, alpha=0.5)
    top.set_title(r"force error $\lambda - \lambda_d$", fontsize="medium")
    finish(top, None, "force error [N]")

    drawn: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for key, sig, label, kw in (
        ("lam", lam, r"$\lambda$ (true)", {"color": "C0"}),
        ("lam_d", lam_d, r"$\lambda_d$ (desired)", {"color": "k", "linestyle": ":"}),
    ):
        sub = aligned(log, sig)
        if sub is None:
            continue
        t, (y,) = sub
        plot_line(bottom, t, y, label=label, **kw, **style(t.size))
        drawn[key] = (t, y)
    if not drawn:
        no_data(bottom, "lam/lam_d")
    elif "lam" in drawn:  # the desired force is smooth: it stays whole within the limits
        t, y = drawn["lam"]
        kept = [d[1] for k, d in drawn.items() if k != "lam"]
        if _clip_startup(bottom, t, [y], startup, always=kept) is None:
            lo, hi = bottom.get_ylim()
            bottom.set_ylim(lo, hi + 0.25 * (hi - lo))  # head room for the legend
    bottom.set_title("contact force", fontsize="medium")
    finish(bottom, T_LABEL, "force [N]", loc="upper right", ncol=2)
    return fig


def fig_control_inputs(log: Mapping[str, Any], title: str | None = None) -> Figure:
    """Joint torques (paper Fig. 6).

    Parameters
    ----------
    log : Mapping[str, numpy.ndarray]
        Simulation log. Uses ``t`` (s) and the joint torques ``tau`` (N m, shape ``(N, n)``).
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        One axis with each joint torque ``tau_i`` (N m) against time (s).
    """
    fig = new_figure(title)
    (ax,) = fig.axes
    pair = aligned(log, series(log, "tau"))
    if pair is None:
        no_data(ax, "tau")
    else:
        t, (tau,) = pair
        for k in range(tau.shape[1]):
            plot_line(ax, t, tau[:, k], label=rf"$\tau_{{{k + 1}}}$", **style(t.size))
    ax.set_title("control inputs", fontsize="medium")
    finish(ax, T_LABEL, "joint torque [N m]")
    return fig


def fig_rotation(log: Mapping[str, Any], title: str | None = None) -> Figure:
    """Rotation-matrix angle against the hazard bound.

    Parameters
    ----------
    log : Mapping[str, numpy.ndarray]
        Simulation log. Uses ``t`` (s) and ``R_angle`` (rad, shape ``(N,)``): the signed angle
        from ``d_hat`` to ``R d_hat``.
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        One axis with the angle in degrees against time (s), and dashed horizontal lines at
        +/- 85 deg marking the hazard bound.
    """
    fig = new_figure(title)
    (ax,) = fig.axes
    pair = aligned(log, scalar_series(log, "R_angle"))
    if pair is None:
        no_data(ax, "R_angle")
    else:
        t, (ang,) = pair
        plot_line(ax, t, np.degrees(ang), color="C0", label="rotation angle", **style(t.size))
    for sign in (1.0, -1.0):
        ax.axhline(
            sign * HAZARD_BOUND_DEG,
            color="C3",
            linestyle="--",
            linewidth=1.0,
            label=rf"hazard bound $\pm{HAZARD_BOUND_DEG:g}^\circ$" if sign > 0 else "_nolegend_",
        )
    ax.set_title(r"angle from $\hat d$ to $R\hat d$", fontsize="medium")
    finish(ax, T_LABEL, "rotation angle [deg]")
    return fig


def fig_lyapunov(
    log: Mapping[str, Any], title: str | None = None, *, noise: bool | None = None
) -> Figure | None:
    """Lyapunov function history (eq. 40), beside the integral of its rate bound (46).

    ``V`` is large and nearly constant in the paper's runs (about 1.49e7, falling by 0.5 in
    10 s), so it is drawn as ``V - V(0)`` with a plain, offset-free axis; where ``V`` is
    positive and spans more than three decades (e.g. exact estimates) it is drawn itself on a
    logarithmic axis. Where ``V_rhs`` is finite, ``integral_0^t RHS(46) dt`` (trapezoids) is
    drawn dashed on the same axis: noise-free, the two curves coincide.

    Parameters
    ----------
    log : Mapping[str, numpy.ndarray]
        Simulation log. Uses ``t`` (s), ``V`` (shape ``(N,)``, energy-like units) and
        optionally ``V_rhs`` (the right-hand side of (46), units of V per second).
    title : str, optional
        Figure title.
    noise : bool, optional
        Whether the run had sensor noise on (``noise.enabled``). When true, the axes carry the
        caveat :data:`NOISE_CAVEAT`: V and (46) use the true parameters and the noise-free
        analysis, so with noise on they are a guide only.

    Returns
    -------
    matplotlib.figure.Figure or None
        One axis against time (s); ``None`` when ``V`` is missing, empty or all NaN.
    """
    pair = aligned(log, scalar_series(log, "V"))
    if pair is None:
        return None
    t, (v,) = pair
    ok = np.isfinite(v)
    if not ok.any():
        return None
    fig = new_figure(title)
    (ax,) = fig.axes
    finite = v[ok]
    v0 = float(finite[0])
    use_log = bool(np.all(finite > 0.0) and finite.max() > _LOG_SPAN * finite.min())
    if use_log:
        plot_line(ax, t, v, color="C0", label="V", **style(t.size))
        ax.set_yscale("log")
        ax.grid(True, which="minor", alpha=0.15)
        ylabel = "V [energy units]"
    else:
        plot_line(ax, t, v - v0, color="C0", label="V - V(0)", **style(t.size))
        ax.ticklabel_format(axis="y", style="sci", scilimits=(-3, 4), useOffset=False)
        ylabel = "V - V(0) [energy units]"
    rhs = scalar_series(log, "V_rhs")
    if rhs is not None and rhs.shape[0] >= t.size and t.size > 1:
        r = rhs[: t.size]
        good = np.isfinite(r)
        if good.sum() > 1 and np.all(good[np.argmax(good) :]):
            i0 = int(np.argmax(good))  # integrate from the first finite sample
            steps = 0.5 * (r[i0 + 1 :] + r[i0:-1]) * np.diff(t[i0:])
            integral = np.concatenate([[0.0], np.cumsum(steps)])
            base = v[i0] if use_log else v[i0] - v0
            plot_line(ax, t[i0:], base + integral, color="C1", linestyle="--", linewidth=1.2,
                    label=r"$\int_0^t$ right side of (46) $dt$")  # fmt: skip
    ax.set_title(f"Lyapunov function (40), V(0) = {v0:.6g}", fontsize="medium")
    if noise:
        ax.text(
            0.98,
            0.96,
            NOISE_CAVEAT,
            transform=ax.transAxes,
            ha="right",
            va="top",
            fontsize="small",
            color="C3",
            bbox={"boxstyle": "round,pad=0.3", "facecolor": "#fff4e0", "edgecolor": "C3"},
        )
    finish(ax, T_LABEL, ylabel, loc="lower left")
    return fig
