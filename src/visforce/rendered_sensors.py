"""Rendered image features for the planar harness (issue 11): the camera sees a marker.

:func:`pinhole_of` writes the thin-lens :class:`~visforce.camera.Camera` (SPEC section 2) as the
equivalent OpenCV pinhole ``(K, R, t)`` in the robot's world (x, y in the plane, z out of it).
For a point r = (r_x, r_y, 0) of the plane, with ``u = r_x - p_x``, ``v = r_y - p_y``, the camera
frame is ``(X_c, Y_c, Z_c) = (cos(tilt) u, v, depth + sin(tilt) u)`` and the thin lens images it
at ``beta f X_c / (Z_c - f) + u0``: a pinhole of focal length ``fx = beta_u f``, ``fy = beta_v f``
(px), principal point (u0, v0), whose optical centre is at distance ``Z_c - f`` from the point.
So ``r_c = R r + t`` with::

    R = [[cos, 0, -sin], [0, 1, 0], [sin, 0, cos]],   t = (-cos p_x, -p_y, depth - f - sin p_x)

(a proper rotation: exact for every point of the plane, the tilted camera included). The image
axes follow the robot's x and y (``R = I`` untilted): the camera sits at ``z = -(depth - f)`` and
looks along +z at the plane. The principal point may be anywhere (the paper's is (0, 0), the
image's corner): :func:`visforce.render.camera_to_mjcf` renders it with ``principalpixel``.

:class:`RenderedSensors` is :class:`~visforce.sensors.Sensors` (same ``measure`` signature, same
noise draws and filters: it calls an inner ``Sensors`` with the rendered features in place of the
true image) whose image feature is the tracked centroid of the emissive tip marker of a
:class:`~visforce.mujoco_plant.MujocoPlant` built with ``**render_options(camera, image_size)``,
rendered by a :class:`~visforce.render.FeatureCamera` at ``frame_rate`` Hz with
``latency_frames`` frames of latency and held between frames. The image velocity is the
configured mode applied to the held features (``"filtered"``, ``"difference"``: the error's
backward difference at the control rate, so it is 0 between frames and a spike at each new
one), ``"true"`` (the analytic one, an idealisation), or ``"frames"``: the difference of the
delivered frame and the one before it, over their time apart (held between frames).

A marker that is not found (outside the image, touching its border, behind the camera) raises
:class:`FeatureLost`, a :class:`~visforce.camera.FeatureBehindCamera`: the harness's existing
``except FeatureBehindCamera`` turns it into status ``"feature_lost"`` once ``measure`` is inside
that ``try``. The render uses a separate MjData set to (q, qd) (``mj_kinematics``,
``mj_camlight``): the plant's own state is not touched.
"""

from __future__ import annotations

import math
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from numpy.typing import ArrayLike, NDArray  # noqa: E402

from visforce.camera import Camera, FeatureBehindCamera  # noqa: E402
from visforce.control.base import Measurement  # noqa: E402
from visforce.render import (  # noqa: E402
    FeatureCamera,
    FeatureSample,
    RenderedCamera,
    camera_to_mjcf,
)
from visforce.sensors import VELOCITY_SOURCES, Sensors  # noqa: E402
from visforce.tracking import MarkerTracker, WindowTracker  # noqa: E402

Array = NDArray[np.float64]

#: image-velocity modes of RenderedSensors: Sensors' and the frames' own difference
RENDERED_VELOCITY_SOURCES = (*VELOCITY_SOURCES, "frames")
#: the tip marker's colour (pure red: emission 1 renders it (255, 0, 0) on black)
MARKER_RGB = (1.0, 0.0, 0.0)
CAMERA_NAME = "feature_camera"


class FeatureLost(FeatureBehindCamera):
    """The rendered camera did not find the marker (the harness's status ``feature_lost``)."""


