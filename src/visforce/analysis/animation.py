"""An animated GIF of a run: the planar arm on the true constraint surface, seen from above.

Each frame draws the links from the logged joint angles ``q`` (any number of links; the
lengths are the scenario's ``robot.link_lengths``), the true surface ``Psi(r) = 0`` (its solid
side ``Psi < 0`` hatched), the desired tool point (``x_d`` back-projected through the true
camera), the tool's trail and the time. Frames are decimated to about ``fps`` per simulated
second, at most ``max_frames`` in all, so a 10 s run renders in a few seconds. Written with
matplotlib's :class:`~matplotlib.animation.PillowWriter` (no dependency beyond Pillow) and
without :mod:`matplotlib.pyplot`.
"""

from __future__ import annotations

import os
import pathlib
import tempfile
from collections.abc import Mapping
from typing import Any

import numpy as np
from matplotlib.animation import PillowWriter
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from numpy.typing import NDArray

from visforce.analysis.plots._common import lookup, scenario_values

Array = NDArray[np.float64]

#: Default frames per simulated second (and playback rate).
FPS: float = 15.0

#: Default upper bound on the number of frames (a longer run plays faster than real time).
MAX_FRAMES: int = 150

#: Length (m) of the contact-force bar at the run's largest |lambda|.
_FORCE_ARROW_M = 0.08

#: Grid points per side on which Psi is evaluated to draw the surface.
_GRID = 160


class _CanvasPillowWriter(PillowWriter):
    """A :class:`PillowWriter` that grabs the canvas as it stands (after blitting).

    The stock ``grab_frame`` redraws the whole figure for every frame (layout and text
    included, ~0.15 s a frame); here the static part is drawn once and each frame only blits
    the moving artists, so a frame costs its quantisation (~10 ms).
    """

    def grab_frame(self, **savefig_kwargs: Any) -> None:
        from PIL import Image  # noqa: PLC0415 (Pillow comes with matplotlib)

        canvas = self.fig.canvas
        w, h = canvas.get_width_height()
        im = Image.frombuffer("RGBA", (w, h), bytes(canvas.buffer_rgba()), "raw", "RGBA", 0, 1)
        self._frames.append(im.convert("RGB"))


def frame_indices(t: Array, fps: float = FPS, max_frames: int = MAX_FRAMES) -> NDArray[np.intp]:
    """Sample indices of the animation frames.

    Parameters
    ----------
    t : (N,) s
        Sample times; NaN entries are never picked.
    fps : float, 1/s
        Frames per simulated second.
    max_frames : int
        Upper bound on the number of frames.

    Returns
    -------
    (F,) int array, increasing and unique: ``F = min(max_frames, floor(span * fps) + 1)``
    frames evenly spread over the finite part of ``t`` (first and last sample included), or
    fewer when the log has fewer samples.
    """
    if fps <= 0 or max_frames < 1:
        raise ValueError("fps must be > 0 and max_frames >= 1")
    t = np.asarray(t, dtype=float).reshape(-1)
    ok = np.flatnonzero(np.isfinite(t))
    if ok.size == 0:
        return np.empty(0, dtype=np.intp)
    tf = t[ok]
    span = float(tf[-1] - tf[0])
    n = max(1, min(max_frames, int(np.floor(span * fps + 1e-9)) + 1))
    targets = np.linspace(tf[0], tf[-1], n) if n > 1 else tf[:1]
    pos = np.clip(np.searchsorted(tf, targets - 1e-12), 0, tf.size - 1)
    return ok[np.unique(pos)]


