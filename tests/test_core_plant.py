"""The compiled plant (visforce.core.plant) and its surface and camera kernels, any n.

The KKT solve is held to the NumPy solve it replaced (re-derived here from PlanarArm and the
surfaces written out by hand), to the constraint's acceleration identity, to the energy balance
of the constrained motion and to finite differences; FastPlant to ConstrainedPlant.
"""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from visforce.camera import Camera
from visforce.core import camera as kcam
from visforce.core import plant as kp
from visforce.core import surface as ksurf
from visforce.core.planar import fk, jac, jdot_qd, kinematics
from visforce.fast import FastPlant
from visforce.plant import ConstrainedPlant
from visforce.robot import PlanarArm
from visforce.surface import PlaneSurface, SineSurface

A, B = 3.1337, -1.4292
BT_ANISO = np.array([[1.3, 0.4], [0.2, 0.6]])  # anisotropic, non-symmetric
NS = (2, 3, 4)
SURFACES = {"plane": PlaneSurface(gamma_s=0.3, c=-0.5), "sine": SineSurface(A, B)}


def rel_err(a, b) -> float:
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))


def random_plant(n: int, rng, surface, gravity: float = 9.81, baumgarte: float = 50.0):
    """An arm of reach ~0.8 m with random links and a full (non-symmetric) joint friction B."""
    l = rng.uniform(0.6, 1.2, n) * 0.8 / n
    B_full = np.diag(rng.uniform(0.5, 1.5, n)) + rng.uniform(-0.1, 0.1, (n, n))
    arm = PlanarArm(
        link_lengths=l,
        link_masses=rng.uniform(1.0, 10.0, n),
        com_fractions=rng.uniform(0.3, 0.7, n),
        inertias=rng.uniform(0.01, 0.3, n),
        joint_friction=B_full,
        gravity=gravity,
    )
    return ConstrainedPlant(arm, surface, contact_friction=BT_ANISO, baumgarte=baumgarte)


def hand_surface(surface, r):
    """Psi, grad Psi and its Hessian of the two surfaces, written out from their definitions."""
    if isinstance(surface, PlaneSurface):
        grad = np.array([1.0, surface.gamma_s])
        return r[0] + surface.gamma_s * r[1] + surface.c, grad, np.zeros((2, 2))
    arg = surface.a * r[0] + surface.b
    H = np.array([[-(surface.a**2) * math.sin(arg), 0.0], [0.0, 0.0]])
    return math.sin(arg) - r[1], np.array([surface.a * math.cos(arg), -1.0]), H


def numpy_kkt(plant: ConstrainedPlant, q, qd, tau):
    """The plant's KKT solve as ConstrainedPlant did it before the compiled core (NumPy)."""
    arm = plant.arm
    n = arm.n
    Jm = arm.jacobian(q)
    r = arm.forward_kinematics(q)
    rd = Jm @ qd
    M = arm.mass_matrix(q)
    nvec = (
        arm.coriolis_vector(q, qd)
        + arm.joint_friction_matrix @ qd
        + arm.gravity_torque(q)
        + Jm.T @ (plant.contact_friction @ rd)
    )
    psi, grad, H = hand_surface(plant.surface, r)
    gnorm = math.hypot(grad[0], grad[1])
    w = plant.baumgarte
    D = (grad / gnorm) @ Jm
    rhs_c = -(rd @ H @ rd + grad @ arm.jacobian_dot_qd(q, qd) + 2 * w * (grad @ rd) + w * w * psi)
    K = np.zeros((n + 1, n + 1))
    K[:n, :n] = M
    K[:n, n] = -D
    K[n, :n] = D
    b = np.concatenate([np.asarray(tau, float) - nvec, [rhs_c / gnorm]])
    sol = np.linalg.solve(K, b)
    return sol[:n], float(sol[n]), np.linalg.cond(K)


def random_state(n: int, rng):
    q = rng.uniform(-math.pi, math.pi, n)
    q[1:] = rng.choice([-1, 1], n - 1) * rng.uniform(0.3, 2.5, n - 1)  # away from stretched
    return q, rng.uniform(-2.0, 2.0, n), rng.uniform(-20.0, 20.0, n)


