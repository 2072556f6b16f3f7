"""Figures for a simulation log of the adaptive vision/force controller.

The figures follow Cheah, Hou, Zhao & Slotine (2010): Fig. 4 (image position and velocity
errors), Fig. 5 (contact force error) and Fig. 6 (joint torques), plus figures for the
parameter estimates, the rotation-matrix angle and the Lyapunov function.

A *log* is any mapping (``dict`` or :class:`numpy.lib.npyio.NpzFile`) of named numpy arrays
with one row per control sample. Every key is optional: a missing or unreadable key skips the
curve that needs it instead of raising. NaN samples are drawn as gaps.

All figures are built on :class:`matplotlib.figure.Figure` directly (Agg rendering on save),
never through :mod:`matplotlib.pyplot`, so no global state is touched and the functions are
safe to call from worker threads.
"""

from __future__ import annotations

import os
import pathlib
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

__all__ = [
    "HAZARD_BOUND_DEG",
    "fig_control_inputs",
    "fig_estimates",
    "fig_force_error",
    "fig_image_errors",
    "fig_lyapunov",
    "fig_rotation",
    "save_figures",
]

#: Rotation angle (deg) beyond which the image-to-Cartesian rotation estimate is hazardous.
HAZARD_BOUND_DEG: float = 85.0

#: Default figure size (inches).
FIGSIZE: tuple[float, float] = (7.0, 5.0)

#: Control sample period (s), used only when the log carries no ``t``.
_DEFAULT_DT: float = 1e-3

_T_LABEL = "t [s]"

# (log key, true-value key, subscript, name) for each parameter group of ``fig_estimates``.
_ESTIMATE_GROUPS: tuple[tuple[str, str, str, str], ...] = (
    ("theta_d_hat", "theta_d_true", "d", "dynamics, Y_d"),
    ("theta_f_hat", "theta_f_true", "f", "link lengths in J_m, Y_f"),
    ("theta_md_hat", "theta_md_true", "md", "normal error, Y_md"),
    ("theta_ki_hat", "theta_ki_true", "ki", "image kinematics, Y_ki"),
)


# --------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------


def _get(log: Mapping[str, Any], key: str) -> np.ndarray | None:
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


def _series(log: Mapping[str, Any], key: str) -> np.ndarray | None:
    """Return a per-sample signal as a 2-D array ``(N, k)``, or ``None`` if unavailable."""
    arr = _get(log, key)
    if arr is None:
        return None
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    elif arr.ndim == 1:
        arr = arr[:, None]
    elif arr.ndim > 2:
        arr = arr.reshape(arr.shape[0], -1)
    return arr


def _scalar_series(log: Mapping[str, Any], key: str) -> np.ndarray | None:
    """Return a per-sample scalar signal as a 1-D array ``(N,)``, or ``None``."""
    arr = _series(log, key)
    if arr is None:
        return None
    return arr[:, 0]


def _time(log: Mapping[str, Any], n: int) -> np.ndarray:
    """Return the time axis (s) for ``n`` samples; falls back to ``k * 1 ms``."""
    t = _get(log, "t")
    if t is not None:
        t = t.reshape(-1)
        if t.size >= n:
            return t[:n]
    return np.arange(n, dtype=float) * _DEFAULT_DT


def _aligned(
    log: Mapping[str, Any], *arrays: np.ndarray | None
) -> tuple[np.ndarray, list[np.ndarray]] | None:
    """Trim signals (and ``t``) to their common sample count.

    Returns ``(t, arrays)`` or ``None`` if any array is missing.
    """
    if any(a is None for a in arrays):
        return None
    present = [a for a in arrays if a is not None]
    n = min(a.shape[0] for a in present)
    t_log = _get(log, "t")
    if t_log is not None and t_log.size > 0:
        n = min(n, t_log.reshape(-1).size)
    return _time(log, n), [a[:n] for a in present]


def _style(n: int) -> dict[str, Any]:
    """Line style keywords; a lone sample gets a marker so that it stays visible."""
    return {"marker": "o", "markersize": 4} if n == 1 else {}


