"""The MuJoCo plant (visforce.mujoco_plant) against the rigid plant and the arm's own dynamics."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from visforce.mujoco_plant import MujocoPlant, planar_mjcf
from visforce.plant import ConstrainedPlant
from visforce.robot import PlanarArm
from visforce.surface import PlaneSurface, SineSurface

DT = 1e-3  # the control period, s
PAPER = PlanarArm(np.array([0.43, 0.43]), np.array([17.4, 4.8]), joint_friction=1.0)
PLANE = PlaneSurface(0.0, -0.52)
FAR = PlaneSurface(0.0, 5.0)  # free space r_x > -5 m: never touched


def _odd_arm(n: int) -> PlanarArm:
    """An arm with non-uniform links, explicit inertias, unequal damping and gravity."""
    rng = np.random.default_rng(n)
    return PlanarArm(
        link_lengths=rng.uniform(0.2, 0.5, n),
        link_masses=rng.uniform(1.0, 10.0, n),
        com_fractions=rng.uniform(0.3, 0.7, n),
        inertias=rng.uniform(0.01, 0.2, n),
        joint_friction=rng.uniform(0.5, 2.0, n),
        gravity=9.81,
    )


def _start() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """IV-A start projected on the plane r_x = 0.52 (q ~ (-0.501, 1.733)), its d and t."""
    q0 = PAPER.inverse_kinematics([0.52, 0.199])
    d = PLANE.normal(PAPER.forward_kinematics(q0))
    return q0, d, np.array([-d[1], d[0]])


@pytest.mark.parametrize("n", [2, 3])
def test_mass_matrix_bias_and_damping_match_the_arm(n):
    arm = _odd_arm(n)
    plant = MujocoPlant(arm, FAR)
    m, d = plant.model, plant.data
    assert np.allclose(m.body_mass[1:], arm.link_masses, rtol=0, atol=0)
    rng = np.random.default_rng(1)
    M = np.zeros((n, n))
    for _ in range(20):
        q, qd = rng.uniform(-np.pi, np.pi, n), rng.uniform(-3, 3, n)
        plant.reset(q, qd)
        mujoco.mj_fullM(m, d, M)  # MuJoCo >= 3.3 signature
        Mr = arm.mass_matrix(q)
        bias = arm.coriolis_vector(q, qd) + arm.gravity_torque(q)
        assert np.abs(M - Mr).max() <= 1e-9 * np.abs(Mr).max()
        assert np.abs(d.qfrc_bias - bias).max() <= 1e-9 * np.abs(bias).max()
        assert np.allclose(d.qfrc_passive, -arm.joint_friction_matrix @ qd, rtol=1e-12, atol=0)
        assert np.allclose(plant.tip_position(), arm.forward_kinematics(q), atol=1e-12)
    # only the tip sphere collides
    coll = [g for g in range(m.ngeom) if m.geom_contype[g] or m.geom_conaffinity[g]]
    names = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in coll}
    assert names == {"tip", "surface"}


def _free_rk4(arm, q, qd, tau, h):
    """One RK4 step of the free dynamics M qdd + C qd + g + B qd = tau (robot.py)."""

    def f(x):
        q, qd = x[: arm.n], x[arm.n :]
        rhs = tau - arm.coriolis_vector(q, qd) - arm.gravity_torque(q)
        rhs = rhs - arm.joint_friction_matrix @ qd
        return np.concatenate([qd, np.linalg.solve(arm.mass_matrix(q), rhs)])

    x = np.concatenate([q, qd])
    k1 = f(x)
    k2 = f(x + h / 2 * k1)
    k3 = f(x + h / 2 * k2)
    k4 = f(x + h * k3)
    x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x[: arm.n], x[arm.n :]


def test_free_motion_matches_the_arms_dynamics():
    """0.2 s of free swinging under a varying torque: MuJoCo's RK4 at 0.5 ms against RK4 of
    robot.py's dynamics at 0.05 ms. Measured: 7e-13 rad, 9e-12 rad/s (Euler: 1e-3 rad)."""
    arm = _odd_arm(2)
    plant = MujocoPlant(arm, FAR)
    q, qd = np.array([0.3, 1.0]), np.array([1.0, -2.0])
    plant.reset(q, qd)
    for k in range(200):
        tau = np.array([3.0 * np.sin(10 * k * DT), 1.0])
        plant.advance(tau, DT)
        for _ in range(20):
            q, qd = _free_rk4(arm, q, qd, tau, DT / 20)
        assert not plant.in_contact()
    qm, qdm = plant.state()
    assert np.abs(qm - q).max() < 1e-9
    assert np.abs(qdm - qd).max() < 1e-8