def on_surface(plant: ConstrainedPlant, q, qd):
    """(q, qd) moved onto the surface (Newton in joint space) and tangent to it."""
    arm = plant.arm
    for _ in range(50):
        psi, g, _ = hand_surface(plant.surface, arm.forward_kinematics(q))
        row = g @ arm.jacobian(q)
        q = q - psi * row / (row @ row)
    D = plant.surface.normal(arm.forward_kinematics(q)) @ arm.jacobian(q)
    assert abs(plant.constraint_violation(q)) < 1e-14
    return q, qd - D * (D @ qd) / (D @ D)


# ----------------------------------------------------------------------------- the KKT solve
@pytest.mark.parametrize("n", NS)
@pytest.mark.parametrize("surface_name", sorted(SURFACES))
@pytest.mark.parametrize("gravity", [0.0, 9.81])
def test_accel_equals_numpy_kkt(n: int, surface_name: str, gravity: float) -> None:
    rng = np.random.default_rng(1000 + 10 * n + len(surface_name) + int(gravity))
    worst = 0.0
    for _ in range(10):
        plant = random_plant(n, rng, SURFACES[surface_name], gravity)
        model, data = kp.make_plant(plant)
        for _ in range(20):
            q, qd, tau = random_state(n, rng)
            qdd_ref, lam_ref, cond = numpy_kkt(plant, q, qd, tau)
            qdd = np.empty(n)
            lam = kp.accel(model, data, q, qd, tau, qdd)
            # two eliminations of the same (n+1) system: rounding times its condition number
            err = rel_err([*qdd, lam], [*qdd_ref, lam_ref])
            assert err < 1e-10
            worst = max(worst, err / cond)
            # the wrappers are the kernel
            qdd_w, lam_w = plant.constrained_dynamics(q, qd, tau)
            np.testing.assert_array_equal(qdd_w, qdd)
            assert lam_w == lam == plant.contact_force(q, qd, tau)
    assert worst < 1e-14  # ~eps per unit condition number (conditions here ~1e1..1e4)


@pytest.mark.parametrize("n", NS)
def test_acceleration_satisfies_the_constraint_row(n: int) -> None:
    """D qdd = c, i.e. Psi_ddot + 2 w Psi_dot + w^2 Psi = 0, with the derivatives of Psi by
    finite differences.

    Along q(t) = q + qd t + qdd t^2 / 2 the derivatives of Psi(h(q(t))) at t = 0 are Psi_dot and
    Psi_ddot. Near the surface (Psi ~ 1e-3) at joint speeds ~1 rad/s, Richardson-extrapolated
    central differences at e = 1e-3 s carry truncation ~e^4 and rounding ~eps / e^2 ~ 1e-10.
    """
    rng = np.random.default_rng(1100 + n)
    for surface in SURFACES.values():
        plant = random_plant(n, rng, surface, baumgarte=20.0)
        model, data = kp.make_plant(plant)
        w = plant.baumgarte
        for _ in range(20):
            q, qd, tau = random_state(n, rng)
            q, _ = on_surface(plant, q, qd)
            q = q + rng.uniform(-2e-3, 2e-3, n)
            qd = 0.5 * qd  # not tangent: Psi_dot != 0
            qdd = np.empty(n)
            kp.accel(model, data, q, qd, tau, qdd)

            def psi(t, q=q, qd=qd, qdd=qdd, plant=plant):
                r = plant.arm.forward_kinematics(q + qd * t + 0.5 * qdd * t * t)
                return hand_surface(plant.surface, r)[0]

            def d12(e):
                return (psi(e) - psi(-e)) / (2 * e), (psi(e) - 2 * psi(0.0) + psi(-e)) / e**2

            e = 1e-3
            (d1a, d2a), (d1b, d2b) = d12(e), d12(e / 2)
            psi_d = (4 * d1b - d1a) / 3
            psi_dd = (4 * d2b - d2a) / 3
            scale = abs(psi_dd) + 2 * w * abs(psi_d) + w * w * abs(psi(0.0))
            assert scale > 0.1  # the three terms are not all ~0
            res = abs(psi_dd + 2 * w * psi_d + w * w * psi(0.0)) / scale
            assert res < 1e-7  # we see <= 4e-9


def energy_run(plant: ConstrainedPlant, q, qd, tau, steps: int, dt: float):
    """E and the power tau.qd - qd^T (B + J^T Bt J) qd at every sample of a held-torque run."""
    fp = FastPlant(plant, q, qd, dt=dt, substeps=2)
    E = np.empty(steps + 1)
    P = np.empty(steps + 1)
    dist = np.empty(steps + 1)
    for k in range(steps + 1):
        if k:
            fp.step(tau)
        E[k] = plant.energy(fp.q, fp.qd)
        P[k] = tau @ fp.qd - fp.qd @ plant.friction_matrix(fp.q) @ fp.qd
        dist[k] = plant.constraint_violation(fp.q)
    return E, P, dist