def _new_figure(title: str | None, nrows: int = 1, ncols: int = 1, **kw: Any) -> Figure:
    fig = Figure(figsize=FIGSIZE, layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False, **kw)
    for ax in axes.flat:
        ax.grid(True, alpha=0.4)
    if title:
        fig.suptitle(title)
    return fig


def _axes(fig: Figure) -> list[Axes]:
    return list(fig.axes)


def _no_data(ax: Axes, what: str) -> None:
    ax.text(
        0.5,
        0.5,
        f"no {what} in log",
        transform=ax.transAxes,
        ha="center",
        va="center",
        color="0.5",
    )


def _finish(ax: Axes, xlabel: str | None, ylabel: str, **legend_kw: Any) -> None:
    """Label an axis and add a legend when it holds more than one labelled artist."""
    if xlabel:
        ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    handles, labels = ax.get_legend_handles_labels()
    if len(handles) > 1:
        legend_kw.setdefault("fontsize", "small")
        ax.legend(handles, labels, **legend_kw)


def _plot_xy_error(
    ax: Axes, log: Mapping[str, Any], key: str, ref_key: str, what: str, unit: str, sym: str
) -> None:
    aligned = _aligned(log, _series(log, key), _series(log, ref_key))
    if aligned is None:
        _no_data(ax, f"{key}/{ref_key}")
    else:
        t, (val, ref) = aligned
        err = val - ref
        for k, name in enumerate(("x", "y")[: err.shape[1]]):
            ax.plot(t, err[:, k], label=name, **_style(t.size))
    ax.axhline(0.0, color="k", linewidth=0.6, alpha=0.5)
    ax.set_title(f"{what} error {sym}", fontsize="medium")
    _finish(ax, None, f"{what} error [{unit}]")


# --------------------------------------------------------------------------------------------
# figures
# --------------------------------------------------------------------------------------------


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
    fig = _new_figure(title, 2, 1, sharex=True)
    top, bottom = _axes(fig)
    _plot_xy_error(top, log, "x", "x_d", "position", "px", r"$x - x_d$")
    _plot_xy_error(bottom, log, "xdot", "xdot_d", "velocity", "px/s", r"$\dot{x} - \dot{x}_d$")
    bottom.set_xlabel(_T_LABEL)
    return fig


def fig_force_error(log: Mapping[str, Any], title: str | None = None) -> Figure:
    """Contact force tracking (paper Fig. 5).

    Parameters
    ----------
    log : Mapping[str, numpy.ndarray]
        Simulation log. Uses ``t`` (s), the true contact force ``lam`` and the desired force
        ``lam_d`` (N, shape ``(N,)``).
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        Two stacked axes: top, force error ``lam - lam_d`` (N) against time (s); bottom,
        ``lam`` and ``lam_d`` themselves (N).
    """
    fig = _new_figure(title, 2, 1, sharex=True)
    top, bottom = _axes(fig)
    lam = _scalar_series(log, "lam")
    lam_d = _scalar_series(log, "lam_d")

    aligned = _aligned(log, lam, lam_d)
    if aligned is None:
        _no_data(top, "lam/lam_d")
    else:
        t, (a, b) = aligned
        top.plot(t, a - b, color="C3", label=r"$\lambda - \lambda_d$", **_style(t.size))
    top.axhline(0.0, color="k", linewidth=0.6, alpha=0.5)
    top.set_title(r"force error $\lambda - \lambda_d$", fontsize="medium")
    _finish(top, None, "force error [N]")

    drawn = False
    for sig, label, kw in (
        (lam, r"$\lambda$ (true)", {"color": "C0"}),
        (lam_d, r"$\lambda_d$ (desired)", {"color": "k", "linestyle": ":"}),
    ):
        sub = _aligned(log, sig)
        if sub is None:
            continue
        t, (y,) = sub
        bottom.plot(t, y, label=label, **kw, **_style(t.size))
        drawn = True
    if not drawn:
        _no_data(bottom, "lam/lam_d")
    bottom.set_title("contact force", fontsize="medium")
    _finish(bottom, _T_LABEL, "force [N]")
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
    fig = _new_figure(title)
    (ax,) = _axes(fig)
    aligned = _aligned(log, _series(log, "tau"))
    if aligned is None:
        _no_data(ax, "tau")
    else:
        t, (tau,) = aligned
        for k in range(tau.shape[1]):
            ax.plot(t, tau[:, k], label=rf"$\tau_{{{k + 1}}}$", **_style(t.size))
    ax.set_title("control inputs", fontsize="medium")
    _finish(ax, _T_LABEL, "joint torque [N m]")
    return fig


