"""URDF arms through Pinocchio (visforce.spatial): truth dynamics, tool point, regressors.

Identities at random states on the Panda and the UR5 (SPEC section 8)."""

from __future__ import annotations

import numpy as np
import pytest

from visforce.spatial import load_arm
from visforce.spatial import regressor as reg

N_STATES = 200
OFFSET = (0.01, -0.005, 0.15)  # SPEC 9's Panda tool tip, m
BT = 3.0  # contact viscous friction, N s/m


@pytest.fixture(scope="module", params=["panda", "ur5"])
def arm(request):
    return load_arm(request.param, tool_offset=OFFSET, tool_mass=0.4, damping=0.7)


def states(arm, seed, count=N_STATES):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        q = arm.random_configuration(rng)
        qd, qr_d, qr_dd = rng.normal(scale=1.5, size=(3, arm.n))
        yield q, qd, qr_d, qr_dd


def rel(a, b):
    return np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300)


# ------------------------------------------------------------------ loading


def test_reduced_panda_and_grasped_tool():
    arm = load_arm("panda", tool_offset=OFFSET, tool_mass=0.4, tool_com=(0.0, 0.0, 0.07))
    assert arm.n == 7 and arm.model.nq == 7
    assert arm.joint_names == [f"panda_joint{i}" for i in range(1, 8)]
    assert arm.flange == "panda_link8" and arm.last_joint == 7
    # the fingers (2 x 0.015 kg) are merged into body 7
    assert arm.nominal.inertias[7].mass == pytest.approx(1.4955, abs=1e-4)
    assert arm.model.inertias[7].mass == pytest.approx(1.4955 + 0.4, abs=1e-4)
    t_true = reg.inertial_parameters(arm.model)
    t_nom = reg.inertial_parameters(arm.nominal)
    assert np.array_equal(t_true[:60], t_nom[:60])
    d = t_true[60:] - t_nom[60:]
    # point mass 0.4 kg at 0.107 + 0.07 m along joint 7's z: m, m c, inertia about the origin
    zc = 0.107 + 0.07
    expect = 0.4 * np.array([1, 0, 0, zc, zc**2, 0, zc**2, 0, 0, 0])
    np.testing.assert_allclose(d, expect, atol=1e-12)
    # the tool changes gravity torques, the nominal model is the arm without it
    q = arm.random_configuration(np.random.default_rng(1))
    nom = load_arm("panda", tool_offset=OFFSET)
    np.testing.assert_allclose(reg.inertial_parameters(nom.model), t_nom, atol=0)
    assert np.abs(arm.gravity(q) - nom.gravity(q)).max() > 1e-2
    assert reg.n_theta_d(arm) == 87 == reg.true_theta_d(arm, BT).size
    ur5 = load_arm("ur5")
    assert ur5.n == 6 and reg.n_theta_d(ur5) == 76 and ur5.flange == "tool0"


def test_tool_frame_at_offset(arm):
    for q, *_ in states(arm, 2, 20):
        R, p = arm.flange_pose(q)
        np.testing.assert_allclose(arm.tool_position(q), p + R @ np.array(OFFSET), atol=1e-14)


def test_flange_choice_and_path_loading():
    ur5 = load_arm("ur5", tool_offset=(0, 0, 0.1))
    path = ur5.urdf
    alt = load_arm(path, tool_offset=(0.1, 0, 0), flange="ee_link")  # ee_link: x out of flange
    q = ur5.random_configuration(np.random.default_rng(3))
    np.testing.assert_allclose(alt.tool_position(q), ur5.tool_position(q), atol=1e-9)
    hand = load_arm("panda", tool_offset=(0, 0, 0.1), flange="panda_hand")
    link8 = load_arm("panda", tool_offset=(0, 0, 0.1))
    q = link8.random_configuration(np.random.default_rng(4))
    np.testing.assert_allclose(hand.tool_position(q), link8.tool_position(q), atol=1e-14)
    R8, _ = link8.flange_pose(q)
    Rh, _ = hand.flange_pose(q)
    c, s = np.cos(-np.pi / 4), np.sin(-np.pi / 4)
    np.testing.assert_allclose(R8.T @ Rh, [[c, -s, 0], [s, c, 0], [0, 0, 1]], atol=1e-12)


