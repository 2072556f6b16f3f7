"""The video scene of a spatial scenario (``visforce run --video``): a visible MuJoCo scene of the
TRUE arm, its surface, markers and cameras, from :func:`visforce.spatial.mujoco_mjcf.spatial_mjcf`.
Split from the MJCF writer so that it may read the world's helpers without an import circle.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from visforce.core.camera3 import PinholeCamera
from visforce.render import camera_to_mjcf
from visforce.spatial.mujoco_mjcf import MARKER_COLORS, VIDEO_MARKER_RADIUS, spatial_mjcf
from visforce.spatial.surfaces import Plane3, Sphere
from visforce.spatial.world import make_surface, true_arm, true_marker_offsets, true_pinholes

Array = NDArray[np.float64]


def spatial_video_scene(values: Any) -> tuple[str, list[str], Any]:
    """A visible MuJoCo scene of a spatial scenario's TRUE arm, for rendering a video.

    The MJCF of :func:`spatial_mjcf` (``visible=True``): lit link capsules between the joint
    origins, the tool shaft from the flange to the tip, the surface (a table plane or the
    ball), the markers as coloured emissive spheres of :data:`VIDEO_MARKER_RADIUS`; the
    scenario's true pinholes as cameras ``camera0..`` (``camera.image_size``; camera i's
    features are the log's columns of camera i) and ``"overview"``, a 640 x 480 px view of the
    arm and the start tip from the front right (fovy 50 deg), last. No physics is meant to run
    on it.

    Parameters
    ----------
    values : Mapping or Scenario
        A validated spatial scenario (``robot.urdf`` set).

    Returns
    -------
    xml : str
    camera_names : list of str
        ``["camera0", ..., "overview"]``: the scenario's cameras in order, then the overview.
    qpos_of_q : callable (n,) rad -> (nq,)
        MuJoCo's qpos of a joint vector q (the joints are Pinocchio's, in its order: a copy).
    """
    v = values if isinstance(values, Mapping) else values.values
    r, s = v["robot"], v["surface"]
    arm = true_arm(v)
    surface, _meta = make_surface(s["kind"], s, "surface.")
    if not isinstance(surface, (Plane3, Sphere)):
        raise ValueError(f"surface.kind {s['kind']!r}: the video scene has plane and sphere")
    markers = true_marker_offsets(v)
    tip = surface.project(np.asarray(r["start_tip"], dtype=float))
    aim = 0.5 * (tip + np.array([0.0, 0.0, 0.4]))
    W, H, f = 640, 480, 240.0 / math.tan(math.radians(25.0))
    over = PinholeCamera(f, f, (W - 1) / 2, (H - 1) / 2, (W, H), aim + [1.3, -1.3, 0.7],
                         look_at=aim)  # fmt: skip
    xml, names = [], []
    Wc, Hc = (int(x) for x in v["camera"]["image_size"])
    for i, cam in enumerate(true_pinholes(v)):
        xml.append(camera_to_mjcf(cam.K, cam.R, cam.t, Wc, Hc, name=f"camera{i}"))
        names.append(f"camera{i}")
    xml.append(camera_to_mjcf(over.K, over.R, over.t, W, H, name="overview", fovy_only=True))
    names.append("overview")
    scene = spatial_mjcf(arm, surface, markers=markers, marker_colors=MARKER_COLORS[
        : markers.shape[0]], marker_radius=VIDEO_MARKER_RADIUS, cameras_xml="".join(xml),
        visible=True)  # fmt: skip
    n = arm.n

    def qpos_of_q(q: ArrayLike) -> Array:
        a = np.array(q, dtype=np.float64).reshape(-1)
        if a.size != n or not np.all(np.isfinite(a)):
            raise ValueError(f"q must have {n} finite entries (rad), got {a.size}")
        return a

    return scene, names, qpos_of_q
