"""Videos of a run seen by its camera (issue 11): the arm rendered offscreen by MuJoCo, and drawn
on it with OpenCV the desired image path, the desired point now, the measured features, the true
projection of the tip, a region's disc and a line of text (t, lambda, lambda_d).

Two layers:

* :func:`render_video`, general: a compiled MuJoCo model, one of its cameras, a frame size, the
  ``qpos`` of each frame and a :class:`~visforce.video_frames.VideoOverlay` (pixel coordinates
  of the rendered image); it writes MP4 (OpenCV's ``cv2.VideoWriter``, fourcc ``mp4v``) or,
  when that writer cannot be opened, an animated GIF (Pillow) beside it. A spatial world plugs
  in through a function ``(values) -> (mjcf_xml, camera_names, qpos_of_q)``:
  :func:`write_scene_video`.
* :func:`write_run_video`, the planar glue: any planar scenario, rigid or MuJoCo plant. The log's
  ``q`` is replayed in the MJCF of :func:`visforce.mujoco_mjcf.planar_mjcf` (the same arm and
  surface, so the same kinematics) with the scenario's camera as a MuJoCo camera (the pinhole of
  :func:`visforce.rendered_sensors.pinhole_of`, scaled to the video's size).

Frames are sampled from the log at ``fps / speed`` per simulated second (``speed`` 1: real time),
each the nearest logged sample (no interpolation). Scaling an image of W x H px to W' x H' keeps
the pixel-centre convention of :mod:`visforce.render` (pixel (i, j) centred at (j, i)): a point
maps as ``u' = s_u u + (s_u - 1) / 2`` (s_u = W'/W; likewise v), and the intrinsics as ``fx' =
s_u fx``, ``cx' = s_u cx + (s_u - 1) / 2``.

The video is analysis: besides the controller's own signals (``x_meas``, ``x_d``) it draws the
truth (``x``, the true projection; the true surface's image). The controller never sees it.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from numpy.typing import ArrayLike, NDArray  # noqa: E402

from visforce.render import RenderedCamera  # noqa: E402
from visforce.video_frames import (  # noqa: E402
    LEGEND,
    FrameWriter,
    VideoOverlay,
    check_positive,
    draw_overlay,
    scale_points,
)

Array = NDArray[np.float64]

DEFAULT_FPS = 25.0


def frame_indices(t: ArrayLike, fps: float = DEFAULT_FPS, speed: float = 1.0) -> NDArray[np.intp]:
    """Indices of the logged samples shown as frames.

    Frame k shows the sample nearest to ``t[0] + k speed / fps`` (s), for every such time up to
    ``t[-1]`` (ties: the earlier sample).

    Parameters
    ----------
    t : (N,) s, non-decreasing sample times
    fps : float, frames per second of the video (> 0)
    speed : float, simulated seconds per video second (> 0; 1 = real time)

    Returns
    -------
    (F,) int, F = floor((t[-1] - t[0]) fps / speed) + 1 (0 for an empty log)
    """
    fps, speed = check_positive(fps, "fps"), check_positive(speed, "speed")
    t = np.asarray(t, dtype=np.float64).reshape(-1)
    if t.size == 0:
        return np.zeros(0, dtype=np.intp)
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0):
        raise ValueError("t must be finite and non-decreasing (the log's sample times, s)")
    step = speed / fps
    n = int(math.floor((t[-1] - t[0]) / step * (1 + 1e-12))) + 1
    tf = t[0] + step * np.arange(n)
    hi = np.clip(np.searchsorted(t, tf), 1, t.size - 1) if t.size > 1 else np.zeros(n, np.intp)
    lo = np.maximum(hi - 1, 0)
    return np.where(np.abs(t[hi] - tf) < np.abs(tf - t[lo]), hi, lo).astype(np.intp)


@dataclass(frozen=True)
class VideoResult:
    """What :func:`render_video` wrote: ``path``, ``n_frames``, ``fallback`` (why a GIF, or "")."""

    path: Path
    n_frames: int
    fallback: str = ""


def render_video(
    model: mujoco.MjModel | str,
    camera: str,
    size: tuple[int, int],
    qpos: ArrayLike,
    overlay: VideoOverlay,
    path: str | os.PathLike[str],
    fps: float = DEFAULT_FPS,
    *,
    scene_option: mujoco.MjvOption | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> VideoResult:
    """Render ``qpos`` frame by frame through ``camera``, draw ``overlay`` on it, write a video.

    Parameters
    ----------
    model : MjModel or MJCF XML str
    camera : str, the name of a camera of the model
    size : (width, height) px of the frames (a ``resolution`` camera's own)
    qpos : (F, nq), the model's joint positions of each frame (``mj_kinematics`` of each)
    overlay : VideoOverlay with F frames, in the rendered image's px
    path : the ``.mp4`` (or ``.gif``) file to write
    fps : float, frames per second (> 0)
    scene_option : MjvOption, optional: the geom groups etc. shown (default MuJoCo's)
    progress : callable(k_done, F), optional, after each frame

    Returns
    -------
    VideoResult (the path written may be the ``.gif`` fallback). A ``KeyboardInterrupt`` while
    rendering closes the file with the frames so far and propagates.
    """
    fps = check_positive(fps, "fps")
    if isinstance(model, str):
        model = mujoco.MjModel.from_xml_string(model)
    qpos = np.asarray(qpos, dtype=np.float64)
    if qpos.ndim != 2 or qpos.shape[1] != model.nq:
        raise ValueError(f"qpos must be (F, nq) = (F, {model.nq}), got shape {qpos.shape}")
    if qpos.shape[0] != overlay.n_frames:
        raise ValueError(f"qpos has {qpos.shape[0]} frames, overlay {overlay.n_frames}")
    W, H = int(size[0]), int(size[1])
    data = mujoco.MjData(model)
    with RenderedCamera(model, camera, W, H) as cam, FrameWriter(path, fps, (W, H)) as out:
        r = cam._renderer
        for k in range(qpos.shape[0]):
            data.qpos[:] = qpos[k]
            mujoco.mj_kinematics(model, data)
            mujoco.mj_camlight(model, data)
            r.update_scene(data, camera=cam.camera_id, scene_option=scene_option)
            out.write(draw_overlay(np.ascontiguousarray(r.render()), overlay, k))
            if progress is not None:
                progress(k + 1, qpos.shape[0])
    return VideoResult(out.path, out.n_frames, out.fallback)


def _column_text(log: Mapping[str, Any], idx: NDArray[np.intp]) -> list[str]:
    """The per-frame text line: t, lambda (the true force) and lambda_d."""

    def col(key: str) -> Array:
        a = log.get(key) if isinstance(log, Mapping) else None
        return np.full(idx.size, np.nan) if a is None else np.asarray(a, float).reshape(-1)[idx]

    t, lam, lam_d = col("t"), col("lam"), col("lam_d")
    return [f"t = {a:6.2f} s   lambda = {b:6.2f} N   lambda_d = {c:6.2f} N"
            for a, b, c in zip(t, lam, lam_d, strict=True)]  # fmt: skip


def write_scene_video(
    scene: tuple[str, list[str], Callable[[Array], Array]],
    log: Any,
    path: str | os.PathLike[str],
    *,
    camera_index: int = 0,
    fps: float = DEFAULT_FPS,
    speed: float = 1.0,
    progress: Callable[[int, int], None] | None = None,
) -> VideoResult:
    """The video of a spatial run (or any log of ``2 P C`` feature columns) from a scene function's
    result ``(mjcf_xml, camera_names, qpos_of_q)``: camera ``camera_index``'s view, rendered at its
    ``resolution`` (else ``log.meta["figures"]["image_size"][c]``), with marker k's columns ``2 (k C
    + c)`` of ``x_meas``, ``x_d``, ``x`` and the region discs of ``meta["figures"]["region"]``."""
    xml, names, qpos_of_q = scene
    data = log.data if hasattr(log, "data") else log
    meta = (getattr(log, "meta", {}) or {}).get("figures", {}) or {}
    n_cam = len(names)
    if not 0 <= camera_index < n_cam:
        raise ValueError(f"camera_index must be in 0..{n_cam - 1}, got {camera_index!r}")
    model = mujoco.MjModel.from_xml_string(xml)
    cid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, names[camera_index])
    if cid < 0:
        raise ValueError(
            f"camera_names[{camera_index}] = {names[camera_index]!r} is not in the MJCF"
        )
    res = tuple(int(v) for v in model.cam_resolution[cid])
    if not np.all(model.cam_sensorsize[cid] > 0):
        sizes = meta.get("image_size") or []
        if len(sizes) <= camera_index:
            raise ValueError("the camera has no resolution and the log no meta image_size")
        res = tuple(int(round(v)) for v in sizes[camera_index])
    idx = frame_indices(data["t"], fps, speed)
    kp = np.asarray(data["x_d"]).shape[1]
    P = kp // (2 * n_cam)
    if P < 1 or kp != 2 * P * n_cam:
        raise ValueError(f"log x_d has {kp} columns, not 2 P C for C = {n_cam} cameras")
    cols = np.array([[2 * (k * n_cam + camera_index) + i for i in (0, 1)] for k in range(P)])

    def feat(key: str) -> Array | None:
        a = data.get(key) if isinstance(data, Mapping) else None
        return None if a is None else np.asarray(a, float)[idx][:, cols]

    reg = meta.get("region") or {}
    rho = np.full(P, np.nan)
    for k in reg.get("markers", []):
        rho[int(k)] = float(reg.get("rho_px", np.nan))
    x_d = np.asarray(data["x_d"], float)
    paths = [x_d[:, cols[k]] for k in range(P) if not np.isfinite(rho[k])]
    overlay = VideoOverlay(feat("x_meas"), feat("x_d"), feat("x"), paths, (), rho,
                           _column_text(data, idx), LEGEND)  # fmt: skip
    q = np.asarray(data["q"], float)[idx]
    qpos = np.array([qpos_of_q(qk) for qk in q]).reshape(idx.size, model.nq)
    return render_video(model, names[camera_index], res, qpos, overlay, path, fps,
                        progress=progress)  # fmt: skip


# --------------------------------------------------------------------------- planar glue
VIDEO_CAMERA = "video_camera"
#: the rods drawn this far (m) behind the robot plane, seen from the camera: the marker in front
_ROD_BEHIND = 0.02
#: the tip marker's radius in the video, m (twice the feature camera's: visible when scaled)
VIDEO_MARKER_RADIUS = 0.008


def _video_size(image_size: ArrayLike, max_width: int) -> tuple[int, int]:
    """Even (W', H') px of at most ``max_width`` wide, the aspect of ``image_size``."""
    W, H = (float(v) for v in np.asarray(image_size, dtype=np.float64).reshape(2))
    s = min(1.0, max_width / W)
    return max(2, 2 * int(round(s * W / 2))), max(2, 2 * int(round(s * H / 2)))


def planar_video_scene(
    values: Mapping[str, Any], max_width: int = 640, marker_radius: float = VIDEO_MARKER_RADIUS
) -> tuple[mujoco.MjModel, tuple[int, int], tuple[float, float]]:
    """The MuJoCo model a planar scenario's video is rendered with.

    The MJCF of :func:`~visforce.mujoco_mjcf.planar_mjcf` (the true arm and surface) with the
    emissive tip marker of :func:`~visforce.rendered_sensors.render_options` (radius
    ``marker_radius`` m, centred on the tool point h(q)) and the true camera as
    the MuJoCo camera ``VIDEO_CAMERA``, scaled to at most ``max_width`` px wide. Only its visuals
    are changed after compiling (the video replays kinematics, no physics): headlight on, the link
    capsules shown, grey, moved 20 mm behind the robot plane so that the marker is in front, the
    tip sphere and the surface's geoms hidden (the surface is drawn as its image instead).

    Returns
    -------
    model : MjModel;  size : (W', H') px;  scale : (s_u, s_v), the video's px per image px
        (:func:`scale_points`). ValueError (naming the camera field) for a camera without a
        pinhole (:func:`~visforce.rendered_sensors.pinhole_of`) or ``max_width`` < 2.
    """
    from visforce.mujoco_mjcf import planar_mjcf  # noqa: PLC0415
    from visforce.render import camera_to_mjcf  # noqa: PLC0415
    from visforce.rendered_sensors import MARKER_RGB, pinhole_of  # noqa: PLC0415
    from visforce.world import true_arm, true_camera, true_surface  # noqa: PLC0415

    if isinstance(max_width, bool) or not isinstance(max_width, int) or max_width < 2:
        raise ValueError(f"max_width must be an integer >= 2 px, got {max_width!r}")
    K, R, t = pinhole_of(true_camera(values))
    size = _video_size(values["camera"]["image_size"], max_width)
    W, H = (float(v) for v in values["camera"]["image_size"])
    s = (size[0] / W, size[1] / H)
    Ks = K.copy()
    for i in (0, 1):
        Ks[i, i] *= s[i]
        Ks[i, 2] = s[i] * K[i, 2] + (s[i] - 1.0) / 2.0
    cam_xml = camera_to_mjcf(Ks, R, t, size[0], size[1], name=VIDEO_CAMERA)
    marker_radius = check_positive(marker_radius, "marker_radius")
    if marker_radius >= _ROD_BEHIND - 0.01:  # the rods (radius 10 mm) must stay behind it
        raise ValueError(f"marker_radius must be < {_ROD_BEHIND - 0.01} m, got {marker_radius}")
    xml = planar_mjcf(true_arm(values), true_surface(values), marker_rgb=MARKER_RGB,
                      marker_radius=marker_radius, cameras_xml=cam_xml)  # fmt: skip
    model = mujoco.MjModel.from_xml_string(xml)
    model.vis.headlight.ambient[:] = 0.45
    model.vis.headlight.diffuse[:] = 0.5
    for g in range(model.ngeom):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
        if name.startswith("rod"):
            model.geom_group[g] = 0
            model.geom_rgba[g] = (0.55, 0.58, 0.65, 1.0)
            model.geom_pos[g, 2] += _ROD_BEHIND
        elif name != "marker":
            model.geom_group[g] = 5
    return model, size, s


def surface_image(values: Mapping[str, Any], n: int = 801) -> Array:
    """The true surface's image (n, 2) px (the scenario's image; NaN behind the camera): the curve
    ``Psi = 0`` over the arm's reach and 0.2 m beyond, projected by the true camera's pinhole."""
    from visforce.rendered_sensors import pinhole_of  # noqa: PLC0415
    from visforce.surface import PlaneSurface, SineSurface  # noqa: PLC0415
    from visforce.world import true_arm, true_camera, true_surface  # noqa: PLC0415

    reach = float(np.sum(true_arm(values).link_lengths)) + 0.2
    s = np.linspace(-reach, reach, n)
    surf = true_surface(values)
    if isinstance(surf, PlaneSurface):  # r_x + gamma_s r_y + c = 0
        r = np.column_stack([-surf.c - surf.gamma_s * s, s])
    elif isinstance(surf, SineSurface):  # r_y = sin(a r_x + b)
        r = np.column_stack([s, np.sin(surf.a * s + surf.b)])
    else:
        return np.zeros((0, 2))
    K, R, t = pinhole_of(true_camera(values))
    C = np.column_stack([r, np.zeros(n)]) @ R.T + t
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = np.column_stack([K[0, 0] * C[:, 0] / C[:, 2] + K[0, 2],
                              K[1, 1] * C[:, 1] / C[:, 2] + K[1, 2]])  # fmt: skip
    uv[C[:, 2] <= 1e-9] = np.nan
    return uv


def write_run_video(
    values: Mapping[str, Any],
    log: Any,
    path: str | os.PathLike[str],
    fps: float = DEFAULT_FPS,
    *,
    speed: float = 1.0,
    max_width: int = 640,
    progress: Callable[[int, int], None] | None = None,
) -> VideoResult:
    """The camera-view video of a planar run (rigid or MuJoCo plant).

    Parameters
    ----------
    values : mapping, the scenario's values (``Scenario.values``)
    log : RunLog or its ``data`` mapping: ``t`` (N,) s, ``q`` (N, n) rad, ``x_meas``, ``x_d`` and
        (optional) ``x`` (N, 2) px, ``lam``, ``lam_d`` (N,) N
    path : the ``.mp4`` file (a ``.gif`` beside it if MP4 cannot be written)
    fps : float, video frames per second (> 0);  speed : simulated s per video s (> 0)
    max_width : int, px, the video's width at most (the image's aspect is kept)
    progress : callable(k_done, F), optional

    Returns
    -------
    VideoResult: the path written, the frame count, why a GIF (or "").
    """
    fps, speed = check_positive(fps, "fps"), check_positive(speed, "speed")
    data = log.data if hasattr(log, "data") else log
    for key in ("t", "q", "x_meas", "x_d"):
        if key not in data:
            raise ValueError(f"log has no {key!r} array (a planar run's log is needed)")
    model, size, s = planar_video_scene(values, max_width)
    idx = frame_indices(data["t"], fps, speed)
    q = np.asarray(data["q"], dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != model.nq:
        raise ValueError(f"log q must be (N, {model.nq}) rad, got shape {q.shape}")

    def pts(key: str) -> Array | None:
        a = data[key] if key in data else None
        return None if a is None else scale_points(np.asarray(a, float)[idx], s)[:, None, :]

    overlay = VideoOverlay(pts("x_meas"), pts("x_d"), pts("x"),
                           [scale_points(np.asarray(data["x_d"], float), s)],
                           [scale_points(surface_image(values), s)], None,
                           _column_text(data, idx), LEGEND)  # fmt: skip
    return render_video(model, VIDEO_CAMERA, size, q[idx], overlay, path, fps, progress=progress)
