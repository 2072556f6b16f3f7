"""The constrained plant (visforce.plant, over the compiled kernels of visforce.core.plant):
static and centripetal contact forces derived by hand, and energy conservation of the unforced
system (run through FastPlant, the public one-call period). The kernels themselves are checked
against a NumPy KKT re-derivation in tests/test_core_plant.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from visforce.fast import FastPlant
from visforce.plant import ConstrainedPlant
from visforce.robot import PlanarArm
from visforce.surface import PlaneSurface, SineSurface

N_STATES = 200
A, B = 3.1337, -1.4292
# anisotropic and non-symmetric contact friction, and a full joint friction matrix, so that
# every element of both reaches the dynamics
BT_ANISO = np.array([[1.3, 0.4], [0.2, 0.6]])
B_FULL = np.array([[0.9, 0.1], [0.05, 1.2]])


def rel_err(a, b) -> float:
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))


def make_arm(gravity: float = 0.0, joint_friction=1.0, **kw) -> PlanarArm:
    """The paper's arm (masses 17.4, 4.8 kg, links 0.43 m) unless overridden."""
    args = dict(link_lengths=[0.43, 0.43], link_masses=[17.4, 4.8])
    args.update(kw)
    return PlanarArm(joint_friction=joint_friction, gravity=gravity, **args)


def tangent_velocity(plant: ConstrainedPlant, q: np.ndarray, speed: float) -> np.ndarray:
    """qd in the null space of D = d^T J_m with tool speed ``speed`` (m/s)."""
    arm = plant.arm
    Jm = arm.jacobian(q)
    d = plant.surface.normal(arm.forward_kinematics(q))
    t = np.array([-d[1], d[0]])
    return np.linalg.solve(Jm, speed * t)


# ----------------------------------------------------------------------------- friction
def test_friction_matrix() -> None:
    arm = make_arm(joint_friction=B_FULL, link_lengths=[0.43, 0.37])
    plant = ConstrainedPlant(arm, PlaneSurface(), contact_friction=BT_ANISO)
    rng = np.random.default_rng(220)
    l1, l2 = 0.43, 0.37
    for _ in range(50):
        q1, q2 = rng.uniform(-math.pi, math.pi, 2)
        s1, c1, s12, c12 = math.sin(q1), math.cos(q1), math.sin(q1 + q2), math.cos(q1 + q2)
        Jm = np.array([[-l1 * s1 - l2 * s12, -l2 * s12], [l1 * c1 + l2 * c12, l2 * c12]])
        np.testing.assert_allclose(
            plant.friction_matrix([q1, q2]), B_FULL + Jm.T @ BT_ANISO @ Jm, rtol=0, atol=1e-14
        )  # entries ~1 N m s: rounding only
    # a scalar contact friction means bt I
    iso = ConstrainedPlant(arm, PlaneSurface(), contact_friction=0.7)
    np.testing.assert_array_equal(iso.contact_friction, 0.7 * np.eye(2))


# ----------------------------------------------------------------------------- contact force
def resting_on_plane(**arm_kw):
    """The IV-A start: at rest at r = (0.52, 0.199) on Psi = r_x - 0.52, gravity 0."""
    arm = make_arm(0.0, **arm_kw)
    plant = ConstrainedPlant(arm, PlaneSurface(gamma_s=0.0, c=-0.52))
    q = arm.inverse_kinematics([0.52, 0.199], elbow_up=True)
    assert plant.constraint_violation(q) == pytest.approx(0.0, abs=1e-15)
    return arm, plant, q


def test_normal_push_is_balanced_by_the_surface() -> None:
    """At rest (qd = 0, Psi = 0, g = 0) the KKT system is M qdd = tau + D^T lambda, D qdd = 0.

    With tau = J_m^T d F = D^T F: M qdd = D^T (F + lambda) and D M^{-1} D^T (F + lambda) = 0,
    so lambda = -F and qdd = 0 for any inertia: the surface cancels a push along its normal.
    """
    arm, plant, q = resting_on_plane()
    Jm = arm.jacobian(q)
    for F in (7.5, -15.0):
        tau = Jm.T @ np.array([F, 0.0])
        qdd, lam = plant.constrained_dynamics(q, np.zeros(2), tau)
        # lambda is ~|F|; the KKT solve has condition ~1e2: 1e-12 relative
        assert lam == pytest.approx(-F, rel=1e-12)
        # M qdd = 0 -> qdd = 0 up to rounding of tau / M ~ 10 rad/s^2
        np.testing.assert_allclose(qdd, 0.0, atol=1e-12)
        assert plant.contact_force(q, np.zeros(2), tau) == lam


