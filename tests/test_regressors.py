"""The controller's kinematic regressors, visforce.estimators.kinematics.PlanarImageKinematics.

Each regressor is checked against the quantity it is defined to reproduce (SPEC section 3), with
the "truth" built from independent code: visforce.robot.PlanarArm for the tool Jacobian and
visforce.camera.Camera for the image Jacobian; for n = 2 also against the paper's printed matrices;
and the SPEC's numerical parameter values to their printed digits.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from visforce.camera import Camera
from visforce.estimators.kinematics import PlanarImageKinematics
from visforce.robot import PlanarArm

N_STATES = 200
RTOL = 1e-10  # identities between closed forms: only rounding may separate the two sides

LENGTHS = {2: np.array([0.43, 0.37]), 3: np.array([0.3, 0.45, 0.25])}


def rel_err(a, b) -> float:
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))


def states(seed: int, n: int, count: int = N_STATES):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield rng, rng.uniform(-math.pi, math.pi, n), rng.uniform(-3.0, 3.0, n)


def unit(v) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


@pytest.fixture(params=[2, 3], ids=["n2", "n3"])
def n(request) -> int:
    return request.param


# ----------------------------------------------------------------------------- Y_ki
def test_Y_ki_times_theta_is_image_jacobian_times_qd(n: int) -> None:
    kin = PlanarImageKinematics(n)
    worst = 0.0
    for rng, q, qd in states(20 + n, n):
        theta = rng.uniform(100.0, 1000.0, 2 * n)
        lhs = kin.Y_ki(q, qd) @ theta
        rhs = kin.image_jacobian(q, theta) @ qd
        worst = max(worst, rel_err(lhs, rhs))
    assert worst < RTOL


def test_Y_ki_with_true_theta_gives_true_image_velocity(n: int) -> None:
    """theta_ki_from(camera gain, l) makes Y_ki theta_ki the camera's true image velocity."""
    kin = PlanarImageKinematics(n)
    l = LENGTHS[n]
    arm = PlanarArm(l, np.ones(n))
    cam = Camera()  # untilted, principal point at the base: constant gain f/(z-f) beta
    theta = kin.theta_ki_from(cam.scale(), l)
    worst = 0.0
    for _, q, qd in states(30 + n, n):
        r = arm.forward_kinematics(q)
        xdot = cam.jacobian(r) @ arm.jacobian(q) @ qd
        worst = max(worst, rel_err(kin.Y_ki(q, qd) @ theta, xdot))
        np.testing.assert_allclose(
            kin.image_jacobian(q, theta), cam.jacobian(r) @ arm.jacobian(q), rtol=0, atol=1e-9
        )  # entries ~1e3 px/rad: 1e-9 px/rad is rounding only
    assert worst < RTOL


def test_Y_ki_is_not_trivially_satisfied() -> None:
    """A wrong camera gain must show up: theta for beta = 8000 does not give the 10000 image."""
    kin = PlanarImageKinematics(2)
    l = LENGTHS[2]
    arm = PlanarArm(l, [1.0, 1.0])
    cam = Camera()
    wrong = kin.theta_ki_from(Camera(pixel_scale=(8000.0, 8000.0)).scale(), l)
    q, qd = np.array([0.3, 1.2]), np.array([0.5, -0.4])
    xdot = cam.jacobian(arm.forward_kinematics(q)) @ arm.jacobian(q) @ qd
    assert rel_err(kin.Y_ki(q, qd) @ wrong, xdot) == pytest.approx(0.2, rel=1e-12)


# ----------------------------------------------------------------------------- Y_f
def test_Y_f_times_lengths_is_JmT_dhat(n: int) -> None:
    kin = PlanarImageKinematics(n)
    worst = 0.0
    for rng, q, _ in states(40 + n, n):
        l = rng.uniform(0.2, 0.6, n)
        ang = rng.uniform(-math.pi, math.pi)
        d_hat = np.array([math.cos(ang), math.sin(ang)])
        worst = max(worst, rel_err(kin.Y_f(q, d_hat) @ l, kin.task_jacobian(q, l).T @ d_hat))
    assert worst < RTOL


def test_Y_f_two_link_is_the_papers_matrix() -> None:
    kin = PlanarImageKinematics(2)
    for rng, q, _ in states(50, 2):
        ang = rng.uniform(-math.pi, math.pi)
        dh1, dh2 = math.cos(ang), math.sin(ang)
        s1, c1 = math.sin(q[0]), math.cos(q[0])
        s12, c12 = math.sin(q[0] + q[1]), math.cos(q[0] + q[1])
        paper = np.array(
            [
                [-s1 * dh1 + c1 * dh2, -s12 * dh1 + c12 * dh2],
                [0.0, -s12 * dh1 + c12 * dh2],
            ]
        )
        # entries are O(1) products of sines and cosines: rounding ~1e-16
        np.testing.assert_allclose(kin.Y_f(q, np.array([dh1, dh2])), paper, rtol=0, atol=1e-14)