def test_pressing_settles_to_the_rigid_lambda_with_tiny_penetration():
    """tau = -15 J^T d holds the tip still on the plane: rigid lambda = 15 N. MuJoCo: 15.0000 N
    after 0.1 s (17.3 N overshoot in the first ms), penetration 3.4e-8 m."""
    q0, d, _ = _start()
    tau = -15.0 * PAPER.jacobian(q0).T @ d
    rigid = ConstrainedPlant(PAPER, PLANE, contact_friction=0.0)
    lam = rigid.contact_force(q0, np.zeros(2), tau)
    plant = MujocoPlant(PAPER, PLANE)
    plant.reset(q0, np.zeros(2))
    for _ in range(300):
        plant.advance(tau, DT)
    fn, ft = plant.contact_force()
    assert lam == pytest.approx(15.0, rel=1e-12)
    assert fn == pytest.approx(lam, rel=1e-3)
    assert ft == 0.0
    assert plant.in_contact()
    assert 0 < plant.penetration() < 2e-4
    assert plant.penetration() == pytest.approx(-plant.constraint_violation(plant.state()[0]))
    # the functional contact force at the same state equals the stateful one
    q, qd = plant.state()
    assert plant.contact_force(q, qd, tau) == pytest.approx((fn, ft), rel=1e-6)  # warm start


def test_frictionless_slide_follows_the_rigid_plant():
    """0.5 s under -15 N normal + 3 N tangential tool force (constant torque): the tip slides
    3.2 cm up the plane. MuJoCo vs rigid: 3e-7 rad, 5e-7 rad/s, tip 1e-7 m, force 1e-6 rel."""
    q0, d, t = _start()
    tau = PAPER.jacobian(q0).T @ (-15.0 * d + 3.0 * t)
    rigid = ConstrainedPlant(PAPER, PLANE, contact_friction=0.0)
    plant = MujocoPlant(PAPER, PLANE, friction=0.0)
    plant.reset(q0, np.zeros(2))
    q, qd = q0.copy(), np.zeros(2)
    for _ in range(500):
        plant.advance(tau, DT)
        q, qd = rigid.step(q, qd, tau, DT, 2)
    qm, qdm = plant.state()
    assert PAPER.forward_kinematics(q)[1] - 0.199 > 0.03
    assert np.abs(qm - q).max() < 1e-5
    assert np.abs(qdm - qd).max() < 1e-5
    assert np.abs(plant.tip_position() - PAPER.forward_kinematics(q)).max() < 1e-5
    assert plant.contact_force()[0] == pytest.approx(rigid.contact_force(q, qd, tau), rel=1e-3)


def test_coulomb_friction_sticks_and_slides():
    """3 N tangential push at 15 N normal: mu = 0.5 sticks (friction ~ -3 N), mu = 0.1 slides
    with friction = -mu N."""
    q0, d, t = _start()
    tau = PAPER.jacobian(q0).T @ (-15.0 * d + 3.0 * t)
    out = {}
    for mu in (0.5, 0.1):
        plant = MujocoPlant(PAPER, PLANE, friction=mu)
        plant.reset(q0, np.zeros(2))
        for _ in range(300):
            plant.advance(tau, DT)
        out[mu] = (plant.contact_force(), plant.tip_position())
    (fn, ft), r = out[0.5]
    assert fn == pytest.approx(15.0, rel=1e-2) and ft == pytest.approx(-3.0, rel=2e-2)
    assert abs(r[1] - PAPER.forward_kinematics(q0)[1]) < 1e-5
    (fn, ft), r = out[0.1]
    assert ft == pytest.approx(-0.1 * fn, rel=1e-6)
    assert r[1] - PAPER.forward_kinematics(q0)[1] > 1e-3


def test_one_sided_contact_lets_go():
    q0, d, _ = _start()
    tau = 15.0 * PAPER.jacobian(q0).T @ d  # pull the tip into free space
    assert ConstrainedPlant(PAPER, PLANE).contact_force(q0, np.zeros(2), tau) < -14.0
    plant = MujocoPlant(PAPER, PLANE)
    plant.reset(q0, np.zeros(2))
    for _ in range(50):
        plant.advance(tau, DT)
    assert not plant.in_contact()
    assert plant.contact_force() == (0.0, 0.0)
    assert plant.penetration() == 0.0
    assert plant.constraint_violation(plant.state()[0]) > 1e-3


