"""The spatial constrained plant (visforce.spatial.plant) on the Panda and the UR5: the KKT
equations at random states, the constraint's acceleration identity, and the energy balance of a
run under a held torque with friction."""

from __future__ import annotations

import numpy as np
import pytest

from visforce.spatial.plant import SpatialPlant
from visforce.spatial.surfaces import Plane3, Sphere
from visforce.spatial.urdf import load_arm

ARMS = {}


def arm(name):
    if name not in ARMS:
        ARMS[name] = load_arm(name, tool_offset=(0.0, 0.0, 0.12), tool_mass=0.4)
    return ARMS[name]


def _on_surface(a, rng, kind):
    """A configuration and a surface through its tool point (plane or sphere), random normal."""
    q = a.random_configuration(rng)
    r = a.tool_position(q)
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    if kind == "plane":
        return q, Plane3(n, -float(n @ r))
    R = rng.uniform(0.2, 0.6)
    return q, Sphere(r - R * n, R)


@pytest.mark.parametrize("name", ["panda", "ur5"])
@pytest.mark.parametrize("kind", ["plane", "sphere"])
def test_kkt_and_constraint_acceleration_at_random_states(name, kind):
    a = arm(name)
    rng = np.random.default_rng(len(name) + len(kind))
    for _ in range(100):
        q, surf = _on_surface(a, rng, kind)
        plant = SpatialPlant(a, surf, contact_friction=np.diag([0.5, 1.0, 2.0]), baumgarte=30.0)
        qd = rng.normal(0, 0.5, a.n)
        tau = rng.normal(0, 5, a.n)
        q_off = q + 1e-3 * rng.normal(size=a.n)  # slightly off the surface: Baumgarte acts
        qdd, lam = plant.constrained_dynamics(q_off, qd, tau)
        M, h, J, jd = a.terms(q_off, qd)
        r = a.tool_position(q_off)
        psi, g, H = surf.value(r), surf.gradient(r), surf.hessian(r)
        rd = J @ qd
        d = g / np.linalg.norm(g)
        nvec = h + a.B @ qd + J.T @ (plant.contact_friction @ rd)
        np.testing.assert_allclose(M @ qdd + nvec, tau + (d @ J) * lam, rtol=1e-9, atol=1e-8)
        w = plant.baumgarte
        psi_dd = g @ (J @ qdd + jd) + rd @ H @ rd
        resid = psi_dd + 2 * w * (g @ rd) + w * w * psi
        assert abs(resid) < 1e-8 * max(1.0, abs(psi_dd))


@pytest.mark.parametrize("name", ["panda", "ur5"])
def test_energy_balance_under_a_held_torque(name):
    """dE/dt = tau.qd - qd^T (B + J^T B_t J) qd: the constraint does no work (tangent motion)."""
    a = arm(name)
    rng = np.random.default_rng(5)
    q, surf = _on_surface(a, rng, "plane")
    plant = SpatialPlant(a, surf, contact_friction=1.5, baumgarte=50.0)
    J = a.tool_jacobian(q)
    D = surf.normal(a.tool_position(q)) @ J
    qd = rng.normal(0, 0.3, a.n)
    qd -= D * (D @ qd) / (D @ D)  # start tangent to the surface
    tau = rng.normal(0, 2, a.n)
    dt, steps = 1e-3, 200
    E = [plant.energy(q, qd)]
    P = []
    for _ in range(steps):
        J = a.tool_jacobian(q)
        P.append(tau @ qd - qd @ (a.B + J.T @ plant.contact_friction @ J) @ qd)
        q, qd = plant.step(q, qd, tau, dt, substeps=2)
        E.append(plant.energy(q, qd))
    J = a.tool_jacobian(q)
    P.append(tau @ qd - qd @ (a.B + J.T @ plant.contact_friction @ J) @ qd)
    P = np.array(P)
    work = dt * (P.sum() - 0.5 * (P[0] + P[-1]))  # trapezoid
    exchanged = dt * np.abs(P).sum()
    assert exchanged > 1e-3
    assert abs((E[-1] - E[0]) - work) < 2e-3 * exchanged
    assert abs(plant.constraint_violation(q)) < 1e-6  # still on the table


def test_bad_parameters_are_refused():
    a = arm("panda")
    with pytest.raises(ValueError, match="contact_friction"):
        SpatialPlant(a, Plane3((0, 0, 1), -0.2), contact_friction=np.ones(2))
    with pytest.raises(ValueError, match="baumgarte"):
        SpatialPlant(a, Plane3((0, 0, 1), -0.2), baumgarte=-1.0)
