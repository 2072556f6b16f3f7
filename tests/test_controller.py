"""The controller: what it computes from measurements alone, and that it never reads the truth."""

from __future__ import annotations

import math

import numpy as np
import pytest

from visforce.control.base import Measurement
from visforce.experiment import build
from visforce.scenario import load_scenario

Q0 = np.array([-0.5011104124970549, 1.7332158200779026])  # IK of (0.52, 0.199) m, elbow up


def _first_step(overrides):
    su = build(load_scenario("planar", overrides))
    meas = Measurement(0.0, Q0.copy(), np.zeros(2), np.array([520.0, 199.0]), np.zeros(2), 0.0)
    tau = su.controller.step(meas, su.reference(0.0))
    return su, tau


def test_first_torque_by_hand():
    """t = 0, at rest on the path, lambda = 0 (SPEC 4): s_bar = 15 Jmh Jh^{-1} xd_d, so R d_hat
    = (1, 0) and tau = Jh^T K xd_d - 15 Jmh^T (1, 0); the reference gives (6.349, 7.767) N m."""
    su, tau = _first_step(["noise.enabled=false"])
    c = su.controller
    np.testing.assert_allclose(su.q0, Q0, atol=1e-12)
    Jh = c.kin.image_jacobian(Q0, c.estimates.theta_ki)
    Jmh = c.kin.task_jacobian(Q0, c.estimates.theta_f)
    expected = Jh.T @ (300e-6 * np.array([0.0, 20.0])) - 15.0 * Jmh.T @ np.array([1.0, 0.0])
    np.testing.assert_allclose(tau, expected, rtol=1e-12)
    np.testing.assert_allclose(tau, [6.349, 7.767], atol=1e-3)
    # the rotation's angle from d_hat = (1, 0.3)/|.| to (1, 0)
    assert c.R_angle == pytest.approx(-math.atan(0.3), rel=1e-12)
    np.testing.assert_allclose(c.Rd, [1.0, 0.0], atol=1e-15)


def test_rotation_satisfies_eq36_and_keeps_unit_length():
    su, _ = _first_step(["noise.enabled=false"])
    c = su.controller
    rng = np.random.default_rng(3)
    for _ in range(200):
        s_bar = rng.normal(size=2) * 10 ** rng.uniform(-6, 3)
        d_hat = rng.normal(size=2)
        d_hat /= np.linalg.norm(d_hat)
        Rd = c.rotated_normal(s_bar, d_hat)
        assert abs(s_bar @ Rd) <= 1e-12 * np.linalg.norm(s_bar)
        assert np.linalg.norm(Rd) == pytest.approx(1.0, abs=1e-14)
        assert Rd @ d_hat >= 0.0
    np.testing.assert_array_equal(c.rotated_normal(np.zeros(2), np.array([0.6, 0.8])), [0.6, 0.8])


def test_controller_never_reads_the_truth():
    """Changing every true plant/camera/surface parameter leaves the controller's torque for the
    same measurement unchanged, bit for bit."""
    _, tau_a = _first_step(["noise.enabled=false"])
    _, tau_b = _first_step(
        [
            "robot.link_masses=[12.0, 3.0]",
            "robot.joint_friction=2.5",
            "contact.friction=0.3",
            "robot.gravity=9.81",
            "camera.focal_length=0.06",
            "camera.depth=0.66",  # the same image of the start point, another lens
            "surface.gamma_s=0.1",
            "surface.c=-0.5399",
            "task.path_check=off",  # the straight path leaves this plane: only step 0 matters
        ]
    )
    np.testing.assert_array_equal(tau_a, tau_b)


def test_true_dynamics_estimate_is_handed_in_explicitly():
    su, _ = _first_step(["estimates.dynamics=true"])
    np.testing.assert_array_equal(su.controller.estimates.theta_d, su.truth.theta_d)
    su0, _ = _first_step([])
    assert np.all(su0.controller.estimates.theta_d == 0.0)


def test_frozen_estimates_when_adapt_false():
    su = build(load_scenario("planar", ["controller.adapt=false", "noise.enabled=false"]))
    c = su.controller
    meas = Measurement(0.0, su.q0, np.array([0.1, -0.2]), np.array([521.0, 198.0]),
                       np.array([3.0, 4.0]), 12.0)  # fmt: skip
    before = [c.theta_d.copy(), c.theta_f.copy(), c.theta_md.copy(), c.theta_ki.copy()]
    c.step(meas, su.reference(0.0))
    for a, b in zip(before, [c.theta_d, c.theta_f, c.theta_md, c.theta_ki], strict=True):
        np.testing.assert_array_equal(a, b)
    assert c.dF == pytest.approx(1e-3 * (12.0 - 15.0))


@pytest.mark.parametrize("method", ["difference"])
def test_qr_ddot_methods_agree_on_a_smooth_run(method):
    """The directional derivative of qr_dot and its backward difference agree (to O(dt))."""
    from visforce.experiment import run

    log_a, _ = run(load_scenario("planar", ["noise.enabled=false", "sim.duration=0.5"]))
    log_b, _ = run(
        load_scenario(
            "planar", ["noise.enabled=false", "sim.duration=0.5", f"controller.qr_ddot={method}"]
        )
    )
    np.testing.assert_allclose(log_a["x"], log_b["x"], atol=1e-3)
