"""`visforce compare --plants` (issue 11): the rigid plant against MuJoCo, analytic and rendered
features; the contact figures (penetration, slip, lost contact) and `contact_lost` on MuJoCo.

Measured (planar-mujoco, noise off, 1.5 s, rigid against MuJoCo with analytic features): the
image within 4.4e-3 px, lambda within 1.3e-2 N after 0.1 s, the table's image RMS 1.7e-3 px and
force RMS 1.5e-6 N apart, penetration 1.6e-15 against 2.3e-6 m (the first 2 ms; 4.5e-8 m after
0.1 s, 2.3e-9 m/N), the slip 8.1e-5 m shorter on MuJoCo (the 5 mm tip sphere turning with the
last link). The bounds leave a factor of ~3.
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import visforce.experiment as experiment
from visforce.analysis import monitors
from visforce.analysis.metrics import contact_metrics, slip_speed
from visforce.cli import main
from visforce.experiment import build
from visforce.plantcompare import CSV_COLUMNS, PLANTS, plant_overrides, run_plants
from visforce.runlog import RunLog
from visforce.scenario import ScenarioError, load_scenario
from visforce.surface import PlaneSurface, SineSurface
from visforce.world import true_arm

# lambda_d = 2 + 5 sin(2 t) N dips below zero from t = 1.78 s: the controller pulls
DIPPING = ["task.force_mean=2", "task.force_amplitude=5", "sim.duration=2.5"]


@pytest.fixture
def keep_logs(monkeypatch):
    """Each run's log by its plant row, as experiment.run returned it."""
    logs: dict[str, RunLog] = {}
    real = experiment.run

    def keeping(sc, progress=None):
        log, summary = real(sc, progress)
        key = "rigid" if sc.get("plant.kind") == "rigid" else f"mujoco-{sc.get('sensors.features')}"
        logs[key] = log
        return log, summary

    monkeypatch.setattr(experiment, "run", keeping)
    return logs


# --------------------------------------------------------------------------- the command
def test_the_comparison_writes_three_rows(tmp_path):
    out = tmp_path / "p"
    args = ["compare", "planar-mujoco", "--plants", "--set", "sim.duration=0.5", "--set",
            "sim.seed=3", "--out", str(out), "--quiet"]  # fmt: skip
    assert main(args) == 0
    rows = json.loads((out / "compare.json").read_text())
    assert [r["name"] for r in rows] == list(PLANTS)
    for r in rows:
        assert r["status"] == "completed" and r["t_end"] == pytest.approx(0.499)
        assert r["image_error_rms_px"] > 0 and r["wall_time_s"] > 0
        assert r["penetration_max_m"] >= 0 and r["contact_lost_fraction"] == 0.0
    with (out / "compare.csv").open() as f:
        table = list(csv.DictReader(f))
    assert tuple(table[0]) == CSV_COLUMNS and [r["name"] for r in table] == list(PLANTS)
    for r, c in zip(rows, table, strict=True):  # the CSV holds the JSON's floats bit for bit
        assert float(c["image_error_rms_px"]) == r["image_error_rms_px"]
        assert float(c["slip_minus_rigid_m"]) == r["slip_distance_m"] - rows[0]["slip_distance_m"]
    md = (out / "compare.md").read_text()
    assert all(f"| {n} | completed |" in md for n in PLANTS) and "penetration max [m]" in md
    assert (out / "compare.png").read_bytes()[:4] == b"\x89PNG"
    # each row's scenario records its plant and features, the --set overrides kept
    want = {"rigid": ("rigid", "analytic"), "mujoco-analytic": ("mujoco", "analytic"),
            "mujoco-rendered": ("mujoco", "rendered")}  # fmt: skip
    for name, (kind, features) in want.items():
        sc = load_scenario(str(out / name / "scenario.toml"))
        assert (sc.get("plant.kind"), sc.get("sensors.features")) == (kind, features)
        assert sc.get("sim.seed") == 3 and sc.get("contact.friction") == 0.0


