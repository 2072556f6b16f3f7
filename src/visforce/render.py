"""Rendered camera images and tracked marker features (issue 11).

:func:`camera_to_mjcf` writes an OpenCV pinhole camera (:mod:`visforce.core.camera3`: ``u = fx
X/Z + cx``, ``v = fy Y/Z + cy``, camera z forward, y down, ``r_c = R r + t``) into a MuJoCo
scene; :class:`RenderedCamera` renders it offscreen; :class:`MarkerTracker` finds emissive
marker spheres; :class:`FeatureCamera` does both at a frame rate, with latency, and differences
successive frames into an image velocity.

* MuJoCo's camera looks along its -z axis with y up, x right; the image's v axis points down
  (row 0 at the top). Its axes are thus ``x = R[0]``, ``y = -R[1]``; its position ``-R^T t``.
* Pixel centres: pixel (row i, column j) is centred at ``(u, v) = (j, i)`` (OpenCV's
  convention; it covers ``[j - 1/2, j + 1/2)``), so a ``fovy`` camera's principal point, the
  image centre, is ``((W-1)/2, (H-1)/2)``. All features here and the analytic projections
  (``cv2.projectPoints`` with the same K) use it; add 0.5 for the ``(j + 1/2, i + 1/2)`` one.
* Intrinsics (MuJoCo 3.x, checked on the installed 3.17.0): ``fovy`` gives fx = fy = (H/2) /
  tan(fovy/2) and a centred principal point. ``<camera>`` also takes ``resolution``,
  ``sensorsize``, ``focalpixel``, ``principalpixel`` (``MjModel.cam_intrinsic``,
  ``cam_sensorsize``, ``cam_resolution``; rendered as an off-axis frustum). With ``sensorsize =
  resolution = (W, H)`` the image has, as measured here, ``cx = (W-1)/2 - px``, ``cy = (H-1)/2
  - py`` (px, py = ``principalpixel``): so fx != fy and an off-centre principal point are
  supported. These apply to offscreen rendering only (not the interactive viewer), and the
  renderer's size must equal ``resolution`` (:class:`RenderedCamera` checks it).
* Centroid bias: a sphere (centre C, camera frame; radius rho) images to an ellipse whose centre
  is not the projection of C. With theta the angle of C off the optical axis and ``sin(alpha) =
  rho / |C|``, the centre lies on the radial line at normalised radius ``sin(2 theta) / (cos(2
  theta) + cos(2 alpha))`` instead of ``tan(theta)``: outward by about ``f tan(theta) alpha^2 /
  cos^2(theta)`` px (0.03 px for 5 mm at 0.5 m, 300 px off-centre, f = 600 px). The weighted
  centroid estimates the ellipse centre, which :func:`sphere_image_centre` gives exactly.
"""

from __future__ import annotations

import math
import os
from collections import deque
from typing import NamedTuple

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from numpy.typing import ArrayLike, NDArray  # noqa: E402

from visforce.tracking import MarkerTracker, _positive_int  # noqa: E402, F401 (MarkerTracker re-exported)

Array = NDArray[np.float64]

#: the most anti-aliasing samples per pixel RenderedCamera accepts
MAX_MULTISAMPLES = 16


def _make_renderer(model: mujoco.MjModel, height: int, width: int) -> mujoco.Renderer:
    """``mujoco.Renderer`` on the backend MUJOCO_GL names now: mujoco picks it at import, GLFW
    if it was imported before MUJOCO_GL was set (no display here; a failed GLFW try cannot be
    recovered from), so switch to EGL before the first context when MUJOCO_GL is "egl"."""
    if os.environ.get("MUJOCO_GL", "").lower() == "egl":
        from mujoco.rendering.classic import gl_context

        if getattr(gl_context.GLContext, "__module__", "").split(".")[1:2] != ["egl"]:
            from mujoco.egl import GLContext

            gl_context.GLContext = GLContext
    return mujoco.Renderer(model, height, width)


def _pinhole(K: ArrayLike, R: ArrayLike, t: ArrayLike) -> tuple[Array, Array, Array]:
    """Validated (K, R, t) as float64 arrays."""
    K, R = np.asarray(K, dtype=np.float64), np.asarray(R, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64).reshape(-1)
    if K.shape != (3, 3) or not np.all(np.isfinite(K)):
        raise ValueError(f"K must be a finite (3, 3) intrinsic matrix, got shape {K.shape}")
    for i, n in ((0, "fx"), (1, "fy")):
        if K[i, i] <= 0.0:
            raise ValueError(f"K: {n} = K[{i}, {i}] must be > 0, got {K[i, i]}")
    if K[0, 1] != 0.0 or np.any(K[2] != (0.0, 0.0, 1.0)) or K[1, 0] != 0.0:
        raise ValueError("K must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] (no skew)")
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise ValueError(f"R must be a finite (3, 3) rotation, got shape {R.shape}")
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0.0:
        raise ValueError("R must be a proper rotation (R R^T = I, det R = +1)")
    if t.shape != (3,) or not np.all(np.isfinite(t)):
        raise ValueError(f"t must be a finite (3,) translation, got shape {t.shape}")
    return K, R, t


