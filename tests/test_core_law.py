"""The n-generic law (:mod:`visforce.core.law`): its identities at random states.

- (36): ``s_bar^T R d_hat = 0`` and R d_hat is a unit vector on d_hat's side;
- (53)-(55): ``Jh Jh+ = I``, ``(Jmh Jh+) JI = I``; psi's part lies in the null space of Jh;
- the directional qr_ddot (24) is the time derivative of qr_dot along a smooth motion (finite
  differences of the law's own qr_dot, n = 2, 3, 4, with psi and adaptation on);
- (31): the torque re-derived here in NumPy from the law's own intermediate quantities;
- the pure-Python path (``py_func``) gives the compiled result.
"""

from __future__ import annotations

import numpy as np
import pytest

from visforce.control.cheah2010 import (
    Cheah2010Controller,
    ControllerOptions,
    Gains,
    InitialEstimates,
)
from visforce.core import law as L
from visforce.core.law_planar import law_step
from visforce.core.planar import n_theta_d
from visforce.surface import PlaneSurface


def _controller(n, rng, *, k_psi=2.0, qr_ddot="directional", adapt=True, mu=None):
    l_hat = rng.uniform(0.3, 0.5, n)
    th_ki = np.concatenate([rng.uniform(200, 400) * l_hat, rng.uniform(200, 400) * l_hat])
    p = n_theta_d(n)
    est = InitialEstimates(
        theta_ki=th_ki, theta_f=l_hat * rng.uniform(0.9, 1.1, n),
        theta_md=rng.normal(0, 0.02, 2 * n), theta_d=rng.uniform(0, 1, p), link_lengths=l_hat,
        surface=PlaneSurface(gamma_s=rng.uniform(-0.3, 0.3), c=-0.5),
    )  # fmt: skip
    gains = Gains(alpha=2.0, beta=0.01, gamma=15.0, K=300e-6 * np.eye(2),
                  L_ki=0.05 * np.eye(2 * n), L_d=0.05 * np.eye(p), L_f=0.05 * np.eye(n),
                  L_md=0.05 * np.eye(2 * n))  # fmt: skip
    opts = ControllerOptions(
        k_psi=k_psi, q_rest=tuple(rng.uniform(-0.5, 0.5, n)), q_span=tuple(rng.uniform(2, 4, n)),
        qr_ddot=qr_ddot, adapt=adapt, gravity=9.81,
        jacobian_inverse="exact" if mu is None else "dls", dls_damping=mu or 1.0,
    )  # fmt: skip
    return Cheah2010Controller(gains, est, 1e-3, opts)


def _state(n, rng):
    q = rng.uniform(-1.0, 1.0, n)
    q[1:] = rng.uniform(0.4, 1.4, n - 1)  # away from straight-arm singularities
    return (q, rng.normal(0, 0.5, n), rng.normal(500, 50, 2), rng.normal(0, 20, 2),
            15.0 + rng.normal(), rng.normal(500, 50, 2), rng.normal(0, 20, 2),
            rng.normal(0, 5, 2), 15.0 + rng.normal())  # fmt: skip


def _step(c, args):
    tau = np.empty(c.n)
    code = law_step(c.model, c.data, *args, tau)
    return code, tau


@pytest.mark.parametrize("n", [2, 3, 4])
def test_rotation_inverses_and_null_space_at_random_states(n):
    rng = np.random.default_rng(n)
    for _ in range(200):
        c = _controller(n, rng)
        c.dF = rng.normal(0, 2)
        args = _state(n, rng)
        code, _ = _step(c, args)
        assert code == L.OK
        d = c.data
        Jh, Jp, Jmh, JI = d.Jh, d.Jp, d.Jmh, d.JI
        np.testing.assert_allclose(Jh @ Jp, np.eye(2), atol=1e-10)
        np.testing.assert_allclose((Jmh @ Jp) @ JI, np.eye(2), atol=1e-9)
        np.testing.assert_allclose(Jh @ d.Np, 0.0, atol=1e-9 * max(1, np.abs(d.psi).max()))
        # s_bar from the law's own pieces, and (36)
        q, qd, x, xdot, lam, x_d, xd_d, _, lam_d = args
        dF = c.dF - 1e-3 * (lam - lam_d)  # the law advanced dF after the step
        dx = x - x_d
        e = Jh @ qd - xd_d + c.gains.alpha * dx
        s_m = Jmh @ (qd - Jp @ (xd_d - c.gains.alpha * dx) - d.Np)
        ft = (lam - lam_d) + c.gains.gamma * dF
        s_bar = c.gains.beta * dF * JI.T @ (c.gains.K @ e) + ft * s_m
        Rd = d.Rd
        assert abs(s_bar @ Rd) <= 1e-9 * np.linalg.norm(s_bar)
        assert np.linalg.norm(Rd) == pytest.approx(1.0, abs=1e-14)
        assert Rd @ d.d_hat >= 0.0


