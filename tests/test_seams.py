"""The seams between the parts: every controller the scenario can build keeps the Controller
protocol (what the simulator logs), and a Setup's sensors rerun bit-identically after a reset."""

from __future__ import annotations

import math

import numpy as np
import pytest

from visforce.analysis.monitors import _sigma_min, _structural_jacobians
from visforce.compare import CONTROLLERS, variant_overrides
from visforce.control.base import LOGGED_ATTRIBUTES, Controller, Reference
from visforce.experiment import build
from visforce.scenario import builtin_scenarios, load_scenario
from visforce.scenario_schema import SCHEMA
from visforce.simulate import simulate

KINDS = SCHEMA["controller.kind"].choices
IMAGE_MODELS = SCHEMA["estimates.image_model"].choices
#: the baselines' laws without a sliding vector (their logged s is NaN)
NO_SLIDING_VECTOR = {"hybrid-known"}


def _setups():
    """(label, kind, setup) for every controller kind, every compare variant, every J_hat model."""
    out = []
    for kind in KINDS:
        sc = load_scenario("planar", [f"controller.kind={kind}", "noise.enabled=false"])
        out.append((f"kind={kind}", kind, sc))
    for name in CONTROLLERS:
        sc = load_scenario("planar", ["noise.enabled=false"])
        sc = sc.with_overrides(variant_overrides(name, sc))
        out.append((f"compare={name}", sc.get("controller.kind"), sc))
    for model in IMAGE_MODELS:
        sc = load_scenario("planar", [f"estimates.image_model={model}", "noise.enabled=false"])
        out.append((f"image_model={model}", "cheah2010", sc))
    sc = load_scenario("curve", ["noise.enabled=false"])
    out.append(("curve", "cheah2010", sc))
    if "planar3" in builtin_scenarios():  # n = 3: the paper's law only (baselines are 2-link)
        out.append(("planar3", "cheah2010", load_scenario("planar3", ["noise.enabled=false"])))
    return out


SETUPS = _setups()


def _check_protocol(c, n: int, kind: str) -> None:
    assert isinstance(c, Controller)  # a structural check: reset and step exist
    for name, what in LOGGED_ATTRIBUTES.items():
        v = getattr(c, name)
        if what == "float":
            assert isinstance(v, float), (name, type(v))
        else:
            assert isinstance(v, np.ndarray) and v.ndim == 1 and v.dtype == np.float64, name
    assert c.s.shape == (n,)
    if kind in NO_SLIDING_VECTOR:
        assert np.all(np.isnan(c.s))
    else:
        assert np.all(np.isfinite(c.s))
    assert math.isfinite(c.dF) and math.isfinite(c.R_angle)
    for name in ("theta_d", "theta_f", "theta_md", "theta_ki"):
        assert np.all(np.isfinite(getattr(c, name))), name


@pytest.mark.parametrize("label, kind, sc", SETUPS, ids=[s[0] for s in SETUPS])
def test_every_controller_keeps_the_protocol(label, kind, sc):
    su = build(sc)
    c = su.controller
    n = su.plant.n
    c.reset()
    _check_protocol(c, n, kind)  # before any step (what row 0 logs)
    shapes0 = {k: np.shape(getattr(c, k)) for k in LOGGED_ATTRIBUTES}
    q, qd = np.array(su.q0, float), np.array(su.qd0, float)
    x, xdot = su.sensors.true_image(q, qd)
    ref = su.reference(0.0)
    meas = su.sensors.measure(0.0, q, qd, 0.0, x, xdot, ref.x_d, ref.xd_d)
    lam_d = ref.lam_d
    tau = c.step(meas, Reference(ref.x_d, ref.xd_d, ref.xdd_d, lam_d))
    assert tau.shape == (n,) and np.all(np.isfinite(tau))
    _check_protocol(c, n, kind)
    assert {k: np.shape(getattr(c, k)) for k in LOGGED_ATTRIBUTES} == shapes0  # fixed shapes
    assert c.dF == pytest.approx(su.dt * (meas.lam - lam_d), rel=1e-12, abs=1e-15)


@pytest.mark.parametrize("kind", KINDS)
def test_the_simulator_logs_the_protocol(kind):
    """The readable loop logs the attributes (a few samples of each kind)."""
    sc = load_scenario("planar", [f"controller.kind={kind}", "noise.enabled=false"])
    su = build(sc)
    log = simulate(su.plant, su.sensors, su.controller, su.reference, su.q0, su.qd0, 0.005,
                   su.dt, su.substeps)  # fmt: skip
    assert log.status == "completed" and len(log.t) == 5
    c = su.controller
    for col, attr in (("theta_d_hat", "theta_d"), ("theta_f_hat", "theta_f"),
                      ("theta_md_hat", "theta_md"), ("theta_ki_hat", "theta_ki")):  # fmt: skip
        assert log[col].shape == (5, getattr(c, attr).size)
    assert np.isnan(log["s"]).all() == (kind in NO_SLIDING_VECTOR)