def _fmt(v: ArrayLike) -> str:
    return " ".join(repr(float(x)) for x in np.asarray(v, dtype=np.float64).reshape(-1))


def camera_to_mjcf(
    K: ArrayLike,
    R: ArrayLike,
    t: ArrayLike,
    width: int,
    height: int,
    name: str = "feature_camera",
    *,
    fovy_only: bool = False,
) -> str:
    """A MuJoCo ``<camera>`` element (for ``<worldbody>``) reproducing an OpenCV pinhole.

    Parameters
    ----------
    K : (3, 3) px
        ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]``, fx, fy > 0.
    R : (3, 3) world->camera rotation;  t : (3,) m, ``r_c = R r + t``
    width, height : int, px, the size it will be rendered at;  name : str
    fovy_only : bool
        ValueError (naming K) unless fx = fy and (cx, cy) = ((W-1)/2, (H-1)/2), i.e. a plain
        ``fovy`` camera (which the interactive viewer also shows right).

    Returns
    -------
    str
        ``<camera name pos xyaxes fovy/>``, or ``resolution sensorsize focalpixel
        principalpixel`` instead of ``fovy`` for other intrinsics. ValueError names a bad
        argument (non-positive size, fx or fy <= 0, skew, a non-rotation R, ...).
    """
    W, H = _positive_int(width, "width"), _positive_int(height, "height")
    K, R, t = _pinhole(K, R, t)
    if not isinstance(name, str) or not name or any(c in name for c in "<>&\"'"):
        raise ValueError(f"name must be a non-empty XML-safe string, got {name!r}")
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    xyaxes = np.concatenate([R[0], -R[1]])
    head = f'<camera name="{name}" pos="{_fmt(-R.T @ t)}" xyaxes="{_fmt(xyaxes)}"'
    px, py = (W - 1) / 2.0 - cx, (H - 1) / 2.0 - cy
    if abs(fx - fy) <= 1e-9 * fy and abs(px) <= 1e-9 and abs(py) <= 1e-9:
        fovy = math.degrees(2.0 * math.atan(H / (2.0 * fy)))
        return f'{head} fovy="{fovy!r}"/>'
    if fovy_only:
        raise ValueError(
            f"K: fx = {fx}, fy = {fy}, (cx, cy) = ({cx}, {cy}) needs fx = fy and the principal "
            f"point at ((W-1)/2, (H-1)/2) = ({(W - 1) / 2}, {(H - 1) / 2}) for a fovy camera"
        )
    return (
        f'{head} resolution="{W} {H}" sensorsize="{W} {H}" focalpixel="{_fmt([fx, fy])}"'
        f' principalpixel="{_fmt([px, py])}"/>'
    )


def sphere_image_centre(
    K: ArrayLike, R: ArrayLike, t: ArrayLike, centres: ArrayLike, radius: float
) -> Array:
    """Exact centres (= area centroids) of the ellipses spheres image to: (N, 2) px for world
    centres (N, 3) m and a radius (m); NaN for a sphere not wholly in front of the camera.
    Minus ``cv2.projectPoints`` of the centres, it is the perspective bias (module docstring).
    """
    K, R, t = _pinhole(K, R, t)
    C = np.atleast_2d(np.asarray(centres, dtype=np.float64)) @ R.T + t
    d, s = np.linalg.norm(C, axis=1), np.hypot(C[:, 0], C[:, 1])
    theta = np.arctan2(s, C[:, 2])
    with np.errstate(invalid="ignore", divide="ignore"):
        alpha = np.arcsin(np.clip(radius / d, 0.0, 1.0))
        rho = np.sin(2 * theta) / (np.cos(2 * theta) + np.cos(2 * alpha))
        n = np.where(s[:, None] > 0, C[:, :2] / s[:, None], 0.0)
    out = np.column_stack([K[0, 0] * rho * n[:, 0] + K[0, 2], K[1, 1] * rho * n[:, 1] + K[1, 2]])
    out[(C[:, 2] <= 0) | (theta + alpha >= math.pi / 2)] = np.nan
    return out


