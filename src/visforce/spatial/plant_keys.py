"""The cross-key checks of a spatial scenario's ``plant.*`` and rendered-feature keys
(:func:`check_plant_keys`, called by :func:`visforce.spatial.world.build_world`): the planar
scenarios' own checks and what the spatial MuJoCo plant adds.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from visforce.scenario_input import ScenarioError
from visforce.task_checks import check_mujoco_keys


def check_plant_keys(v: Mapping[str, Any]) -> None:
    """Cross-key checks of ``plant.*`` and the rendered features: planar scenarios' own
    (:func:`visforce.task_checks.check_mujoco_keys`: rendered features need the MuJoCo plant,
    ``frames`` needs rendered features, no viscous B_t, ``plant.timestep`` dividing the control
    period, solref), then a pinhole truth for rendered features and plane or sphere surfaces.

    Raises
    ------
    ScenarioError
        On the key at fault.
    """
    check_mujoco_keys(v)
    if v["sensors"]["features"] == "rendered" and v["camera"]["model"] != "pinhole":
        raise ScenarioError("camera.model", "rendered features need pinhole cameras")
    if v["plant"]["kind"] != "mujoco":
        return
    if v["surface"]["kind"] not in ("plane", "sphere"):
        raise ScenarioError(
            "surface.kind", f"{v['surface']['kind']}: the MuJoCo plant has plane and sphere "
            "surfaces",
        )  # fmt: skip
    if v["surface"]["kind"] == "sphere" and not v["plant"]["tip_radius"] < v["surface"]["radius"]:
        raise ScenarioError("plant.tip_radius", "must be below the sphere's surface.radius")
