"""The sensor kernel (visforce.core.sensors) and Sensors.measure, its thin wrapper.

Three independent checks: the kernel against a closed-form numpy re-derivation of the filters;
``Sensors.measure`` bit for bit against a verbatim transcription of the pre-kernel
implementation (kept here, plus a few values recorded from it); the pre-drawn noise of the
compiled loop against the draws of ``measure``.
"""

from __future__ import annotations

import itertools
import math
import os

import numpy as np
import pytest

from visforce.camera import Camera
from visforce.core.sensors import (
    MODES,
    SensorData,
    draw_noise,
    make_model,
    make_sensors,
    new_data,
    sensor_reset,
    sensor_step,
)
from visforce.robot import PlanarArm
from visforce.sensors import Sensors

DT = 1e-3
N = 60


class _OldSensors:
    """``Sensors.measure`` as it was before the kernel (commit b8c243e), transcribed verbatim."""

    def __init__(self, dt, image_sigma, force_sigma, force_bias, seed, mode, fc, fe):
        self.dt, self.image_sigma = dt, image_sigma
        self.force_sigma, self.force_bias = force_sigma, force_bias
        self.rng = np.random.default_rng(seed)
        self.mode = mode
        self._a = dt / (dt + 1.0 / (2.0 * math.pi * fc))
        self._a_err = dt / (dt + 1.0 / (2.0 * math.pi * fe)) if fe > 0 else 0.0
        self._prev_err = None
        self._err_f = None
        self._vel = np.zeros(2)

    def measure(self, lam, x_true, xdot_true, x_d, xd_d):
        if self.image_sigma > 0.0:
            x = x_true + self.image_sigma * self.rng.standard_normal(2)
        else:
            x = x_true.copy()
        if self._a_err > 0.0:
            err = x - x_d
            self._err_f = (
                err if self._err_f is None else self._err_f + self._a_err * (err - self._err_f)
            )
            x = x_d + self._err_f
        lam_m = lam + self.force_sigma * self.rng.standard_normal() if self.force_sigma else lam
        lam_m = lam_m + self.force_bias if self.force_bias else lam_m
        if self.mode == "true":
            xdot = xdot_true.copy()
        else:
            err = x - x_d
            diff = np.zeros(2) if self._prev_err is None else (err - self._prev_err) / self.dt
            if self.mode == "difference":
                xdot = xd_d + diff
            else:
                self._vel = self._vel + self._a * (diff - self._vel)
                xdot = xd_d + self._vel
            self._prev_err = err
        return x, xdot, float(lam_m)


def _inputs(seed: int = 5, n: int = N):
    rng = np.random.default_rng(seed)
    x = 300.0 + 50.0 * rng.standard_normal((n, 2))
    xdot = 10.0 * rng.standard_normal((n, 2))
    x_d = 300.0 + 50.0 * rng.standard_normal((n, 2))
    xd_d = 10.0 * rng.standard_normal((n, 2))
    lam = rng.standard_normal(n)
    return x, xdot, x_d, xd_d, lam


def _sensors(mode="filtered", isig=0.0, fsig=0.0, bias=0.0, fe=0.0, seed=3, fc=20.0):
    arm = PlanarArm(np.array([0.5, 0.4]), np.array([1.0, 1.0]))  # (measure reads neither)
    cam = Camera()
    return Sensors(arm, cam, DT, isig, fsig, bias, np.random.default_rng(seed), mode, fc, fe)


def _run_kernel(model, data, inputs, img, f, step=sensor_step):
    x, xdot, x_d, xd_d, lam = inputs
    n = len(lam)
    X, V, L = np.empty((n, 2)), np.empty((n, 2)), np.empty(n)
    for k in range(n):
        L[k] = step(model, data, x[k], xdot[k], lam[k], x_d[k], xd_d[k], img[k], f[k], X[k], V[k])
    return X, V, L


def _low_pass(u: np.ndarray, a: float, z0: np.ndarray) -> np.ndarray:
    """Closed form of z_k = z_{k-1} + a (u_k - z_{k-1}) from z_{-1} = z0, k = 0..n-1:
    z_k = (1-a)^{k+1} z0 + sum_{j<=k} a (1-a)^{k-j} u_j."""
    n = len(u)
    k = np.arange(n)
    W = np.tril(a * (1.0 - a) ** (k[:, None] - k[None, :]).clip(0))
    return W @ u + ((1.0 - a) ** (k + 1))[:, None] * z0[None, :]


