"""Kinematics and rigid-body dynamics of visforce.robot.PlanarArm, and the 2-link regressor Y_d.

Every identity is checked against something computed independently of the implementation:
finite differences, the Christoffel definition, the Euler-Lagrange equations, a kinetic energy
built from the centre-of-mass velocities, the closed-form 2-link mass matrix and the SPEC's
regressor definition ``Y_d theta_d = M a + C v + B v + g + J_m^T B_t J_m v``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from visforce.estimators.dynamics import two_link_Y_d
from visforce.robot import PlanarArm

N_STATES = 200  # the brief's minimum for identities checked at random states


def two_link(gravity: float = 9.81, joint_friction=0.0) -> PlanarArm:
    """A 2-link arm with non-uniform links: centres of mass off mid-link, custom inertias."""
    return PlanarArm(
        link_lengths=[0.43, 0.37],
        link_masses=[17.4, 4.8],
        com_fractions=[0.35, 0.62],
        inertias=[0.31, 0.047],
        joint_friction=joint_friction,
        gravity=gravity,
    )


def three_link(gravity: float = 9.81) -> PlanarArm:
    return PlanarArm(
        link_lengths=[0.3, 0.45, 0.25],
        link_masses=[3.0, 2.0, 1.2],
        com_fractions=[0.3, 0.6, 0.45],
        inertias=[0.021, 0.04, 0.0075],
        gravity=gravity,
    )


ARMS = {"two_link": two_link, "three_link": three_link}


@pytest.fixture(params=sorted(ARMS))
def arm(request) -> PlanarArm:
    return ARMS[request.param]()


def random_states(rng: np.random.Generator, n: int, count: int):
    """(q, qd) pairs: angles anywhere, rates up to 3 rad/s."""
    for _ in range(count):
        yield rng.uniform(-math.pi, math.pi, n), rng.uniform(-3.0, 3.0, n)


def central_diff(f, x: np.ndarray, h: float) -> np.ndarray:
    """d f / d x by central differences, stacked along the last axis (one column per x_c)."""
    cols = []
    for c in range(x.size):
        e = np.zeros_like(x)
        e[c] = h
        cols.append((np.asarray(f(x + e)) - np.asarray(f(x - e))) / (2 * h))
    return np.stack(cols, axis=-1)


def rel_err(a, b) -> float:
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))


# ----------------------------------------------------------------------------- kinematics
def test_forward_kinematics_hand_values() -> None:
    arm = two_link()
    # straight out along x, then the elbow bent 90 deg: the tip is at (l1, l2)
    np.testing.assert_allclose(arm.forward_kinematics([0.0, 0.0]), [0.80, 0.0], atol=1e-15)
    np.testing.assert_allclose(arm.forward_kinematics([0.0, math.pi / 2]), [0.43, 0.37], atol=1e-15)
    np.testing.assert_allclose(arm.forward_kinematics([math.pi / 2, 0.0]), [0.0, 0.80], atol=1e-15)


def test_jacobian_matches_finite_differences(arm: PlanarArm) -> None:
    rng = np.random.default_rng(1)
    h = 1e-6
    for q, _ in random_states(rng, arm.n, 50):
        fd = central_diff(arm.forward_kinematics, q, h)
        # truncation h^2 |h'''| / 6 ~ 1e-13 m/rad, rounding eps |r| / h ~ 2e-10 m/rad
        np.testing.assert_allclose(arm.jacobian(q), fd, rtol=0, atol=1e-8)


def test_jacobian_dot_qd_matches_finite_difference_along_qd(arm: PlanarArm) -> None:
    rng = np.random.default_rng(2)
    h = 1e-6
    for q, qd in random_states(rng, arm.n, 50):
        fd = (arm.jacobian(q + h * qd) - arm.jacobian(q - h * qd)) @ qd / (2 * h)
        # |Jdot qd| ~ l |qd|^2 ~ 10 m/s^2; FD rounding eps |J| |qd|^2 / h ~ 1e-9
        np.testing.assert_allclose(arm.jacobian_dot_qd(q, qd), fd, rtol=0, atol=1e-7)


@given(
    rho=st.floats(0.061, 0.799),  # strictly inside the annulus |l1 - l2| < |r| < l1 + l2
    angle=st.floats(-math.pi, math.pi),
    elbow_up=st.booleans(),
)
@settings(max_examples=60, deadline=None)
def test_inverse_kinematics_round_trips(rho: float, angle: float, elbow_up: bool) -> None:
    arm = two_link()
    r = np.array([rho * math.cos(angle), rho * math.sin(angle)])
    q = arm.inverse_kinematics(r, elbow_up=elbow_up)
    # near the reach boundary c2 -> +-1 and arccos amplifies rounding by 1/sqrt(1 - c2^2)
    # (~1e3 at 1 mm from it): 1e-11 m is still far below anything physical
    np.testing.assert_allclose(arm.forward_kinematics(q), r, rtol=0, atol=1e-11)
    assert (q[1] >= 0) == elbow_up


def test_inverse_kinematics_both_elbows_and_reach() -> None:
    arm = two_link()
    r = np.array([0.52, 0.199])
    up = arm.inverse_kinematics(r, elbow_up=True)
    down = arm.inverse_kinematics(r, elbow_up=False)
    assert up[1] > 0 > down[1]
    assert up[1] == pytest.approx(-down[1], abs=1e-14)  # the two elbows mirror q2
    for q in (up, down):
        np.testing.assert_allclose(arm.forward_kinematics(q), r, rtol=0, atol=1e-14)
    with pytest.raises(ValueError):
        arm.inverse_kinematics([0.9, 0.0])  # beyond l1 + l2 = 0.8
    with pytest.raises(ValueError):
        arm.inverse_kinematics([0.03, 0.0])  # inside the hole of radius l1 - l2 = 0.06
    with pytest.raises(NotImplementedError):
        three_link().inverse_kinematics([0.5, 0.1])


# ----------------------------------------------------------------------------- mass matrix
def test_mass_matrix_symmetric_positive_definite(arm: PlanarArm) -> None:
    rng = np.random.default_rng(3)
    for q, _ in random_states(rng, arm.n, N_STATES):
        M = arm.mass_matrix(q)
        # symmetry is structural: only rounding (~1e-16 of |M| ~ 3) may differ
        np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-14)
        eig = np.linalg.eigvalsh(M)
        # every link has positive inertia, so M is PD everywhere; these arms' condition number
        # stays below ~1e3, so demand a clear margin rather than just eig > 0
        assert eig.min() > 1e-4 * eig.max()


def test_mass_matrix_two_link_closed_form() -> None:
    arm = two_link()
    a1, a2, a3 = arm.dynamic_parameters()[:3]
    rng = np.random.default_rng(4)
    for q, _ in random_states(rng, 2, N_STATES):
        c2 = math.cos(q[1])
        M_ref = np.array([[a1 + 2 * a3 * c2, a2 + a3 * c2], [a2 + a3 * c2, a2]])
        # two ways of summing the same few products: 1e-12 relative is rounding only
        assert rel_err(arm.mass_matrix(q), M_ref) < 1e-12


def test_dynamic_parameters_from_link_geometry() -> None:
    arm = two_link(joint_friction=[0.7, 1.3])
    l1, l2 = 0.43, 0.37
    m1, m2 = 17.4, 4.8
    lc1, lc2 = 0.35 * l1, 0.62 * l2
    I1, I2 = 0.31, 0.047
    bt = 0.8
    expected = [
        I1 + m1 * lc1**2 + I2 + m2 * (l1**2 + lc2**2),
        I2 + m2 * lc2**2,
        m2 * l1 * lc2,
        m1 * lc1 + m2 * l1,
        m2 * lc2,
        0.7,
        1.3,
        bt * l1**2,
        bt * l2**2,
        bt * l1 * l2,
    ]
    np.testing.assert_allclose(arm.dynamic_parameters(bt), expected, rtol=1e-14)


def kinetic_energy_from_links(arm: PlanarArm, q: np.ndarray, qd: np.ndarray) -> float:
    """T = sum_i 1/2 m_i |v_ci|^2 + 1/2 I_i w_i^2, written from the link geometry only.

    Centre of mass i: ``sum_{j<i} l_j (cos phi_j, sin phi_j) + lc_i (cos phi_i, sin phi_i)``;
    its velocity follows by differentiating each term, ``d/dt (cos, sin) phi = w (-sin, cos)``,
    with the link's angular rate ``w_i = sum_{k<=i} qd_k``.
    """
    l = np.asarray(arm.link_lengths, float)
    m = np.asarray(arm.link_masses, float)
    lc = np.asarray(arm.com_fractions, float) * l
    inertia = np.asarray(arm.inertias, float)
    T = 0.0
    for i in range(q.size):
        phi_i = sum(q[: i + 1])
        w_i = sum(qd[: i + 1])
        vx, vy = 0.0, 0.0
        for j in range(i):
            phi_j = sum(q[: j + 1])
            w_j = sum(qd[: j + 1])
            vx += -l[j] * w_j * math.sin(phi_j)
            vy += l[j] * w_j * math.cos(phi_j)
        vx += -lc[i] * w_i * math.sin(phi_i)
        vy += lc[i] * w_i * math.cos(phi_i)
        T += 0.5 * m[i] * (vx * vx + vy * vy) + 0.5 * inertia[i] * w_i * w_i
    return T


def test_kinetic_energy_matches_centre_of_mass_velocities(arm: PlanarArm) -> None:
    rng = np.random.default_rng(5)
    for q, qd in random_states(rng, arm.n, N_STATES):
        T_links = kinetic_energy_from_links(arm, q, qd)
        T_M = 0.5 * qd @ arm.mass_matrix(q) @ qd
        # the same sum of positive terms evaluated two ways: rounding only
        assert T_M == pytest.approx(T_links, rel=1e-12)
        assert arm.kinetic_energy(q, qd) == pytest.approx(T_links, rel=1e-12)


def test_mass_matrix_derivatives_match_finite_differences(arm: PlanarArm) -> None:
    rng = np.random.default_rng(6)
    h = 1e-6
    for q, _ in random_states(rng, arm.n, 50):
        fd = central_diff(arm.mass_matrix, q, h)  # [a, b, c] = dM_ab/dq_c
        fd = np.moveaxis(fd, -1, 0)  # -> [c, a, b]
        # |M| ~ 3 kg m^2: truncation ~1e-12, rounding eps |M| / h ~ 1e-9
        np.testing.assert_allclose(arm.mass_matrix_derivatives(q), fd, rtol=0, atol=1e-8)


def test_mass_matrix_dot_is_chain_rule(arm: PlanarArm) -> None:
    rng = np.random.default_rng(7)
    for q, qd in random_states(rng, arm.n, N_STATES):
        dM = arm.mass_matrix_derivatives(q)
        expected = np.einsum("cab,c->ab", dM, qd)
        # different summation order of the same products: rounding, ~1e-15 of |Mdot| ~ 10
        np.testing.assert_allclose(arm.mass_matrix_dot(q, qd), expected, rtol=0, atol=1e-12)


# ----------------------------------------------------------------------------- Coriolis
def test_mdot_minus_2c_is_skew_symmetric(arm: PlanarArm) -> None:
    rng = np.random.default_rng(8)
    worst = 0.0
    for q, qd in random_states(rng, arm.n, N_STATES):
        N = arm.mass_matrix_dot(q, qd) - 2 * arm.coriolis_matrix(q, qd)
        worst = max(worst, float(np.abs(N + N.T).max()))
    # exact identity; the entries are ~10 so rounding leaves ~1e-15
    assert worst < 1e-12


def test_coriolis_matrix_is_christoffel_from_finite_differences(arm: PlanarArm) -> None:
    """C[k, j] = sum_i 1/2 (dM_kj/dq_i + dM_ki/dq_j - dM_ij/dq_k) qd_i with FD derivatives."""
    rng = np.random.default_rng(9)
    h = 1e-6
    n = arm.n
    for q, qd in random_states(rng, n, 30):
        dM = np.moveaxis(central_diff(arm.mass_matrix, q, h), -1, 0)  # [c, a, b]
        C = np.zeros((n, n))
        for k in range(n):
            for j in range(n):
                for i in range(n):
                    C[k, j] += 0.5 * (dM[i, k, j] + dM[j, k, i] - dM[k, i, j]) * qd[i]
        # FD error of dM (~1e-9) times |qd| ~ 3
        np.testing.assert_allclose(arm.coriolis_matrix(q, qd), C, rtol=0, atol=1e-7)


def test_coriolis_vector_equals_matrix_times_qd(arm: PlanarArm) -> None:
    rng = np.random.default_rng(10)
    for q, qd in random_states(rng, arm.n, N_STATES):
        cv = arm.coriolis_vector(q, qd)
        Cq = arm.coriolis_matrix(q, qd) @ qd
        # two algebraically equal formulas; |C qd| ~ 10, rounding ~1e-14
        np.testing.assert_allclose(cv, Cq, rtol=0, atol=1e-11 * max(1.0, np.abs(Cq).max()))


def test_coriolis_vector_from_euler_lagrange(arm: PlanarArm) -> None:
    """C qd = Mdot qd - 1/2 d/dq (qd^T M qd), both derivatives by finite differences."""
    rng = np.random.default_rng(11)
    h = 1e-6
    for q, qd in random_states(rng, arm.n, 30):
        Mdot = (arm.mass_matrix(q + h * qd) - arm.mass_matrix(q - h * qd)) / (2 * h)
        grad_T = central_diff(lambda x, qd=qd: qd @ arm.mass_matrix(x) @ qd, q, h)
        expected = Mdot @ qd - 0.5 * grad_T
        # FD rounding eps |qd^T M qd| / h ~ 1e-8
        np.testing.assert_allclose(arm.coriolis_vector(q, qd), expected, rtol=0, atol=1e-6)


# ----------------------------------------------------------------------------- gravity
def test_gravity_torque_is_gradient_of_potential(arm: PlanarArm) -> None:
    rng = np.random.default_rng(12)
    h = 1e-5
    for q, _ in random_states(rng, arm.n, 50):
        fd = central_diff(arm.potential_energy, q, h)
        # |U| ~ 50 J: rounding eps |U| / h ~ 1e-9, truncation h^2 |U'''| / 6 ~ 1e-9 N m
        np.testing.assert_allclose(arm.gravity_torque(q), fd, rtol=0, atol=1e-7)


def test_potential_energy_and_gravity_from_centre_of_mass_heights(arm: PlanarArm) -> None:
    """U = g sum m_i y_ci and g(q) = sum_i m_i g J_ci^T (0, 1), from the geometry alone."""
    l = arm.link_lengths
    lc = arm.com_fractions * l
    m = arm.link_masses
    g = arm.gravity
    rng = np.random.default_rng(13)
    for q, _ in random_states(rng, arm.n, 50):
        phi = np.cumsum(q)
        U = 0.0
        tau = np.zeros(arm.n)
        for i in range(arm.n):
            y_ci = sum(l[j] * math.sin(phi[j]) for j in range(i)) + lc[i] * math.sin(phi[i])
            U += g * m[i] * y_ci
            # d y_ci / d q_k = sum_{j >= k, j < i} l_j cos phi_j + [k <= i] lc_i cos phi_i
            for k in range(i + 1):
                dy = sum(l[j] * math.cos(phi[j]) for j in range(k, i)) + lc[i] * math.cos(phi[i])
                tau[k] += g * m[i] * dy
        assert arm.potential_energy(q) == pytest.approx(U, rel=1e-12, abs=1e-12)
        np.testing.assert_allclose(arm.gravity_torque(q), tau, rtol=1e-12, atol=1e-12)


def test_no_gravity_means_no_gravity_torque() -> None:
    arm = two_link(gravity=0.0)
    q = np.array([0.3, -1.1])
    assert arm.potential_energy(q) == 0.0
    np.testing.assert_array_equal(arm.gravity_torque(q), np.zeros(2))


# ----------------------------------------------------------------------------- Y_d
@pytest.mark.parametrize("gravity", [0.0, 9.81])
def test_two_link_dynamic_regressor(gravity: float) -> None:
    """Y_d(q, qd, v, a) theta_d = M a + C(q, qd) v + B v + g(q) + J_m^T (bt I) J_m v."""
    friction = [0.7, 1.3]  # a diagonal B, different per joint, so b1 and b2 are told apart
    bt = 0.8
    arm = two_link(gravity=gravity, joint_friction=friction)
    theta = arm.dynamic_parameters(bt)
    B = np.diag(friction)
    rng = np.random.default_rng(14 + int(gravity))
    worst = 0.0
    for _ in range(N_STATES):
        q = rng.uniform(-math.pi, math.pi, 2)
        qd, v = rng.uniform(-3.0, 3.0, (2, 2))
        a = rng.uniform(-10.0, 10.0, 2)
        Jm = arm.jacobian(q)
        expected = (
            arm.mass_matrix(q) @ a
            + arm.coriolis_matrix(q, qd) @ v
            + B @ v
            + arm.gravity_torque(q)
            + Jm.T @ (bt * np.eye(2)) @ Jm @ v
        )
        Y = two_link_Y_d(q, qd, v, a, gravity)
        assert Y.shape == (2, 10)
        worst = max(worst, rel_err(Y @ theta, expected))
    # the same model evaluated two ways: 1e-10 relative leaves room for rounding only
    assert worst < 1e-10


def test_dynamic_regressor_separates_qd_from_v() -> None:
    """The Coriolis columns are C(q, qd) v, bilinear in (qd, v), not the quadratic C(q, v) v.

    (Christoffel symbols are symmetric in their first two indices, so C(q, qd) v = C(q, v) qd:
    only the quadratic form tells the two velocities apart.)
    """
    arm = two_link(gravity=0.0)
    theta = arm.dynamic_parameters(0.0)
    q = np.array([0.4, 1.1])
    qd = np.array([1.5, -0.7])
    v = np.array([-0.3, 2.0])
    a = np.zeros(2)
    y_mixed = two_link_Y_d(q, qd, v, a) @ theta
    y_swapped = two_link_Y_d(q, v, qd, a) @ theta
    y_quadratic = two_link_Y_d(q, v, v, a) @ theta
    Bv = arm.joint_friction_matrix @ v  # zero here: the friction columns do not interfere
    np.testing.assert_allclose(y_mixed, arm.coriolis_matrix(q, qd) @ v + Bv, rtol=1e-12)
    np.testing.assert_allclose(y_swapped, y_mixed, rtol=1e-12)
    assert np.linalg.norm(y_quadratic - y_mixed) > 1e-2 * np.linalg.norm(y_mixed)