def test_tangential_push_contact_force_from_closed_form() -> None:
    """tau = J_m^T (0, F): lambda = -(D M^-1 D^T)^-1 D M^-1 tau, generally non-zero.

    In task space, with the mobility Lambda^-1 = J_m M^-1 J_m^T, this is
    lambda = -F (d^T Lambda^-1 t) / (d^T Lambda^-1 d): the arm's inertia couples a tangential
    push into the normal direction, and the rigid surface must take that up.
    """
    arm, plant, q = resting_on_plane()
    Jm = arm.jacobian(q)
    M = arm.mass_matrix(q)
    d, t = np.array([1.0, 0.0]), np.array([0.0, 1.0])
    D = d @ Jm
    F = 10.0
    tau = Jm.T @ (F * t)
    Minv = np.linalg.inv(M)
    lam_hand = -(D @ Minv @ tau) / (D @ Minv @ D)
    mobility = Jm @ Minv @ Jm.T
    lam_task = -F * (d @ mobility @ t) / (d @ mobility @ d)
    assert lam_task == pytest.approx(lam_hand, rel=1e-12)
    qdd, lam = plant.constrained_dynamics(q, np.zeros(2), tau)
    assert lam == pytest.approx(lam_hand, rel=1e-10)  # condition ~1e2: rounding
    # the coupling is real for this arm (lambda is not trivially zero) ...
    assert abs(lam) > 0.1
    # ... and the tool acceleration J_m qdd (= rdd at rest) is tangent to the surface
    rdd = Jm @ qdd
    assert abs(rdd[0]) < 1e-12 * np.linalg.norm(rdd)
    assert rdd[1] * F > 0  # it moves the way it is pushed


def point_mass_arm(m: float = 2.0) -> dict:
    """Massless links with a point mass m at the tip: M = m J_m^T J_m, Lambda = m I."""
    return dict(link_masses=[0.0, m], com_fractions=[0.5, 1.0], inertias=[0.0, 0.0])


def test_point_mass_tangential_push_slides_freely() -> None:
    """A point mass pushed along a frictionless wall: lambda = 0 and rdd = F / m exactly."""
    m, F = 2.0, 10.0
    arm, plant, q = resting_on_plane(joint_friction=0.0, **point_mass_arm(m))
    Jm = arm.jacobian(q)
    qdd, lam = plant.constrained_dynamics(q, np.zeros(2), Jm.T @ np.array([0.0, F]))
    assert lam == pytest.approx(0.0, abs=1e-12)  # against F = 10 N: rounding only
    np.testing.assert_allclose(Jm @ qdd, [0.0, F / m], rtol=0, atol=1e-12)
    qdd, lam = plant.constrained_dynamics(q, np.zeros(2), Jm.T @ np.array([F, 0.0]))
    assert lam == pytest.approx(-F, rel=1e-12)


@pytest.mark.parametrize("speed", [0.3, -0.8])
def test_point_mass_on_curve_feels_centripetal_force(speed: float) -> None:
    """Unforced point mass sliding over the sine curve: the surface supplies m v^2 kappa.

    With massless links and tau = 0 the equations reduce to m rdd = d lambda; at Psi = 0 and
    Psidot = 0 the constraint gives grad^T rdd = -rd^T H rd. On y = sin(a x + b) near
    x = 0.52 the curve is a hill (y'' < 0) and free space lies below it, towards the centre of
    curvature, so lambda = + m v^2 kappa, kappa = |y''| / (1 + y'^2)^{3/2}.
    """
    m = 2.0
    arm = make_arm(0.0, joint_friction=0.0, **point_mass_arm(m))
    plant = ConstrainedPlant(arm, SineSurface(A, B), contact_friction=0.0)
    x = 0.52
    r = np.array([x, math.sin(A * x + B)])
    q = arm.inverse_kinematics(r)
    qd = tangent_velocity(plant, q, speed)
    assert np.linalg.norm(arm.jacobian(q) @ qd) == pytest.approx(abs(speed), rel=1e-12)
    qdd, lam = plant.constrained_dynamics(q, qd, np.zeros(2))
    yp = A * math.cos(A * x + B)
    ypp = -A * A * math.sin(A * x + B)
    assert ypp < 0
    kappa = abs(ypp) / (1 + yp * yp) ** 1.5
    # closed form against a KKT solve: rounding only
    assert lam == pytest.approx(m * speed**2 * kappa, rel=1e-10)
    # the tool acceleration is purely normal (no tangential force acts) and centripetal
    rdd = arm.jacobian(q) @ qdd + arm.jacobian_dot_qd(q, qd)
    d = plant.surface.normal(r)
    np.testing.assert_allclose(rdd, d * lam / m, rtol=1e-10, atol=1e-12)


