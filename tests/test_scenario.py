"""Scenario loading, overrides and validation: every bad value is refused with its key named."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from visforce.cli import main
from visforce.scenario import SCHEMA, ScenarioError, load_scenario, parse_override


def test_planar_loads_with_paper_values():
    sc = load_scenario("planar")
    assert sc.get("gains.alpha") == 0.42
    assert sc.get("gains.K") == pytest.approx(300e-6)
    assert sc.get("robot.link_masses") == [17.4, 4.8]
    assert sc.get("surface.c") == -0.52
    assert sc.get("noise.image_sigma") == pytest.approx(math.sqrt(10**0.1), abs=1e-3)


def test_resolved_toml_round_trips(tmp_path):
    sc = load_scenario("planar", ["gains.K=[[3e-4, 0.0], [0.0, 4e-4]]", "sim.seed=7"])
    path = tmp_path / "resolved.toml"
    path.write_text(sc.to_toml())
    again = load_scenario(path)
    assert again.values == sc.values


@pytest.mark.parametrize(
    "text, key, value",
    [
        ("sim.duration=2.5", "sim.duration", 2.5),
        ("gains.K=[[1, 0], [0, 2]]", "gains.K", [[1, 0], [0, 2]]),
        ("controller.rotation=identity", "controller.rotation", "identity"),
        ('controller.rotation="identity"', "controller.rotation", "identity"),
        ("noise.enabled=false", "noise.enabled", False),
        ("task.image_start=[520, 199.5]", "task.image_start", [520, 199.5]),
    ],
)
def test_parse_override(text, key, value):
    assert parse_override(text) == (key, value)


# (override, key expected in the message)
BAD = [
    ("sim.duration=0", "sim.duration"),
    ("sim.duration=-1", "sim.duration"),
    ("sim.duration=nan", "sim.duration"),
    ("sim.duration=inf", "sim.duration"),
    ('sim.duration="ten"', "sim.duration"),
    ("sim.control_rate=0", "sim.control_rate"),
    ("sim.substeps=0", "sim.substeps"),
    ("sim.substeps=1.5", "sim.substeps"),
    ("sim.seed=-3", "sim.seed"),
    ("sim.seed=true", "sim.seed"),
    ("robot.link_lengths=[0.43]", "robot.link_lengths"),
    ("robot.link_lengths=[0.43, -0.43]", "robot.link_lengths"),
    ("robot.link_masses=[17.4, 0]", "robot.link_masses"),
    ("robot.link_masses=[17.4, nan]", "robot.link_masses"),
    ("robot.link_masses=17.4", "robot.link_masses"),
    ("robot.com_fractions=[0.5, 1.5]", "robot.com_fractions"),
    ("robot.joint_friction=-1", "robot.joint_friction"),
    ("robot.gravity=-9.81", "robot.gravity"),
    ("robot.elbow=sideways", "robot.elbow"),
    ("contact.friction=-0.1", "contact.friction"),
    ("surface.kind=sphere", "surface.kind"),
    ("surface.c=-0.3", "task.image_start"),  # the start point is no longer on the surface
    ("camera.focal_length=0", "camera.focal_length"),
    ("camera.depth=0.04", "camera.depth"),
    ("camera.pixel_scale=[10000]", "camera.pixel_scale"),
    ("task.image_start=[5200, 199]", "task.image_start"),  # out of reach
    ("task.image_start=[520, nan]", "task.image_start"),
    ("task.force_amplitude=-5", "task.force_amplitude"),
    ("estimates.focal_length=-0.04", "estimates.focal_length"),
    ("estimates.depth=0.01", "estimates.depth"),
    ("estimates.link_lengths=[0.4, 0]", "estimates.link_lengths"),
    ("estimates.dynamics=exact", "estimates.dynamics"),
    ("gains.alpha=0", "gains.alpha"),
    ("gains.beta=-0.01", "gains.beta"),
    ("gains.gamma=nan", "gains.gamma"),
    ("gains.K=-1", "gains.K"),
    ("gains.K=[[1, 2], [0, 1]]", "gains.K"),  # not symmetric
    ("gains.K=[[1, 2], [2, 1]]", "gains.K"),  # symmetric, not positive definite
    ("gains.K=[[1, 0, 0], [0, 1, 0], [0, 0, 1]]", "gains.K"),  # wrong size
    ("gains.L_ki=[[1, 0], [0, 1]]", "gains.L_ki"),
    ("gains.L_d=0", "gains.L_d"),
    ("noise.enabled=1", "noise.enabled"),
    ("noise.image_sigma=-1", "noise.image_sigma"),
    ("sensors.image_velocity=kalman", "sensors.image_velocity"),
    ("sensors.image_velocity_cutoff=0", "sensors.image_velocity_cutoff"),
    ("controller.rotation=flip", "controller.rotation"),
    ("controller.adapt=yes", "controller.adapt"),
    ("gains.Kp=1", "gains.Kp"),  # unknown
    ("gain.K=1", "gain.K"),  # misspelt section
    ("sim=1", "sim"),
    ("camera.image_size=[500.0, 1024.0]", "task.image_start"),  # the start is off the sensor
    ("camera.image_size=[0.0, 1024.0]", "camera.image_size"),
    ("monitors.contact_lost=maybe", "monitors.contact_lost"),
    ("monitors.rotation_jump_deg=200", "monitors.rotation_jump_deg"),
    ("adaptation.safeguard=clip", "adaptation.safeguard"),
    ("adaptation.radius_ki=0", "adaptation.radius_ki"),
    ("controller.kind=pid", "controller.kind"),
    ("controller.jacobian_inverse=pinv", "controller.jacobian_inverse"),
    ("baseline.K_s=-20", "baseline.K_s"),
    ("noise.force_bias=nan", "noise.force_bias"),
    ("rbf.counts=[8.5, 5]", "rbf.counts"),
]


@pytest.mark.parametrize("override, key", BAD)
def test_bad_value_refused_with_key(override, key):
    with pytest.raises(ScenarioError) as info:
        load_scenario("planar", [override])
    assert info.value.key == key
    assert f"'{key}'" in str(info.value)


@pytest.mark.parametrize("override, key", BAD)
def test_cli_refuses_with_exit_2(override, key, capsys, tmp_path):
    rc = main(["run", "planar", "--set", override, "--out", str(tmp_path), "--no-figures"])
    err = capsys.readouterr().err
    assert rc == 2
    assert key in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "summary.json").exists()


def test_unknown_key_suggests_the_right_one():
    with pytest.raises(ScenarioError, match="did you mean 'gains.alpha'"):
        load_scenario("planar", ["gains.alpah=1"])


def test_missing_key_and_bad_file(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(load_scenario("planar").to_toml().replace("alpha = 0.42\n", ""))
    assert load_scenario(p).get("gains.alpha") == SCHEMA["gains.alpha"].default  # a missing key
    # takes its default (tests/test_scenario_defaults.py)
    p.write_text("[sim\nduration = ")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(p)
    with pytest.raises(ScenarioError, match="unknown scenario"):
        load_scenario("no-such-scenario")


def test_config_text_is_never_run_as_code():
    with pytest.raises(ScenarioError):
        load_scenario("planar", ["sim.duration=__import__('os').getcwd()"])


FLOAT_KEYS = [k for k, f in SCHEMA.items() if f.kind == "float" and f.low is not None]


@settings(max_examples=60, deadline=None)
@given(
    key=st.sampled_from(FLOAT_KEYS),
    value=st.one_of(
        st.just(float("nan")),
        st.just(float("inf")),
        st.just(-float("inf")),
        st.text(max_size=5),
        st.booleans(),
        st.lists(st.floats(allow_nan=True), max_size=3),
    ),
)
def test_random_bad_values_always_give_a_clean_refusal(key, value):
    with pytest.raises(ScenarioError) as info:
        load_scenario("planar", [(key, value)])
    assert info.value.key == key


@settings(max_examples=40, deadline=None)
@given(st.text(min_size=1, max_size=30))
def test_random_override_text_never_tracebacks(text):
    """Any --set text either loads or is refused with a ScenarioError (never another error)."""
    try:
        load_scenario("planar", [text])
    except ScenarioError:
        pass
