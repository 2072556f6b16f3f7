"""Frames of the run videos (:mod:`visforce.video`): what is drawn on a rendered camera image
(:class:`VideoOverlay`, :func:`draw_overlay`, sub-pixel OpenCV drawing in the pixel-centre
convention of :mod:`visforce.render`: pixel (i, j) centred at (u, v) = (j, i)) and the file the
frames go to (:class:`FrameWriter`: MP4 by OpenCV, else an animated GIF by Pillow).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

#: RGB colours of the overlay
COLORS = {
    "scene": (90, 90, 90),  # lines of the scene (the surface's image)
    "path": (0, 190, 255),  # the whole desired path
    "desired": (255, 220, 0),  # the desired point now (a region's centre)
    "region": (255, 220, 0),
    "measured": (0, 255, 0),  # the measured features
    "true": (255, 0, 255),  # the true projection
    "text": (255, 255, 255),
}
_SHIFT = 4  # OpenCV's fractional bits: sub-pixel drawing (1/16 px)
_CROSS = (4.0, 11.0)  # px, the measured cross's gap and arm ends (from its centre)

#: the constant legend line of the videos
LEGEND = "+ measured   o true   [] desired   - desired path"


def check_positive(value: object, name: str) -> float:
    """A finite float > 0, else ValueError naming it."""
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        v = math.nan
    if isinstance(value, bool) or not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return v


def scale_points(x: ArrayLike, scale: tuple[float, float]) -> Array:
    """Image points (..., 2) px of the scenario's image in a (s_u, s_v)-scaled image:
    ``u' = s_u u + (s_u - 1) / 2`` (keeps pixel edges on pixel edges; :mod:`visforce.video`)."""
    s = np.asarray(scale, dtype=np.float64)
    return np.asarray(x, dtype=np.float64) * s + (s - 1.0) / 2.0


@dataclass
class VideoOverlay:
    """What is drawn on the frames, in the rendered image's px (NaN entries are not drawn).

    Attributes
    ----------
    measured : (F, P, 2) px, the measured features (crosses)
    desired : (F, P, 2) px, the desired points now (small squares; a region's centre)
    true : (F, P, 2) px or None, the true projections (small circles)
    paths : sequence of (M, 2) px, polylines drawn thin on every frame (the desired path)
    scene : sequence of (M, 2) px, grey polylines of the scene (e.g. the surface's image)
    region_rho : (P,) px or None, the radius of marker k's region disc around ``desired``
        (NaN or 0: none)
    text : sequence of F str, one line per frame (top left)
    legend : str, a constant line (bottom left)
    """

    measured: Array
    desired: Array
    true: Array | None = None
    paths: Sequence[Array] = ()
    scene: Sequence[Array] = ()
    region_rho: Array | None = None
    text: Sequence[str] = field(default_factory=list)
    legend: str = ""

    def __post_init__(self) -> None:
        self.measured = np.asarray(self.measured, dtype=np.float64)
        if self.measured.ndim != 3 or self.measured.shape[2] != 2:
            raise ValueError(f"measured must be (F, P, 2) px, got shape {self.measured.shape}")
        shape = self.measured.shape
        self.desired = np.asarray(self.desired, dtype=np.float64)
        if self.desired.shape != shape:
            raise ValueError(
                f"desired must have measured's shape {shape}, got {self.desired.shape}"
            )
        if self.true is not None:
            self.true = np.asarray(self.true, dtype=np.float64)
            if self.true.shape != shape:
                raise ValueError(f"true must have measured's shape {shape}, got {self.true.shape}")
        if self.region_rho is not None:
            self.region_rho = np.asarray(self.region_rho, dtype=np.float64).reshape(-1)
            if self.region_rho.shape != (shape[1],):
                raise ValueError(f"region_rho must be (P,) = ({shape[1]},) px")
        if self.text and len(self.text) != shape[0]:
            raise ValueError(
                f"text must have one line per frame ({shape[0]}), got {len(self.text)}"
            )

    @property
    def n_frames(self) -> int:
        return int(self.measured.shape[0])


def _fix(p: ArrayLike) -> tuple[int, int]:
    """A point (px) in OpenCV's fixed-point drawing coordinates."""
    a = np.asarray(p, dtype=np.float64)
    return int(round(a[0] * (1 << _SHIFT))), int(round(a[1] * (1 << _SHIFT)))


def _polyline(img: NDArray[np.uint8], pts: Array, color: tuple, width: int) -> None:
    """Draw a polyline, split at non-finite points and points far outside the image."""
    pts = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
    H, W = img.shape[:2]
    ok = np.all(np.isfinite(pts), axis=1) & np.all(np.abs(pts) < 4 * max(W, H) + 100, axis=1)
    runs = np.split(np.arange(len(pts)), np.flatnonzero(np.diff(ok.astype(int)) != 0) + 1)
    for idx in runs:
        if idx.size >= 2 and ok[idx[0]]:
            fixed = np.round(pts[idx] * (1 << _SHIFT)).astype(np.int32)
            cv2.polylines(img, [fixed], False, color, width, cv2.LINE_AA, _SHIFT)


