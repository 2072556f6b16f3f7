"""The compiled planar core (visforce.core.planar, visforce.core.linalg) against the readable code.

Every identity is checked at 200 random states for n = 2, 3, 4 on random arms (masses, lengths,
centre-of-mass fractions, inertias, diagonal joint friction, contact friction, g in {0, 9.81}).
"""

from __future__ import annotations

import numpy as np
import pytest

from visforce.core import linalg, planar
from visforce.estimators.dynamics import two_link_Y_d
from visforce.estimators.kinematics import PlanarImageKinematics
from visforce.robot import PlanarArm

NS = (2, 3, 4)
N_STATES = 200


def random_arm(rng: np.random.Generator, n: int, gravity: float) -> PlanarArm:
    """A random n-link arm with diagonal joint friction."""
    return PlanarArm(
        link_lengths=rng.uniform(0.2, 0.8, n),
        link_masses=rng.uniform(0.5, 20.0, n),
        com_fractions=rng.uniform(0.1, 0.9, n),
        inertias=rng.uniform(0.01, 1.0, n),
        joint_friction=rng.uniform(0.1, 3.0, n),
        gravity=gravity,
    )


def states(rng: np.random.Generator, n: int, count: int = N_STATES):
    """count random (q, qd, qr, qra)."""
    for _ in range(count):
        yield (
            rng.uniform(-np.pi, np.pi, n),
            rng.normal(0.0, 2.0, n),
            rng.normal(0.0, 2.0, n),
            rng.normal(0.0, 5.0, n),
        )


def rel_err(a, b) -> float:
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / max(1.0, np.max(np.abs(b))))


# ============================================================================ dynamics


@pytest.mark.parametrize("n", NS)
@pytest.mark.parametrize("g", [0.0, 9.81])
def test_regressor_d_reproduces_planar_arm(n, g):
    """Y_d theta_d = M qra + C qr + B qr + g(q) + J^T bt J qr (Christoffel C of PlanarArm)."""
    rng = np.random.default_rng(100 * n + int(g))
    arm = random_arm(rng, n, g)
    bt = rng.uniform(0.1, 3.0)
    theta = planar.true_theta_d(arm, bt)
    p = planar.n_theta_d(n)
    assert theta.shape == (p,) == (4 * n + n * (n - 1),)
    assert len(planar.theta_d_names(n)) == p
    Y = np.full((n, p), np.nan)  # regressor_d must overwrite every entry
    worst = 0.0
    for q, qd, qr, qra in states(rng, n):
        planar.regressor_d(q, qd, qr, qra, g, Y)
        J = arm.jacobian(q)
        ref = (
            arm.mass_matrix(q) @ qra
            + arm.coriolis_matrix(q, qd) @ qr
            + arm.joint_friction_matrix @ qr
            + arm.gravity_torque(q)
            + bt * J.T @ (J @ qr)
        )
        worst = max(worst, rel_err(Y @ theta, ref))
    assert worst < 1e-10


def test_regressor_d_is_the_paper_two_link_form():
    """n = 2: regressor_d == two_link_Y_d and true_theta_d == PlanarArm.dynamic_parameters."""
    rng = np.random.default_rng(7)
    Y = np.empty((2, 10))
    for g in (0.0, 9.81):
        arm = random_arm(rng, 2, g)
        bt = rng.uniform(0.1, 3.0)
        ref_theta = arm.dynamic_parameters(bt)
        assert np.max(np.abs(planar.true_theta_d(arm, bt) - ref_theta)) <= 1e-14 * max(
            1.0, np.max(np.abs(ref_theta))
        )
        for q, qd, qr, qra in states(rng, 2):
            planar.regressor_d(q, qd, qr, qra, g, Y)
            ref = two_link_Y_d(q, qd, qr, qra, g)
            assert rel_err(Y, ref) < 1e-12
    assert planar.theta_d_names(2) == [
        "A1", "A2", "Pi12", "mu1", "mu2", "b1", "b2", "bt*l1^2", "bt*l2^2", "bt*l1*l2",
    ]  # fmt: skip


def test_paper_true_theta_d():
    """The paper's arm (uniform links, B = I, bt = 1): SPEC section 3's printed vector."""
    arm = PlanarArm([0.43, 0.43], [17.4, 4.8], joint_friction=1.0)
    ref = [2.2558, 0.2958, 0.4438, 5.805, 1.032, 1, 1, 0.1849, 0.1849, 0.1849]
    np.testing.assert_allclose(planar.true_theta_d(arm, 1.0), ref, rtol=2e-4)