def test_rigid_and_mujoco_agree_on_a_stiff_frictionless_contact(tmp_path, keep_logs):
    sc = load_scenario("planar-mujoco", ["noise.enabled=false", "sim.duration=1.5"])
    rigid, soft = run_plants(sc, tmp_path, figures=False, plants=("rigid", "mujoco-analytic"))
    assert rigid["status"] == soft["status"] == "completed"
    a, b = keep_logs["rigid"], keep_logs["mujoco-analytic"]
    late = a.t >= 0.1
    assert np.abs(a["x"] - b["x"]).max() < 0.015  # px
    assert np.abs(a["lam"] - b["lam"])[late].max() < 0.04  # N
    assert abs(rigid["image_error_rms_px"] - soft["image_error_rms_px"]) < 0.01
    assert abs(rigid["force_error_rms_N"] - soft["force_error_rms_N"]) < 1e-3
    # the soft contact penetrates a little; the rigid plant holds the tool on the surface
    assert rigid["penetration_max_m"] < 1e-12 < 1e-8 < soft["penetration_max_m"] < 1e-5
    # after the start-up the soft contact is a linear spring: depth / lambda within 15 % of its
    # median (measured 2.26-2.40e-9 m/N), so the late depth is the compliance times lambda max
    depth_per_n = -b["psi_dist"][late] / b["lam"][late]
    compliance = np.median(depth_per_n)
    assert np.ptp(depth_per_n) < 0.15 * compliance
    assert soft["penetration_late_max_m"] == pytest.approx(
        compliance * b["lam"][late].max(), rel=0.1
    )
    assert soft["penetration_late_max_m"] < soft["penetration_max_m"]  # the start-up's impact
    # rigid: the tool point slides on the plane, so its slip is its path length
    h = np.array([true_arm(sc.values).forward_kinematics(q) for q in a["q"]])
    path = np.sum(np.linalg.norm(np.diff(h, axis=0), axis=1))
    assert rigid["slip_distance_m"] == pytest.approx(path, rel=2e-3)
    # MuJoCo: the contact point of the 5 mm sphere turning with the last link slides
    # rho * (its rotation) less (the same path to 1e-5 rad)
    turn = abs(np.sum(b["q"][-1]) - np.sum(b["q"][0]))
    rho = sc.get("plant.tip_radius")
    assert abs(rigid["slip_distance_m"] - soft["slip_distance_m"]) == pytest.approx(
        rho * turn, rel=0.2
    )


# --------------------------------------------------------------------------- lost contact
def test_a_separating_mujoco_contact_is_contact_lost_where_the_rigid_surface_pulls(
    tmp_path, keep_logs
):
    sc = load_scenario("planar-mujoco", DIPPING)
    rigid, soft = run_plants(sc, tmp_path, figures=False, plants=("rigid", "mujoco-analytic"))
    a, b = keep_logs["rigid"], keep_logs["mujoco-analytic"]
    # MuJoCo: the tip lets go (lambda exactly 0, the tool above the surface) and the run stops
    assert soft["status"] == "contact_lost" and "left the one-sided surface" in soft["message"]
    assert 1.5 < soft["t_end"] < 2.0 and np.min(b["lam"]) >= 0.0
    assert np.all(b["lam"][-20:] == 0.0) and b["psi_dist"][-1] > 0.0
    assert soft["lambda_negative_fraction"] == 0.0 and soft["contact_lost_fraction"] > 0
    soft_summary = json.loads((tmp_path / "mujoco-analytic" / "summary.json").read_text())
    assert "surface_pulls" not in [w["monitor"] for w in soft_summary["warnings"]]
    # rigid: the two-sided surface pulls the tool (lambda < 0) and holds it on the surface
    rigid_summary = json.loads((tmp_path / "rigid" / "summary.json").read_text())
    found = [rigid["status"], *(w["monitor"] for w in rigid_summary["warnings"])]
    assert "surface_pulls" in found and rigid["lambda_min_N"] < -1.0
    assert np.abs(a["psi_dist"]).max() < 1e-9