# ----------------------------------------------------------------------------- energy
def simulate_energy(plant: ConstrainedPlant, q0, qd0, T: float = 10.0, dt: float = 1e-3):
    """Run the plant unforced; return the energy, kinetic energy, distance and q histories."""
    fp = FastPlant(plant, q0, qd0, dt=dt, substeps=2)
    steps = int(round(T / dt))
    E = np.empty(steps + 1)
    T_kin = np.empty(steps + 1)
    dist = np.empty(steps + 1)
    qs = np.empty((steps + 1, 2))
    arm = plant.arm
    zero = np.zeros(2)
    q, qd = np.array(q0, float), np.array(qd0, float)
    for k in range(steps + 1):
        if k:
            q, qd = (a.copy() for a in fp.step(zero))
        T_kin[k] = arm.kinetic_energy(q, qd)
        E[k] = T_kin[k] + arm.potential_energy(q)
        dist[k] = plant.constraint_violation(q)
        qs[k] = q
    return E, T_kin, dist, qs


def test_energy_conserved_on_plane_without_gravity() -> None:
    arm = make_arm(0.0, joint_friction=0.0)
    plant = ConstrainedPlant(arm, PlaneSurface(0.0, -0.52), contact_friction=0.0)
    q0 = arm.inverse_kinematics([0.52, -0.1])
    qd0 = tangent_velocity(plant, q0, 0.5)  # 0.5 m/s along the wall
    E, _, dist, qs = simulate_energy(plant, q0, qd0)
    assert E[0] > 0.1  # a real motion: ~0.25 J
    # RK4 at h = 0.5 ms conserves to ~1e-11 here (Baumgarte only acts on rounding);
    # 1e-6 is the brief's bound and leaves room for a changed integrator, not for wrong physics
    assert np.abs(E - E[0]).max() / E[0] < 1e-6
    assert np.abs(dist).max() < 1e-8
    # it really slid: the tool swept the wall to both reach limits (y = +-0.685 m) and the
    # elbow flipped through the stretched arm, so the run covers the whole reachable wall
    y = np.array([arm.forward_kinematics(q)[1] for q in qs[::50]])
    assert y.min() < -0.6 and y.max() > 0.6
    assert qs[:, 1].min() < -1.0 and qs[:, 1].max() > 1.0


def test_energy_conserved_on_sine_with_gravity() -> None:
    arm = make_arm(9.81, joint_friction=0.0)
    plant = ConstrainedPlant(arm, SineSurface(A, B), contact_friction=0.0)
    x0 = 0.52
    q0 = arm.inverse_kinematics([x0, math.sin(A * x0 + B)])  # exactly on the curve
    qd0 = tangent_velocity(plant, q0, 0.5)
    E, T_kin, dist, qs = simulate_energy(plant, q0, qd0)
    # U's zero is arbitrary, so measure drift against the energy actually exchanged, max T
    # (~50 J: the arm falls along the curve and swings back); we see ~2e-9
    assert T_kin.max() > 1.0
    assert np.abs(E - E[0]).max() / T_kin.max() < 1e-6
    assert np.abs(dist).max() < 1e-8
    # the tool ran down the curve to the reach limit near x = 0.13 m and back
    x = np.array([arm.forward_kinematics(q)[0] for q in qs[::50]])
    assert x.min() < 0.2 and x.max() > 0.5
