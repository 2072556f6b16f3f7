"""Spatial scenarios as data: the four built-ins load, and malformed input is refused on its key."""

from __future__ import annotations

import pytest

from visforce.scenario import ScenarioError, load_scenario
from visforce.spatial.schema import SPATIAL_SCHEMA

SPATIAL = ["panda-table", "panda-table-affine", "panda-region", "ur5-sphere", "panda-table-mujoco"]


@pytest.mark.parametrize("name", SPATIAL)
def test_builtin_spatial_scenarios_load(name):
    s = load_scenario(name)
    assert s.name == name
    assert set(s.flat()) == set(SPATIAL_SCHEMA)


#: The keys where panda-table departs from the schema's defaults (SPEC 9's reference setting):
#: the documented improvements of its [gains], [controller] and [sensors] sections.
PANDA_TABLE_CHANGES = {
    "gains.alpha": 4.0,
    "gains.K_s": 3.0,
    "controller.rotation": "regularised",
    "controller.qr_ddot": "filtered",
    "controller.qr_ddot_cutoff": 5.0,
    "controller.psi": "tangent",
    "sensors.image_error_cutoff": 10.0,
}


def test_defaults_are_panda_table():
    """The schema's defaults are panda-table with SPEC 9's reference gains and the paper's law;
    panda-table itself differs only in the documented keys."""
    s = load_scenario("panda-table")
    for key, f in SPATIAL_SCHEMA.items():
        if key in ("name", "description"):
            continue
        d = f.default_for(s.values)
        if key in PANDA_TABLE_CHANGES:
            assert s.get(key) == PANDA_TABLE_CHANGES[key] != d, key
        elif d is not None:  # None: no default (estimates.marker_offsets must be given)
            assert s.get(key) == d, key


def test_children_inherit():
    a, r = load_scenario("panda-table-affine"), load_scenario("panda-region")
    assert a.get("camera.model") == "affine" and a.get("noise.enabled") is False
    assert r.get("markers.mode") == "region" and r.get("region.rho") == 10.0
    assert a.get("robot.tool_offset") == [0.01, -0.005, 0.15]


@pytest.mark.parametrize(
    "override, key",
    [
        ("robot.urdf='no/such/arm.urdf'", "robot.urdf"),
        ("robot.urdf='kuka'", "robot.urdf"),
        ("robot.start_posture=[0.0, 0.1, 0.2]", "robot.start_posture"),
        ("robot.joint_friction=[0.1, 0.2]", "robot.joint_friction"),
        ("robot.tool_offset=[0.0, 0.1]", "robot.tool_offset"),
        ("robot.start_tip=[2.0, 0.0, 0.2]", "robot.start_tip"),
        ("markers.offsets=[[0,0,0.05],[0,0.02,0.08],[0.02,0,0.09]]", "markers.offsets"),
        ("estimates.marker_offsets=[]", "estimates.marker_offsets"),
        ("estimates.normal=[0.0, 0.0, 0.0]", "estimates.normal"),
        ("estimates.axes=[0, 0]", "estimates.axes"),
        ("camera.count=2", "camera.positions"),
        ("task.path='arc'", "task.path"),
        ("task.direction=[0.0, 0.0, 1.0]", "task.direction"),
        ("estimates.normal_model='structural'", None),  # valid on panda-table
        ("robot.flange='no_such_frame'", "robot.flange"),
        ("gains.K=[1e-4, 1e-4]", "gains.K"),
        ("markers.names=['a', 'b']", "markers.names"),
        ("markers.names=['a', 'a']", "markers.names"),
        ("estimates.marker_offsets=[[0,0,0.04],[0,0,0.05]]", "estimates.marker_offsets"),
        ("markers.offsets=[[0,0,0.05],[0,0.02,0.08]]", "markers.names"),
    ],
)
def test_malformed_input_names_the_key(override, key):
    if key is None:
        load_scenario("panda-table", [override])
        return
    with pytest.raises(ScenarioError) as exc:
        load_scenario("panda-table", [override])
    assert exc.value.key == key, str(exc.value)


def test_two_cameras_on_the_tip_alone_are_refused():
    ov = [
        "camera.count=2",
        "camera.positions=[[1.25,-0.5,0.9],[1.0,0.6,0.9]]",
        "camera.look_at=[[0.42,0,0.2],[0.42,0,0.2]]",
        "estimates.camera_positions=[[1.26,-0.52,0.9],[1.0,0.6,0.9]]",
        "estimates.camera_look_at=[[0.38,0.05,0.2],[0.42,0,0.2]]",
        "markers.offsets=[]",
        "markers.names=[]",
        "estimates.marker_offsets=[]",
    ]
    with pytest.raises(ScenarioError) as exc:
        load_scenario("panda-table", ov)
    assert exc.value.key == "camera.count"
    # the same two cameras on the tip and the shaft marker: kappa = 8 > n = 7 joints
    with pytest.raises(ScenarioError) as exc:
        load_scenario("panda-table", ov[:5])
    assert exc.value.key == "markers.offsets"


def test_region_needs_markers_and_structural_needs_a_plane():
    with pytest.raises(ScenarioError) as exc:
        load_scenario(
            "panda-region",
            ["markers.offsets=[]", "markers.names=[]", "estimates.marker_offsets=[]"],
        )
    assert exc.value.key == "markers.mode"
    with pytest.raises(ScenarioError) as exc:
        load_scenario("ur5-sphere", ["estimates.normal_model=structural"])
    assert exc.value.key == "estimates.normal_model"


def test_planar_keys_are_refused_with_a_hint():
    with pytest.raises(ScenarioError) as exc:
        load_scenario("panda-table", ["robot.link_lengths=[0.4, 0.5]"])
    assert exc.value.key == "robot.link_lengths"
    assert "planar" in exc.value.message