@settings(max_examples=60, deadline=None)
@given(st.lists(st.sampled_from([0.0, 0.0, 3.0, -1.0]), min_size=1, max_size=60))
def test_contact_lost_counts_a_zero_force_on_mujoco_only(lam):
    """The monitor on a hand-made lambda against a plain loop over its definition: on MuJoCo
    lambda <= 0 for 20 ms in a row, on the rigid plant lambda < 0."""
    only = [f"monitors.{m}=off" for m in ("diverged", "surface_pulls", "singular",
                                          "feature_lost", "rotation_singular")]  # fmt: skip
    lam = np.array(lam)
    for name, extra, lost in (
        ("planar-mujoco", ["sensors.features=analytic", "sensors.image_velocity=filtered"],
         lambda x: x <= 0.0),
        ("planar", [], lambda x: x < 0.0),
    ):  # fmt: skip
        setup = build(load_scenario(name, [*extra, *only, "sim.duration=0.1"]))
        need = int(np.ceil(setup.scenario.get("monitors.contact_lost_time") / setup.dt - 1e-9))
        run_len, expected = 0, None
        for k, x in enumerate(lam):
            run_len = run_len + 1 if lost(x) else 0
            if run_len >= need:
                expected = k
                break
        log = RunLog({"t": np.arange(lam.size) * setup.dt, "lam": lam})
        got = monitors.trips(log, setup).get("contact_lost")
        assert (got[0] if got else None) == expected


# --------------------------------------------------------------------------- the slip speed
@pytest.mark.parametrize("surface", [PlaneSurface(0.3, -0.5), SineSurface(3.1337, -1.4292)])
def test_slip_speed_is_the_contact_material_points_tangential_velocity(surface):
    """Against a central difference of the sphere's material point at the contact (fixed in
    the last link), projected on the tangent, at random states."""
    arm = true_arm(load_scenario("planar").values)
    rng = np.random.default_rng(5)
    Q = rng.uniform(-2.0, 2.0, (20, 2))
    Qd = rng.uniform(-1.5, 1.5, (20, 2))
    rho, eps = 0.005, 1e-6
    got = slip_speed(arm, surface, Q, Qd, rho)
    for q, qd, v in zip(Q, Qd, got, strict=True):
        h = arm.forward_kinematics(q)
        d = surface.normal(h)
        phi = np.sum(q)
        body = -rho * np.array([[np.cos(phi), np.sin(phi)], [-np.sin(phi), np.cos(phi)]]) @ d

        def point(s, q=q, qd=qd, body=body):
            qs = q + s * qd
            c, sn = np.cos(np.sum(qs)), np.sin(np.sum(qs))
            return arm.forward_kinematics(qs) + np.array([[c, -sn], [sn, c]]) @ body

        vel = (point(eps) - point(-eps)) / (2 * eps)
        assert v == pytest.approx(-d[1] * vel[0] + d[0] * vel[1], abs=1e-8)


def test_contact_figures_of_a_log_without_contact():
    setup = build(load_scenario("planar", ["sim.duration=0.2"]))
    n = 200
    log = RunLog({"t": np.arange(n) * setup.dt, "lam": np.full(n, -2.0),
                  "q": np.tile(setup.q0, (n, 1)), "qd": np.full((n, 2), 0.3),
                  "psi_dist": np.linspace(1e-3, 2e-3, n)})  # fmt: skip
    m = contact_metrics(log, setup)
    assert m["penetration_max_m"] == 0.0  # always above the surface
    assert m["slip_distance_m"] == 0.0 and m["stick_fraction"] is None  # never pushed
    assert m["contact_lost_fraction"] == 1.0  # lambda < 0 at every t >= 0.1 s