def _good(p: Array) -> bool:
    return bool(np.all(np.isfinite(p)) and np.all(np.abs(p) < 1e5))


def draw_cross(
    img: NDArray[np.uint8], centre: ArrayLike, color: tuple = COLORS["measured"]
) -> None:
    """A '+' of four arms from ``_CROSS[0]`` to ``_CROSS[1]`` px around ``centre`` (px), its
    middle left open so that the marker under it shows; symmetric about the centre."""
    c = np.asarray(centre, dtype=np.float64)
    if not _good(c):
        return
    g, e = _CROSS
    for d in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        d = np.asarray(d, dtype=np.float64)
        cv2.line(img, _fix(c + g * d), _fix(c + e * d), color, 1, cv2.LINE_AA, _SHIFT)


def draw_overlay(img: NDArray[np.uint8], ov: VideoOverlay, k: int) -> NDArray[np.uint8]:
    """Draw frame k of ``ov`` on an (H, W, 3) uint8 RGB image, in place (also returned)."""
    for pts in ov.scene:
        _polyline(img, pts, COLORS["scene"], 1)
    for pts in ov.paths:
        _polyline(img, pts, COLORS["path"], 1)
    for j in range(ov.measured.shape[1]):
        d = ov.desired[k, j]
        rho = math.nan if ov.region_rho is None else float(ov.region_rho[j])
        if _good(d) and math.isfinite(rho) and rho > 0:
            cv2.circle(img, _fix(d), int(round(rho * (1 << _SHIFT))), COLORS["region"], 1,
                       cv2.LINE_AA, _SHIFT)  # fmt: skip
        if _good(d):
            cv2.rectangle(img, _fix(d - 3), _fix(d + 3), COLORS["desired"], 1, cv2.LINE_AA, _SHIFT)
        if ov.true is not None and _good(ov.true[k, j]):
            r = 7 << _SHIFT
            cv2.circle(img, _fix(ov.true[k, j]), r, COLORS["true"], 1, cv2.LINE_AA, _SHIFT)
        draw_cross(img, ov.measured[k, j])
    font, h = cv2.FONT_HERSHEY_SIMPLEX, img.shape[0]
    size = max(0.4, h / 1000.0)
    if ov.text:
        cv2.putText(img, ov.text[k], (8, int(24 * size / 0.5)), font, size, COLORS["text"], 1,
                    cv2.LINE_AA)  # fmt: skip
    if ov.legend:
        cv2.putText(img, ov.legend, (8, h - 10), font, 0.8 * size, COLORS["text"], 1, cv2.LINE_AA)
    return img


class FrameWriter:
    """MP4 frames by ``cv2.VideoWriter`` (fourcc ``mp4v``); if it cannot be opened, an animated
    GIF (Pillow, palette per frame) at ``path`` with the suffix ``.gif``. A context manager:
    leaving it (Ctrl-C included) closes the file, so a partial video stays playable.

    Attributes
    ----------
    path : Path, the file written;  fallback : str, why the GIF was written ("" for MP4)
    """

    def __init__(self, path: str | os.PathLike[str], fps: float, size: tuple[int, int]):
        self.fps = check_positive(fps, "fps")
        self.size = (int(size[0]), int(size[1]))
        self.path, self.n_frames, self.fallback = Path(path), 0, ""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._gif: Any = None
        self._cv: cv2.VideoWriter | None = None
        if self.path.suffix.lower() != ".gif":
            w = cv2.VideoWriter(
                str(self.path), cv2.VideoWriter_fourcc(*"mp4v"), self.fps, self.size
            )
            if w.isOpened():
                self._cv = w
                return
            w.release()
            self.fallback = "OpenCV's MP4 writer (mp4v) could not be opened: wrote an animated GIF"
            self.path = self.path.with_suffix(".gif")
        self._gif = []

    def write(self, rgb: NDArray[np.uint8]) -> None:
        """Append one (H, W, 3) uint8 RGB frame of the writer's size."""
        if rgb.shape != (self.size[1], self.size[0], 3):
            raise ValueError(f"frame must be (H, W, 3) = {self.size[::-1]} + (3,), got {rgb.shape}")
        if self._cv is not None:
            self._cv.write(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        elif self._gif is not None:
            from PIL import Image  # noqa: PLC0415

            self._gif.append(Image.fromarray(rgb).quantize(colors=128))
        else:
            raise RuntimeError("FrameWriter is closed")
        self.n_frames += 1

    def close(self) -> None:
        """Finish the file (idempotent)."""
        if self._cv is not None:
            self._cv.release()
            self._cv = None
        if self._gif is not None:
            frames, self._gif = self._gif, None
            if frames:
                ms = int(round(1000.0 / self.fps))
                frames[0].save(self.path, save_all=True, append_images=frames[1:], duration=ms,
                               loop=0)  # fmt: skip

    def __enter__(self) -> FrameWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