def _measure_run(su, n: int = 30):
    s = su.sensors
    rng = np.random.default_rng(2)
    q = np.array(su.q0, float) + 0.01 * rng.standard_normal((n, su.plant.n))
    out = []
    for k in range(n):
        x, xdot = s.true_image(q[k], np.zeros(su.plant.n))
        ref = su.reference(k * su.dt)
        m = s.measure(k * su.dt, q[k], q[k], 1.0 + 0.01 * k, x, xdot, ref.x_d, ref.xd_d)
        out.append(np.concatenate([m.x, m.xdot, [m.lam]]))
    return np.array(out)


@pytest.mark.parametrize("velocity", ["filtered", "difference"])
def test_sensors_reset_with_the_seed_reruns_bit_identically(velocity):
    extra = ["sensors.image_error_cutoff=30", "noise.force_bias=0.5"]
    sc = load_scenario("planar", [f"sensors.image_velocity={velocity}", *extra])
    su = build(sc)
    seed = sc.get("sim.seed")
    su.sensors.reset(seed)
    a = _measure_run(su)
    su.sensors.reset(seed)
    b = _measure_run(su)
    assert np.array_equal(a, b)
    assert np.array_equal(a, _measure_run(build(sc)))  # == a freshly built setup
    su.sensors.reset()  # filters forgotten, the noise goes on: not a rerun
    assert not np.array_equal(a, _measure_run(su))
    su.sensors.reset(seed + 1)
    assert not np.array_equal(a, _measure_run(su))


def test_monitor_jacobians_equal_the_two_link_formula():
    """monitors' vectorised J(q; theta) through core.planar.image_jac == the 2-link formula."""
    rng = np.random.default_rng(0)
    Q = rng.uniform(-4.0, 4.0, (500, 2))
    th = rng.uniform(-500.0, 500.0, (500, 4))
    p1, p12 = Q[:, 0], Q[:, 0] + Q[:, 1]
    want = np.empty((500, 2, 2))
    want[:, 0, 0] = -th[:, 0] * np.sin(p1) - th[:, 1] * np.sin(p12)
    want[:, 0, 1] = -th[:, 1] * np.sin(p12)
    want[:, 1, 0] = th[:, 2] * np.cos(p1) + th[:, 3] * np.cos(p12)
    want[:, 1, 1] = th[:, 3] * np.cos(p12)
    J = _structural_jacobians(Q, th)
    np.testing.assert_allclose(J, want, rtol=1e-14, atol=1e-11)
    np.testing.assert_allclose(_sigma_min(J), np.linalg.svd(J, compute_uv=False)[:, -1],
                               rtol=1e-7, atol=1e-9)  # fmt: skip
    # n = 3: the Gram form, against the SVD
    Q3 = rng.uniform(-3.0, 3.0, (200, 3))
    th3 = rng.uniform(0.1, 2.0, (200, 6))
    J3 = _structural_jacobians(Q3, th3)
    p3 = Q3.sum(axis=1)
    np.testing.assert_allclose(J3[:, 0, 2], -th3[:, 2] * np.sin(p3), rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(J3[:, 1, 2], th3[:, 5] * np.cos(p3), rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(_sigma_min(J3), np.linalg.svd(J3, compute_uv=False)[:, -1],
                               rtol=1e-6, atol=1e-9)  # fmt: skip


def test_a_setup_reruns_bit_identically_on_both_engines():
    """Issue 9 item 5: reset(seed) everywhere - running one (noisy) Setup twice on each engine
    gives the same log bit for bit, and the two engines agree."""
    from visforce.experiment import build
    from visforce.fast import simulate_fast
    from visforce.simulate import simulate

    su = build(load_scenario("planar", ["sim.duration=0.3"]))  # noise on

    def python():
        su.reset()
        return simulate(su.plant, su.sensors, su.controller, su.reference, su.q0, su.qd0,
                        su.duration, su.dt, su.substeps)  # fmt: skip

    a, b = simulate_fast(su), simulate_fast(su)
    c, d = python(), python()
    for key in ("q", "tau", "x_meas", "lam_meas", "theta_d_hat"):
        np.testing.assert_array_equal(a[key], b[key])
        np.testing.assert_array_equal(c[key], d[key])
        np.testing.assert_allclose(a[key], c[key], rtol=1e-12, atol=1e-12)


def test_controller_pickles_and_steps_the_same_after():
    """A controller holds a compiled entry point (not picklable): it is dropped and rebuilt."""
    import pickle

    from visforce.control.base import Measurement
    from visforce.experiment import build

    su = build(load_scenario("planar", ["noise.enabled=false"]))
    c = su.controller
    again = pickle.loads(pickle.dumps(c))
    ref = su.reference(0.0)
    m = Measurement(0.0, su.q0, np.array([0.01, -0.02]), np.array([520.3, 199.2]),
                    np.array([0.1, 19.0]), 15.0)  # fmt: skip
    np.testing.assert_array_equal(c.step(m, ref), again.step(m, ref))