# --------------------------------------------------------------------------- input and Ctrl-C
@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["panda-table", "--plants", "--set", "plant.tip_radius=-0.01"], "plant.tip_radius"),
        (["planar-mujoco", "--plants", "--controllers", "cheah2010"], "--controllers"),
        (["planar-mujoco", "--plants", "--set", "plant.solref=[0, 1]"], "plant.solref"),
        (["planar-mujoco", "--plants", "--set", "plant.tip_radius=-0.01"], "plant.tip_radius"),
        (["planar-mujoco", "--plants", "--set", "sim.duration=0"], "sim.duration"),
    ],
)
def test_malformed_input_is_refused(tmp_path, capsys, argv, needle):
    assert main(["compare", *argv, "--out", str(tmp_path / "o"), "--quiet"]) == 2
    assert needle in capsys.readouterr().err
    assert not (tmp_path / "o" / "compare.json").exists()


def test_unknown_plant_rows_are_refused(tmp_path):
    sc = load_scenario("planar-mujoco")
    with pytest.raises(ValueError, match="mujoco-analytic"):
        plant_overrides("soft", sc)
    with pytest.raises(ValueError, match="non-empty subset"):
        run_plants(sc, tmp_path, plants=("rigid", "soft"))
    with pytest.raises(ScenarioError, match="plant.timestep.*mujoco-analytic row"):
        run_plants(load_scenario("planar", ["plant.timestep=0.002"]), tmp_path)  # rigid: loads


def test_ctrl_c_writes_the_finished_rows(tmp_path, monkeypatch):
    real = experiment.run

    def interrupt_mujoco(sc, progress=None):
        if sc.get("plant.kind") == "mujoco":
            raise KeyboardInterrupt
        return real(sc, progress)

    monkeypatch.setattr(experiment, "run", interrupt_mujoco)
    rows = run_plants(load_scenario("planar-mujoco", ["sim.duration=0.1"]), tmp_path,
                      figures=False)  # fmt: skip
    assert [r["status"] for r in rows] == ["completed", "interrupted", "not run"]
    with (tmp_path / "compare.csv").open() as f:
        assert [r["status"] for r in csv.DictReader(f)] == ["completed", "interrupted", "not run"]
    assert (tmp_path / "rigid" / "summary.json").is_file()


@pytest.mark.parametrize("name", ["planar-mujoco", "panda-table-mujoco"])
def test_mujoco_timestep_must_divide_the_control_period(name):
    """round(dt / timestep) steps of timestep a period would let the plant's clock drift."""
    load_scenario(name, ["plant.timestep=0.00025"])  # 4 steps a period: fine
    with pytest.raises(ScenarioError) as exc:
        load_scenario(name, ["plant.timestep=0.0003"])
    assert exc.value.key == "plant.timestep" and "divide" in str(exc.value)


# --------------------------------------------------------------------------- spatial
def test_spatial_plants_compare(tmp_path):
    """``--plants`` on a URDF arm: the three rows run; with stiff, frictionless contact and
    analytic features MuJoCo follows the rigid plant (tip image and lambda), and each row has
    the contact figures (the rigid plant's penetration is its constraint drift)."""
    out = tmp_path / "o"
    rc = main(["compare", "panda-table-mujoco", "--plants", "--set", "sim.duration=0.15",
               "--set", "noise.enabled=false", "--out", str(out), "--quiet"])  # fmt: skip
    assert rc == 0
    rows = {r["name"]: r for r in json.loads((out / "compare.json").read_text())}
    assert list(rows) == list(PLANTS)
    assert all(r["status"] == "completed" for r in rows.values())
    rigid, ana = rows["rigid"], rows["mujoco-analytic"]
    assert rigid["penetration_max_m"] < 1e-9
    assert 1e-9 < ana["penetration_late_max_m"] < 1e-5  # a stiff spring: microns at 15 N
    assert abs(ana["lambda_min_N"] - rigid["lambda_min_N"]) < 0.05
    assert abs(ana["image_error_max_px"] - rigid["image_error_max_px"]) < 0.01
    assert abs(ana["slip_distance_m"] - rigid["slip_distance_m"]) < 2e-4
    with (out / "compare.csv").open() as f:
        assert [r["name"] for r in csv.DictReader(f)] == list(PLANTS)