def test_true_theta_d_refuses_coupled_friction():
    arm = PlanarArm([0.4, 0.4], [1.0, 1.0], joint_friction=np.array([[1.0, 0.1], [0.0, 1.0]]))
    with pytest.raises(NotImplementedError):
        planar.true_theta_d(arm, 0.0)


@pytest.mark.parametrize("n", NS)
@pytest.mark.parametrize("g", [0.0, 9.81])
def test_mass_matrix_and_bias(n, g):
    """dynamics: M == PlanarArm.mass_matrix; C qd + g == coriolis_vector + gravity_torque."""
    rng = np.random.default_rng(200 + 10 * n + int(g))
    arm = random_arm(rng, n, g)
    theta = planar.true_theta_d(arm, rng.uniform(0.1, 3.0))
    M = np.full((n, n), np.nan)
    b = np.full(n, np.nan)
    wm = wb = 0.0
    for q, qd, _, _ in states(rng, n):
        phi = np.cumsum(q)
        planar.dynamics(theta, np.cos(phi), np.sin(phi), qd, g, M, b)
        wm = max(wm, rel_err(M, arm.mass_matrix(q)))
        wb = max(wb, rel_err(b, arm.coriolis_vector(q, qd) + arm.gravity_torque(q)))
    assert wm < 1e-12
    assert wb < 1e-10


# ============================================================================ kinematics


@pytest.mark.parametrize("n", NS)
def test_kinematics_against_planar_arm(n):
    """fk, jac, jac_dot, jdot_qd against PlanarArm and a central difference of jac along qd."""
    rng = np.random.default_rng(300 + n)
    arm = random_arm(rng, n, 0.0)
    l = arm.link_lengths
    kin = PlanarImageKinematics(n)
    r = np.empty(2)
    J = np.empty((2, n))
    Jd = np.empty((2, n))
    Jp = np.empty((2, n))
    Jm = np.empty((2, n))
    a = np.empty(2)
    h = 1e-6
    for q, qd, _, _ in states(rng, n):
        planar.fk(l, q, r)
        planar.jac(l, q, J)
        planar.jac_dot(l, q, qd, Jd)
        planar.jdot_qd(l, q, qd, a)
        assert rel_err(r, arm.forward_kinematics(q)) < 1e-14
        assert rel_err(J, arm.jacobian(q)) < 1e-14
        assert rel_err(a, arm.jacobian_dot_qd(q, qd)) < 1e-13
        assert rel_err(Jd, kin.task_jacobian_dot(q, qd, l)) < 1e-13
        assert rel_err(Jd @ qd, a) < 1e-13
        planar.jac(l, q + h * qd, Jp)
        planar.jac(l, q - h * qd, Jm)
        assert rel_err(Jd, (Jp - Jm) / (2 * h)) < 1e-7
        # the Jacobian is the derivative of fk
        rp, rm = np.empty(2), np.empty(2)
        planar.fk(l, q + h * qd, rp)
        planar.fk(l, q - h * qd, rm)
        assert rel_err(J @ qd, (rp - rm) / (2 * h)) < 1e-7


@pytest.mark.parametrize("n", NS)
def test_belief_regressors(n):
    """Y_f, Y_md, Y_ki, image_jac, image_jac_dot against PlanarImageKinematics and identities."""
    rng = np.random.default_rng(400 + n)
    kin = PlanarImageKinematics(n)
    Yf = np.full((n, n), np.nan)
    Ymd = np.full((n, 2 * n), np.nan)
    Yki = np.full((2, 2 * n), np.nan)
    Jh = np.empty((2, n))
    Jhd = np.empty((2, n))
    Jp = np.empty((2, n))
    Jm = np.empty((2, n))
    Jl = np.empty((2, n))
    h = 1e-6
    for q, qd, _, _ in states(rng, n):
        l = rng.uniform(0.2, 0.8, n)
        ang = rng.uniform(-np.pi, np.pi, 2)
        d = np.array([np.cos(ang[0]), np.sin(ang[0])])
        d_hat = np.array([np.cos(ang[1]), np.sin(ang[1])])
        th = rng.uniform(100.0, 1000.0, 2 * n)
        planar.Y_f(q, d_hat, Yf)
        planar.Y_md(q, Ymd)
        planar.Y_ki(q, qd, Yki)
        planar.image_jac(q, th, Jh)
        planar.image_jac_dot(q, qd, th, Jhd)
        planar.jac(l, q, Jl)
        assert rel_err(Yf, kin.Y_f(q, d_hat)) < 1e-15
        assert rel_err(Ymd, kin.Y_md(q)) < 1e-15
        assert rel_err(Yki, kin.Y_ki(q, qd)) < 1e-15
        assert rel_err(Jh, kin.image_jacobian(q, th)) < 1e-14
        assert rel_err(Jhd, kin.image_jacobian_dot(q, qd, th)) < 1e-14
        # defining identities
        assert rel_err(Yf @ l, Jl.T @ d_hat) < 1e-14
        e = d - d_hat
        assert rel_err(Ymd @ np.concatenate([l * e[0], l * e[1]]), Jl.T @ e) < 1e-14
        assert rel_err(Yki @ th, Jh @ qd) < 1e-14
        # an untilted camera's J_hat is diag(scale) J_m with theta_ki = (s_x l, s_y l)
        s = rng.uniform(500.0, 1500.0, 2)
        planar.image_jac(q, np.concatenate([s[0] * l, s[1] * l]), Jp)
        assert rel_err(Jp, s[:, None] * Jl) < 1e-14
        planar.image_jac(q + h * qd, th, Jp)
        planar.image_jac(q - h * qd, th, Jm)
        assert rel_err(Jhd, (Jp - Jm) / (2 * h)) < 1e-7


