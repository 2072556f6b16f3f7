"""The monitors' compiled pass of the sweep's batch path (visforce.analysis.monitors.trips,
visforce.analysis.convergence.first_trips and settling) and the sigma_min bound against their
former NumPy expressions (:func:`_reference_trips`, :func:`_reference_settling`), on real logs
edited to trip each monitor near each threshold."""

from __future__ import annotations

import math

import numpy as np
import pytest

from visforce.analysis import convergence as C
from visforce.analysis import monitors
from visforce.analysis import monitors as M
from visforce.estimators.kinematics import StructuralImageJacobian
from visforce.experiment import build
from visforce.fast import simulate_fast
from visforce.runlog import RunLog
from visforce.scenario import load_scenario


def _setup(seed=3, **over):
    sc = load_scenario("planar").with_overrides({"sim.duration": 1.0, "sim.seed": seed, **over})
    return build(sc)


# ---------------------------------------------------------------- the monitors, exactly as before
MONITORS = ("diverged", "contact_lost", "surface_pulls", "singular", "feature_lost",
            "rotation_singular")  # fmt: skip
WARN_ALL = {f"monitors.{k}": "warn" for k in MONITORS}


def _reference_trips(log, setup):
    """The monitors' NumPy expressions before the compiled pass (the reference, verbatim)."""
    m = setup.scenario.values["monitors"]
    out: dict[str, tuple[int, str]] = {}
    N = len(log.t)
    if N == 0:
        return out
    if m["diverged"] != "off":
        qd_max = np.max(np.abs(log["qd"]), axis=1)
        tau_max = np.max(np.abs(log["tau"]), axis=1)
        k = M._first((qd_max > m["diverged_qd_max"]) | (tau_max > m["diverged_tau_max"]))
        if k is not None:
            out["diverged"] = (
                k,
                f"|qd| = {qd_max[k]:.4g} rad/s, |tau| = {tau_max[k]:.4g} N m beyond the bounds "
                f"({m['diverged_qd_max']:g} rad/s, {m['diverged_tau_max']:g} N m)",
            )
    lam = log["lam"]
    if m["contact_lost"] != "off":
        need = M._samples(m["contact_lost_time"], setup.dt)
        k = C.consecutive_trip(M.contact_lost_mask(lam, setup), need)
        if k is not None:
            lim = m["contact_lambda_min"]
            out["contact_lost"] = (
                k,
                f"lambda <= {lim:g} N for {need * setup.dt:.3g} s in a row (lambda = "
                f"{lam[k]:.4g} N): the tool left the one-sided surface"
                if M.one_sided(setup)
                else f"lambda < {lim:g} N for {need * setup.dt:.3g} s in a row "
                f"(lambda = {lam[k]:.4g} N): the surface would have to pull",
            )
    if m["surface_pulls"] != "off":
        need = M._samples(m["surface_pulls_time"], setup.dt)
        neg = lam < 0.0
        k = C.cumulative_trip(neg, need)
        if k is not None:
            st = C.negative_stretches(lam[: k + 1], setup.dt)
            out["surface_pulls"] = (
                k,
                f"lambda < 0 on {need * setup.dt:.3g} s in total, in {st['stretches']} "
                f"stretch(es) (lambda = {lam[k]:.4g} N, min {float(np.min(lam[: k + 1])):.4g} N): "
                "the two-sided surface pulls, a real one would let go",
            )
    if m["singular"] != "off":
        c = setup.controller
        Q = log["q"]
        th_ki = log["theta_ki_hat"]
        model = getattr(c, "image_model", None)
        if th_ki.shape[1] == 0 or model is None:  # no estimated image Jacobian (baselines)
            s_img = np.full(N, np.inf)
        elif isinstance(model, StructuralImageJacobian):
            s_img = M._sigma_min(M._structural_jacobians(Q, th_ki))
        else:
            J = np.array([model.jacobian(q, th) for q, th in zip(Q, th_ki, strict=True)])
            s_img = M._sigma_min(J)
        tf = log["theta_f_hat"]
        s_task = M._sigma_min(M._structural_jacobians(Q, np.hstack([tf, tf])))
        bad_img = s_img < m["singular_image_min"]
        bad_task = s_task < m["singular_task_min"]
        k = M._first(bad_img | bad_task)
        if k is not None:
            what = (
                f"sigma_min(J_hat) = {s_img[k]:.4g} px/rad"
                if bad_img[k]
                else f"sigma_min(J_m_hat) = {s_task[k]:.4g} m/rad"
            )
            out["singular"] = (k, f"{what} below its threshold")
    if m["feature_lost"] != "off":
        W, H = setup.scenario.values["camera"]["image_size"]
        x = log["x"]
        k = M._first((x[:, 0] < 0) | (x[:, 0] > W) | (x[:, 1] < 0) | (x[:, 1] > H))
        if k is not None:
            out["feature_lost"] = (
                k,
                f"the feature at ({x[k, 0]:.1f}, {x[k, 1]:.1f}) px left the {W:g} x {H:g} image",
            )
    if m["rotation_singular"] != "off":
        a = log["R_angle"]
        jump = np.zeros(N)
        jump[1:] = np.abs(np.angle(np.exp(1j * np.diff(a))))
        big = np.abs(a)
        k = M._first(
            (jump > math.radians(m["rotation_jump_deg"]))
            | (big > math.radians(m["rotation_max_deg"]))
        )
        if k is not None:
            out["rotation_singular"] = (
                k,
                f"R d_hat at {math.degrees(a[k]):.1f} deg from d_hat "
                f"(changed {math.degrees(jump[k]):.1f} deg in one sample)",
            )
    return out