# ----------------------------------------------------------------------------- Y_md
def test_Y_md_times_theta_md_is_JmT_normal_error(n: int) -> None:
    kin = PlanarImageKinematics(n)
    worst = 0.0
    for rng, q, _ in states(60 + n, n):
        l = rng.uniform(0.2, 0.6, n)
        d = unit(rng.normal(size=2))
        d_hat = unit(rng.normal(size=2))
        e = d - d_hat
        lhs = kin.Y_md(q) @ kin.theta_md_from(l, e)
        worst = max(worst, rel_err(lhs, kin.task_jacobian(q, l).T @ e))
    assert worst < RTOL


def test_Y_md_two_link_is_the_spec_matrix() -> None:
    kin = PlanarImageKinematics(2)
    for _, q, _ in states(70, 2):
        s1, c1 = math.sin(q[0]), math.cos(q[0])
        s12, c12 = math.sin(q[0] + q[1]), math.cos(q[0] + q[1])
        spec = np.array([[-s1, -s12, c1, c12], [0.0, -s12, 0.0, c12]])
        np.testing.assert_allclose(kin.Y_md(q), spec, rtol=0, atol=1e-15)


# ----------------------------------------------------------------------------- Jacobians
def test_task_jacobian_and_fk_match_planar_arm(n: int) -> None:
    kin = PlanarImageKinematics(n)
    l = LENGTHS[n]
    arm = PlanarArm(l, np.ones(n))
    for _, q, _ in states(80 + n, n):
        # two implementations of the same sums: rounding only, values ~1 m
        np.testing.assert_allclose(kin.task_jacobian(q, l), arm.jacobian(q), rtol=0, atol=1e-14)
        np.testing.assert_allclose(
            kin.forward_kinematics(q, l), arm.forward_kinematics(q), rtol=0, atol=1e-14
        )


def test_jacobian_dots_match_finite_differences_along_qd(n: int) -> None:
    kin = PlanarImageKinematics(n)
    l = LENGTHS[n]
    h = 1e-6
    for rng, q, qd in states(90 + n, n, 50):
        theta = rng.uniform(100.0, 1000.0, 2 * n)
        fd_task = (kin.task_jacobian(q + h * qd, l) - kin.task_jacobian(q - h * qd, l)) / (2 * h)
        # |J_m| ~ 1 m: FD rounding eps / h ~ 2e-10, truncation h^2 |qd|^3 ~ 3e-11
        np.testing.assert_allclose(kin.task_jacobian_dot(q, qd, l), fd_task, rtol=0, atol=1e-8)
        fd_img = (kin.image_jacobian(q + h * qd, theta) - kin.image_jacobian(q - h * qd, theta)) / (
            2 * h
        )
        # the same with entries ~1e3 px/rad: scale the tolerance by 1e3
        np.testing.assert_allclose(kin.image_jacobian_dot(q, qd, theta), fd_img, rtol=0, atol=1e-5)


# ----------------------------------------------------------------------------- SPEC numbers
def digits_close(value: float, printed: str) -> bool:
    """value agrees with the printed decimal to its last printed digit (half a unit)."""
    decimals = len(printed.split(".")[1]) if "." in printed else 0
    return abs(value - float(printed)) <= 0.5 * 10.0**-decimals + 1e-12


def test_spec_theta_ki_true_and_initial() -> None:
    kin = PlanarImageKinematics(2)
    true = kin.theta_ki_from(Camera().scale(), [0.43, 0.43])
    # f/(z-f) beta l = 0.05/0.5 * 10000 * 0.43 = 430 (rounding only)
    np.testing.assert_allclose(true, [430.0] * 4, rtol=1e-12)
    cam0 = Camera(focal_length=0.04, depth=0.5, pixel_scale=(8000.0, 8000.0))
    initial = kin.theta_ki_from(cam0.scale(), [0.4, 0.5])
    for value, printed in zip(initial, ["278.26", "347.83", "278.26", "347.83"], strict=True):
        assert digits_close(value, printed), (value, printed)


def test_spec_theta_md_true() -> None:
    kin = PlanarImageKinematics(2)
    d = np.array([1.0, 0.0])
    d_hat = np.array([1.0, 0.3]) / math.sqrt(1.09)
    theta = kin.theta_md_from([0.43, 0.43], d - d_hat)
    for value, printed in zip(theta, ["0.01813", "0.01813", "-0.12356", "-0.12356"], strict=True):
        assert digits_close(value, printed), (value, printed)


def test_spec_theta_d_true() -> None:
    arm = PlanarArm([0.43, 0.43], [17.4, 4.8], joint_friction=1.0)  # uniform links (default)
    theta = arm.dynamic_parameters(contact_friction=1.0)
    printed = [
        "2.2558",
        "0.2958",
        "0.4438",
        "5.805",
        "1.032",
        "1",
        "1",
        "0.1849",
        "0.1849",
        "0.1849",
    ]
    for value, p in zip(theta, printed, strict=True):
        assert digits_close(value, p), (value, p)
