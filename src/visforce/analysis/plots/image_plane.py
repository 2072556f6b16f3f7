"""The image-plane figure: the path of the true image x against x_d, inside the image border.

As in the Machine Vision Toolbox's IBVS plots, pixel coordinates are drawn with the origin at
the top left and v growing downwards, at equal aspect.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from visforce.analysis.plots._common import aligned, new_figure, no_data, series

#: Seconds between the thin segments joining x(t) to x_d(t) on the zoomed panel.
_LINK_EVERY_S = 1.0


def _draw_paths(ax: Axes, t: np.ndarray, x: np.ndarray, xd: np.ndarray, links: bool) -> None:
    ax.plot(x[:, 0], x[:, 1], color="C0", linewidth=2.0, label="x (true image)")
    ax.plot(xd[:, 0], xd[:, 1], color="k", linestyle="--", linewidth=1.0, label=r"$x_d$ (desired)",
            zorder=4)  # fmt: skip
    if links and t.size > 1:
        span = t[-1] - t[0]
        every = _LINK_EVERY_S if span >= 2 * _LINK_EVERY_S else max(span / 5.0, 1e-12)
        marks = np.searchsorted(t, np.arange(t[0], t[-1] + 0.5 * every, every))
        for k in np.unique(np.clip(marks, 0, t.size - 1)):
            ax.plot([x[k, 0], xd[k, 0]], [x[k, 1], xd[k, 1]], color="0.55", linewidth=0.7,
                    label="_nolegend_")  # fmt: skip
    finite = np.flatnonzero(np.all(np.isfinite(x), axis=1))
    if finite.size:
        i0, i1 = finite[0], finite[-1]
        ax.plot(*x[i0], "o", color="C2", markersize=7, label="start", zorder=5)
        ax.plot(*x[i1], "s", color="C3", markersize=7, label=f"end (t = {t[i1]:.3g} s)", zorder=5)
        ax.plot(*xd[i1], "s", markerfacecolor="none", markeredgecolor="C3", markersize=9,
                label=r"$x_d$ at the end", zorder=5)  # fmt: skip


def fig_image_plane(
    log: Mapping[str, Any],
    title: str | None = None,
    *,
    image_size: Sequence[float] | None = None,
) -> Figure:
    """Path of the true image position against the desired one, in pixel coordinates.

    Parameters
    ----------
    log : Mapping[str, numpy.ndarray]
        Simulation log. Uses ``t`` (s), the true image position ``x`` and the desired
        position ``x_d`` (px, shape ``(N, 2)``).
    title : str, optional
        Figure title.
    image_size : (2,) sequence of float, px, optional
        Sensor width and height (``camera.image_size``). When given, the left panel shows the
        whole image with its border; without it, the left panel spans the paths.

    Returns
    -------
    matplotlib.figure.Figure
        Two axes at equal aspect, v pointing down: left, the whole image (border drawn as a
        rectangle ``[0, W] x [0, H]``) with both paths and the start and end marked; right, a
        zoom on the paths with thin grey segments joining x(t) to x_d(t) once a second.
    """
    fig = new_figure(title, 1, 2, figsize=(10.0, 4.8))
    whole, zoom = fig.axes
    pair = aligned(log, series(log, "x"), series(log, "x_d"))
    if pair is None or pair[1][0].shape[1] < 2 or pair[1][1].shape[1] < 2:
        no_data(whole, "x/x_d")
        no_data(zoom, "x/x_d")
        return fig
    t, (x, xd) = pair
    x, xd = x[:, :2], xd[:, :2]
    _draw_paths(whole, t, x, xd, links=False)
    _draw_paths(zoom, t, x, xd, links=True)
    if image_size is not None:
        w, h = float(image_size[0]), float(image_size[1])
        for ax in (whole, zoom):
            ax.add_patch(Rectangle((0.0, 0.0), w, h, fill=False, edgecolor="0.3", linewidth=1.5,
                                   label="image border"))  # fmt: skip
        pad = 0.03 * max(w, h)
        whole.set_xlim(-pad, w + pad)
        whole.set_ylim(h + pad, -pad)
    else:
        whole.invert_yaxis()
    pts = np.vstack([x, xd])
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if pts.size:
        # the zoom box has the image's aspect ratio, so both panels are the same shape
        ratio = float(image_size[1]) / float(image_size[0]) if image_size is not None else 1.0
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        mid = 0.5 * (lo + hi)
        half_u = 0.5 * 1.15 * max(float(hi[0] - lo[0]), float(hi[1] - lo[1]) / ratio, 1.0)
        half_v = ratio * half_u
        zoom.set_xlim(mid[0] - half_u, mid[0] + half_u)
        zoom.set_ylim(mid[1] + half_v, mid[1] - half_v)
    for ax, name in ((whole, "image plane"), (zoom, "zoom on the paths")):
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("u [px]")
        ax.set_ylabel("v [px]")
        ax.set_title(name, fontsize="medium")
    handles, labels = zoom.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=3, fontsize="small")
    return fig
