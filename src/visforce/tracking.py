"""Finding emissive markers in rendered images: :class:`MarkerTracker` (the whole image) and
:class:`WindowTracker` (a window about the last positions first, the whole image as fallback).

Both return intensity-weighted sub-pixel centroids in OpenCV's pixel-centre convention (pixel
(row i, column j) centred at (u, v) = (j, i); :mod:`visforce.render` explains it and the
centroid's bias for a sphere). Split from :mod:`visforce.render` (which re-exports
:class:`MarkerTracker`) by concept.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


def _positive_int(value: object, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


class MarkerTracker:
    """Finds emissive marker spheres, one colour each, in RGB images.

    Per marker: pixels within ``tol`` of its colour in every channel form the core mask; of its
    8-connected components the one nearest the marker's previous position (else the largest)
    is taken; the centroid is weighted by each pixel's coverage ``a = clip((p - b).(c - b) /
    |c - b|^2, 0, 1)`` (p pixel, c colour, b background) over the component grown by ``pad``
    px, so anti-aliased edge pixels count by their fraction. It estimates the centroid of the
    sphere's image (bias: module docstring), in the ``(j, i)`` pixel-centre convention.

    Parameters
    ----------
    colors : (P, 3)
        RGB in [0, 1], as MJCF ``rgba`` (emission 1 and no lighting renders ``255 rgb``).
    tol : float
        Core-mask colour distance, max over channels, in [0, 1] units of 255.
    min_pixels : int
        Fewer core pixels (e.g. mostly occluded): not found.
    pad : int, px
    background : (3,) RGB in [0, 1]
    reject_border : bool
        A component touching the image border (truncated centroid) is not found.

    Raises ValueError naming the argument (colours not (P, 3) in [0, 1], tol not in (0, 1], ...).
    """

    def __init__(
        self,
        colors: ArrayLike,
        tol: float = 0.3,
        min_pixels: int = 4,
        pad: int = 2,
        background: ArrayLike = (0.0, 0.0, 0.0),
        reject_border: bool = True,
    ):
        c = np.asarray(colors, dtype=np.float64)
        if c.ndim != 2 or c.shape[1] != 3 or c.shape[0] < 1:
            raise ValueError(f"colors must have shape (P, 3), got {c.shape}")
        if not np.all(np.isfinite(c)) or np.any(c < 0.0) or np.any(c > 1.0):
            raise ValueError("colors must be RGB in [0, 1]")
        b = np.asarray(background, dtype=np.float64)
        if b.shape != (3,) or np.any(b < 0.0) or np.any(b > 1.0):
            raise ValueError(f"background must be (3,) RGB in [0, 1], got {b!r}")
        if not 0.0 < tol <= 1.0:
            raise ValueError(f"tol must be in (0, 1], got {tol}")
        if np.any(np.max(np.abs(c - b), axis=1) <= tol):
            raise ValueError("colors: a marker colour is within tol of the background")
        self.colors, self.background, self.tol = c * 255.0, b * 255.0, float(tol) * 255.0
        self.min_pixels = _positive_int(min_pixels, "min_pixels")
        self.pad = _positive_int(pad, "pad")
        self.reject_border = bool(reject_border)
        self._kernel = np.ones((2 * self.pad + 1, 2 * self.pad + 1), np.uint8)
        self.reset()

    @property
    def n_markers(self) -> int:
        return self.colors.shape[0]

    def reset(self, positions: ArrayLike | None = None) -> None:
        """Forget (or set, (P, 2) px) the previous positions that pick among components."""
        p = np.full((self.n_markers, 2), np.nan)
        if positions is not None:
            p[:] = np.asarray(positions, dtype=np.float64).reshape(self.n_markers, 2)
        self._prev = p

    def track(self, image: ArrayLike) -> tuple[Array, NDArray[np.bool_]]:
        """Marker centroids in one image.

        Parameters
        ----------
        image : (H, W, 3) uint8, RGB (as :meth:`RenderedCamera.render` returns)

        Returns
        -------
        x : (P, 2) px
            Centroids ``(u, v)``, pixel (i, j) centred at (j, i); NaN where not found.
        found : (P,) bool
        """
        img = np.asarray(image)
        if img.ndim != 3 or img.shape[2] != 3 or img.size == 0 or img.dtype != np.uint8:
            raise ValueError(f"image must be (H, W, 3) uint8, got {img.shape} {img.dtype}")
        img = np.ascontiguousarray(img)
        H, W = img.shape[:2]
        x, found = np.full((self.n_markers, 2), np.nan), np.zeros(self.n_markers, dtype=bool)
        for k in range(self.n_markers):
            c = self.colors[k]
            lo, hi = np.clip(np.ceil(c - self.tol), 0, 255), np.clip(np.floor(c + self.tol), 0, 255)
            core = cv2.inRange(img, lo, hi)
            n, labels, stats, cents = cv2.connectedComponentsWithStats(core, connectivity=8)
            if n < 2:
                continue
            area = stats[1:, cv2.CC_STAT_AREA]
            if np.all(np.isfinite(self._prev[k])):
                lab = 1 + int(np.argmin(np.sum((cents[1:] - self._prev[k]) ** 2, axis=1)))
            else:
                lab = 1 + int(np.argmax(area))
            j0, i0, w, h, a = stats[lab]
            if a < self.min_pixels:
                continue
            if self.reject_border and (j0 == 0 or i0 == 0 or j0 + w == W or i0 + h == H):
                continue
            p = self.pad
            i_lo, i_hi = max(i0 - p, 0), min(i0 + h + p, H)
            j_lo, j_hi = max(j0 - p, 0), min(j0 + w + p, W)
            region = cv2.dilate((labels[i_lo:i_hi, j_lo:j_hi] == lab).view(np.uint8), self._kernel)
            d = img[i_lo:i_hi, j_lo:j_hi].astype(np.float64) - self.background
            cb = c - self.background
            cov = np.clip(d @ cb / float(cb @ cb), 0.0, 1.0)
            resid = np.linalg.norm(d - cov[..., None] * cb, axis=2)
            wgt = np.where((region > 0) & (resid <= self.tol), cov, 0.0)
            s = wgt.sum()
            ii, jj = np.mgrid[i_lo:i_hi, j_lo:j_hi]
            x[k] = ((wgt * jj).sum() / s, (wgt * ii).sum() / s)
            found[k] = True
            self._prev[k] = x[k]
        return x, found


class WindowTracker:
    """A :class:`~visforce.render.MarkerTracker` that looks first in a window of the image: the
    box of the markers' previous positions grown by ``margin`` px. Where a marker is not found
    there (or touches the window's edge inside the image), the whole image is tracked, so the
    result is the whole-image tracker's whenever the window holds every marker's component
    (it is ~20x faster on a 1280 x 960 image). The interface FeatureCamera uses: ``track``,
    ``reset``, ``n_markers``.
    """

    def __init__(self, tracker: MarkerTracker, margin: int = 24) -> None:
        if isinstance(margin, bool) or not isinstance(margin, int) or margin < 1:
            raise ValueError(f"margin must be a positive whole number of px, got {margin!r}")
        self.inner, self.margin = tracker, margin
        self.reset()

    @property
    def n_markers(self) -> int:
        return self.inner.n_markers

    def reset(self, positions: ArrayLike | None = None) -> None:
        """Forget (or set, (P, 2) px) the previous positions."""
        self.inner.reset(positions)
        self._prev = self.inner._prev.copy()

    def track(self, image: ArrayLike) -> tuple[Array, NDArray[np.bool_]]:
        """As :meth:`MarkerTracker.track`: (P, 2) px centroids (NaN: not found), (P,) found."""
        img = np.asarray(image)
        H, W = img.shape[:2]
        if np.all(np.isfinite(self._prev)):
            lo = np.floor(self._prev.min(axis=0)).astype(int) - self.margin
            hi = np.ceil(self._prev.max(axis=0)).astype(int) + self.margin + 1
            j0, i0 = max(lo[0], 0), max(lo[1], 0)
            j1, i1 = min(hi[0], W), min(hi[1], H)
            if j1 - j0 > 2 and i1 - i0 > 2:
                off = np.array([j0, i0], dtype=float)
                self.inner.reset(self._prev - off)
                x, found = self.inner.track(img[i0:i1, j0:j1])
                x = x + off
                inner_edge = (j0 > 0, i0 > 0, j1 < W, i1 < H)
                if np.all(found) and not self._at_edge(x, (j0, i0, j1, i1), inner_edge):
                    self._prev = x.copy()
                    return x, found
        self.inner.reset(self._prev)
        x, found = self.inner.track(img)
        self._prev = np.where(found[:, None], x, self._prev)
        return x, found

    def _at_edge(self, x: Array, box: tuple, inner_edge: tuple) -> bool:
        """Whether a centroid lies within 2 marker sizes of a window edge inside the image."""
        j0, i0, j1, i1 = box
        m = 0.5 * self.margin
        near = (x[:, 0] < j0 + m, x[:, 1] < i0 + m, x[:, 0] > j1 - m, x[:, 1] > i1 - m)
        return any(bool(np.any(n)) and e for n, e in zip(near, inner_edge, strict=True))