@pytest.mark.parametrize("mode, fe", list(itertools.product(MODES, [0.0, 15.0])))
def test_kernel_matches_the_closed_form_filters(mode, fe):
    """Kernel = numpy re-derivation of SPEC section 1's filters, noise and bias included."""
    inputs = _inputs()
    x, xdot, x_d, xd_d, lam = inputs
    rng = np.random.default_rng(9)
    img, f = 0.7 * rng.standard_normal((N, 2)), 0.2 * rng.standard_normal(N)
    model = make_model(DT, mode, 20.0, fe, image_sigma=0.7, force_sigma=0.2, force_bias=1.5)
    X, V, L = _run_kernel(model, new_data(), inputs, img, f)
    e = x + img - x_d
    if fe > 0.0:  # started at the first error: z_0 = e_0, so z_{-1} = e_0 works as well
        e = _low_pass(e, model.a_err, e[0])
    np.testing.assert_allclose(X, x_d + e, rtol=0, atol=1e-9)
    u = np.vstack([np.zeros((1, 2)), np.diff(e, axis=0) / DT])  # first sample: rate 0
    want = {
        "true": xdot,
        "difference": xd_d + u,
        "filtered": xd_d + _low_pass(u, model.a_vel, np.zeros(2)),
    }
    np.testing.assert_allclose(V, want[mode], rtol=0, atol=1e-6)
    np.testing.assert_allclose(L, lam + f + 1.5, rtol=0, atol=1e-14)
    assert model.a_vel == pytest.approx(DT / (DT + 1.0 / (2.0 * math.pi * 20.0)), rel=1e-15)


def test_kernel_without_noise_passes_the_truth_bit_for_bit():
    """sigma = 0 and bias = 0: the noise arguments are ignored, lam and x pass unchanged."""
    inputs = _inputs()
    x, xdot, x_d, xd_d, lam = inputs
    big = np.full((N, 2), 1e9)
    X, V, L = _run_kernel(make_model(DT, "true"), new_data(), inputs, big, big[:, 0])
    assert np.array_equal(X, x) and np.array_equal(V, xdot) and np.array_equal(L, lam)


CONFIGS = list(itertools.product(MODES, [0.0, 0.5], [0.0, 0.3], [0.0, 0.7], [0.0, 15.0]))


@pytest.mark.parametrize("mode, isig, fsig, bias, fe", CONFIGS)
def test_measure_is_bit_identical_to_the_old_implementation(mode, isig, fsig, bias, fe):
    s = _sensors(mode, isig, fsig, bias, fe)
    old = _OldSensors(DT, isig, fsig, bias, 3, mode, 20.0, fe)
    x, xdot, x_d, xd_d, lam = _inputs()
    q = np.zeros(2)
    for k in range(N):
        m = s.measure(k * DT, q, q, lam[k], x[k], xdot[k], x_d[k], xd_d[k])
        xo, vo, lo = old.measure(lam[k], x[k], xdot[k], x_d[k], xd_d[k])
        assert np.array_equal(m.x, xo) and np.array_equal(m.xdot, vo) and m.lam == lo, k
    assert s.rng.random() == old.rng.random()  # the same number of draws


# recorded from the pre-kernel Sensors.measure: filtered, image 0.5 px, force 0.3 N, bias 0.7 N,
# error low-pass 15 Hz, rng seed 11; rows (x_meas, xdot_meas, lam_meas)
RECORDED = [
    (300.0170963836266, 200.67987377015498, 0.5, 0.0, 3.06741632357578),
    (300.53671254328907, 200.4362236208553, 2.6898541367513515, -27.199935998943598,
     2.6417847420899725),
    (301.1442160065848, 200.05171637451008, 14.446561190598715, -67.08801323307142,
     3.124065684876963),
    (301.68143472569693, 199.59794441487236, 17.044553466990262, -110.25555745274767,
     2.9710703519533137),
]  # fmt: skip