@pytest.mark.parametrize("n", NS)
def test_energy_balance_under_held_torque(n: int) -> None:
    """dE/dt = tau.qd - qd^T (B + J_m^T B_t J_m) qd: the constraint does no work (D qd = 0)."""
    rng = np.random.default_rng(1200 + n)
    plant = random_plant(n, rng, SURFACES["sine"], gravity=9.81)
    q, qd, _ = random_state(n, rng)
    q, qd = on_surface(plant, q, qd)
    tau = rng.uniform(-3.0, 3.0, n)
    dt, steps = 1e-3, 400
    E, P, dist = energy_run(plant, q, qd, tau, steps, dt)
    # Simpson's rule over the samples (error ~dt^4 |P''''| T) against RK4's energy error; we see
    # <= 5e-8 of the energy exchanged
    work = dt / 3 * (P[0] + P[-1] + 4 * P[1:-1:2].sum() + 2 * P[2:-1:2].sum())
    exchanged = dt * np.abs(P).sum()
    assert exchanged > 0.1  # a real exchange: J, not rounding
    assert abs((E[-1] - E[0]) - work) < 3e-7 * exchanged
    assert np.abs(dist).max() < 1e-9  # it stayed on the surface (Baumgarte, rounding)


# ----------------------------------------------------------------------------- the kernels
def test_kinematics_pass_equals_planar_kernels() -> None:
    rng = np.random.default_rng(1300)
    for n in NS:
        l = rng.uniform(0.1, 0.5, n)
        for _ in range(20):
            q, qd, _ = random_state(n, rng)
            r, J, jd = np.empty(2), np.empty((2, n)), np.empty(2)
            cp, sp = np.empty(n), np.empty(n)
            kinematics(l, q, qd, r, J, jd, cp, sp)
            np.testing.assert_array_equal(cp, np.cos(np.cumsum(q)))
            np.testing.assert_array_equal(sp, np.sin(np.cumsum(q)))
            r0, J0, jd0 = np.empty(2), np.empty((2, n)), np.empty(2)
            fk(l, q, r0)
            jac(l, q, J0)
            jdot_qd(l, q, qd, jd0)
            np.testing.assert_array_equal(r, r0)  # the same sums: bit for bit
            np.testing.assert_array_equal(J, J0)
            np.testing.assert_array_equal(jd, jd0)


@pytest.mark.parametrize("surface_name", sorted(SURFACES))
def test_surface_kernels_against_finite_differences(surface_name: str) -> None:
    surface = SURFACES[surface_name]
    kind, par = surface.kind, surface.params
    rng = np.random.default_rng(1400)
    g, H, d = np.empty(2), np.empty((2, 2)), np.empty(2)
    E2 = np.eye(2)
    h = 1e-6

    def val(r):
        return ksurf.surface_eval(kind, par, np.asarray(r, float), np.empty(2), np.empty((2, 2)))

    def grad(r):
        out = np.empty(2)
        ksurf.surface_eval(kind, par, np.asarray(r, float), out, np.empty((2, 2)))
        return out

    for _ in range(50):
        r = rng.uniform(-0.8, 0.8, 2)
        psi = ksurf.surface_eval(kind, par, r, g, H)
        assert psi == pytest.approx(hand_surface(surface, r)[0], abs=1e-15)
        # central differences, |Psi| ~ 1: rounding eps / h ~ 2e-10, truncation h^2 a^3 / 6
        g_fd = np.array([(val(r + h * e) - val(r - h * e)) / (2 * h) for e in E2])
        np.testing.assert_allclose(g, g_fd, rtol=0, atol=1e-8)
        H_fd = np.array([(grad(r + h * e) - grad(r - h * e)) / (2 * h) for e in E2]).T
        np.testing.assert_allclose(H, H_fd, rtol=0, atol=1e-7)  # |H| <= a^2 ~ 10
        ksurf.surface_normal(kind, par, r, d)
        assert math.hypot(*d) == pytest.approx(1.0, abs=1e-15)
        np.testing.assert_allclose(d * math.hypot(*g), g, rtol=1e-15, atol=1e-15)
    # an unknown kind is NaN, not a wrong number
    assert math.isnan(ksurf.surface_eval(7, par, r, g, H)) and np.isnan(H).all()


