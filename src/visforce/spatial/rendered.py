"""Image features of a spatial MuJoCo world (issue 11): rendered and tracked, or MuJoCo's sites
projected exactly; the interface of :class:`~visforce.spatial.sensors.SpatialSensors`.

:class:`SpatialRenderedSensors` wraps a ``SpatialSensors`` (the same noise draws, filters and
image-error low-pass) whose image features come from a
:class:`~visforce.spatial.mujoco_plant.SpatialMujocoPlant`'s model:

* ``features = "rendered"``: one offscreen renderer per camera (``camera<c>`` of the MJCF,
  :func:`visforce.render.camera_to_mjcf` of the true pinhole at ``camera.image_size``), one
  tracked emissive marker per (camera, marker) (:class:`~visforce.render.MarkerTracker`, a
  colour per marker), frames at ``frame_rate`` Hz with ``latency_frames`` frames of latency,
  the features held between frames (:class:`~visforce.render.FeatureCamera`). Image velocity:
  the configured mode applied to the held features (``filtered``, ``difference``), ``true``
  (the analytic velocity, an idealisation) or ``frames`` (the difference of the delivered
  frame and the one before, over their time apart). A marker not found in its camera (outside
  the image, touching its border, behind the camera, occluded) raises :class:`FeatureLost`.
* ``features = "analytic"``: the exact projections of MuJoCo's marker sites (positions and
  velocities from the model, ``mj_objectVelocity``) through the true cameras, no renderer.

Either way ``last_true`` is the TRUE analytic features of the world (for the log and the
analysis), and the render uses an MjData of its own set to (q, qd): the plant's state is not
touched. The renderers are made on first use (:meth:`reset`; building a world to check a
scenario opens no GL context) and freed by :meth:`close`.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from numpy.typing import ArrayLike, NDArray  # noqa: E402

from visforce.render import FeatureCamera, RenderedCamera  # noqa: E402
from visforce.rendered_sensors import FeatureLost  # noqa: E402
from visforce.spatial.reference import stack_features  # noqa: E402
from visforce.spatial.sensors import SpatialSensors  # noqa: E402
from visforce.tracking import MarkerTracker, WindowTracker  # noqa: E402

Array = NDArray[np.float64]

FEATURE_MODES = ("analytic", "rendered")
VELOCITY_MODES = ("filtered", "difference", "true", "frames")

__all__ = ["FEATURE_MODES", "FeatureLost", "SpatialRenderedSensors", "VELOCITY_MODES"]


class SpatialRenderedSensors:
    """Sensors whose image features come from MuJoCo (module docstring).

    Parameters
    ----------
    plant : SpatialMujocoPlant
        Its model has the sites ``marker0..`` and, for rendered features, the marker geoms
        (``marker_colors``) and the cameras ``camera0..`` (``cameras_xml``).
    cameras : list of PinholeCamera / AffineCamera
        The TRUE cameras (the analytic projections; ``image_size`` of each is rendered).
    true_features : callable (q, qd) -> (x (kappa,) px, xdot (kappa,) px/s)
        The world's true features (``last_true``).
    dt : float, s
    features : {"rendered", "analytic"}
    frame_rate : float, Hz;  latency_frames : int >= 0
    image_velocity : {"filtered", "difference", "true", "frames"} ("frames": rendered only)
    image_sigma, force_sigma, force_bias, image_velocity_cutoff, image_error_cutoff, seed
        As :class:`~visforce.spatial.sensors.SpatialSensors`.
    """

    def __init__(
        self,
        plant,
        cameras: list,
        true_features,
        dt: float,
        *,
        features: str = "rendered",
        frame_rate: float = 100.0,
        latency_frames: int = 1,
        image_velocity: str = "frames",
        image_sigma: float = 0.0,
        force_sigma: float = 0.0,
        force_bias: float = 0.0,
        image_velocity_cutoff: float = 20.0,
        image_error_cutoff: float = 0.0,
        seed: int = 0,
        multisamples: int | None = None,
    ) -> None:
        if features not in FEATURE_MODES:
            raise ValueError(f"features must be one of {FEATURE_MODES}, got {features!r}")
        if image_velocity not in VELOCITY_MODES:
            raise ValueError(f"image_velocity must be one of {VELOCITY_MODES}")
        if image_velocity == "frames" and features != "rendered":
            raise ValueError('image_velocity "frames" needs features = "rendered"')
        if not (isinstance(frame_rate, (int, float)) and 0 < frame_rate < float("inf")):
            raise ValueError(f"frame_rate must be > 0 Hz, got {frame_rate!r}")
        if isinstance(latency_frames, bool) or not isinstance(latency_frames, (int, np.integer)) \
                or latency_frames < 0:  # fmt: skip
            raise ValueError(f"latency_frames must be an integer >= 0, got {latency_frames!r}")
        model = getattr(plant, "model", None)
        if not isinstance(model, mujoco.MjModel) or not getattr(plant, "marker_sites", None):
            raise ValueError("plant must be a SpatialMujocoPlant with marker sites")
        self.model, self.cameras = model, list(cameras)
        self.sites = list(plant.marker_sites)
        P, C = len(self.sites), len(self.cameras)
        obj = mujoco.mjtObj
        if features == "rendered":
            colors = plant.marker_colors
            if colors is None or any(
                mujoco.mj_name2id(model, obj.mjOBJ_GEOM, f"marker{k}") < 0 for k in range(P)
            ):
                raise ValueError("plant has no marker geoms: build it with marker_colors")
            for c in range(C):
                if mujoco.mj_name2id(model, obj.mjOBJ_CAMERA, f"camera{c}") < 0:
                    raise ValueError(f"plant's model has no camera 'camera{c}' (cameras_xml)")
            self._colors = np.asarray(colors, dtype=float)
        self.mode, self.frame_rate, self.latency_frames = features, frame_rate, latency_frames
        self.multisamples = multisamples
        self.image_velocity, self.kappa, self.P, self.C = image_velocity, 2 * P * C, P, C
        self._true_features = true_features
        self._cur = (np.zeros(self.kappa), np.zeros(self.kappa))
        self._base = SpatialSensors(
            lambda q, qd: self._cur, self.kappa, dt, image_sigma, force_sigma, force_bias,
            "true" if image_velocity == "frames" else image_velocity, image_velocity_cutoff,
            image_error_cutoff, seed,
        )  # fmt: skip
        self._data = mujoco.MjData(model)
        self._v6 = np.zeros(6)
        self.feature_cameras: list[FeatureCamera] | None = None
        self.last_true = (np.zeros(self.kappa), np.zeros(self.kappa))
        self.last_samples: list | None = None

    # the fields SpatialSensors has (seed, dt, image_sigma, ...)
    def __getattr__(self, name: str):
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(self._base, name)

    def _open(self) -> None:
        if self.mode != "rendered" or self.feature_cameras is not None:
            return
        fcs = []
        for c, cam in enumerate(self.cameras):
            W, H = (int(s) for s in cam.image_size)
            rc = RenderedCamera(self.model, f"camera{c}", W, H, self.multisamples)
            tracker = WindowTracker(MarkerTracker(self._colors))
            fcs.append(FeatureCamera(rc, tracker, self.frame_rate, self.latency_frames))
        self.feature_cameras = fcs

    def reset(self, seed: int | None = None) -> None:
        """As :meth:`SpatialSensors.reset`; also opens the renderers (once) and forgets the
        frames."""
        self._base.reset(seed)
        self._open()
        for fc in self.feature_cameras or []:
            fc.reset()
        self.last_samples = None
        self.last_true = (np.zeros(self.kappa), np.zeros(self.kappa))

    def _set(self, q: ArrayLike, qd: ArrayLike) -> mujoco.MjData:
        d = self._data
        d.qpos[:] = np.asarray(q, dtype=np.float64).reshape(-1)
        d.qvel[:] = np.asarray(qd, dtype=np.float64).reshape(-1)
        mujoco.mj_kinematics(self.model, d)
        return d

    def site_features(self, q: ArrayLike, qd: ArrayLike) -> tuple[Array, Array]:
        """The exact projections (kappa,) px and velocities (kappa,) px/s of MuJoCo's marker
        sites at (q rad, qd rad/s) in the true cameras (marker-major, as the world's)."""
        m, d = self.model, self._set(q, qd)
        mujoco.mj_comPos(m, d)
        mujoco.mj_comVel(m, d)
        P = np.empty((self.P, 1, 3))
        V = np.empty((self.P, 1, 3))
        for k, s in enumerate(self.sites):
            P[k, 0] = d.site_xpos[s]
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, s, self._v6, 0)
            V[k, 0] = self._v6[3:]
        x, xd = stack_features(self.cameras, P, V)
        return x[0], xd[0]

    def render_samples(self, t: float, q: ArrayLike, qd: ArrayLike) -> list:
        """Each camera's :class:`~visforce.render.FeatureSample` at time t (s) with the arm at
        (q, qd) (rendered features only)."""
        self._open()
        d = self._set(q, qd)
        mujoco.mj_camlight(self.model, d)
        out = [fc.sample(float(t), d) for fc in self.feature_cameras]  # type: ignore[union-attr]
        self.last_samples = out
        return out

    def rendered_features(self, t: float, q: ArrayLike, qd: ArrayLike) -> tuple[Array, Array]:
        """The held rendered features (kappa,) px and their frame difference (kappa,) px/s.

        Raises
        ------
        FeatureLost
            When a camera's delivered frame did not find a marker.
        """
        s = self.render_samples(t, q, qd)
        x, xd = np.empty(self.kappa), np.empty(self.kappa)
        for c, sc in enumerate(s):
            for k in range(self.P):
                if not sc.found[k]:
                    raise FeatureLost(f"marker {k} is not found in camera {c}'s frame of "
                                      f"t = {sc.t_frame:.4f} s")  # fmt: skip
                j = 2 * (k * self.C + c)
                x[j : j + 2], xd[j : j + 2] = sc.x[k], sc.xdot[k]
        return x, xd

    def measure(
        self, t: float, q: Array, qd: Array, lam: float, x_d: Array, xd_d: Array
    ) -> tuple[Array, Array, float]:
        """One sample, as :meth:`SpatialSensors.measure` (same arguments and returns); the
        image features are MuJoCo's (module docstring). Raises FeatureLost (rendered)."""
        truth = self._true_features(q, qd)
        if self.mode == "analytic":
            self._cur = self.site_features(q, qd)
        else:
            x, xd = self.rendered_features(t, q, qd)
            self._cur = (x, xd if self.image_velocity == "frames" else truth[1])
        out = self._base.measure(t, q, qd, lam, x_d, xd_d)
        self.last_true = truth
        return out

    def close(self) -> None:
        """Free the GL contexts (the renderers reopen on the next :meth:`reset`)."""
        for fc in self.feature_cameras or []:
            fc.camera.close()
        self.feature_cameras = None

    def __enter__(self) -> SpatialRenderedSensors:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def world_sensors(v, world, pinholes: list) -> SpatialRenderedSensors:
    """The sensors of a spatial scenario on the MuJoCo plant: ``sensors.features`` from the
    world's plant (rendered through ``pinholes``, the true pinholes; analytic through
    ``world.cameras``), the noise of ``noise.*`` as :class:`SpatialSensors`."""
    s, noise = v["sensors"], v["noise"]
    on = noise["enabled"]
    cams = pinholes if s["features"] == "rendered" else world.cameras
    return SpatialRenderedSensors(
        world.plant, cams, world.features, world.dt, features=s["features"],
        frame_rate=s["frame_rate"], latency_frames=s["latency_frames"],
        image_velocity=s["image_velocity"], image_sigma=noise["image_sigma"] if on else 0.0,
        force_sigma=noise["force_sigma"] if on else 0.0, force_bias=noise["force_bias"],
        image_velocity_cutoff=s["image_velocity_cutoff"],
        image_error_cutoff=s["image_error_cutoff"], seed=v["sim"]["seed"],
        multisamples=s["multisamples"],
    )  # fmt: skip