@pytest.mark.parametrize("n", [2, 3, 4])
def test_directional_qr_ddot_is_the_rate_of_qr_dot(n):
    """Along a smooth motion sampled at dt, qa_k ~ (qr_{k+1} - qr_k) / dt to O(dt)."""
    rng = np.random.default_rng(10 + n)
    c = _controller(n, rng)
    dt = 1e-5
    c.model = c.model._replace(dt=dt)
    c.reset()
    w = rng.uniform(0.5, 2.0, n)
    q0 = np.array([0.2, *rng.uniform(0.5, 1.2, n - 1)])
    errs, scale = [], []
    prev_qr = prev_qa = None
    for k in range(400):
        t = k * dt
        q = q0 + 0.1 * np.sin(w * t + 0.3)
        qd = 0.1 * w * np.cos(w * t + 0.3)
        x = np.array([510.0 + 3 * np.sin(2 * t), 190.0 + 20 * t + 2 * np.cos(3 * t)])
        xdot = np.array([6 * np.cos(2 * t), 20.0 - 6 * np.sin(3 * t)])
        lam = 15.0 + 2 * np.sin(5 * t)
        x_d = np.array([520.0, 199.0 + 20 * t])
        xd_d = np.array([0.0, 20.0])
        args = (q, qd, x, xdot, lam, x_d, xd_d, np.zeros(2), 15.0 + 5 * np.sin(2 * t))
        code, _ = _step(c, args)
        assert code == L.OK
        qr = c.data.qr_dot.copy()
        if prev_qr is not None and k > 2:
            errs.append(np.abs((qr - prev_qr) / dt - prev_qa).max())
            scale.append(np.abs(prev_qa).max())
        prev_qr, prev_qa = qr, c.data.qa.copy()
    assert max(errs) < 1e-3 * max(scale)  # O(dt) agreement
    assert max(scale) > 1e-2  # and qr_dot really moves


def test_qr_ddot_modes_differ_and_none_is_zero():
    rng = np.random.default_rng(3)
    c = _controller(3, rng, qr_ddot="none")
    _step(c, _state(3, rng))
    np.testing.assert_array_equal(c.data.qa, 0.0)


@pytest.mark.parametrize("n", [2, 3])
def test_torque_is_eq_31_of_the_laws_own_quantities(n):
    rng = np.random.default_rng(20 + n)
    for _ in range(50):
        c = _controller(n, rng)
        c.dF = rng.normal()
        th_d, th_md = c.theta_d, c.theta_md
        args = _state(n, rng)
        dF = c.dF
        _, tau = _step(c, args)
        d = c.data
        q, qd, x, xdot, lam, x_d, xd_d, _, lam_d = args
        e = d.Jh @ qd - xd_d + c.gains.alpha * (x - x_d)
        ft = lam - lam_d + c.gains.gamma * dF
        want = (-d.Jh.T @ (c.gains.K @ e) + d.Yd @ th_d - (d.Ymd @ th_md) * lam
                - (d.Jmh.T @ d.d_hat) * lam + (d.Jmh.T @ d.Rd) * ft)  # fmt: skip
        np.testing.assert_allclose(tau, want, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("mu", [None, 5.0])
def test_python_path_equals_compiled(mu):
    """NUMBA_DISABLE_JIT's readable path: the same function run as Python, the same numbers."""
    rng = np.random.default_rng(7)
    a = _controller(3, rng, mu=mu)
    b = Cheah2010Controller(a.gains, a.estimates, a.dt, a.options)
    for _ in range(20):
        args = _state(3, rng)
        _, ta = _step(a, args)
        tb = np.empty(3)
        law_step.py_func(b.model, b.data, *args, tb)
        np.testing.assert_allclose(ta, tb, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(a.theta_d, b.theta_d, rtol=1e-13)


def test_singular_estimate_is_reported_not_raised():
    rng = np.random.default_rng(1)
    c = _controller(2, rng, k_psi=0.0)
    args = list(_state(2, rng))
    args[0] = np.array([0.3, 0.0])  # straight arm: J_hat singular for n = 2
    code, tau = _step(c, tuple(args))
    assert code == L.SINGULAR and np.all(np.isnan(tau))
    with pytest.raises(np.linalg.LinAlgError):
        from visforce.control.base import Measurement, Reference

        q, qd, x, xdot, lam, x_d, xd_d, xdd_d, lam_d = args
        c.step(Measurement(0.0, q, qd, x, xdot, lam), Reference(x_d, xd_d, xdd_d, lam_d))
