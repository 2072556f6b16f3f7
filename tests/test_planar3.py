"""The redundant ``planar3`` scenario: n-link schema keys, the IK start, psi, (46), joints.png."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from visforce import experiment
from visforce.analysis import plots
from visforce.analysis.metrics import lyapunov_check
from visforce.analysis.plots import fig_joints
from visforce.cli import main
from visforce.core.planar import n_theta_d, true_theta_d
from visforce.experiment import build, run
from visforce.scenario import ScenarioError, load_scenario
from visforce.world import true_start_posture

NOISE_FREE = ["noise.enabled=false", "sensors.image_velocity=difference"]


def cost(q: np.ndarray, values: dict) -> np.ndarray:
    """psi's c(q) = 1/2 sum ((q - mid) / span)^2 : (N,)."""
    lim = np.array(values["robot"]["joint_limits"])
    return 0.5 * np.sum(((q - lim.mean(axis=1)) / (lim[:, 1] - lim[:, 0])) ** 2, axis=1)


@pytest.fixture(scope="module")
def noise_free_runs():
    """10 s noise-free runs: the scenario, with k_psi = 0, and with R = I (0.2 s each), and the
    scenario once more on the Python engine (~1.5 s)."""
    out = {}
    for label, extra in (("psi", []), ("no_psi", ["controller.k_psi=0"]),
                         ("identity", ["controller.rotation=identity"])):  # fmt: skip
        sc = load_scenario("planar3", NOISE_FREE + extra)
        out[label] = (sc, *run(sc, engine="fast"))
    sc = load_scenario("planar3", NOISE_FREE)
    out["psi_python"] = (sc, *run(sc, engine="readable"))
    return out


# --------------------------------------------------------------------------- schema
def test_planar3_resolves_with_n_sized_keys():
    s = load_scenario("planar3")
    assert len(s.get("robot.link_lengths")) == 3 and s.get("noise.enabled") is True
    assert s.get("robot.joint_limits") == [[-1.5, 1.0], [0.0, 2.5], [0.0, 2.5]]
    assert s.get("controller.k_psi") == 2.0 and s.get("controller.q_rest") == "mid"
    assert n_theta_d(3) == 18 == 3 * (3 + 3)
    eye18 = np.eye(18).tolist()
    assert load_scenario("planar3", {"gains.L_d": eye18}).get("gains.L_d") == eye18


@pytest.mark.parametrize(
    ("override", "key", "says"),
    [
        ("robot.joint_limits=[[-1, 1], [0, 2]]", "robot.joint_limits", "3 pairs"),
        ("robot.joint_limits=[[-1, 1], [2, 0], [0, 2]]", "robot.joint_limits", "low < high"),
        ("robot.joint_limits=[[-1, 1], [0, 2], [0, 7]]", "robot.joint_limits", "6.28319]"),
        ("robot.joint_limits=[1, 2, 3]", "robot.joint_limits", "pairs [low, high]"),
        ("robot.start_posture=[0, 1]", "robot.start_posture", "3 entries"),
        ("controller.q_rest=[0, 1]", "controller.q_rest", "3 entries"),
        ("controller.q_rest=middle", "controller.q_rest", '"mid"'),
        ("controller.q_rest=[0, 1, 2.6]", "controller.q_rest", "joint 3"),
        ("controller.k_psi=-1", "controller.k_psi", ">= 0"),
        ("gains.L_d=[[1, 0], [0, 1]]", "gains.L_d", "18x18"),
        ("robot.link_masses=[1, 2]", "robot.link_masses", "3 entries"),
        ("estimates.link_lengths=[0.4, 0.5]", "estimates.link_lengths", "3 entries"),
        ("estimates.normal_model=rbf", "estimates.normal_model", "two-link"),
        ("estimates.image_model=rbf", "estimates.image_model", "two-link"),
        ("controller.kind=arimoto", "controller.kind", "two-link"),
    ],
)  # fmt: skip
def test_n_link_values_are_checked_naming_the_key(override, key, says):
    with pytest.raises(ScenarioError) as info:
        load_scenario("planar3", [override])
    assert info.value.key == key and says in str(info.value), str(info.value)


@pytest.mark.parametrize("lengths", ["[0.43]", str([0.05] * 11)])
def test_link_count_is_2_to_10(lengths):
    with pytest.raises(ScenarioError, match="2 to 10") as info:
        load_scenario("planar", [f"robot.link_lengths={lengths}"])
    assert info.value.key == "robot.link_lengths"


# --------------------------------------------------------------------------- build
def test_build_starts_on_the_surface_by_ik():
    s = load_scenario("planar3")
    setup = build(s)
    arm = setup.plant.arm
    r0 = setup.camera.back_project(s.get("task.image_start"))
    r = arm.forward_kinematics(setup.q0)
    assert np.hypot(*(r - r0)) <= 1e-12
    assert abs(setup.plant.surface.distance(r)) <= 1e-12
    assert np.allclose(setup.camera.project(r), s.get("task.image_start"), atol=1e-8)
    np.testing.assert_allclose(setup.q0, [-0.476, 1.055, 1.205], atol=5e-4)  # as documented
    assert setup.controller.theta_d.shape == (18,) and not setup.controller.theta_d.any()
    assert setup.controller.gains.L_d.shape == (18, 18)
    np.testing.assert_array_equal(setup.truth.theta_d, true_theta_d(arm, 1.0))
    np.testing.assert_allclose(setup.truth.theta_ki, 1000.0 * np.tile(arm.link_lengths, 2))


