"""The closed-form 2-link plant (visforce.core.plant2) against the general kernels it specialises.

``make_plant`` builds a 2-link arm with kind TWO_LINK; ``kind=GENERAL`` (or the module flag
``FORCE_GENERAL``) runs the same arm through the general any-n kernels. At random states over
plane, tilted plane and sine surfaces, with and without Baumgarte stabilisation, joint friction B,
contact friction B_t and gravity, every output must agree: the kinematics, M and the velocity
terms are the same operations in the same order (equal to rounding, we see 0); lambda and qdd
come from a different elimination (M^-1 by its adjugate instead of a Cholesky factor), so they
agree to rounding times the condition of the KKT system.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from visforce.core import plant as kp
from visforce.fast import FastPlant
from visforce.plant import ConstrainedPlant
from visforce.robot import PlanarArm
from visforce.surface import PlaneSurface, SineSurface

SURFACES = {
    "plane": PlaneSurface(gamma_s=0.0, c=-0.52),
    "tilted": PlaneSurface(gamma_s=0.4, c=-0.5),
    "sine": SineSurface(3.1337, -1.4292),
}
#: the terms both paths compute by the same operations
SAME_OPS = ("r", "J", "jd", "cp", "sp", "M", "nv", "g", "H", "rd", "fr")
#: (baumgarte 1/s, friction on, gravity m/s^2): every combination
OPTIONS = [(w, f, g) for w in (0.0, 50.0) for f in (False, True) for g in (0.0, 9.81)]


def rel_err(a, b) -> float:
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))


def random_plant(rng, surface, baumgarte: float, friction: bool, gravity: float):
    """A 2-link arm of reach ~0.8 m with random links; with ``friction`` a full non-symmetric
    joint friction B and an anisotropic non-symmetric contact friction B_t, else none."""
    l = rng.uniform(0.3, 0.5, 2)
    B = np.diag(rng.uniform(0.5, 1.5, 2)) + rng.uniform(-0.1, 0.1, (2, 2)) if friction else 0.0
    Bt = np.array([[1.3, 0.4], [0.2, 0.6]]) * rng.uniform(0.5, 2.0) if friction else 0.0
    arm = PlanarArm(
        link_lengths=l,
        link_masses=rng.uniform(1.0, 15.0, 2),
        com_fractions=rng.uniform(0.3, 0.7, 2),
        inertias=rng.uniform(0.01, 0.3, 2),
        joint_friction=B,
        gravity=gravity,
    )
    return ConstrainedPlant(arm, surface, contact_friction=Bt, baumgarte=baumgarte)


def random_state(rng):
    """q away from the stretched arm, qd and tau of a fast motion (~ +-2 rad/s, +-20 N m)."""
    q = np.array([rng.uniform(-math.pi, math.pi), rng.choice([-1, 1]) * rng.uniform(0.3, 2.5)])
    return q, rng.uniform(-2.0, 2.0, 2), rng.uniform(-20.0, 20.0, 2)


def both(plant):
    """(model, data) of the closed form and of the general kernels for one plant."""
    m2, d2 = kp.make_plant(plant)
    m0, d0 = kp.make_plant(plant, kind=kp.GENERAL)
    assert (m2.kind, m0.kind) == (kp.TWO_LINK, kp.GENERAL)
    return (m2, d2), (m0, d0)


def kkt_condition(data) -> float:
    """The condition number of the KKT matrix [[M, -D^T], [D, 0]] at the prepared state."""
    K = np.zeros((3, 3))
    K[:2, :2] = data.M
    K[:2, 2] = -data.D
    K[2, :2] = data.D
    return float(np.linalg.cond(K))


# ----------------------------------------------------------------------------- one solve
@pytest.mark.parametrize("surface_name", sorted(SURFACES))
def test_every_output_equals_the_general_kernels(surface_name: str) -> None:
    rng = np.random.default_rng(2000 + len(surface_name))
    worst_same, worst_kkt = 0.0, 0.0
    states = 0
    for w, friction, gravity in OPTIONS:
        for _ in range(3):
            plant = random_plant(rng, SURFACES[surface_name], w, friction, gravity)
            (m2, d2), (m0, d0) = both(plant)
            for _ in range(4):
                q, qd, tau = random_state(rng)
                assert kp.prepare(m2, d2, q, qd) == kp.prepare(m0, d0, q, qd) == 0
                for name in SAME_OPS:
                    err = rel_err(getattr(d2, name), getattr(d0, name))
                    worst_same = max(worst_same, err)
                    assert err <= 1e-15, name
                cond = kkt_condition(d0)
                assert cond < 1e5  # the states are regular: the bound below is not vacuous
                # the constraint row, M^-1 (K of the closed form) and the Schur complement
                assert rel_err(d2.D, d0.D) < 1e-15
                Minv = np.linalg.inv(d0.M)
                K2 = np.array([[d2.K[0, 0], d2.K[0, 1]], [d2.K[0, 1], d2.K[1, 1]]])
                assert rel_err(K2, Minv) < 1e-14
                assert rel_err(d2.Dv, d0.Dv) < 1e-14
                assert rel_err(d2.cd, d0.cd) < 1e-14
                # lambda and qdd under two torques at the one preparation (the loop's reuse)
                for t in (tau, -0.5 * tau):
                    a2, a0 = np.empty(2), np.empty(2)
                    l2 = kp.solve(m2, d2, t, a2)
                    l0 = kp.solve(m0, d0, t, a0)
                    err = rel_err([*a2, l2], [*a0, l0])
                    worst_kkt = max(worst_kkt, err / cond)
                    assert err < 1e-12
                    assert rel_err(d2.b[:2], d0.b[:2]) < 1e-12  # u = M^-1 (tau - n)
                # accel is prepare + solve
                a2, a0 = np.empty(2), np.empty(2)
                l2 = kp.accel(m2, d2, q, qd, tau, a2)
                assert l2 == kp.solve(m2, d2, tau, a0) and np.array_equal(a2, a0)
                states += 1
    assert states >= 80
    print(f"same operations: worst {worst_same:.1e}; KKT: worst error / condition {worst_kkt:.1e}")
    assert worst_kkt < 1e-14  # ~eps per unit condition (we see < 1e-15; conditions 1e1..1e4)


def test_not_positive_definite_mass_gives_nan_on_both_paths() -> None:
    rng = np.random.default_rng(2100)
    plant = random_plant(rng, SURFACES["sine"], 50.0, True, 9.81)
    (m2, d2), (m0, d0) = both(plant)
    for bad in (-1.0, 0.0, math.nan):  # A_2 = M[1, 1]: not positive, or NaN
        th = m2.theta.copy()
        th[1] = bad
        for model, data in ((m2._replace(theta=th), d2), (m0._replace(theta=th), d0)):
            q, qd, tau = random_state(rng)
            qdd = np.empty(2)
            assert kp.prepare(model, data, q, qd) == 1 or math.isnan(bad)
            lam = kp.accel(model, data, q, qd, tau, qdd)
            assert math.isnan(lam) and np.isnan(qdd).all()


# ----------------------------------------------------------------------------- RK4
@pytest.mark.parametrize("surface_name", sorted(SURFACES))
@pytest.mark.parametrize("substeps", [1, 2, 3])
def test_rk4_period_equals_the_general_stage_loop(surface_name: str, substeps: int) -> None:
    rng = np.random.default_rng(2200 + 10 * substeps + len(surface_name))
    for w, friction, gravity in OPTIONS:
        plant = random_plant(rng, SURFACES[surface_name], w, friction, gravity)
        (m2, d2), (m0, d0) = both(plant)
        for _ in range(3):
            q, qd, tau = random_state(rng)
            x2, v2, x0, v0 = q.copy(), qd.copy(), q.copy(), qd.copy()
            kp.step(m2, d2, x2, v2, tau, 1e-3, substeps)
            kp.step(m0, d0, x0, v0, tau, 1e-3, substeps)
            assert rel_err(x2, x0) < 1e-14
            assert rel_err(v2, v0) < 1e-12
            assert rel_err(v2, qd) > 1e-6  # the period moved the state
            # the prepared period (the compiled loop's) is the plain one, bit for bit
            xp, vp = q.copy(), qd.copy()
            kp.prepare(m2, d2, xp, vp)
            kp.solve(m2, d2, -tau, np.empty(2))  # the loop's force under another torque first
            kp.step_prepared(m2, d2, xp, vp, tau, 1e-3, substeps)
            np.testing.assert_array_equal(xp, x2)
            np.testing.assert_array_equal(vp, v2)
            # step_force: the period, then the force and accelerations at the new state
            xf, vf, af, a0 = q.copy(), qd.copy(), np.empty(2), np.empty(2)
            lam = kp.step_force(m2, d2, xf, vf, tau, 1e-3, substeps, af)
            np.testing.assert_array_equal(vf, v2)
            lam0 = kp.accel(m0, d0, x0, v0, tau, a0)
            assert rel_err([*af, lam], [*a0, lam0]) < 1e-11


def test_fast_plant_follows_the_general_kernels_on_the_surface() -> None:
    """200 periods of FastPlant (the one-call object, kind TWO_LINK by default) against the
    general kernels under the same torques: the state stays on the surface and the two runs
    differ by rounding only."""
    rng = np.random.default_rng(2300)
    plant = random_plant(rng, SURFACES["sine"], 50.0, True, 9.81)
    q = np.array([-0.3, 1.6])
    for _ in range(50):  # Newton onto Psi = 0 in joint space
        r = plant.arm.forward_kinematics(q)
        row = plant.surface.gradient(r) @ plant.arm.jacobian(q)
        q = q - plant.surface.value(r) * row / (row @ row)
    fp = FastPlant(plant, q, np.zeros(2), dt=1e-3, substeps=2)
    assert fp.model.kind == kp.TWO_LINK
    m0, d0 = kp.make_plant(plant, kind=kp.GENERAL)
    x0, v0 = q.copy(), np.zeros(2)
    for _ in range(200):
        tau = rng.uniform(-5.0, 5.0, 2)
        x2, v2 = fp.step(tau)
        lam0 = kp.step_force(m0, d0, x0, v0, tau, 1e-3, 2, np.empty(2))
        assert rel_err(x2, x0) < 1e-12 and rel_err(v2, v0) < 1e-10
        assert abs(fp.lam - lam0) < 1e-10 * max(abs(lam0), 1.0)
    assert abs(plant.constraint_violation(fp.q)) < 1e-9
    assert np.abs(fp.qd).max() > 0.05  # it moved


# ----------------------------------------------------------------------------- the switch
def test_kind_selection_and_the_test_hook(monkeypatch) -> None:
    rng = np.random.default_rng(2400)
    plant = random_plant(rng, SURFACES["plane"], 50.0, False, 9.81)
    assert kp.make_plant(plant)[0].kind == kp.TWO_LINK
    monkeypatch.setattr(kp, "FORCE_GENERAL", True)
    assert kp.make_plant(plant)[0].kind == kp.GENERAL
    assert ConstrainedPlant(plant.arm, plant.surface)._kernels()[0].kind == kp.GENERAL
    assert kp.make_plant(plant, kind=kp.TWO_LINK)[0].kind == kp.TWO_LINK
    arm3 = PlanarArm(link_lengths=[0.3, 0.3, 0.2], link_masses=[3.0, 2.0, 1.0])
    plant3 = ConstrainedPlant(arm3, plant.surface)
    monkeypatch.setattr(kp, "FORCE_GENERAL", False)
    assert kp.make_plant(plant3)[0].kind == kp.GENERAL
    with pytest.raises(ValueError, match="not one for a 3-link arm"):
        kp.make_plant(plant3, kind=kp.TWO_LINK)


def test_planar_run_moves_by_rounding_only(monkeypatch) -> None:
    """A 10 s ``planar`` run (noise on) on the closed form against the general kernels: the log
    moves by rounding amplified over 10^4 periods (we see <= 3e-12 relative in every array,
    <= 6e-14 in those checked here; the constraint violation stays ~3e-15 m on both)."""
    from visforce.experiment import build
    from visforce.fast import simulate_fast
    from visforce.scenario import load_scenario

    sc = load_scenario("planar")
    log2 = simulate_fast(build(sc))
    monkeypatch.setattr(kp, "FORCE_GENERAL", True)
    log0 = simulate_fast(build(sc))
    assert log2.status == log0.status == "completed"
    for key in ("q", "qd", "x", "xdot", "lam", "tau", "theta_d_hat", "theta_ki_hat"):
        a, b = log2[key], log0[key]
        assert np.isfinite(b).all()
        assert np.abs(a - b).max() <= 1e-9 * np.abs(b).max(), key
    assert np.abs(log2["psi_dist"]).max() < 1e-12  # m: on the surface to rounding