CONTINUOUS_URDF = """<robot name="w">
  <link name="base"/>
  <link name="wheel"><inertial><mass value="1"/><origin xyz="0 0 0"/>
    <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <joint name="spin" type="continuous"><parent link="base"/><child link="wheel"/>
    <axis xyz="0 0 1"/></joint>
</robot>
"""


def test_clear_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="name_or_path"):
        load_arm(tmp_path / "nope.urdf")
    with pytest.raises(ValueError, match="flange: unknown frame 'hand'"):
        load_arm("panda", flange="hand")
    with pytest.raises(ValueError, match="tool_offset must be 3"):
        load_arm("panda", tool_offset=(0.0, 0.1))
    with pytest.raises(ValueError, match="tool_com must be 3"):
        load_arm("panda", tool_mass=0.1, tool_com=(0.0,))
    with pytest.raises(ValueError, match="tool_inertia"):
        load_arm("panda", tool_mass=0.1, tool_inertia=np.eye(2))
    with pytest.raises(ValueError, match="lock: unknown joint"):
        load_arm("panda", lock=["finger"])
    with pytest.raises(ValueError, match="damping must be 7"):
        load_arm("panda", damping=[0.1, 0.2])
    assert load_arm("panda", lock=[]).n == 9  # fingers free: prismatic 1-dof joints load
    urdf = tmp_path / "wheel.urdf"
    urdf.write_text(CONTINUOUS_URDF)
    with pytest.raises(ValueError, match="'spin' .* is not 1-dof"):
        load_arm(urdf, flange="wheel")
    ur5 = load_arm("ur5")
    with pytest.raises(ValueError, match="flange: required"):
        load_arm(ur5.urdf)
    with pytest.raises(ValueError, match="axes"):
        reg.offset_jacobians(ur5, np.zeros(6), axes=(0, 3))


# ------------------------------------------------------------------ dynamics


def test_polarised_regressor(arm):
    th = reg.true_theta_d(arm, BT)
    thI = reg.inertial_parameters(arm.model)
    worst = worst_full = 0.0
    for q, qd, qr_d, qr_dd in states(arm, 10):
        M = arm.mass_matrix(q)
        C = arm.coriolis_matrix(q, qd)
        g = arm.gravity(q)
        ref = M @ qr_dd + C @ qr_d + g
        worst = max(worst, rel(reg.Y_SL_inertial(arm, q, qd, qr_d, qr_dd) @ thI, ref))
        Jm = arm.tool_jacobian(q)
        ref_full = ref + arm.B @ qr_d + BT * Jm.T @ (Jm @ qr_d)
        Y = reg.Y_SL(arm, q, qd, qr_d, qr_dd)
        assert Y.shape == (arm.n, th.size)
        worst_full = max(worst_full, rel(Y @ th, ref_full))
    assert worst < 1e-12 and worst_full < 1e-12


def test_polarised_regressor_partial_offset(arm):
    """One uncertain axis (p = 1: 3 contact columns), the others known."""
    axes = (2,)
    th = reg.true_theta_d(arm, BT, axes=axes)
    assert th.size == 11 * arm.n + 3
    for q, qd, qr_d, qr_dd in states(arm, 11, 20):
        Jm = arm.tool_jacobian(q)
        ref = (
            arm.mass_matrix(q) @ qr_dd
            + arm.coriolis_matrix(q, qd) @ qr_d
            + arm.gravity(q)
            + arm.B @ qr_d
            + BT * Jm.T @ (Jm @ qr_d)
        )
        Y = reg.Y_SL(arm, q, qd, qr_d, qr_dd, axes=axes, offset0=OFFSET)
        assert rel(Y @ th, ref) < 1e-12


