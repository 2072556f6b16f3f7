"""The Sec. IV-B figures of issue 3, as runs (10 s each): the paper noise-free, and curve-robust."""

from __future__ import annotations

import numpy as np

from visforce.experiment import run
from visforce.scenario import load_scenario


def test_curve_noise_free_meets_the_figures():
    log, s = run(load_scenario("curve", ["noise.enabled=false"]))
    assert s["status"] == "completed"
    assert s["image_error_rms_px"] < 0.5  # measured 0.21 px
    assert s["force_error_rms_N"] < 0.3  # measured 0.093 N
    # no true vector for an RBF part or a tilted camera: V is NaN, not a made-up number
    assert np.all(np.isnan(log["V"]))
    assert log["theta_md_hat"].shape[1] == 80 and "theta_md_norm" in log


def test_curve_robust_survives_the_noise():
    log, s = run(load_scenario("curve-robust"))
    assert s["status"] == "completed"
    assert s["image_error_rms_px"] < 1.0  # measured 0.30 px
    assert s["force_error_rms_N"] < 2.0  # measured 1.44 N
    assert s["lambda_min_N"] > 0.0  # measured 4.84 N
    assert s["R_angle_max_deg"] <= 45.0 + 1e-9  # the safeguard bounds the rotation