# ============================================================================ linalg


@pytest.mark.parametrize("n", [1, 2, 3, 5, 8])
def test_spd_solve2(n):
    """Two right-hand sides through one Cholesky factor, against numpy; not-PD reports 1."""
    rng = np.random.default_rng(500 + n)
    L = np.empty((n + 1, n + 1))  # a larger work array: only its top-left block is used
    for _ in range(N_STATES):
        G = rng.normal(size=(n, n))
        M = G @ G.T + 0.1 * np.eye(n) * rng.uniform(0.01, 10.0)
        x, y = rng.normal(size=n), rng.normal(size=n)
        u, v = x.copy(), y.copy()
        M0 = M.copy()
        assert linalg.spd_solve2(M, L, n, u, v) == 0
        np.testing.assert_array_equal(M, M0)  # M is read only
        np.testing.assert_allclose(u, np.linalg.solve(M, x), rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(v, np.linalg.solve(M, y), rtol=1e-9, atol=1e-12)
    bad = -np.eye(n)
    assert linalg.spd_solve2(bad, L, n, np.ones(n), np.ones(n)) == 1
    assert linalg.spd_solve2(np.full((n, n), np.nan), L, n, np.ones(n), np.ones(n)) == 1
    if n > 1:  # positive semi-definite, singular
        w = rng.normal(size=(n, 1))
        assert linalg.spd_solve2(w @ w.T, L, n, np.ones(n), np.ones(n)) == 1


def test_copyto():
    a, b = np.arange(5.0), np.zeros(5)
    linalg.copyto(b, a)
    np.testing.assert_array_equal(a, b)


def test_inv2():
    rng = np.random.default_rng(600)
    out = np.empty((2, 2))
    for _ in range(N_STATES):
        A = rng.normal(size=(2, 2))
        det = linalg.inv2(A, out)
        assert det == pytest.approx(np.linalg.det(A), rel=1e-12, abs=1e-14)
        np.testing.assert_allclose(out @ A, np.eye(2), atol=1e-9 * max(1.0, 1 / abs(det)))
    with np.errstate(divide="ignore", invalid="ignore"):
        assert linalg.inv2(np.array([[1.0, 2.0], [2.0, 4.0]]), out) == 0.0
    assert not np.all(np.isfinite(out))


# ============================================================================ compiled vs Python


def test_regressor_d_py_func_matches_compiled():
    """The plain-Python regressor_d (NUMBA_DISABLE_JIT path) equals the compiled one."""
    if not hasattr(planar.regressor_d, "py_func"):
        pytest.skip("NUMBA_DISABLE_JIT=1: nothing is compiled")
    rng = np.random.default_rng(800)
    for n in NS:
        p = planar.n_theta_d(n)
        Yc = np.empty((n, p))
        Yp = np.empty((n, p))
        for q, qd, qr, qra in states(rng, n, 50):
            planar.regressor_d(q, qd, qr, qra, 9.81, Yc)
            planar.regressor_d.py_func(q, qd, qr, qra, 9.81, Yp)
            np.testing.assert_allclose(Yp, Yc, rtol=1e-14, atol=1e-14)
        theta = rng.normal(size=p)
        b1, b2 = np.empty(n), np.empty(n)
        M1, M2 = np.empty((n, n)), np.empty((n, n))
        cp, sp = np.cos(np.cumsum(q)), np.sin(np.cumsum(q))
        planar.dynamics(theta, cp, sp, qd, 9.81, M1, b1)
        planar.dynamics.py_func(theta, cp, sp, qd, 9.81, M2, b2)
        np.testing.assert_allclose(b2, b1, rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(M2, M1, rtol=1e-14, atol=1e-14)