def fig_estimates(log: Mapping[str, Any], title: str | None = None) -> Figure:
    """Adaptive parameter estimates against their true values.

    Parameters
    ----------
    log : Mapping[str, numpy.ndarray]
        Simulation log. Uses ``t`` (s) and, for each parameter group ``g`` in ``d``
        (dynamics), ``f`` (link lengths in J_m), ``md`` (normal error) and ``ki``
        (image kinematics),
        the estimate history ``theta_g_hat`` (shape ``(N, m)``) and the true vector
        ``theta_g_true`` (shape ``(m,)``). Parameters are in the units of their regressors
        (mixed; shown as "[param units]"). A true component that is NaN (or a missing true
        vector) draws no truth line.
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        A 2 x 2 grid with one axis per group; each estimate component is a solid line, and its
        true value (when finite) a dashed horizontal line of the same colour.
    """
    fig = _new_figure(title, 2, 2, sharex=True)
    axes = _axes(fig)
    for ax, (key, true_key, sub, name) in zip(axes, _ESTIMATE_GROUPS, strict=True):
        aligned = _aligned(log, _series(log, key))
        truth = _get(log, true_key)
        truth = None if truth is None else truth.reshape(-1)
        any_truth = False
        if aligned is None:
            _no_data(ax, key)
        else:
            t, (est,) = aligned
            for k in range(est.shape[1]):
                many = est.shape[1] > 12  # e.g. RBF weights: lines without a legend entry each
                (line,) = ax.plot(
                    t,
                    est[:, k],
                    label="_nolegend_" if many else rf"$\hat\theta_{{{sub},{k + 1}}}$",
                    linewidth=1.2,
                    **_style(t.size),
                )
                if truth is not None and k < truth.size and np.isfinite(truth[k]):
                    ax.axhline(
                        truth[k],
                        color=line.get_color(),
                        linestyle="--",
                        linewidth=0.9,
                        alpha=0.8,
                        label="_nolegend_",
                    )
                    any_truth = True
        ax.set_title(rf"$\hat\theta_{{{sub}}}$ ({name})", fontsize="medium")
        if aligned is not None and aligned[1][0].shape[1] > 12:
            ax.set_title(
                rf"$\hat\theta_{{{sub}}}$ ({name}; {aligned[1][0].shape[1]} weights)",
                fontsize="medium",
            )
        handles, labels = ax.get_legend_handles_labels()
        if any_truth:
            handles.append(Line2D([], [], color="0.3", linestyle="--", linewidth=0.9))
            labels.append("true")
        ax.set_ylabel("estimate [param units]")
        if len(handles) > 1:
            ax.legend(
                handles,
                labels,
                fontsize="x-small",
                ncol=2 if len(handles) > 4 else 1,
                handlelength=1.5,
                labelspacing=0.2,
                columnspacing=0.8,
                borderpad=0.3,
            )
    for ax in axes[2:]:
        ax.set_xlabel(_T_LABEL)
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
    fig = _new_figure(title)
    (ax,) = _axes(fig)
    aligned = _aligned(log, _scalar_series(log, "R_angle"))
    if aligned is None:
        _no_data(ax, "R_angle")
    else:
        t, (ang,) = aligned
        ax.plot(t, np.degrees(ang), color="C0", label="rotation angle", **_style(t.size))
    for sign in (1.0, -1.0):
        ax.axhline(
            sign * HAZARD_BOUND_DEG,
            color="C3",
            linestyle="--",
            linewidth=1.0,
            label=rf"hazard bound $\pm{HAZARD_BOUND_DEG:g}^\circ$" if sign > 0 else "_nolegend_",
        )
    ax.set_title(r"angle from $\hat d$ to $R\hat d$", fontsize="medium")
    _finish(ax, _T_LABEL, "rotation angle [deg]")
    return fig