def pinhole_of(camera: Camera) -> tuple[Array, Array, Array]:
    """The thin-lens camera as the equivalent pinhole: ``(K (3, 3) px, R (3, 3), t (3,) m)``.

    ``r_c = R r + t`` for world points r (m, the robot plane is z = 0); ``cv2.projectPoints``
    with them equals :meth:`Camera.project` on the plane (module docstring). ValueError names a
    camera whose pinhole does not exist (``focal_length``, ``depth - focal_length`` or a pixel
    scale not > 0, or a non-finite entry).
    """
    if not isinstance(camera, Camera):
        raise ValueError(f"camera must be a visforce.camera.Camera, got {type(camera).__name__}")
    f, depth = float(camera.focal_length), float(camera.depth)
    bu, bv = (float(b) for b in camera.pixel_scale)
    u0, v0 = (float(c) for c in camera.principal_point)
    px, py = (float(c) for c in camera.axis_point)
    vals = dict(focal_length=f, depth=depth, pixel_scale=bu * bv, principal_point=u0 + v0,
                axis_point=px + py, tilt_deg=float(camera.tilt_deg))  # fmt: skip
    for name, val in vals.items():
        if not math.isfinite(val):
            raise ValueError(f"camera.{name} must be finite, got {getattr(camera, name)!r}")
    if f <= 0:
        raise ValueError(f"camera.focal_length must be > 0 m, got {f!r}")
    if depth - f <= 0:
        raise ValueError(f"camera.depth {depth} m must exceed focal_length {f} m (pinhole)")
    if bu <= 0 or bv <= 0:
        raise ValueError(f"camera.pixel_scale must be > 0 px/m, got {camera.pixel_scale!r}")
    ct, st = camera._ct_st
    K = np.array([[bu * f, 0.0, u0], [0.0, bv * f, v0], [0.0, 0.0, 1.0]])
    R = np.array([[ct, 0.0, -st], [0.0, 1.0, 0.0], [st, 0.0, ct]])
    t = np.array([-ct * px, -py, depth - f - st * px])
    return K, R, t


def _image_size(image_size: ArrayLike) -> tuple[int, int]:
    try:
        s = [float(v) for v in np.asarray(image_size, dtype=np.float64).reshape(-1)]
    except (TypeError, ValueError):
        s = []
    if len(s) != 2 or not all(math.isfinite(v) and v >= 1 and v == int(v) for v in s):
        raise ValueError(f"image_size must be (width, height) whole px >= 1, got {image_size!r}")
    return int(s[0]), int(s[1])


def render_options(
    camera: Camera,
    image_size: ArrayLike,
    *,
    marker_rgb: tuple[float, float, float] = MARKER_RGB,
    marker_radius: float = 0.004,
    name: str = CAMERA_NAME,
) -> dict:
    """Keyword arguments of :class:`~visforce.mujoco_plant.MujocoPlant` (and ``HarnessPlant``)
    adding the tip marker and the camera ``pinhole_of(camera)`` rendered at ``image_size``
    (width, height) px."""
    W, H = _image_size(image_size)
    xml = camera_to_mjcf(*pinhole_of(camera), W, H, name=name)
    return dict(marker_rgb=tuple(marker_rgb), marker_radius=marker_radius, cameras_xml=xml)