def test_measure_reproduces_recorded_values():
    s = _sensors("filtered", 0.5, 0.3, 0.7, 15.0, seed=11)
    for k, row in enumerate(RECORDED):
        x_true, xdot_true = np.array([300.0 + k, 200.0 - 2.0 * k]), np.array([1.0, -2.0])
        x_d, xd_d = np.array([301.0 + 0.5 * k, 199.0]), np.array([0.5, 0.0])
        m = s.measure(k * DT, np.zeros(2), np.zeros(2), 2.0 + 0.1 * k, x_true, xdot_true, x_d,
                      xd_d)  # fmt: skip
        assert (*m.x, *m.xdot, m.lam) == row


@pytest.mark.parametrize("mode, isig, fsig, bias, fe", CONFIGS[::3])
def test_draw_noise_gives_the_draws_of_measure(mode, isig, fsig, bias, fe):
    """The compiled loop's pre-drawn noise through the kernel == N calls of measure."""
    inputs = _inputs()
    x, xdot, x_d, xd_d, lam = inputs
    s1, s2 = _sensors(mode, isig, fsig, bias, fe), _sensors(mode, isig, fsig, bias, fe)
    img, f = draw_noise(s2, N)
    assert img.shape == (N, 2) and f.shape == (N,) and img.flags.c_contiguous
    model, data = make_sensors(s2)
    X, V, L = _run_kernel(model, data, inputs, img, f)
    for k in range(N):
        m = s1.measure(k * DT, np.zeros(2), np.zeros(2), lam[k], x[k], xdot[k], x_d[k], xd_d[k])
        assert np.array_equal(m.x, X[k]) and np.array_equal(m.xdot, V[k]) and m.lam == L[k]
    assert s1.rng.random() == s2.rng.random()
    if isig == 0.0:
        assert not img.any()
    if fsig == 0.0:
        assert not f.any()  # the bias is not in the noise


def test_reset_forgets_the_filters_and_reseeds():
    inputs = _inputs(n=20)
    x, xdot, x_d, xd_d, lam = inputs
    s = _sensors("filtered", 0.5, 0.3, 0.0, 15.0, seed=4)

    def seq():
        return [s.measure(0.0, np.zeros(2), np.zeros(2), lam[k], x[k], xdot[k], x_d[k], xd_d[k])
                for k in range(20)]  # fmt: skip

    a = seq()
    s.reset(seed=4)
    b = seq()
    for ma, mb in zip(a, b, strict=True):
        assert np.array_equal(ma.x, mb.x) and np.array_equal(ma.xdot, mb.xdot)
        assert ma.lam == mb.lam
    s.reset()  # filters forgotten, the noise goes on: the first sample is a first sample again
    c = seq()
    assert np.array_equal(c[0].xdot, xd_d[0]) and not np.array_equal(c[0].x, a[0].x)
    d = make_sensors(s)[1]
    d.vel[:] = 3.0
    d.started[0] = 1.0
    sensor_reset(d)
    assert isinstance(d, SensorData)
    assert not (d.vel.any() or d.prev_err.any() or d.err_f.any() or d.started.any())


@pytest.mark.parametrize("mode", list(MODES))
def test_pure_python_kernel_equals_compiled(mode):
    inputs = _inputs(seed=8)
    rng = np.random.default_rng(1)
    img, f = 0.5 * rng.standard_normal((N, 2)), 0.3 * rng.standard_normal(N)
    model = make_model(DT, mode, 25.0, 10.0, image_sigma=0.5, force_sigma=0.3, force_bias=-0.4)
    got = _run_kernel(model, new_data(), inputs, img, f)
    if os.environ.get("NUMBA_DISABLE_JIT", "0") == "0":
        assert hasattr(sensor_step, "py_func")  # compiled here: the comparison is not vacuous
    py = getattr(sensor_step, "py_func", sensor_step)
    want = _run_kernel(model, new_data(), inputs, img, f, step=py)
    for g, w in zip(got, want, strict=True):
        np.testing.assert_allclose(g, w, rtol=1e-15, atol=1e-12)


def test_unknown_mode_is_refused():
    with pytest.raises(ValueError, match="image_velocity"):
        make_model(DT, "kalman")