class RenderedCamera:
    """Offscreen renderer of one camera (name or id) of an MjModel, (width, height) px.

    ``multisamples`` (optional): the anti-aliasing samples per pixel of the offscreen buffer
    (MuJoCo's ``vis.quality.offsamples``, set on the model; None keeps the model's, 4 by
    default). Measured on ``planar-mujoco`` (1280 x 1024, a 4 mm marker): 4 samples, tracked
    centroids within a mean 0.052 px (max 0.10) of the analytic projection at ~25 ms a frame;
    0 samples, 0.077 px (max 0.18) at ~4 ms. The model's ``vis.global_.offwidth/offheight``
    are raised to the size when smaller. Raises
    ValueError for a non-positive size, an unknown camera, or an intrinsic (``sensorsize``)
    camera whose ``resolution`` is not (width, height).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        camera: str | int,
        width: int,
        height: int,
        multisamples: int | None = None,
    ):
        self.width, self.height = _positive_int(width, "width"), _positive_int(height, "height")
        if multisamples is not None:
            if isinstance(multisamples, bool) or not isinstance(multisamples, (int, np.integer)) \
                    or not 0 <= multisamples <= MAX_MULTISAMPLES:  # fmt: skip
                raise ValueError(f"multisamples must be a whole number 0..{MAX_MULTISAMPLES}, "
                                 f"got {multisamples!r}")  # fmt: skip
            model.vis.quality.offsamples = int(multisamples)  # read when the context is made
        obj = mujoco.mjtObj.mjOBJ_CAMERA
        cid = mujoco.mj_name2id(model, obj, camera) if isinstance(camera, str) else int(camera)
        if not 0 <= cid < model.ncam:
            raise ValueError(f"camera {camera!r} is not a camera of the model")
        self.camera_id = cid
        res = tuple(int(v) for v in model.cam_resolution[cid])
        if np.all(model.cam_sensorsize[cid] > 0) and res != (self.width, self.height):
            raise ValueError(f"width, height {self.width, self.height} != resolution {res}")
        g = model.vis.global_
        g.offwidth, g.offheight = max(g.offwidth, self.width), max(g.offheight, self.height)
        self._renderer: mujoco.Renderer | None = _make_renderer(model, self.height, self.width)

    def render(self, data: mujoco.MjData) -> NDArray[np.uint8]:
        """(H, W, 3) uint8 RGB image (row 0 at the top) of ``data`` (after ``mj_forward``)."""
        if self._renderer is None:
            raise RuntimeError("RenderedCamera is closed")
        self._renderer.update_scene(data, camera=self.camera_id)
        return self._renderer.render()

    def close(self) -> None:
        """Free the GL context (call it: MuJoCo's EGL teardown at exit is noisy)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __enter__(self) -> RenderedCamera:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class FeatureSample(NamedTuple):
    """What :meth:`FeatureCamera.sample` returns: ``t_frame`` (s) when the delivered frame was
    rendered; its features ``x`` (P, 2) px (NaN: not found) and ``found`` (P,); ``xdot`` (P, 2)
    px/s = (x_k - x_{k-1}) / (t_k - t_{k-1}) with the frame before it (0 before there is one,
    NaN where either lost the marker); ``new_frame``: not delivered before."""

    t_frame: float
    x: Array
    xdot: Array
    found: NDArray[np.bool_]
    new_frame: bool


class FeatureCamera:
    """A :class:`RenderedCamera` and a :class:`MarkerTracker` at ``rate`` Hz, with latency.

    Frame k is due at ``t0 + k / rate`` (s); a :meth:`sample` at or after a due time renders
    ``data`` as it is then (one frame per call, however many were due). It delivers the frame
    ``latency_frames`` (>= 0) frames before the newest (until there are that many, the oldest).
    """

    def __init__(
        self,
        camera: RenderedCamera,
        tracker: MarkerTracker,
        rate: float = 100.0,
        latency_frames: int = 1,
        t0: float = 0.0,
    ):
        if not (math.isfinite(rate) and rate > 0.0):
            raise ValueError(f"rate must be > 0 Hz, got {rate}")
        if (
            isinstance(latency_frames, bool)
            or int(latency_frames) != latency_frames
            or (latency_frames < 0)
        ):
            raise ValueError(f"latency_frames must be >= 0, got {latency_frames}")
        self.camera, self.tracker = camera, tracker
        self.rate = float(rate)
        self.latency_frames = int(latency_frames)
        self.t0 = float(t0)
        self.reset()

    def reset(self) -> None:
        """Forget all frames (and the tracker's previous positions)."""
        self._frames: deque = deque(maxlen=self.latency_frames + 2)
        self._k_next, self._last_t, self._delivered = 0, -math.inf, math.nan
        self.tracker.reset()

    def sample(self, t: float, data: mujoco.MjData) -> FeatureSample:
        """Features at time t (s), rendering ``data`` when a frame is due (ValueError when t
        goes backwards or precedes t0)."""
        if t < self._last_t:
            raise ValueError(f"t = {t} s is before the previous sample {self._last_t} s")
        period = 1.0 / self.rate
        due = self.t0 + self._k_next * period
        if t >= due - 1e-9 * period:
            x, found = self.tracker.track(self.camera.render(data))
            self._frames.append((float(t), x, found))
            self._k_next = math.floor((t - self.t0) / period + 1e-9) + 1
        self._last_t = t
        if not self._frames:
            raise ValueError(f"t = {t} s is before the first frame at t0 = {self.t0} s")
        i = max(len(self._frames) - 1 - self.latency_frames, 0)
        tk, xk, fk = self._frames[i]
        if i > 0:
            tp, xp, fp = self._frames[i - 1]
            xdot = (xk - xp) / (tk - tp)
            xdot[~(fk & fp)] = np.nan
        else:
            xdot = np.where(fk[:, None], np.zeros_like(xk), np.nan)
        new = tk != self._delivered
        self._delivered = tk
        return FeatureSample(tk, xk.copy(), xdot, fk.copy(), new)
