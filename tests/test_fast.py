"""The compiled fast path holds to the readable implementation (issue 5)."""

from __future__ import annotations

import numpy as np
import pytest

from visforce.control.base import Measurement
from visforce.experiment import build, run
from visforce.fast import FastController, simulate_fast, supported
from visforce.scenario import load_scenario
from visforce.simulate import simulate


def _readable(sc):
    su = build(sc)
    return simulate(
        su.plant, su.sensors, su.controller, su.reference, su.q0, su.qd0, su.duration, su.dt,
        su.substeps,
    )  # fmt: skip


def _assert_same(a, b, rtol):
    assert a.status == b.status
    assert a.keys() == b.keys()
    for k in a.keys():
        x, y = a[k], b[k]
        assert x.shape == y.shape, k
        if k == "psi_dist":  # round-off sized (~1e-15 m): compare absolutely
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-12, err_msg=k)
            continue
        scale = max(np.max(np.abs(x)), 1e-300)
        np.testing.assert_allclose(x, y, rtol=0, atol=rtol * scale, err_msg=k)


def test_whole_noise_free_planar_log_matches_readable():
    """Issue 5: the whole 10 s noise-free planar log of both to 1e-9 relative (measured ~1e-12)."""
    sc = load_scenario("planar", ["noise.enabled=false"])
    _assert_same(_readable(sc), simulate_fast(build(sc)), 1e-9)


@pytest.mark.parametrize(
    "overrides",
    [
        ["sim.duration=2"],  # noise on: the same Generator draws in the same order
        ["sim.duration=1", "sensors.image_velocity=difference", "controller.rotation=identity"],
        ["sim.duration=1", "sensors.image_velocity=true", "controller.qr_ddot=difference"],
        ["sim.duration=1", "controller.adapt=false", "robot.gravity=9.81"],
    ],
)
def test_planar_variants_match_readable(overrides):
    sc = load_scenario("planar", overrides)
    _assert_same(_readable(sc), simulate_fast(build(sc)), 1e-9)


def test_curve_with_structural_normal_matches_readable():
    """Sine surface, tilted camera, spline path, rotation guard, image-error filter, noise."""
    sc = load_scenario("curve-robust", ["sim.duration=1.5", "estimates.normal_model=structural"])
    _assert_same(_readable(sc), simulate_fast(build(sc)), 1e-9)


def test_rbf_curve_runs_compiled_and_baselines_say_why():
    """Issue 9: one law - the RBF models of IV-B run in the compiled loop too (they used to fall
    back), with the Python loop's log; the baselines are other laws and say so."""
    sc = load_scenario("curve", ["noise.enabled=false", "sim.duration=0.3"])
    su = build(sc)
    assert supported(su) is None
    fast = simulate_fast(su)
    slow, _ = run(sc, engine="readable")
    assert fast.meta["engine"] == "fast" and len(fast.t) == len(slow.t) > 0
    for key in ("q", "tau", "lam", "theta_ki_hat", "theta_md_hat"):
        np.testing.assert_allclose(fast[key], slow[key], rtol=1e-9, atol=1e-12)
    sc = load_scenario("planar", ["controller.kind=arimoto", "sim.duration=0.05"])
    assert "paper's law only" in supported(build(sc))
    with pytest.raises(ValueError, match="paper's law only"):
        FastController(build(sc).controller)


def test_fast_controller_step_equals_the_readable_controller():
    """The user-loop controller gives the readable controller's torque, sample for sample."""
    su = build(load_scenario("planar", ["noise.enabled=false"]))
    slow = su.controller
    fast = FastController(slow)
    rng = np.random.default_rng(4)
    q = su.q0.copy()
    for k in range(300):
        q = q + 1e-3 * rng.normal(size=2)
        qd = 0.1 * rng.normal(size=2)
        x = np.array([520.0, 199.0]) + rng.normal(size=2)
        xdot = rng.normal(size=2)
        lam = 15.0 + rng.normal()
        ref = su.reference(k * 1e-3)
        tau_slow = slow.step(Measurement(k * 1e-3, q, qd, x, xdot, lam), ref)
        tau_fast = fast.step(q, qd, x, xdot, lam, ref.x_d, ref.xd_d, ref.xdd_d, ref.lam_d)
        np.testing.assert_allclose(tau_fast, tau_slow, rtol=1e-11, atol=1e-12)
    np.testing.assert_allclose(fast.theta_d, slow.theta_d, rtol=1e-10, atol=1e-15)
    np.testing.assert_allclose(fast.theta_ki, slow.theta_ki, rtol=1e-12)
    assert fast.dF == pytest.approx(slow.dF, rel=1e-12)


def test_fast_controller_allocates_only_its_result():
    """Per call, Python-level allocation is the returned (2,) array and nothing that stays."""
    import tracemalloc

    su = build(load_scenario("planar", ["noise.enabled=false"]))
    fc = FastController(su.controller)
    ref = su.reference(0.0)
    args = (su.q0, np.zeros(2), np.array([520.0, 199.0]), np.zeros(2), 15.0, ref.x_d, ref.xd_d,
            ref.xdd_d, ref.lam_d)  # fmt: skip
    for _ in range(100):
        fc.step(*args)
    keep = []
    tracemalloc.start()
    start = tracemalloc.get_traced_memory()[0]
    for _ in range(1000):
        keep.append(fc.step(*args))
    per_call = (tracemalloc.get_traced_memory()[0] - start) / 1000
    tracemalloc.stop()
    # a (2,) float64 array is ~128 bytes with its header, plus the list's 8-byte slot: that is
    # all a call may leave behind (measured 137 bytes)
    assert per_call < 160
    assert all(k.shape == (2,) for k in keep)


@pytest.mark.parametrize("safeguard", ["projection", "sigma", "deadzone"])
def test_safeguards_match_readable(safeguard):
    sc = load_scenario("planar", ["sim.duration=1", f"adaptation.safeguard={safeguard}",
                                  "adaptation.radius_f=0.001", "adaptation.deadzone_px=5",
                                  "noise.force_bias=2.0"])  # fmt: skip
    _assert_same(_readable(sc), simulate_fast(build(sc)), 1e-9)
