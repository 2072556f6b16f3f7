"""The command line and its outputs: files, keys, re-runnable scenario, determinism."""

from __future__ import annotations

import json

import numpy as np
import pytest

from visforce.cli import main
from visforce.runlog import RunLog

LOG_KEYS = [
    "t", "q", "qd", "x", "x_meas", "xdot", "xdot_meas", "x_d", "xdot_d", "lam", "lam_meas",
    "lam_d", "tau", "dF", "s", "R_angle", "theta_d_hat", "theta_f_hat", "theta_md_hat",
    "theta_ki_hat", "theta_d_true", "theta_f_true", "theta_md_true", "theta_ki_true", "V",
]  # fmt: skip
SUMMARY_KEYS = [
    "status", "t_end", "image_error_rms_px", "image_error_max_px", "force_error_rms_N",
    "force_error_max_N", "lambda_min_N", "constraint_violation_max_m", "versions",
]  # fmt: skip


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    rc = main(["run", "planar", "--duration", "0.3", "--seed", "5", "--out", str(out), "--quiet"])
    return rc, out


def test_outputs_written(short_run):
    rc, out = short_run
    assert rc == 0
    for name in ("summary.json", "log.npz", "scenario.toml"):
        assert (out / name).is_file()
    figs = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert {"fig4_image_errors.png", "fig5_force_error.png", "fig6_control_inputs.png"} <= set(figs)
    assert not list(out.rglob("*.tmp"))


def test_summary_and_log_contract(short_run):
    _, out = short_run
    summary = json.loads((out / "summary.json").read_text())
    for k in SUMMARY_KEYS:
        assert k in summary
    assert summary["status"] == "completed"
    assert summary["t_end"] == pytest.approx(0.299)
    log = RunLog.load(out / "log.npz")
    for k in LOG_KEYS:
        assert k in log, k
    assert log["q"].shape == (300, 2)
    assert log["theta_d_hat"].shape == (300, 10)
    # errors in the summary use the truth, not the noisy measurement
    e_true = np.hypot(*(log["x"] - log["x_d"]).T)
    e_meas = np.hypot(*(log["x_meas"] - log["x_d"]).T)
    half = log.t >= 0.15
    assert summary["image_error_rms_px"] == pytest.approx(np.sqrt(np.mean(e_true[half] ** 2)))
    assert not np.allclose(e_true, e_meas)  # noise was on


def test_resolved_scenario_reruns_identically(short_run, tmp_path):
    _, out = short_run
    rc = main(
        ["run", str(out / "scenario.toml"), "--out", str(tmp_path), "--quiet", "--no-figures"]
    )
    assert rc == 0
    a = RunLog.load(out / "log.npz")
    b = RunLog.load(tmp_path / "log.npz")
    for k in a.keys():
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_same_seed_identical_other_seed_differs(tmp_path):
    logs = []
    for i, seed in enumerate([11, 11, 12]):
        d = tmp_path / str(i)
        assert main(["run", "planar", "--duration", "0.2", "--seed", str(seed), "--out", str(d),
                     "--quiet", "--no-figures"]) == 0  # fmt: skip
        logs.append(RunLog.load(d / "log.npz"))
    for k in logs[0].keys():
        np.testing.assert_array_equal(logs[0][k], logs[1][k], err_msg=k)
    assert not np.array_equal(logs[0]["x_meas"], logs[2]["x_meas"])
    np.testing.assert_array_equal(logs[0]["lam_d"], logs[2]["lam_d"])


def test_terminal_summary_table(capsys, tmp_path):
    rc = main(["run", "planar", "--duration", "0.1", "--out", str(tmp_path), "--no-figures"])
    out = capsys.readouterr().out
    assert rc == 0
    assert "image error RMS" in out and "force error RMS" in out and "completed" in out


def test_help_and_bad_usage(capsys):
    assert main(["--help"]) == 0
    assert main(["run"]) == 2
    assert main(["run", "planar", "--seed", "x"]) == 2
