"""The compiled belief models (visforce.core.belief) against NumPy re-derivations kept here, and
their defining identities at random states: Y_ki w = J_hat(q; w) qd, the rate of J_hat against a
finite difference, and the known-camera J_hat against the chain rule of the camera and the arm."""

from __future__ import annotations

import numpy as np
import pytest

from visforce.camera import Camera
from visforce.estimators.kinematics import CameraImageJacobian
from visforce.estimators.rbf import RBFImageJacobian, RBFNetwork, RBFNormalError
from visforce.robot import PlanarArm


def _np_phi(centres, width, q):
    d = q[None, :] - centres
    return np.exp(-np.einsum("ij,ij->i", d, d) / width**2)


@pytest.mark.parametrize("n", [2, 3])
def test_rbf_models_against_numpy(n):
    rng = np.random.default_rng(40 + n)
    net = RBFNetwork.grid([-1.5] * n, [1.5] * n, [4] * n, 1.3)
    img, nrm = RBFImageJacobian(net, n), RBFNormalError(net, n)
    N = net.size
    for _ in range(200):
        q, qd = rng.uniform(-1.5, 1.5, n), rng.normal(0, 1, n)
        w = rng.normal(0, 1, img.n_params)
        p = _np_phi(net.centres, net.width, q)
        np.testing.assert_allclose(net.phi(q), p, rtol=1e-13)
        W = w.reshape(2, n, N)
        np.testing.assert_allclose(img.jacobian(q, w), W @ p, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(img.Y(q, qd) @ w, (W @ p) @ qd, rtol=1e-11, atol=1e-13)
        np.testing.assert_allclose(nrm.Y(q), np.kron(np.eye(n), p[None, :]), rtol=1e-13)
        h = 1e-6
        fd = (img.jacobian(q + h * qd, w) - img.jacobian(q - h * qd, w)) / (2 * h)
        np.testing.assert_allclose(img.jacobian_dot(q, qd, w), fd, rtol=1e-6, atol=1e-8)
        _, rate = net.phi_and_rate(q, qd)
        fdp = (net.phi(q + h * qd) - net.phi(q - h * qd)) / (2 * h)
        np.testing.assert_allclose(rate, fdp, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("tilt", [0.0, 25.0])
def test_camera_model_is_the_chain_rule(tilt):
    rng = np.random.default_rng(7)
    cam = Camera(0.04, 0.6, (8000.0, 9000.0), (10.0, -5.0), (0.2, 0.1), tilt)
    l = np.array([0.41, 0.38, 0.2])
    arm = PlanarArm(l, [1.0, 1.0, 1.0])
    model = CameraImageJacobian(cam, l)
    for _ in range(200):
        q = rng.uniform(-1.0, 1.0, 3)
        qd = rng.normal(0, 1, 3)
        r = arm.forward_kinematics(q)
        J = cam.jacobian(r) @ arm.jacobian(q)
        np.testing.assert_allclose(model.jacobian(q, np.zeros(0)), J, rtol=1e-12, atol=1e-9)
        h = 1e-6
        fd = (model.jacobian(q + h * qd, None) - model.jacobian(q - h * qd, None)) / (2 * h)
        np.testing.assert_allclose(model.jacobian_dot(q, qd, None), fd, rtol=1e-7, atol=1e-6)
        # the image velocity is the rate of the projection
        x1, x0 = cam.project(arm.forward_kinematics(q + h * qd)), cam.project(r)
        np.testing.assert_allclose(J @ qd, (x1 - x0) / h, rtol=1e-4, atol=1e-3)
