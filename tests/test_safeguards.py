"""Adaptation safeguards (off by default) and the damped least-squares inverse (Remark 2)."""

from __future__ import annotations

import numpy as np
import pytest

from visforce.experiment import run
from visforce.scenario import load_scenario

# a slower path (5 px/s) followed for 90 s with faster adaptation (L = 1/20): the arm stays
# inside its workspace (it leaves it at ~97 s), constant desired force
DRIFT = [
    "noise.enabled=false", "sim.duration=90", "gains.L_md=0.05", "gains.L_f=0.05",
    "gains.L_d=0.05", "task.force_amplitude=0", "task.image_velocity=[0.0, 5.0]",
]  # fmt: skip


def _theta_d_excursion(overrides):
    log, s = run(load_scenario("planar", DRIFT + overrides), lyapunov_terms=False)
    th = log["theta_d_hat"]
    return s, np.linalg.norm(th - th[0], axis=1)


def test_plain_adaptation_drifts_under_a_force_sensor_bias():
    """A constant 5 N offset of the force sensor makes theta_d_hat grow without settling
    (measured |theta_d - theta_d(0)|: 0.0017 at 50 s, 0.21 at 90 s; without the bias 0.0004);
    continued, the run diverges at 93.6 s."""
    s0, clean = _theta_d_excursion([])
    s1, biased = _theta_d_excursion(["noise.force_bias=5.0"])
    assert s0["status"] == s1["status"] == "completed"
    assert clean[-1] < 1e-3
    assert biased[-1] > 0.1
    assert biased[-1] / biased[50_000] > 50  # still growing fast at the end: drift


def test_sigma_modification_keeps_the_estimates_bounded():
    s, d = _theta_d_excursion(["noise.force_bias=5.0", "adaptation.safeguard=sigma",
                               "adaptation.sigma=1.0"])  # fmt: skip
    assert s["status"] == "completed"
    assert d.max() < 2e-3  # measured 0.0007


def test_projection_keeps_each_estimate_in_its_ball():
    s, d = _theta_d_excursion(["noise.force_bias=5.0", "adaptation.safeguard=projection",
                               "adaptation.radius_d=0.05"])  # fmt: skip
    assert d.max() <= 0.05 + 1e-12
    assert d.max() > 0.049  # it was needed: the drift reached the bound


def test_deadzone_freezes_adaptation_near_the_path():
    log, _ = run(load_scenario("planar", ["noise.enabled=false", "sim.duration=1",
                                          "adaptation.safeguard=deadzone",
                                          "adaptation.deadzone_px=1e6"]))  # fmt: skip
    for g in ("d", "f", "md", "ki"):
        th = log[f"theta_{g}_hat"]
        np.testing.assert_array_equal(th, np.broadcast_to(th[0], th.shape))


def test_safeguards_are_off_in_the_paper_scenarios():
    for name in ("planar", "curve", "curve-robust"):
        assert load_scenario(name).get("adaptation.safeguard") == "none"


def test_damped_least_squares_tends_to_the_exact_inverse():
    base = ["noise.enabled=false", "sim.duration=0.3"]
    exact, _ = run(load_scenario("planar", base))
    dls, s = run(load_scenario("planar", base + ["controller.jacobian_inverse=dls",
                                                 "controller.dls_damping=1e-6"]))  # fmt: skip
    assert s["status"] == "completed"
    np.testing.assert_allclose(dls["tau"], exact["tau"], rtol=0, atol=1e-8)
    damped, _ = run(load_scenario("planar", base + ["controller.jacobian_inverse=dls",
                                                    "controller.dls_damping=200"]))  # fmt: skip
    assert np.max(np.abs(damped["tau"] - exact["tau"])) > 1e-3  # the damping does act


@pytest.mark.parametrize(
    "key", ["adaptation.sigma", "adaptation.radius_f", "monitors.contact_lost_time"]
)
def test_safeguard_and_monitor_keys_validated(key):
    from visforce.scenario import ScenarioError

    with pytest.raises(ScenarioError) as info:
        load_scenario("planar", [f"{key}=-1"])
    assert info.value.key == key