def fig_lyapunov(log: Mapping[str, Any], title: str | None = None) -> Figure | None:
    """Lyapunov function history.

    Parameters
    ----------
    log : Mapping[str, numpy.ndarray]
        Simulation log. Uses ``t`` (s) and ``V`` (shape ``(N,)``, energy-like units).
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure or None
        One axis with ``V`` against time (s), on a logarithmic y axis when every finite value
        is positive; ``None`` when ``V`` is missing, empty or all NaN.
    """
    aligned = _aligned(log, _scalar_series(log, "V"))
    if aligned is None:
        return None
    t, (v,) = aligned
    finite = v[np.isfinite(v)]
    if finite.size == 0:
        return None
    fig = _new_figure(title)
    (ax,) = _axes(fig)
    ax.plot(t, v, color="C0", label="V", **_style(t.size))
    if np.all(finite > 0.0):
        ax.set_yscale("log")
        ax.grid(True, which="minor", alpha=0.15)
    ax.set_title("Lyapunov function", fontsize="medium")
    _finish(ax, _T_LABEL, "V [energy units]")
    return fig


# --------------------------------------------------------------------------------------------
# saving
# --------------------------------------------------------------------------------------------

_FIGURES: Sequence[tuple[str, Any]] = (
    ("fig4_image_errors.png", fig_image_errors),
    ("fig5_force_error.png", fig_force_error),
    ("fig6_control_inputs.png", fig_control_inputs),
    ("estimates.png", fig_estimates),
    ("rotation.png", fig_rotation),
    ("lyapunov.png", fig_lyapunov),
)


def _save_atomic(fig: Figure, path: pathlib.Path, dpi: int) -> None:
    """Write ``fig`` as PNG to ``path`` atomically (``runlog.atomic_write_bytes``)."""
    import io

    from visforce.runlog import atomic_write_bytes  # noqa: PLC0415

    buf = io.BytesIO()
    fig.savefig(buf, dpi=dpi, format="png")
    atomic_write_bytes(path, buf.getvalue())


def save_figures(
    log: Mapping[str, Any],
    out_dir: str | os.PathLike[str],
    prefix: str = "",
    dpi: int = 120,
) -> list[pathlib.Path]:
    """Render every figure of a log and write them as PNG files.

    Parameters
    ----------
    log : Mapping[str, numpy.ndarray]
        Simulation log (see the module docstring and the individual ``fig_*`` functions).
    out_dir : str or os.PathLike
        Output directory; created (with parents) if needed.
    prefix : str, optional
        String prepended to each file name.
    dpi : int, optional
        Resolution (dots per inch) of the PNGs.

    Returns
    -------
    list of pathlib.Path
        Paths written, in order: ``fig4_image_errors.png``, ``fig5_force_error.png``,
        ``fig6_control_inputs.png``, ``estimates.png``, ``rotation.png`` and, when ``V`` is
        available, ``lyapunov.png``. Each file is written atomically.
    """
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[pathlib.Path] = []
    for name, make in _FIGURES:
        fig = make(log)
        if fig is None:
            continue
        path = out / f"{prefix}{name}"
        _save_atomic(fig, path, dpi)
        written.append(path)
    return written