class RenderedSensors:
    """Sensors whose image feature is rendered and tracked (module docstring).

    Parameters
    ----------
    plant : MujocoPlant
        Built with ``**render_options(camera, image_size)`` (its model has the marker geom and
        the camera ``camera_name``); only its model is used (on a MjData of this object's own).
    arm, camera, dt, image_sigma, force_sigma, force_bias, rng, image_velocity_cutoff,
    image_error_cutoff
        As :class:`~visforce.sensors.Sensors` (the image noise is added to the rendered feature).
    image_velocity : {"filtered", "difference", "true", "frames"}
    image_size : (width, height) px, the scenario's ``camera.image_size``
    frame_rate : float, Hz
    latency_frames : int, >= 0
    camera_name : str
    tracker : MarkerTracker or WindowTracker, optional (default: a WindowTracker of one marker
        of the plant's ``marker_rgb``: the whole-image result, ~20x faster)
    multisamples : int, optional
        Anti-aliasing samples per pixel (:class:`~visforce.render.RenderedCamera`; None: the
        model's).
    """

    def __init__(
        self,
        plant,
        arm,
        camera: Camera,
        dt: float,
        *,
        image_size: ArrayLike = (1280, 1024),
        frame_rate: float = 100.0,
        latency_frames: int = 1,
        image_velocity: str = "frames",
        camera_name: str = CAMERA_NAME,
        tracker: MarkerTracker | WindowTracker | None = None,
        multisamples: int | None = None,
        **sensor_options,
    ) -> None:
        if image_velocity not in RENDERED_VELOCITY_SOURCES:
            raise ValueError(f"image_velocity must be one of {RENDERED_VELOCITY_SOURCES}")
        model = getattr(plant, "model", None)
        if not isinstance(model, mujoco.MjModel):
            raise ValueError(f"plant must be a MujocoPlant (with .model), got {type(plant)}")
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "marker") < 0:
            raise ValueError("plant has no marker geom: build it with **render_options(...)")
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera_name) < 0:
            raise ValueError(f"plant's model has no camera {camera_name!r} (camera_name)")
        W, H = _image_size(image_size)
        if not (
            isinstance(frame_rate, (int, float)) and math.isfinite(frame_rate) and frame_rate > 0
        ):
            raise ValueError(f"frame_rate must be > 0 Hz, got {frame_rate!r}")
        if isinstance(latency_frames, bool) or not isinstance(latency_frames, (int, np.integer)) \
                or latency_frames < 0:  # fmt: skip
            raise ValueError(f"latency_frames must be an integer >= 0, got {latency_frames!r}")
        if tracker is None:
            tracker = WindowTracker(MarkerTracker([plant.marker_rgb]))
        if tracker.n_markers != 1:
            raise ValueError(f"tracker must track 1 marker, got {tracker.n_markers}")
        self.image_velocity = image_velocity
        self._frames_mode = image_velocity == "frames"
        self._base = Sensors(
            arm, camera, dt, image_velocity="true" if self._frames_mode else image_velocity,
            **sensor_options,
        )  # fmt: skip
        self.model = model
        self._data = mujoco.MjData(model)
        self.features = FeatureCamera(
            RenderedCamera(model, camera_name, W, H, multisamples),
            tracker,
            frame_rate,
            latency_frames,
        )
        self.last_sample: FeatureSample | None = None

    # the fields Sensors has (read by the harness and make_sensors)
    def __getattr__(self, name: str):
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(self._base, name)

    def reset(self, seed: int | None = None) -> None:
        """As :meth:`Sensors.reset`; also forgets the frames."""
        self._base.reset(seed)
        self.features.reset()
        self.last_sample = None

    def true_image(self, q: Array, qd: Array) -> tuple[Array, Array]:
        """The true (analytic) image position and velocity of the tool, as Sensors."""
        return self._base.true_image(q, qd)

    def render_sample(self, t: float, q: ArrayLike, qd: ArrayLike) -> FeatureSample:
        """The feature camera's sample at time t (s) with the arm at (q rad, qd rad/s)."""
        d = self._data
        d.qpos[:] = np.asarray(q, dtype=np.float64).reshape(-1)
        d.qvel[:] = np.asarray(qd, dtype=np.float64).reshape(-1)
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_camlight(self.model, d)
        s = self.features.sample(float(t), d)
        self.last_sample = s
        return s

    def measure(
        self,
        t: float,
        q: Array,
        qd: Array,
        lam: float,
        x_true: Array,
        xdot_true: Array,
        x_d: Array,
        xd_d: Array,
    ) -> Measurement:
        """One sample, as :meth:`Sensors.measure`; the image is the held rendered feature.

        Raises
        ------
        FeatureLost
            When the delivered frame did not find the marker (no noise is drawn then).
        """
        s = self.render_sample(t, q, qd)
        if not s.found[0]:
            raise FeatureLost(
                f"the rendered marker is not found in the frame of t = {s.t_frame:.4f} s"
            )
        x = s.x[0]
        if self._frames_mode:  # FeatureCamera's first frames give xdot of shape (P, 1): widen it
            xdot = np.array(np.broadcast_to(s.xdot[0], (2,)), dtype=np.float64)
        else:
            xdot = np.asarray(xdot_true, dtype=np.float64)
        return self._base.measure(t, q, qd, lam, x, xdot, x_d, xd_d)

    def close(self) -> None:
        """Free the GL context."""
        self.features.camera.close()

    def __enter__(self) -> RenderedSensors:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
