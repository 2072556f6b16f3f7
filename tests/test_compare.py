"""Baselines and `visforce compare` (issue 4)."""

from __future__ import annotations

import json

import numpy as np

from visforce.cli import main
from visforce.compare import CONTROLLERS, run_compare, variant_overrides
from visforce.experiment import build, run
from visforce.scenario import load_scenario


def _variant(name, overrides=()):
    sc = load_scenario("planar", ["noise.enabled=false", *overrides])
    return sc.with_overrides(variant_overrides(name, sc))


def test_arimoto_tracks_its_joint_path_and_the_force():
    """Eq. (11), exact models: |q - q_d| < 1e-3 rad and |lambda - lambda_d| < 0.1 N after 2 s."""
    sc = _variant("arimoto", ["sim.duration=3"])
    su = build(sc)
    log, s = run(sc)
    assert s["status"] == "completed"
    late = log.t >= 2.0
    arm, cam = su.plant.arm, su.camera
    q_d = np.array([arm.inverse_kinematics(cam.back_project(xd)) for xd in log["x_d"][late]])
    assert np.max(np.abs(log["q"][late] - q_d)) < 1e-3  # measured 4.2e-7 rad
    assert np.max(np.abs(log["lam"][late] - log["lam_d"][late])) < 0.1  # measured 0.0037 N


def test_exact_meets_its_figures_on_noise_free_planar():
    log, s = run(_variant("exact"))
    assert s["status"] == "completed"
    assert s["image_error_rms_px"] < 0.5  # measured 0.028 px
    assert s["force_error_rms_N"] < 0.05  # measured 0.0009 N
    # the truth was handed in and recorded in the run's scenario
    sc = _variant("exact")
    assert sc.get("estimates.link_lengths") == sc.get("robot.link_lengths")
    assert sc.get("estimates.dynamics") == "true"
    assert sc.get("controller.adapt") is False


def test_exact_on_the_tilted_camera_uses_the_camera_model():
    sc = load_scenario("curve", ["noise.enabled=false"])
    ex = sc.with_overrides(variant_overrides("exact", sc))
    assert ex.get("estimates.image_model") == "camera"
    su = build(ex)
    q = su.q0
    J_true = su.camera.jacobian(su.plant.arm.forward_kinematics(q)) @ su.plant.arm.jacobian(q)
    J_hat = su.controller.image_model.jacobian(q, su.controller.theta_ki)
    np.testing.assert_allclose(J_hat, J_true, rtol=1e-12)


def test_compare_writes_every_row(tmp_path):
    rc = main(["compare", "planar", "--duration", "0.2", "--out", str(tmp_path), "--quiet"])
    assert rc == 0
    rows = json.loads((tmp_path / "compare.json").read_text())
    assert [r["name"] for r in rows] == list(CONTROLLERS)
    for r in rows:
        assert r["status"] == "completed"
        assert r["image_error_rms_px"] is not None and r["torque_max_Nm"] > 0
        assert (tmp_path / r["name"] / "scenario.toml").is_file()
    md = (tmp_path / "compare.md").read_text()
    assert all(f"| {n} |" in md for n in CONTROLLERS)
    assert (tmp_path / "compare.png").read_bytes()[:4] == b"\x89PNG"


def test_a_failing_controller_gets_its_status_and_the_others_run(tmp_path, monkeypatch):
    import visforce.experiment as experiment

    real = experiment.run

    def flaky(sc, progress=None):
        if sc.get("controller.kind") == "arimoto":
            raise np.linalg.LinAlgError("Singular matrix")
        return real(sc, progress)

    monkeypatch.setattr(experiment, "run", flaky)
    sc = load_scenario("planar", ["sim.duration=0.1"])
    rows = run_compare(sc, ["cheah2010", "arimoto", "fixed"], tmp_path, figures=False)
    assert [r["status"] for r in rows] == [
        "completed",
        "error: LinAlgError: Singular matrix",
        "completed",
    ]


def test_compare_refuses_unknown_controller(capsys):
    assert main(["compare", "planar", "--controllers", "cheah2010,pid"]) == 2
    assert "pid" in capsys.readouterr().err


def test_naive_image_never_reads_the_truth():
    """naive-image runs on the scenario's estimates: its torque ignores the true plant."""
    from visforce.control.base import Measurement

    q0 = np.array([-0.5011104124970549, 1.7332158200779026])
    taus = []
    for extra in ([], ["robot.link_masses=[12.0, 3.0]", "contact.friction=0.3"]):
        su = build(_variant("naive-image", extra))
        meas = Measurement(0.0, q0, np.zeros(2), np.array([520.0, 199.0]), np.zeros(2), 0.0)
        taus.append(su.controller.step(meas, su.reference(0.0)))
    np.testing.assert_array_equal(taus[0], taus[1])
