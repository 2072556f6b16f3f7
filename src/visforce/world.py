"""The scenario's world as objects: the truth (arm, surface, camera), the belief's fixed models
(the estimated camera and surface), the desired image path, and the types of one built run.

These factories read a scenario's plain values (``Scenario.values``, a nested mapping) and import
nothing of the harness or the analysis, so that every module may build from a scenario without an
import circle: the harness (:mod:`visforce.experiment`), the scenario's consistency checks
(:mod:`visforce.task_checks`), the figures and the analysis. Which world a factory belongs to is
in its name: ``true_*`` for the simulator and the analysis only, ``estimated_*`` for the
controller (built from ``estimates`` alone).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from visforce.camera import Camera
from visforce.estimators.rbf import RBFNetwork
from visforce.plant import ConstrainedPlant
from visforce.robot import PlanarArm
from visforce.sensors import Sensors
from visforce.surface import PlaneSurface, SineSurface, Surface
from visforce.trajectory import LinearImagePath, SurfaceImagePath, TaskReference

Array = NDArray[np.float64]


# --------------------------------------------------------------------------- truth
def true_surface(v: Mapping[str, Any]) -> Surface:
    """The true constraint surface of a scenario."""
    s = v["surface"]
    if s["kind"] == "plane":
        return PlaneSurface(gamma_s=s["gamma_s"], c=s["c"])
    if s["kind"] == "sine":
        return SineSurface(a=s["a"], b=s["b"])
    raise ValueError(f"unknown surface kind {s['kind']!r}")


def _camera(c: Mapping[str, Any]) -> Camera:
    """A camera from a section holding its keys (``camera`` for the truth, ``estimates`` for
    the belief: both use the same key names)."""
    return Camera(
        focal_length=c["focal_length"],
        depth=c["depth"],
        pixel_scale=tuple(c["pixel_scale"]),
        principal_point=tuple(c["principal_point"]),
        axis_point=tuple(c["axis_point"]),
        tilt_deg=c["tilt_deg"],
    )


def true_camera(v: Mapping[str, Any]) -> Camera:
    """The true camera of a scenario."""
    return _camera(v["camera"])


def true_arm(v: Mapping[str, Any]) -> PlanarArm:
    """The true arm of a scenario."""
    r = v["robot"]
    return PlanarArm(
        link_lengths=np.array(r["link_lengths"]),
        link_masses=np.array(r["link_masses"]),
        com_fractions=np.array(r["com_fractions"]),
        joint_friction=r["joint_friction"],
        gravity=r["gravity"],
    )


def estimated_camera(v: Mapping[str, Any]) -> Camera:
    """The camera the controller believes in (``estimates.*``)."""
    return _camera(v["estimates"])


def estimated_surface(v: Mapping[str, Any]) -> Surface:
    """The controller's fixed surface estimate (it gives d_hat)."""
    est = v["estimates"]
    if v["surface"]["kind"] == "plane":
        return PlaneSurface(gamma_s=est["gamma_s"], c=v["surface"]["c"])
    if v["surface"]["kind"] == "sine":
        return SineSurface(a=est["a"], b=est["b"])
    raise ValueError(f"unknown surface kind {v['surface']['kind']!r}")


def image_path(v: Mapping[str, Any], cam: Camera) -> LinearImagePath | SurfaceImagePath:
    """The desired image path of a scenario.

    ``task.image_path = "line"``: ``x_d = image_start + image_velocity t``. ``"surface"``: the
    image of the true surface (any kind, planes included) from ``image_start``, driven along image
    x at ``image_velocity[0]`` px/s, or along image y at ``image_velocity[1]`` where
    ``image_velocity[0] = 0`` or the surface's image is vertical (see
    :class:`~visforce.trajectory.SurfaceImagePath`).

    Parameters
    ----------
    v : mapping, the scenario's values
    cam : Camera, the true camera

    Raises
    ------
    ValueError
        When a ``"surface"`` path can be driven along neither image axis at the start.
    """
    task = v["task"]
    if task["image_path"] == "line":
        return LinearImagePath(tuple(task["image_start"]), tuple(task["image_velocity"]))
    return SurfaceImagePath(
        cam, true_surface(v), tuple(task["image_start"]), tuple(task["image_velocity"])
    )


def rbf_network(v: Mapping[str, Any]) -> RBFNetwork:
    """The Gaussian RBF layout of the scenario's ``rbf`` section."""
    r = v["rbf"]
    lows = [r["q1_range"][0], r["q2_range"][0]]
    highs = [r["q1_range"][1], r["q2_range"][1]]
    return RBFNetwork.grid(lows, highs, [int(c) for c in r["counts"]], r["width"])


@dataclass(frozen=True)
class Truth:
    """The true parameter vectors, for analysis only (NaN where no constant vector exists)."""

    theta_d: Array
    theta_f: Array
    theta_md: Array
    theta_ki: Array


@dataclass
class Setup:
    """Everything one run needs, built from a scenario."""

    scenario: Any  # visforce.scenario.Scenario
    plant: ConstrainedPlant
    camera: Camera
    sensors: Sensors
    controller: Any  # Cheah2010Controller or a baseline from visforce.control.baselines
    reference: TaskReference
    q0: Array
    qd0: Array
    duration: float
    dt: float
    substeps: int
    truth: Truth