def test_ik_newton_converges_and_is_least_norm():
    arm = build(load_scenario("planar3")).plant.arm
    r0 = np.array([0.52, 0.199])
    for seed in ([0.0, 1.0, 1.0], [-1.0, 2.0, 0.4], [0.3, 0.5, 1.8], [0.0, 0.0, 0.0]):
        q = true_start_posture(arm, r0, seed)
        assert np.hypot(*(arm.forward_kinematics(q) - r0)) <= 1e-12
    q = true_start_posture(arm, r0, [0.0, 1.0, 1.0])
    assert np.array_equal(true_start_posture(arm, r0, q), q)  # a solution: no step taken
    # one least-norm step from a nearby seed moves orthogonally to the self-motion (null space)
    J = arm.jacobian(q)
    null = np.linalg.svd(J)[2][-1]
    near = q + 1e-4 * np.array([1.0, -0.5, 0.3])
    moved = true_start_posture(arm, r0, near) - near
    assert abs(null @ moved) <= 1e-4 * np.linalg.norm(moved)  # second order: ~7e-6 here
    with pytest.raises(ValueError, match="did not converge"):
        true_start_posture(arm, np.array([0.9, 0.0]), [0.0, 1.0, 1.0])  # beyond 0.85 m


def test_ik_that_does_not_converge_is_a_setup_fault(monkeypatch):
    def one_step(arm, r0, seed):
        return true_start_posture(arm, r0, seed, iters=1)

    monkeypatch.setattr(experiment, "true_start_posture", one_step)
    log, summary = run(load_scenario("planar3", ["sim.duration=0.01"]))
    assert summary["status"] == "unreachable" and summary["complete"] is False
    assert "robot.start_posture" in summary["message"] and len(log.t) == 0


def test_psi_options_are_wired():
    o = build(load_scenario("planar3")).controller.options
    assert (o.k_psi, o.q_rest, o.q_span) == (2.0, (-0.25, 1.25, 1.25), (2.5, 2.5, 2.5))
    limits = "robot.joint_limits=[[-2, 1], [0, 2], [-1, 2]]"
    s = load_scenario("planar3", ["controller.q_rest=[0.1, 1.0, 0.9]", limits])
    o = build(s).controller.options
    assert (o.q_rest, o.q_span) == ((0.1, 1.0, 0.9), (3.0, 2.0, 3.0))


def test_two_link_build_is_the_closed_form():
    s = load_scenario("planar")
    setup = build(s)
    arm = setup.plant.arm
    r0 = setup.camera.back_project(s.get("task.image_start"))
    assert np.array_equal(setup.q0, arm.inverse_kinematics(r0, elbow_up=True))
    assert np.array_equal(setup.truth.theta_d, arm.dynamic_parameters(1.0))
    o = setup.controller.options
    assert (o.k_psi, o.q_rest, o.q_span) == (0.0, (0.0, 0.0), (2 * math.pi, 2 * math.pi))


# --------------------------------------------------------------------------- runs
def test_psi_keeps_the_joints_nearer_mid_range(noise_free_runs):
    sc, log, _ = noise_free_runs["psi"]
    _, log0, _ = noise_free_runs["no_psi"]
    c, c0 = cost(log["q"], sc.values), cost(log0["q"], sc.values)
    assert c[0] == c0[0]  # the same start
    assert c.mean() < 0.6 * c0.mean() and c[-1] < 0.5 * c0[-1]
    assert log["q"][-1, 2] > log0["q"][-1, 2] + 0.3  # the wrist kept off its lower limit


def test_lyapunov_check_passes_and_fails_with_identity(noise_free_runs):
    for label in ("psi", "no_psi", "psi_python"):  # both engines, explicitly
        _, log, summary = noise_free_runs[label]
        assert summary["status"] == "completed"
        chk = lyapunov_check(log.t, log["V"], log["V_rhs"])
        assert chk["steps"] == 9999 and chk["increases"] == 0, label
        assert chk["ratio"] < 2e-3, (label, chk)
    _, log, _ = noise_free_runs["identity"]
    chk = lyapunov_check(log.t, log["V"], log["V_rhs"])
    assert chk["ratio"] > 2e-2, chk  # >> 2e-3: the check tests the rotation


def test_noisy_run_completes_and_writes_the_joints_figure(tmp_path):
    rc = main(["run", "planar3", "--duration", "1.0", "--out", str(tmp_path), "--quiet"])
    assert rc == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["noise_enabled"] is True
    png = tmp_path / "figures" / "joints.png"
    assert png.is_file() and png.read_bytes().startswith(b"\x89PNG")


def test_joints_figure_draws_limits_rest_and_cost(noise_free_runs):
    sc, log, _ = noise_free_runs["psi"]
    fig = fig_joints(log.data, sc.get("robot.joint_limits"), "mid")
    assert len(fig.axes) == 4  # three joints and c(q)
    lines = [ln.get_ydata() for ln in fig.axes[2].get_lines()]
    np.testing.assert_allclose(lines[0], log["q"][:, 2])
    assert [float(y[0]) for y in lines[1:]] == [0.0, 2.5, 1.25]  # limits, then q_rest
    np.testing.assert_allclose(fig.axes[3].get_lines()[0].get_ydata(), cost(log["q"], sc.values))
    assert len(fig_joints(log.data).axes) == 3  # no limits: the angles only
    assert fig_joints({"t": np.zeros(3)}) is None
    two = {"t": np.arange(5) * 1e-3, "q": np.zeros((5, 2))}
    assert "joints.png" not in plots.render_figures(two)  # two links: no null space to show
    assert "joints.png" in plots.render_figures(log.data, sc)
