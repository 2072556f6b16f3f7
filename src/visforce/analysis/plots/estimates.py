"""The figure of the adaptive parameter estimates against their true values."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from visforce.analysis.plots._common import (
    T_LABEL,
    aligned,
    get,
    new_figure,
    no_data,
    plot_line,
    series,
    style,
)

# (log key, true-value key, subscript, name) for each parameter group of ``fig_estimates``.
_ESTIMATE_GROUPS: tuple[tuple[str, str, str, str], ...] = (
    ("theta_d_hat", "theta_d_true", "d", "dynamics, Y_d"),
    ("theta_f_hat", "theta_f_true", "f", "link lengths in J_m, Y_f"),
    ("theta_md_hat", "theta_md_true", "md", "normal error, Y_md"),
    ("theta_ki_hat", "theta_ki_true", "ki", "image kinematics, Y_ki"),
)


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
    fig = new_figure(title, 2, 2, sharex=True)
    axes = fig.axes
    for ax, (key, true_key, sub, name) in zip(axes, _ESTIMATE_GROUPS, strict=True):
        pair = aligned(log, series(log, key))
        truth = get(log, true_key)
        truth = None if truth is None else truth.reshape(-1)
        any_truth = False
        if pair is None:
            no_data(ax, key)
        else:
            t, (est,) = pair
            for k in range(est.shape[1]):
                many = est.shape[1] > 12  # e.g. RBF weights: lines without a legend entry each
                (line,) = plot_line(
                    ax,
                    t,
                    est[:, k],
                    label="_nolegend_" if many else rf"$\hat\theta_{{{sub},{k + 1}}}$",
                    linewidth=1.2,
                    **style(t.size),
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
        if pair is not None and pair[1][0].shape[1] > 12:
            ax.set_title(
                rf"$\hat\theta_{{{sub}}}$ ({name}; {pair[1][0].shape[1]} weights)",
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
        ax.set_xlabel(T_LABEL)
    return fig