def joint_positions(q: Array, link_lengths: Array) -> Array:
    """Base, joint and tool positions of a planar arm.

    Parameters
    ----------
    q : (F, n) rad, relative joint angles (as :class:`visforce.robot.PlanarArm`)
    link_lengths : (n,) m

    Returns
    -------
    (F, n + 1, 2) m: the base (origin), each joint, and the tool.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    lengths = np.asarray(link_lengths, dtype=float).reshape(-1)
    if q.shape[1] != lengths.size:
        raise ValueError(f"q has {q.shape[1]} columns but there are {lengths.size} link lengths")
    phi = np.cumsum(q, axis=1)
    steps = np.stack([lengths * np.cos(phi), lengths * np.sin(phi)], axis=-1)
    zero = np.zeros((q.shape[0], 1, 2))
    return np.concatenate([zero, np.cumsum(steps, axis=1)], axis=1)


def _desired_points(values: Mapping[str, Any], x_d: Array | None) -> Array | None:
    """x_d back-projected onto the robot plane through the true camera, or ``None``."""
    if x_d is None:
        return None
    from visforce.world import true_camera  # noqa: PLC0415

    try:
        cam = true_camera(values)
        return np.array([cam.back_project(p) if np.all(np.isfinite(p)) else [np.nan, np.nan]
                         for p in x_d])  # fmt: skip
    except (KeyError, TypeError, ValueError, ZeroDivisionError):
        return None


def _draw_surface(ax: Any, surface: Any, kind: str, box: tuple[float, float, float, float]) -> None:
    """Draw the zero set Psi = 0 of the true surface over ``box`` (a contour of Psi)."""
    x0, x1, y0, y1 = box
    gx, gy = np.meshgrid(np.linspace(x0, x1, _GRID), np.linspace(y0, y1, _GRID))
    psi = np.array([surface.value((a, b)) for a, b in zip(gx.ravel(), gy.ravel(), strict=True)])
    psi = psi.reshape(gx.shape)
    if psi.min() < 0.0 < psi.max():
        ax.contour(gx, gy, psi, levels=[0.0], colors=["k"], linewidths=2.0)
    ax.plot([], [], color="k", linewidth=2.0, label=f"true surface ({kind})")


def save_animation(
    log: Mapping[str, Any],
    scenario: Any,
    path: str | os.PathLike[str],
    *,
    fps: float = FPS,
    max_frames: int = MAX_FRAMES,
    dpi: int = 80,
) -> pathlib.Path:
    """Write an animated GIF of the arm on the surface.

    Parameters
    ----------
    log : Mapping[str, numpy.ndarray]
        Simulation log. Uses ``t`` (s), ``q`` (rad, ``(N, n)``) and, if present, ``x_d``
        (px, ``(N, 2)``) for the desired tool point.
    scenario : visforce.scenario.Scenario or nested mapping
        The run's resolved scenario: ``robot.link_lengths`` (m), ``surface.*`` and
        ``camera.*``.
    path : str or os.PathLike
        The GIF to write (atomically; parent folders are created).
    fps : float, 1/s
        Frames per simulated second and playback rate (real time unless ``max_frames`` caps
        the count; then it plays faster, as the title says).
    max_frames : int
        Upper bound on the frame count.
    dpi : int
        Resolution; the figure is 5.5 x 4.5 in.

    Returns
    -------
    pathlib.Path
        The path written. Its frame count is ``len(frame_indices(t, fps, max_frames))``.

    Raises
    ------
    ValueError
        When the log has no usable ``t``/``q`` or ``q`` does not match the link lengths.
    """
    from visforce.runlog import atomic_write_bytes  # noqa: PLC0415

    values = scenario_values(scenario)
    lengths = lookup(values, "robot.link_lengths")
    if values is None or lengths is None:
        raise ValueError("the scenario has no robot.link_lengths")
    try:
        t = np.asarray(log["t"], dtype=float).reshape(-1)
        q = np.asarray(log["q"], dtype=float)
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"the log has no usable t/q ({exc})") from None
    q = q.reshape(q.shape[0], -1)
    n = min(t.size, q.shape[0])
    t, q = t[:n], q[:n]
    t = np.where(np.all(np.isfinite(q), axis=1), t, np.nan)  # no frame of a non-finite state
    idx = frame_indices(t, fps, max_frames)
    if idx.size == 0:
        raise ValueError("the log has no finite sample of t and q")
    arm = joint_positions(q[idx], np.asarray(lengths, dtype=float))
    x_d = log["x_d"] if "x_d" in log else None
    target = _desired_points(values, None if x_d is None else np.asarray(x_d, float)[idx])

    pts = arm.reshape(-1, 2)
    if target is not None:
        pts = np.vstack([pts, target[np.all(np.isfinite(target), axis=1)]])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = 0.12 * max(float(np.max(hi - lo)), 0.1)
    box = (lo[0] - pad, hi[0] + pad, lo[1] - pad, hi[1] + pad)

    from visforce.world import true_surface  # noqa: PLC0415

    surface = true_surface(values)
    lam = np.asarray(log["lam"], float).reshape(-1) if "lam" in log else None
    lam = lam[idx] if lam is not None and lam.size >= n else None
    force = None  # the contact force on the tool, f = d lambda, drawn from the tool
    if lam is not None and np.any(np.isfinite(lam)):
        scale = _FORCE_ARROW_M / max(float(np.nanmax(np.abs(lam))), 1e-9)
        normals = np.array([surface.normal(p) for p in arm[:, -1]])
        force = arm[:, -1] + scale * lam[:, None] * normals

    fig = Figure(figsize=(5.5, 5.0), dpi=dpi, layout="constrained")
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    _draw_surface(ax, surface, str(lookup(values, "surface.kind")), box)
    ax.set_xlim(box[0], box[1])
    ax.set_ylim(box[2], box[3])
    ax.set_aspect("equal", adjustable="box")
    ax.grid(True, alpha=0.3)
    ax.set_xlabel("r_x [m]")
    ax.set_ylabel("r_y [m]")
    span = float(t[idx[-1]] - t[idx[0]])
    speed = span * fps / max(idx.size - 1, 1) if idx.size > 1 else 1.0
    name = lookup(values, "name") or "run"
    note = "" if abs(speed - 1.0) < 0.05 else f", {speed:.2g}x real time"
    ax.set_title(f"{name}: {len(lengths)}-link arm on the surface{note}", fontsize="medium")
    anim = {"animated": True}
    (trail,) = ax.plot([], [], color="C1", linewidth=1.2, label="tool path", **anim)
    (links,) = ax.plot([], [], "-o", color="C0", linewidth=3.0, markersize=5,
                       markerfacecolor="white", label="arm", **anim)  # fmt: skip
    (goal,) = ax.plot([], [], "x", color="C3", markersize=9, mew=2, label=r"desired ($x_d$)",
                      **anim)  # fmt: skip
    (push,) = ax.plot([], [], color="C2", linewidth=2.5, solid_capstyle="butt",
                      label=rf"contact force $d\lambda$ (bar {_FORCE_ARROW_M:g} m = "
                      rf"{0.0 if lam is None else float(np.nanmax(np.abs(lam))):.3g} N)",
                      **anim)  # fmt: skip
    stamp = ax.text(0.02, 0.97, "", transform=ax.transAxes, ha="left", va="top",
                    fontsize="medium", family="monospace", **anim)  # fmt: skip
    fig.legend(loc="outside lower center", ncol=2, fontsize="small")
    # draw the static part once (layout included), then blit the moving artists onto it
    canvas.draw()
    fig.set_layout_engine("none")
    background = canvas.copy_from_bbox(fig.bbox)
    moving = (trail, push, links, goal, stamp)

    out = pathlib.Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=".anim-", dir=out.parent) as tmp:
        tmp_gif = pathlib.Path(tmp) / "animation.gif"
        writer = _CanvasPillowWriter(fps=fps)
        with writer.saving(fig, str(tmp_gif), dpi):
            for k in range(idx.size):
                links.set_data(arm[k, :, 0], arm[k, :, 1])
                trail.set_data(arm[: k + 1, -1, 0], arm[: k + 1, -1, 1])
                if target is not None:
                    goal.set_data([target[k, 0]], [target[k, 1]])
                if force is not None:
                    push.set_data([arm[k, -1, 0], force[k, 0]], [arm[k, -1, 1], force[k, 1]])
                stamp.set_text(f"t = {t[idx[k]]:6.2f} s")
                canvas.restore_region(background)
                for artist in moving:
                    ax.draw_artist(artist)
                writer.grab_frame()
        atomic_write_bytes(out, tmp_gif.read_bytes())
    return out