def _mutations(log, setup):
    """(name, log): a real log and copies edited to trip each monitor, at and near its
    threshold, with NaN and inf samples."""
    m = setup.scenario.values["monitors"]
    yield "as run", log
    rng = np.random.default_rng(11)

    def edit(**cols):
        data = {k: np.array(v, copy=True) for k, v in log.data.items()}
        for key, fn in cols.items():
            fn(data[key])
        return RunLog(data, status=log.status, message=log.message, meta=log.meta)

    def at(k, v, j=None):
        def f(a):
            a[k if j is None else (k, j)] = v

        return f

    lim_j = math.radians(m["rotation_jump_deg"])
    yield "qd nan then big", edit(qd=lambda a: (at(50, np.nan, 0)(a), at(90, 1e9, 1)(a)))
    yield "tau inf", edit(tau=at(70, np.inf, 1))
    yield "qd at the bound", edit(qd=at(40, m["diverged_qd_max"], 0))
    yield "lam chatter", edit(lam=lambda a: a.__setitem__(slice(100, 400, 7), -1.0))
    yield "lam lost", edit(lam=lambda a: a.__setitem__(slice(300, 340), -0.5))
    yield "lam nan", edit(lam=lambda a: a.__setitem__(slice(300, 340, 2), np.nan))
    yield "x out", edit(x=at(200, -1e-9, 1))
    yield "x nan", edit(x=at(150, np.nan, 0))
    yield "angle big", edit(R_angle=at(250, 2.0))
    yield "angle wraps", edit(R_angle=lambda a: a.__setitem__(slice(300, None), a[300:] + 6.2))
    for f in (1 - 1e-8, 1 - 1e-12, 1.0, 1 + 1e-12):  # near the jump limit: the exact path
        step = lim_j * f
        yield f"jump {f}", edit(R_angle=lambda a, s=step: a.__setitem__(slice(320, None),
                                                                      a[320:] + s))  # fmt: skip
    yield "angle nan", edit(R_angle=at(10, np.nan))
    yield "angle noise", edit(R_angle=lambda a: a.__iadd__(rng.normal(0, 0.5, a.shape)))
    yield "straight arm", edit(q=at(500, 0.0, 1))
    yield "q nan", edit(q=at(20, np.nan, 0))
    yield "theta_f inf", edit(theta_f_hat=at(30, np.inf, 1))
    J = M._structural_jacobians(log["q"], log["theta_ki_hat"])
    s_img = M._sigma_min(J)
    for f in (0.5, 1 - 1e-7, 1 + 1e-7, 1.01, 2.0):  # J_hat scaled to sigma_min = f x the limit
        k = 600
        scale = f * m["singular_image_min"] / s_img[k]
        yield f"J_hat {f}", edit(theta_ki_hat=lambda a, s=scale, k=k: a.__setitem__(k, a[k] * s))