def test_sine_chain_error_and_pressing():
    """The sine as a box chain: MuJoCo's sphere-box distance with the tool point on the true
    curve is within 0.1 mm of 0 (measured ~4e-5 m at 6 mm chords) over the reachable curve."""
    curve = SineSurface()
    plant = MujocoPlant(PAPER, curve)
    m, d = plant.model, plant.data
    boxes = [g for g in range(m.ngeom) if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX]
    tip = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "tip")
    ft = np.zeros(6)
    worst = 0.0
    for x in np.linspace(-0.2, 0.85, 120):
        r = np.array([x, np.sin(curve.a * x + curve.b)])
        if np.hypot(*r) > 0.855:
            continue
        plant.reset(PAPER.inverse_kinematics(r), np.zeros(2))
        dist = min(mujoco.mj_geomDistance(m, d, g, tip, 0.01, ft) for g in boxes)
        worst = max(worst, abs(dist))
    assert worst < 1e-4
    q0 = PAPER.inverse_kinematics([0.52, np.sin(0.52 * curve.a + curve.b)])
    dn = curve.normal(PAPER.forward_kinematics(q0))
    plant.reset(q0, np.zeros(2))
    for _ in range(200):
        plant.advance(-15.0 * PAPER.jacobian(q0).T @ dn, DT)
    fn, ft = plant.contact_force()
    assert fn == pytest.approx(15.0, rel=1e-2) and abs(ft) < 0.05
    assert 0 < plant.penetration() < 2e-4


def test_deterministic_and_step_is_a_function_of_its_inputs():
    q0, d, t = _start()
    tau = PAPER.jacobian(q0).T @ (-15.0 * d + 3.0 * t)
    runs = []
    for _ in range(2):
        plant = MujocoPlant(PAPER, PLANE, friction=0.3)
        q, qd = q0, np.zeros(2)
        for _ in range(100):
            q, qd = plant.step(q, qd, tau, DT)
        runs.append((q, qd, plant.contact_force()))
    assert np.array_equal(runs[0][0], runs[1][0]) and np.array_equal(runs[0][1], runs[1][1])
    assert runs[0][2] == runs[1][2]
    a = plant.step(q0, np.zeros(2), tau, DT)
    plant.step(q, qd, -tau, DT)
    b = plant.step(q0, np.zeros(2), tau, DT)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    # substeps=2 at dt = 1 ms is the default 0.5 ms step
    c = plant.step(q0, np.zeros(2), tau, DT, substeps=2)
    assert all(np.array_equal(x, y) for x, y in zip(a, c, strict=True))


@pytest.mark.parametrize(
    ("kwargs", "word"),
    [
        ({"solref": (-0.002, 1.0)}, "solref"),
        ({"solref": (0.0005, 1.0)}, "solref"),
        ({"solref": (0.002, -1.0)}, "solref"),
        ({"friction": -0.1}, "friction"),
        ({"friction": float("nan")}, "friction"),
        ({"solimp": (0.99, 1.5, 0.001, 0.5, 2)}, "solimp"),
        ({"tip_radius": 0.0}, "tip_radius"),
        ({"timestep": -1e-3}, "timestep"),
        ({"integrator": "leapfrog"}, "integrator"),
    ],
)
def test_malformed_options_raise(kwargs, word):
    with pytest.raises(ValueError, match=word):
        MujocoPlant(PAPER, PLANE, **kwargs)
    with pytest.raises(ValueError, match=word):
        planar_mjcf(PAPER, PLANE, **kwargs)


def test_a_misspelt_option_is_refused_by_name():
    """The contact options have one home (contact_options): a typo is not silently dropped."""
    with pytest.raises(TypeError, match="tip_radus"):
        MujocoPlant(PAPER, PLANE, tip_radus=0.01)
    with pytest.raises(TypeError, match="solrf"):
        planar_mjcf(PAPER, PLANE, solrf=(0.002, 1.0))
    assert MujocoPlant(PAPER, PLANE, tip_radius=0.007, integrator="Euler").tip_radius == 0.007


def test_malformed_inputs_raise():
    plant = MujocoPlant(PAPER, PLANE)
    with pytest.raises(ValueError, match="q must have 2 finite"):
        plant.step(np.zeros(3), np.zeros(2), np.zeros(2), DT)
    with pytest.raises(ValueError, match="tau"):
        plant.advance([np.nan, 0.0], DT)
    with pytest.raises(ValueError, match="dt"):
        plant.advance(np.zeros(2), 1e-5)
    with pytest.raises(ValueError, match="joint_friction"):
        arm = PlanarArm(np.ones(2), np.ones(2), joint_friction=np.array([[1, 0.1], [0.1, 1.0]]))
        MujocoPlant(arm, PLANE)