def test_bias_and_skew(arm):
    h = 1e-6
    for q, qd, _, _ in states(arm, 20):
        C = arm.coriolis_matrix(q, qd)
        np.testing.assert_allclose(arm.bias(q, qd), C @ qd + arm.gravity(q), atol=1e-10)
        M = arm.mass_matrix(q)
        assert np.array_equal(M, M.T)
        Mdot = (arm.mass_matrix(q + h * qd) - arm.mass_matrix(q - h * qd)) / (2 * h)
        N = Mdot - 2 * C
        assert np.abs(N + N.T).max() < 1e-7 * max(1.0, np.abs(Mdot).max())
        # the skew part is not trivially zero
        assert np.abs(N).max() > 1e-6


def test_terms_match_separate_calls(arm):
    for q, qd, _, _ in states(arm, 30, 20):
        M, hb, Jm, drift = arm.terms(q, qd)
        np.testing.assert_allclose(M, arm.mass_matrix(q), atol=1e-14)
        np.testing.assert_allclose(hb, arm.bias(q, qd), atol=1e-12)
        np.testing.assert_allclose(Jm, arm.tool_jacobian(q), atol=1e-14)
        np.testing.assert_allclose(drift, arm.tool_drift(q, qd), atol=1e-12)


# ------------------------------------------------------------------ tool point


def test_tool_jacobian_and_drift_fd(arm):
    h = 1e-6
    worst_J = worst_d = 0.0
    for q, qd, _, _ in states(arm, 40):
        J = arm.tool_jacobian(q)
        Jfd = np.column_stack(
            [
                (arm.tool_position(q + h * e) - arm.tool_position(q - h * e)) / (2 * h)
                for e in np.eye(arm.n)
            ]
        )
        worst_J = max(worst_J, np.abs(J - Jfd).max())
        drift_fd = (arm.tool_jacobian(q + h * qd) - arm.tool_jacobian(q - h * qd)) @ qd / (2 * h)
        worst_d = max(worst_d, rel(arm.tool_drift(q, qd), drift_fd))
    assert worst_J < 1e-8 and worst_d < 1e-6


def test_Jm_affine_in_offset_and_Y_f(arm):
    rng = np.random.default_rng(50)
    th_f = reg.theta_f(OFFSET)
    for q, *_ in states(arm, 51):
        J0, G = reg.offset_jacobians(arm, q)
        Jm = arm.tool_jacobian(q)
        np.testing.assert_allclose(J0 + np.tensordot(th_f, G, 1), Jm, atol=1e-14)
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        Yf0, Yf = reg.Y_f(arm, q, d)
        assert Yf.shape == (arm.n, 3)
        assert np.abs(Yf0 + Yf @ th_f - Jm.T @ d).max() < 1e-10
        # SPEC 8's form of the offset term: -J_w^T [d]_x R o
        R, _, Jw = arm.flange_jacobians(q)
        np.testing.assert_allclose(Yf @ th_f, -Jw.T @ reg.skew(d) @ R @ th_f, atol=1e-14)
    # another offset: the same J0, G describe it (J_m is affine in the offset)
    other = load_arm(arm.name, tool_offset=(-0.03, 0.02, 0.08))
    for q, *_ in states(arm, 52, 10):
        J0, G = reg.offset_jacobians(arm, q)
        np.testing.assert_allclose(
            J0 + np.tensordot([-0.03, 0.02, 0.08], G, 1), other.tool_jacobian(q), atol=1e-14
        )


def test_contact_column_count():
    assert [reg.n_contact_columns(p) for p in (0, 1, 2, 3)] == [1, 3, 6, 10]
    assert reg.pair_index(3) == [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)]
