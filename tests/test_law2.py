"""The 2-link law in scalars (visforce.core.law2) against the general law it specialises.

``law_step`` runs :func:`~visforce.core.law2.law_step2` for a 2-link arm with the structural
belief and :func:`~visforce.core.law_planar.law_step_general` (the general stages) otherwise.
Both compute the same operations in the same order, so every output must be equal bit for bit:
the torque, the estimates, dF, s, qr_dot, qr_ddot, R d_hat, the belief's Jacobians and the
diagnostics, at random states, over every option the scalar form covers (rotations, qr_ddot
methods, safeguards, the damped inverse, joint damping K_s, surfaces, gravity, RBF dynamics),
and along a closed-loop run of the plant.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from visforce.core import law2
from visforce.core import law_planar as LP
from visforce.core.law_model import OK, SINGULAR, new_data
from visforce.experiment import build
from visforce.fast import FastPlant
from visforce.scenario import load_scenario

#: every field of LawData the two forms must leave equal (the rest is scratch)
FIELDS = ("th_ki", "th_f", "th_md", "th_d", "cs", "sc", "prev_Rd", "prev_qr", "s", "qr_dot",
          "Rd", "d_hat", "R_angle", "qa", "Jh", "Jmh", "Jp", "JI", "psi", "Np", "sb", "Yd", "Yf",
          "Ymd", "Yki", "cp", "sp")  # fmt: skip

#: scenario keys of each variant, and changes to the law's model beyond the scenario keys
VARIANTS = {
    "paper": ([], {}),
    "identity-rotation": (["controller.rotation=identity"], {}),
    "regularised-rotation": ([], {"rot_identity": 2, "rot_eps": 3.0}),
    "rotation-safeguard": (["controller.rotation_safeguard_deg=20"], {}),
    "difference": (["controller.qr_ddot=difference"], {}),
    "none-frozen": (["controller.qr_ddot=none", "controller.adapt=false"], {}),
    "filtered": ([], {"qrdd": 3, "qrdd_a": 0.3}),
    "dls-projection": (
        [
            "controller.jacobian_inverse=dls",
            "controller.dls_damping=3.0",
            "adaptation.safeguard=projection",
        ],
        {},
    ),  # fmt: skip
    "sigma-damping": (["adaptation.safeguard=sigma"], {"K_s": "random"}),
    "deadzone": (["adaptation.safeguard=deadzone", "adaptation.deadzone_px=40"], {}),
    "tilted-gravity": (["estimates.gamma_s=0.6", "robot.gravity=9.81"], {}),
    "sine-estimate": (["estimates.surface_kind=sine"], {}),
    "rbf-dynamics-psi": (["estimates.dynamics=rbf"], {"k_psi": 1.5}),
}


def _model(variant):
    sets, extra = VARIANTS[variant]
    m = build(load_scenario("planar", sets)).controller.model
    if extra.get("K_s") == "random":
        extra = {**extra, "K_s": np.array([[2.0, 0.3], [-0.4, 1.1]])}
    return m._replace(**extra)


def _pair(m, d_two, d_gen, args):
    ta, tb = np.empty(2), np.empty(2)
    ca = law2.law_step2(m, d_two, *args, ta)
    cb = LP.law_step_general(m, d_gen, *args, tb)
    assert ca == cb
    np.testing.assert_array_equal(ta, tb)
    for field in FIELDS:
        np.testing.assert_array_equal(getattr(d_two, field), getattr(d_gen, field), field)
    return ca, ta


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_scalar_law_equals_general_law_at_random_states(variant):
    m = _model(variant)
    assert law2.applies(m)
    a, b = new_data(m), new_data(m)
    rng = np.random.default_rng(sorted(VARIANTS).index(variant))
    moved = 0
    for _ in range(150):
        q = np.array([rng.uniform(-1.5, 1.5), rng.uniform(0.3, 2.5) * rng.choice([-1, 1])])
        qd = rng.normal(0, 1.0, 2)
        x, xdot = rng.normal(500, 80, 2), rng.normal(0, 30, 2)
        x_d, xd_d, xdd_d = x + rng.normal(0, 30, 2), rng.normal(0, 20, 2), rng.normal(0, 5, 2)
        lam, lam_d = rng.uniform(0.0, 30.0), 15.0 + rng.normal()
        code, tau = _pair(m, a, b, (q, qd, x, xdot, lam, x_d, xd_d, xdd_d, lam_d))
        assert code == OK and np.all(np.isfinite(tau))
        moved += not np.array_equal(a.th_ki, m.th0_ki)
    assert (moved > 0) == (m.adapt != 0)  # the updates ran (or, frozen, did not)


@pytest.mark.parametrize("zero", ["th0_ki", "th0_f"])
def test_singular_jacobians_are_refused_by_both(zero):
    """J_hat = 0 (the Gram matrix is singular) or J_m_hat = 0 (so is J_m_hat J_hat^+)."""
    m = _model("paper")
    m = m._replace(**{zero: np.zeros(getattr(m, zero).size)})
    a, b = new_data(m), new_data(m)
    z = np.zeros(2)
    code, tau = _pair(m, a, b, (np.array([0.2, 1.0]), z, z, z, 10.0, z, z, z, 15.0))
    assert code == SINGULAR and np.all(np.isnan(tau))


def test_equal_along_a_closed_loop_run():
    """2 s of the planar task with noise, the plant driven by the scalar law: the general law,
    fed the same measurements, gives the same torque at every sample (its state never departs)."""
    setup = build(load_scenario("planar", ["sim.duration=2.0"]))
    m = setup.controller.model
    a, b = new_data(m), new_data(m)
    fp = FastPlant(setup.plant, setup.q0, setup.qd0, dt=setup.dt, substeps=setup.substeps)
    ref, cam = setup.reference, setup.camera
    rng = np.random.default_rng(7)
    lam = 0.0
    for k in range(2000):
        t = k * setup.dt
        x_d, xd_d, xdd_d = (np.ascontiguousarray(v[0]) for v in ref.path.samples(np.array([t])))
        lam_d = float(ref.force.samples(np.array([t]))[0])
        r = setup.plant.arm.forward_kinematics(fp.q)
        x = cam.project(r) + rng.normal(0, 1.0, 2)
        xdot = cam.jacobian(r) @ (setup.plant.arm.jacobian(fp.q) @ fp.qd)
        args = (fp.q.copy(), fp.qd.copy(), x, xdot, lam + rng.normal(0, 1.0), x_d, xd_d, xdd_d,
                lam_d)  # fmt: skip
        code, tau = _pair(m, a, b, args)
        assert code == OK
        fp.step(tau)
        lam = fp.lam
    assert math.isfinite(lam) and lam > 0.0  # still in contact, pushing
    assert not np.array_equal(a.th_ki, m.th0_ki)


@pytest.mark.parametrize(
    "sets",
    [
        ["estimates.image_model=rbf"],
        ["estimates.normal_model=rbf"],
    ],
)
def test_other_beliefs_take_the_general_law(sets):
    assert not law2.applies(build(load_scenario("planar", sets)).controller.model)


def test_three_links_take_the_general_law():
    assert not law2.applies(build(load_scenario("planar3")).controller.model)


def test_region_marker_takes_the_general_law():
    m = _model("paper")
    assert not law2.applies(m._replace(reg_k=np.array([1e-3])))


def test_python_path_equals_compiled():
    """NUMBA_DISABLE_JIT's readable path of the scalar form: the same numbers (to the last bits
    of the trigonometric functions, which Python and LLVM take from different libraries)."""
    m = _model("paper")
    a, b = new_data(m), new_data(m)
    rng = np.random.default_rng(11)
    py = getattr(law2.law_step2, "py_func", law2.law_step2)
    for _ in range(20):
        q = np.array([rng.uniform(-1.0, 1.0), rng.uniform(0.4, 1.4)])
        args = (q, rng.normal(0, 0.5, 2), rng.normal(500, 50, 2), rng.normal(0, 20, 2),
                15.0 + rng.normal(), rng.normal(500, 50, 2), rng.normal(0, 20, 2),
                rng.normal(0, 5, 2), 15.0 + rng.normal())  # fmt: skip
        ta, tb = np.empty(2), np.empty(2)
        assert law2.law_step2(m, a, *args, ta) == py(m, b, *args, tb) == OK
        np.testing.assert_allclose(ta, tb, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(a.th_d, b.th_d, rtol=1e-12, atol=1e-15)