def fig_compare(logs: Mapping[str, Mapping[str, Any]], title: str | None = None) -> Figure:
    """Overlay of several runs: image error norm (px, log scale) and force error (N) against t.

    Parameters
    ----------
    logs : mapping of controller name -> log (each with ``t``, ``x``, ``x_d``, ``lam``,
        ``lam_d``; true signals)
    """
    fig = _new_figure(title, nrows=2, sharex=True)
    top, bottom = _axes(fig)
    late_peak = 0.0
    for name, log in logs.items():
        t = _scalar_series(log, "t")
        x, xd = _series(log, "x"), _series(log, "x_d")
        lam, lam_d = _scalar_series(log, "lam"), _scalar_series(log, "lam_d")
        if t is None or x is None or xd is None or lam is None or lam_d is None or t.size == 0:
            continue
        e = np.hypot(*(x - xd).T)
        top.semilogy(t, np.maximum(e, 1e-6), label=name, linewidth=1.1)
        bottom.plot(t, lam - lam_d, label=name, linewidth=0.9)
        late = np.abs(lam - lam_d)[(t >= 0.1) & np.isfinite(lam)]
        if late.size:
            late_peak = max(late_peak, float(late.max()))
    top.set_title("image error |x - x_d| (true)", fontsize="medium")
    bottom.set_title(r"force error $\lambda - \lambda_d$ (true; y range of t >= 0.1 s)",
                     fontsize="medium")  # fmt: skip
    if 0.0 < late_peak < 1e6:  # the start-up transient (lambda_0 = 0) would flatten the rest
        bottom.set_ylim(-1.2 * late_peak, 1.2 * late_peak)
    _finish(top, None, "image error [px]", ncol=2)
    _finish(bottom, "t [s]", "force error [N]", ncol=2)
    return fig


def save_compare_figure(
    logs: Mapping[str, Mapping[str, Any]], path: str | os.PathLike[str], dpi: int = 120
) -> pathlib.Path:
    """Write :func:`fig_compare` as a PNG (atomically) and return its path."""
    p = pathlib.Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    _save_atomic(fig_compare(logs), p, dpi)
    return p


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
    fig = _new_figure(f"{ok.sum()} of {len(rows)} runs completed", nrows=1, ncols=2)
    a, b = _axes(fig)
    for ax, data, label in ((a, img, "image error RMS [px]"), (b, frc, "force error RMS [N]")):
        d = data[ok & np.isfinite(data)]
        if d.size:
            ax.hist(d, bins=min(40, max(5, d.size // 5)), color="C0", alpha=0.8)
        else:
            _no_data(ax, "completed run")
        ax.set_xlabel(label)
        ax.set_ylabel("runs")
    path = out / "distributions.png"
    _save_atomic(fig, path, dpi)
    written.append(path)
    # outcomes
    counts: dict[str, int] = {}
    for r in rows:
        counts[str(r.get("status"))] = counts.get(str(r.get("status")), 0) + 1
    fig = _new_figure(f"failure rate {1 - ok.mean():.1%}")
    (ax,) = _axes(fig)
    names = sorted(counts, key=lambda k: (k != "completed", k))
    ax.bar(range(len(names)), [counts[k] for k in names], color="C1")
    ax.set_xticks(range(len(names)), names, rotation=20, ha="right")
    ax.set_ylabel("runs")
    path = out / "outcomes.png"
    _save_atomic(fig, path, dpi)
    written.append(path)
    # error against each varied key
    for key in varied:
        xv = _numeric(rows, key)
        if not np.any(np.isfinite(xv)):
            continue
        fig = _new_figure(None, nrows=2, sharex=True)
        top, bottom = _axes(fig)
        for ax, data, label in ((top, img, "image error RMS [px]"), (bottom, frc, "force RMS [N]")):
            ax.plot(xv[ok], data[ok], "o", markersize=3, alpha=0.6, label="completed")
            bad = ~ok & np.isfinite(xv)
            if bad.any():
                top_y = np.nanmax(data[ok]) if np.any(ok & np.isfinite(data)) else 1.0
                ax.plot(xv[bad], np.full(bad.sum(), top_y), "x", color="C3", label="failed")
            _finish(ax, None, label)
        bottom.set_xlabel(key)
        path = out / f"vs_{key.replace('.', '_')}.png"
        _save_atomic(fig, path, dpi)
        written.append(path)
    return written
