"""The joints figure of a redundant arm: each joint angle against its range (``joints.png``).

For n > 2 joints the image and force tasks leave n - 2 degrees of self-motion free; the
redundancy term psi of (23) (SPEC section 8, ``controller.k_psi``) moves the arm along them
towards ``q_rest``, by default the middle of ``robot.joint_limits``. Drawing every joint angle
with its limits and its rest angle makes that null-space motion visible.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from visforce.analysis.plots._common import (
    T_LABEL,
    aligned,
    finish,
    lookup,
    new_figure,
    plot_line,
    scenario_values,
    series,
    style,
)

__all__ = ["fig_joints", "joints_figure"]


def fig_joints(
    log: Mapping[str, Any],
    limits: Sequence[Sequence[float]] | None = None,
    q_rest: Sequence[float] | str | None = None,
    title: str | None = None,
) -> Figure | None:
    """Each joint angle against time, with its limits and its rest angle.

    Parameters
    ----------
    log : Mapping[str, numpy.ndarray]
        Simulation log. Uses ``t`` (s) and ``q`` (rad, shape ``(N, n)``).
    limits : (n, 2) rad, optional
        ``[low, high]`` per joint (``robot.joint_limits``): dashed red lines. Left out when
        missing or of another length.
    q_rest : (n,) rad or ``"mid"``, optional
        psi's rest posture (``controller.q_rest``; ``"mid"``: the middle of ``limits``): a dotted
        green line.
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure or None
        One axis per joint (angles in rad against time in s, shared time axis) and, where the
        limits and the rest posture are known, a last one with psi's cost
        ``c(q) = 1/2 sum ((q - q_rest) / (high - low))^2``; None when the log has no ``q``.
    """
    pair = aligned(log, series(log, "q"))
    if pair is None:
        return None
    t, (q,) = pair
    n = q.shape[1]
    lim = _limits(limits, n)
    rest = _rest(q_rest, lim, n)
    cost = lim is not None and rest is not None
    rows = n + 1 if cost else n
    fig = new_figure(title, nrows=rows, ncols=1, figsize=(7.0, 1.6 + 1.4 * rows), sharex=True)
    for i, ax in enumerate(fig.axes[:n]):
        plot_line(ax, t, q[:, i], color="C0", label=f"$q_{i + 1}$", **style(t.size))
        if lim is not None:
            lo, hi = lim[i]
            ax.axhline(lo, color="C3", linestyle="--", linewidth=1.0, label="limits")
            ax.axhline(hi, color="C3", linestyle="--", linewidth=1.0, label="_nolegend_")
        if rest is not None:
            ax.axhline(rest[i], color="C2", linestyle=":", linewidth=1.2, label=r"$q_{rest}$")
        finish(ax, T_LABEL if i == rows - 1 else None, f"$q_{i + 1}$ [rad]", loc="best")
    if cost:  # psi's cost: how far from q_rest the posture is, in units of each joint's range
        span = lim[:, 1] - lim[:, 0]
        c = 0.5 * np.sum(((q - rest[None, :]) / span[None, :]) ** 2, axis=1)
        ax = fig.axes[n]
        plot_line(ax, t, c, color="C1", label=r"$c(q)$", **style(t.size))
        ax.set_ylim(bottom=0.0)
        cost_text = r"$c(q) = \frac{1}{2}\sum_i ((q_i - q_{rest,i}) / span_i)^2$"
        ax.set_title(cost_text, fontsize="small")
        finish(ax, T_LABEL, r"$c(q)$")
    fig.axes[0].set_title("joint angles against their range (null-space motion)", fontsize="medium")
    return fig


def joints_figure(log: Mapping[str, Any], scenario: Any = None) -> Figure | None:
    """:func:`fig_joints` for runs of redundant arms (more than two joints), else None.

    Parameters
    ----------
    log : Mapping[str, numpy.ndarray]
    scenario : visforce.scenario.Scenario or nested mapping, optional
        Gives ``robot.joint_limits``, ``controller.q_rest`` and ``controller.k_psi`` (in the
        title); without it only the angles are drawn.
    """
    q = series(log, "q")
    if q is None or q.shape[1] <= 2:
        return None
    values = scenario_values(scenario)
    k_psi = lookup(values, "controller.k_psi")
    title = None if k_psi is None else rf"redundancy term $\psi$: $k_\psi$ = {float(k_psi):g} 1/s"
    return fig_joints(
        log,
        limits=lookup(values, "robot.joint_limits"),
        q_rest=lookup(values, "controller.q_rest"),
        title=title,
    )


def _limits(limits: Any, n: int) -> np.ndarray | None:
    """The limits as an (n, 2) float array, or None when absent or malformed."""
    if limits is None:
        return None
    try:
        lim = np.asarray(limits, dtype=float)
    except (TypeError, ValueError):
        return None
    return lim if lim.shape == (n, 2) and np.all(np.isfinite(lim)) else None


def _rest(q_rest: Any, lim: np.ndarray | None, n: int) -> np.ndarray | None:
    """The rest posture as an (n,) array (``"mid"``: the middle of the limits), or None."""
    if isinstance(q_rest, str):
        return None if q_rest != "mid" or lim is None else lim.mean(axis=1)
    if q_rest is None:
        return None
    try:
        rest = np.asarray(q_rest, dtype=float)
    except (TypeError, ValueError):
        return None
    return rest if rest.shape == (n,) and np.all(np.isfinite(rest)) else None
