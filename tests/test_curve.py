"""Sec. IV-B pieces: RBF networks, the image path of the curve, the robust options."""

from __future__ import annotations

import math

import numpy as np
import pytest

from visforce.estimators.rbf import RBFImageJacobian, RBFNetwork, RBFNormalError
from visforce.experiment import build
from visforce.scenario import load_scenario

NET = RBFNetwork.grid([-1.5, 0.0], [1.5, 2.5], [8, 5], 1.8)


def test_grid_layout_matches_spec():
    assert NET.size == 40
    assert NET.centres[:, 0].min() == -1.5 and NET.centres[:, 0].max() == 1.5
    assert NET.centres[:, 1].min() == 0.0 and NET.centres[:, 1].max() == 2.5
    q = np.array([0.3, 1.1])
    np.testing.assert_allclose(NET.phi(q), np.exp(-np.sum((q - NET.centres) ** 2, 1) / 1.8**2))


def test_rbf_fit_of_a_smooth_function_reaches_stated_accuracy():
    """40 wide Gaussians fit a smooth function of the arm's joint box well: the structural image
    Jacobian entry 278 (-sin q1) - 348 sin(q1 + q2) (px/rad, range ~ +-600) is reproduced to
    better than 1 px/rad (0.2 % of its range) everywhere on a 41 x 41 check grid."""
    f = lambda q: -278.26 * np.sin(q[0]) - 347.83 * np.sin(q[0] + q[1])  # noqa: E731
    g1, g2 = np.meshgrid(np.linspace(-1.5, 1.5, 21), np.linspace(0, 2.5, 21), indexing="ij")
    Q = np.column_stack([g1.ravel(), g2.ravel()])
    W = NET.fit(Q, np.array([f(q) for q in Q])[:, None])
    h1, h2 = np.meshgrid(np.linspace(-1.5, 1.5, 41), np.linspace(0, 2.5, 41), indexing="ij")
    C = np.column_stack([h1.ravel(), h2.ravel()])
    err = max(abs(NET.phi(q) @ W[:, 0] - f(q)) for q in C)
    assert err < 1.0


def test_rbf_regressors_are_linear_in_weights():
    rng = np.random.default_rng(0)
    im = RBFImageJacobian(NET, 2)
    nm = RBFNormalError(NET, 2)
    for _ in range(200):
        q, qd = rng.uniform(-1, 2, 2), rng.normal(size=2)
        w = rng.normal(size=im.n_params)
        np.testing.assert_allclose(im.Y(q, qd) @ w, im.jacobian(q, w) @ qd, rtol=1e-10, atol=1e-12)
        v = rng.normal(size=nm.n_params)
        expected = np.array([NET.phi(q) @ v[:40], NET.phi(q) @ v[40:]])
        np.testing.assert_allclose(nm.Y(q) @ v, expected, rtol=1e-12)
        h = 1e-6  # central difference: error ~ h^2 |J'''| ~ 1e-10 of |J|
        fd = (im.jacobian(q + h * qd, w) - im.jacobian(q - h * qd, w)) / (2 * h)
        np.testing.assert_allclose(im.jacobian_dot(q, qd, w), fd, rtol=1e-6, atol=1e-7)


@pytest.fixture(scope="module")
def curve_setup():
    return build(load_scenario("curve", ["noise.enabled=false"]))


def test_image_path_back_projects_onto_the_surface(curve_setup):
    """Every x_d(t) at the control samples is the image of a point of the true curve (< 1e-9 m)."""
    su = curve_setup
    cam, surf = su.camera, su.plant.surface
    for k in range(0, int(su.duration / su.dt) + 1, 7):
        ref = su.reference(k * su.dt)
        r = cam.back_project(ref.x_d)
        assert abs(surf.distance(r)) < 1e-9
    assert su.reference(0.0).x_d == pytest.approx([520.0, 199.0], abs=1e-9)
    assert su.reference(10.0).x_d[0] == pytest.approx(570.0)


def test_image_path_derivatives_are_consistent(curve_setup):
    ref = curve_setup.reference
    h = 1e-4
    for t in (0.5, 3.0, 7.7):
        num_v = (ref(t + h).x_d - ref(t - h).x_d) / (2 * h)
        num_a = (ref(t + h).xd_d - ref(t - h).xd_d) / (2 * h)
        np.testing.assert_allclose(ref(t).xd_d, num_v, atol=1e-6)
        np.testing.assert_allclose(ref(t).xdd_d, num_a, atol=1e-5)


def test_curve_scenario_is_the_papers(curve_setup):
    su = curve_setup
    g = su.controller.gains
    assert (g.alpha, g.beta, g.gamma) == (25.0, 0.25, 8.0)
    np.testing.assert_allclose(np.diag(g.K), 400e-6)
    np.testing.assert_allclose(np.diag(g.L_ki), 1 / 50)
    np.testing.assert_allclose(np.diag(g.L_d), 1 / 100)
    np.testing.assert_allclose(np.diag(g.L_f), 1 / 500)
    np.testing.assert_allclose(np.diag(g.L_md), 1 / 100)
    assert su.controller.estimates.surface.a == pytest.approx(0.8 * 3.1337)
    assert su.camera.tilt_deg == 15.0
    # no true vector exists for an RBF part, nor for J with a depth that varies
    assert np.all(np.isnan(su.truth.theta_md)) and su.truth.theta_md.size == 80
    assert np.all(np.isnan(su.truth.theta_ki))
    r0 = su.plant.arm.forward_kinematics(su.q0)
    np.testing.assert_allclose(r0, [0.52, math.sin(0.52 * 3.1337 - 1.4292)], atol=1e-12)


def test_rotation_safeguard_falls_back_to_identity():
    su = build(load_scenario("curve-robust", ["noise.enabled=false"]))
    c = su.controller
    d_hat = np.array([1.0, 0.0])
    # s_bar at 30 deg from d_hat: R d_hat is 60 deg away -> beyond 45 deg -> R = I
    s_bar = np.array([math.cos(math.radians(30)), math.sin(math.radians(30))])
    np.testing.assert_array_equal(c.rotated_normal(s_bar, d_hat), d_hat)
    # s_bar at 80 deg: R d_hat 10 deg away -> kept, and orthogonal to s_bar
    s_bar = np.array([math.cos(math.radians(80)), math.sin(math.radians(80))])
    Rd = c.rotated_normal(s_bar, d_hat)
    assert abs(Rd @ s_bar) < 1e-15 and Rd @ d_hat == pytest.approx(math.cos(math.radians(10)))


def test_image_error_low_pass():
    """With a 10 Hz error filter, a step of the image error is followed as 1 - (1 - a)^k."""
    su = build(load_scenario("curve-robust", ["noise.enabled=false"]))
    s = su.sensors
    xd = np.array([520.0, 199.0])
    z = np.zeros(2)
    s.measure(0.0, su.q0, z, 15.0, xd.copy(), z, xd, z)
    a = su.dt / (su.dt + 1 / (2 * math.pi * 10.0))
    for k in range(1, 6):
        m = s.measure(k * su.dt, su.q0, z, 15.0, xd + [1.0, 0.0], z, xd, z)
        assert m.x[0] - xd[0] == pytest.approx(1 - (1 - a) ** k, rel=1e-12)