def test_spatial_one_sided_contact_that_separates_is_contact_lost():
    """lambda_d = 2 + 5 sin 2t asks for a pull: MuJoCo's tip lets go (lambda exactly 0 for
    20 ms: ``contact_lost``), the rigid plant pulls (lambda < 0: ``surface_pulls``)."""
    from visforce.spatial.run import run_spatial

    ov = ["sim.duration=2.6", "noise.enabled=false", "task.force_mean=2", "contact.friction=0",
          "sensors.features=analytic", "sensors.image_velocity=filtered"]  # fmt: skip
    _, soft = run_spatial(load_scenario("panda-table-mujoco", ov))
    _, rigid = run_spatial(load_scenario("panda-table-mujoco", [*ov, "plant.kind=rigid"]))
    soft_w = {w["monitor"] for w in soft["warnings"]}
    rigid_w = {w["monitor"] for w in rigid["warnings"]}
    assert "contact_lost" in soft_w and "surface_pulls" not in soft_w
    assert soft["lambda_min_N"] == 0.0 and soft["contact_lost_fraction"] > 0.01
    assert "surface_pulls" in rigid_w and rigid["lambda_min_N"] < -0.5


@pytest.mark.parametrize("rho", [0.0, 0.005])
def test_spatial_slip_speed_is_the_contact_points_velocity(rho):
    """slip_speed equals the tangential part of a central difference of the tool's material
    point at the contact (fixed in the flange frame at h - rho d), at random states."""
    from visforce.spatial.contact import slip_speed
    from visforce.spatial.world import build_world

    w = build_world(load_scenario("panda-table").values)
    arm, surf = w.arm, w.surface
    rng = np.random.default_rng(3)
    Q = w.q0 + 0.1 * rng.standard_normal((5, w.n))
    Qd = rng.standard_normal((5, w.n))
    v = slip_speed(arm, surf, Q, Qd, rho)
    h = 1e-6
    for k in range(5):
        q, qd = Q[k], Qd[k]
        d = surf.normal(arm.tool_position(q))
        R0, p0 = arm.flange_pose(q)
        body = R0.T @ (arm.tool_position(q) - rho * d - p0)  # the material point, flange frame

        def point(qq, body=body):
            R, p = arm.flange_pose(qq)
            return R @ body + p

        vc = (point(q + h * qd) - point(q - h * qd)) / (2 * h)
        np.testing.assert_allclose(v[k], np.linalg.norm(vc - (vc @ d) * d), rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("name", ["planar-mujoco", "panda-table-mujoco"])
def test_solimp_is_a_key_checked_by_the_plants_own_rule(name):
    sc = load_scenario(name, ["plant.solimp=[0.9, 0.95, 0.002, 0.5, 2.0]"])
    assert sc.get("plant.solimp") == [0.9, 0.95, 0.002, 0.5, 2.0]
    if name == "planar-mujoco":
        plant = build(sc).plant
    else:
        from visforce.spatial.world import build_world

        plant = build_world(sc.values).plant
    assert list(plant.model.geom_solimp[plant._tip_geom]) == [0.9, 0.95, 0.002, 0.5, 2.0]
    with pytest.raises(ScenarioError) as exc:
        load_scenario(name, ["plant.solimp=[0.9, 1.5, 0.002, 0.5, 2.0]"])  # dwidth >= 1
    assert exc.value.key == "plant.solimp" and "dwidth" in str(exc.value)
    with pytest.raises(ScenarioError) as exc:
        load_scenario(name, ["plant.solref=[0.0005, 1.0]"])  # below 2 timesteps
    assert exc.value.key == "plant.solref"