@pytest.mark.parametrize("over", [{}, {"monitors.contact_lambda_min": 0.3,
                                       "monitors.contact_lost_time": 0.0,
                                       "monitors.singular_task_min": 0.2,
                                       "monitors.rotation_jump_deg": 0.0,
                                       "monitors.surface_pulls_time": 0.0},
                                  {"monitors.diverged": "off", "monitors.feature_lost": "off",
                                   "monitors.rotation_singular": "off"}])  # fmt: skip
def test_trips_equal_the_numpy_expressions(over):
    """Every monitor on (warn; some off in the last case): the first trips and their messages
    equal the former NumPy code's on a real log and on copies edited to trip each monitor,
    near each threshold."""
    setup = _setup(5, **{**WARN_ALL, **over})
    log = simulate_fast(setup)
    assert isinstance(setup.controller.image_model, StructuralImageJacobian)
    tripped = set()
    for name, lg in _mutations(log, setup):
        got = monitors.trips(lg, setup)
        with np.errstate(all="ignore"):
            assert got == _reference_trips(lg, setup), name
        tripped |= set(got)
    assert tripped == {k for k in MONITORS if setup.scenario.get(f"monitors.{k}") != "off"}


def test_the_sigma_bound_is_never_wrong():
    """Random 2x2 and 2x3 Jacobians over 12 decades, conditioned up to 1e12: wherever the
    bound says clear, sigma_min as computed is >= the limit."""
    rng = np.random.default_rng(5)
    for n in (2, 3):
        N = 200_000
        U = rng.normal(size=(N, 2, n)) * 10.0 ** rng.uniform(-6, 6, (N, 1, 1))
        U[:, 1] = U[:, 0] * (1 + 10.0 ** rng.uniform(-12, 0, (N, 1))) + U[:, 1] * 10.0 ** (
            rng.uniform(-12, 0, (N, 1))
        )  # nearly dependent rows
        lim = M._sigma_min(U) * 10.0 ** rng.uniform(-0.01, 0.01, N)  # limits at sigma_min
        clear = np.array([M._clear_of(U[k], lim[k] ** 2) for k in range(2000)])
        s = M._sigma_min(U[:2000])
        assert np.all(s[clear] >= lim[:2000][clear])
        assert 0 < clear.sum() < 2000


def _reference_settling(t, e, band):
    """convergence.settling before its index arrays were dropped (the reference, verbatim)."""
    n = e.size
    with np.errstate(invalid="ignore"):
        inside = np.isfinite(e) & (e <= band)
    outside = np.flatnonzero(~inside)
    if outside.size == 0:
        settle = float(t[0])
    elif outside[-1] == n - 1:
        settle = None
    else:
        settle = float(t[outside[-1] + 1])
    entered = np.flatnonzero(inside)
    overshoot = None
    if entered.size:
        tail = e[entered[0] :]
        overshoot = C.finite_or_none(np.max(tail)) if np.all(np.isfinite(tail)) else None
    return {"settling_time": settle, "overshoot": overshoot,
            "within_band_fraction": float(np.count_nonzero(inside)) / n,
            "final": C.finite_or_none(e[-1])}  # fmt: skip


def test_settling_equals_the_reference():
    rng = np.random.default_rng(1)
    for _ in range(5000):
        n = int(rng.integers(1, 30))
        e = np.abs(rng.normal(0, 1, n))
        e[rng.integers(0, n, 2)] = rng.choice([np.nan, np.inf, 0.2], 2)
        t = np.arange(n) * 0.001 + rng.random()
        band = float(rng.choice([0.0, 0.5, 1.0, 5.0]))
        assert C.settling(t, e, band) == _reference_settling(t, e, band)