@pytest.mark.parametrize("tilt", [0.0, 15.0])
def test_camera_kernels_against_finite_differences(tilt: float) -> None:
    cam = Camera(axis_point=(0.52, 0.2), principal_point=(30.0, -10.0), tilt_deg=tilt)
    par = cam.params
    rng = np.random.default_rng(1500)
    x, JI = np.empty(2), np.empty((2, 2))
    h = 1e-6

    def proj(r):
        out = np.empty(2)
        kcam.project(par, np.asarray(r, float), out)
        return out

    R = rng.uniform([0.2, -0.4], [0.8, 0.6], (40, 2))
    dens = np.empty(40)
    kcam.lens_distances(par, np.ascontiguousarray(R.T), dens)
    for r, den_many in zip(R, dens, strict=True):
        den = kcam.project(par, r, x)
        X_c, Y_c, Z_c = cam.camera_frame(r)
        assert den == pytest.approx(Z_c - cam.focal_length, abs=1e-15)
        assert den_many == den
        np.testing.assert_allclose(x, cam.project(r), rtol=0, atol=0)
        kcam.image_jacobian(par, r, JI)
        # x ~ 1e3 px: rounding 1e3 eps / h ~ 2e-7 px/m; truncation h^2 |x'''| ~ 1e-8
        J_fd = np.array([(proj(r + h * e) - proj(r - h * e)) / (2 * h) for e in np.eye(2)]).T
        np.testing.assert_allclose(JI, J_fd, rtol=0, atol=1e-5)  # |JI| ~ 1e3 px/m


@pytest.mark.skipif(not hasattr(kp.accel, "py_func"), reason="NUMBA_DISABLE_JIT: nothing compiled")
def test_accel_py_func_equals_compiled() -> None:
    rng = np.random.default_rng(1600)
    for n in NS:
        plant = random_plant(n, rng, SURFACES["sine"])
        model, data = kp.make_plant(plant)
        for _ in range(10):
            q, qd, tau = random_state(n, rng)
            a_c, a_p = np.empty(n), np.empty(n)
            lam_c = kp.accel(model, data, q, qd, tau, a_c)
            lam_p = kp.accel.py_func(model, data, q, qd, tau, a_p)
            # the same operations in the same order; LLVM may only reassociate nothing (no
            # fastmath): rounding-level differences at most
            assert rel_err([*a_p, lam_p], [*a_c, lam_c]) < 1e-13


# ----------------------------------------------------------------------------- FastPlant
@pytest.mark.parametrize("n", NS)
def test_fast_plant_equals_constrained_plant_step(n: int) -> None:
    rng = np.random.default_rng(1700 + n)
    plant = random_plant(n, rng, SURFACES["sine"])
    q, qd, _ = random_state(n, rng)
    q, qd = on_surface(plant, q, qd)
    fp = FastPlant(plant, q, qd, dt=1e-3, substeps=2)
    assert fp.lam == plant.contact_force(q, qd, np.zeros(n))  # zero torque before the first step
    for k in range(50):
        tau = rng.uniform(-10.0, 10.0, n)
        q, qd = plant.step(q, qd, tau, 1e-3, substeps=2)
        q_f, qd_f = fp.step(tau)
        np.testing.assert_array_equal(q_f, q)  # the same kernel: bit for bit
        np.testing.assert_array_equal(qd_f, qd)
        assert fp.lam == plant.contact_force(q, qd, tau)
        assert fp.t == pytest.approx((k + 1) * 1e-3, abs=1e-15)
    qdd, _ = plant.constrained_dynamics(q, qd, tau)
    np.testing.assert_array_equal(fp.qdd, qdd)
    fp.reset(q, np.zeros(n))
    assert fp.t == 0.0 and fp.lam == plant.contact_force(q, np.zeros(n), np.zeros(n))
    # a plant that was used, pickled and restored steps the same way
    again = pickle.loads(pickle.dumps(plant))
    for a, b in zip(again.step(q, qd, tau, 1e-3), plant.step(q, qd, tau, 1e-3), strict=True):
        np.testing.assert_array_equal(a, b)


def test_wrappers_refuse_wrong_sizes() -> None:
    plant = random_plant(3, np.random.default_rng(1800), SURFACES["plane"])
    with pytest.raises(ValueError, match="tau must have 3"):
        plant.constrained_dynamics(np.zeros(3), np.zeros(3), np.zeros(2))
