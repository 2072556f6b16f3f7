"""Convergence figures of the summary (settling, overshoot, final error, time in band) and the
metrics of a diverged run: checked on hand-made signals against analytic values or a brute-force
reading of each definition, never against the code's own output."""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from visforce.analysis.convergence import negative_stretches, safe_rms, settling
from visforce.analysis.metrics import lyapunov, lyapunov_check, summarize
from visforce.experiment import build, run
from visforce.runlog import RunLog
from visforce.scenario import ScenarioError, load_scenario

DT = 1e-3


def _brute_settling(t, e, band):
    """The definitions read literally, sample by sample (O(N^2))."""
    n = len(e)
    ok = [bool(np.isfinite(x) and x <= band) for x in e]
    settle = None
    for k in range(n):
        if all(ok[k:]):
            settle = float(t[k])
            break
    first_in = next((k for k in range(n) if ok[k]), None)
    tail = [float(x) for x in e[first_in:]] if first_in is not None else []
    over = max(tail) if tail and all(math.isfinite(x) for x in tail) else None
    return settle, over, sum(ok) / n


# --------------------------------------------------------------------------- settling
def test_first_order_step_settles_at_the_analytic_time():
    """e = E0 exp(-t / tau) enters the band b for good at t_s = tau ln(E0 / b)."""
    tau, E0, b = 0.3, 20.0, 1.0
    t = np.arange(0, 3.0, DT)
    r = settling(t, E0 * np.exp(-t / tau), b)
    t_s = tau * math.log(E0 / b)  # 0.8987 s
    assert t_s - DT < r["settling_time"] <= t_s + DT  # the first sample at or after t_s
    assert r["overshoot"] == pytest.approx(b, rel=1e-2)  # monotone: never leaves once inside
    assert r["within_band_fraction"] == pytest.approx((3.0 - t_s) / 3.0, abs=2e-3)
    assert r["final"] == pytest.approx(E0 * math.exp(-t[-1] / tau))


def test_underdamped_error_overshoots_and_settles_on_its_envelope():
    """|e| = E0 exp(-z w t) |cos(w_d t)|: it dips into the band at the first zero crossing, then
    leaves it on the next peak; it stays inside only once the envelope is below the band."""
    E0, zw, wd, b = 10.0, 1.0, 2 * np.pi, 1.0
    t = np.arange(0, 6.0, DT)
    e = E0 * np.exp(-zw * t) * np.abs(np.cos(wd * t))
    r = settling(t, e, b)
    # the last peak above b: peaks of |cos| at t = k / 2; envelope below b after ln(E0 / b) / zw
    t_env = math.log(E0 / b) / zw  # 2.303 s: the settling time lies before it, after the last peak
    last_peak = max(k / 2 for k in range(20) if E0 * math.exp(-zw * k / 2) > b)  # 2.0 s
    assert last_peak < r["settling_time"] < t_env
    # the first entry is near the first zero (t = 0.25 s); the next peak (t ~ 0.5 s) is the
    # overshoot: E0 exp(-0.5) |cos| at most, and the decay moves the peak ~0.025 s earlier, so
    # it lies between E0 exp(-0.5) and E0 exp(-0.475)
    assert E0 * math.exp(-0.5) * (1 - 1e-9) <= r["overshoot"] <= E0 * math.exp(-0.475)
    assert r["overshoot"] > b  # it does leave the band again: the case that must trip


def test_always_inside_never_inside_and_leaving_at_the_end():
    t = np.arange(0, 1.0, DT)
    inside = settling(t, np.full(t.size, 0.2), 1.0)
    assert inside["settling_time"] == 0.0 and inside["within_band_fraction"] == 1.0
    assert inside["overshoot"] == pytest.approx(0.2)
    never = settling(t, np.full(t.size, 3.0), 1.0)
    assert never["settling_time"] is None and never["overshoot"] is None
    assert never["within_band_fraction"] == 0.0 and never["final"] == 3.0
    leaves = np.where(t < 0.9, 0.1, 2.0)  # settled, then out again at the end: not settled
    r = settling(t, leaves, 1.0)
    assert r["settling_time"] is None and r["overshoot"] == 2.0
    assert r["within_band_fraction"] == pytest.approx(0.9, abs=DT)


def test_piecewise_signal_by_hand():
    t = np.arange(0, 4.0, DT)
    e = np.select([t < 1, t < 2, t < 3], [5.0, 0.5, 3.0], 0.2)
    r = settling(t, e, 1.0)
    assert r["settling_time"] == pytest.approx(3.0)
    assert r["overshoot"] == 3.0  # entered at 1 s, out again to 3 between 2 and 3 s
    assert r["within_band_fraction"] == pytest.approx(0.5, abs=DT)
    assert r["final"] == 0.2


@settings(max_examples=150, deadline=None)
@given(
    st.lists(st.floats(0, 5, allow_nan=False) | st.just(math.nan) | st.just(math.inf),
             min_size=1, max_size=40),
    st.floats(0.1, 4),
)  # fmt: skip
def test_settling_matches_the_literal_definition(values, band):
    e = np.array(values)
    t = np.arange(e.size) * DT
    r = settling(t, e, band)
    settle, over, frac = _brute_settling(t, e, band)
    assert r["settling_time"] == settle
    assert r["within_band_fraction"] == pytest.approx(frac)
    assert r["overshoot"] == over


# --------------------------------------------------------------------------- lambda < 0
def test_negative_stretches_by_hand():
    lam = np.array([1, -1, -2, 3, -1, 4, -1, -1, -1, 2], dtype=float)
    r = negative_stretches(lam, DT)
    assert r["fraction"] == pytest.approx(6 / 10)
    assert r["longest"] == pytest.approx(3 * DT)
    assert r["stretches"] == 3
    none = negative_stretches(np.array([0.0, 1.0, np.nan, 5.0]), DT)  # 0 and NaN do not pull
    assert none == {"fraction": 0.0, "longest": 0.0, "stretches": 0}


@settings(max_examples=150, deadline=None)
@given(st.lists(st.sampled_from([-2.0, -0.0, 0.0, 1e-12, -1e-12, 3.0]), min_size=1, max_size=60))
def test_negative_stretches_match_a_loop(values):
    lam = np.array(values)
    longest = run_len = stretches = 0
    for x in values:
        run_len = run_len + 1 if x < 0 else 0
        stretches += run_len == 1
        longest = max(longest, run_len)
    r = negative_stretches(lam, DT)
    assert r["fraction"] == pytest.approx(sum(x < 0 for x in values) / len(values))
    assert r["longest"] == pytest.approx(longest * DT) and r["stretches"] == stretches


def test_safe_rms():
    a = np.array([3.0, -4.0])
    assert safe_rms(a) == pytest.approx(math.sqrt(12.5))
    assert safe_rms(np.array([1e300, 1e300])) == pytest.approx(1e300)  # a * a would overflow
    assert math.isnan(safe_rms(np.zeros(0))) and math.isnan(safe_rms(np.array([1.0, np.inf])))


# --------------------------------------------------------------------------- summarize
def _synthetic_log(setup, e_img, lam, lam_d):
    """A RunLog-like log: x = x_d + (e_img, 0), the other analysed arrays benign."""
    n = e_img.size
    t = np.arange(n) * setup.dt
    x_d = np.column_stack([500 + 5 * t, 300 + 0 * t])
    x = x_d + np.column_stack([e_img, np.zeros(n)])
    z2 = np.zeros((n, 2))
    return RunLog({"t": t, "x": x, "x_d": x_d, "lam": lam, "lam_d": lam_d, "tau": z2 + 1.0,
                   "psi_dist": np.zeros(n), "R_angle": np.zeros(n)})  # fmt: skip


def test_summary_takes_the_bands_from_the_scenario():
    """A first-order image error and force error: settling times from the analytic formula."""
    setup = build(load_scenario("planar", ["sim.duration=3"]))
    t = np.arange(3000) * setup.dt
    e_img = 20.0 * np.exp(-t / 0.5)  # px; within 1 px after 0.5 ln 20 = 1.498 s
    lam_d = np.full(t.size, 15.0)
    lam = lam_d - 15.0 * np.exp(-t / 0.1)  # starts at 0; |e_F| <= 0.5 N after 0.1 ln 30
    s = summarize(_synthetic_log(setup, e_img, lam, lam_d), setup)
    assert s["image_settling_time_s"] == pytest.approx(0.5 * math.log(20), abs=setup.dt)
    assert s["force_settling_time_s"] == pytest.approx(0.1 * math.log(30), abs=setup.dt)
    assert s["image_error_final_px"] == pytest.approx(e_img[-1])
    assert s["force_error_final_N"] == pytest.approx(15.0 * math.exp(-t[-1] / 0.1), abs=1e-12)
    assert s["lambda_negative_fraction"] == 0.0 and s["lambda_negative_longest_s"] == 0.0
    assert s["image_band_px"] == 1.0 and s["force_band_N"] == 0.5
    # a wider band settles earlier: 0.5 ln(20 / 4)
    setup4 = build(load_scenario("planar", ["sim.duration=3", "analysis.image_band_px=4"]))
    s4 = summarize(_synthetic_log(setup4, e_img, lam, lam_d), setup4)
    assert s4["image_settling_time_s"] == pytest.approx(0.5 * math.log(5), abs=setup.dt)


def test_summary_counts_negative_lambda_over_the_whole_run():
    setup = build(load_scenario("planar", ["sim.duration=1"]))
    n = 1000
    lam = np.full(n, 10.0)
    lam[20:25] = -1.0  # before 0.1 s: outside lambda_min's window, inside the fraction
    lam[500:512] = -3.0
    s = summarize(_synthetic_log(setup, np.zeros(n), lam, np.full(n, 10.0)), setup)
    assert s["lambda_negative_fraction"] == pytest.approx(17 / n)
    assert s["lambda_negative_longest_s"] == pytest.approx(0.012)
    assert s["lambda_negative_stretches"] == 2
    assert s["lambda_min_N"] == -3.0


@pytest.mark.parametrize(
    "key, value", [("analysis.image_band_px", 0), ("analysis.force_band_N", -1),
                   ("analysis.force_band_N", "wide")],
)  # fmt: skip
def test_bad_band_is_refused_naming_the_key(key, value):
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.")) as exc:
        load_scenario("planar", [f"{key}={value}"])
    assert exc.value.key == key


# --------------------------------------------------------------------------- diverged runs
def _all_finite_or_none(summary):
    json.dumps(summary, allow_nan=False)  # NaN / inf would raise here
    for k, v in summary.items():
        assert not isinstance(v, float) or math.isfinite(v), k


def test_metrics_of_huge_and_non_finite_samples_do_not_overflow_or_warn():
    setup = build(load_scenario("planar", ["sim.duration=0.01", "noise.enabled=false"]))
    n = 10
    log = _synthetic_log(setup, np.full(n, 1e200), np.full(n, -1e300), np.full(n, 1e300))
    log.data["x"][-1] = [np.inf, np.nan]
    log.data["tau"][-1] = np.inf
    for key in ("q", "qd", "s", "theta_d_hat", "theta_f_hat", "theta_md_hat", "theta_ki_hat"):
        w = {"q": 2, "qd": 2, "s": 2, "theta_d_hat": 10, "theta_f_hat": 2, "theta_md_hat": 4,
             "theta_ki_hat": 4}[key]  # fmt: skip
        log.data[key] = np.full((n, w), 1e200)
    log.data["dF"] = np.full(n, 1e300)
    log.data["xdot"] = log.data["xdot_d"] = np.full((n, 2), 1e300)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any RuntimeWarning (overflow, invalid) fails the test
        V, rhs = lyapunov(log, setup)
        log.data["V"], log.data["V_rhs"] = V, rhs
        lyapunov_check(log.t, V, rhs)
        s = summarize(log, setup)
    _all_finite_or_none(s)
    assert s["image_error_final_px"] is None and s["torque_max_Nm"] is None
    assert s["lambda_negative_fraction"] == 1.0  # -1e300 still pulls


@pytest.mark.parametrize(
    "overrides",
    [["gains.K=1e6"],  # the first torque is beyond the bound: diverged at t = 0
     ["gains.L_ki=1e16", "monitors.diverged=off"],  # V's Y_ki term overflowed before
     ["gains.K=1e3", "monitors.diverged=off"]],  # a non-finite state at 2 ms
)  # fmt: skip
def test_a_diverged_run_summarises_without_warnings(overrides):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _, s = run(load_scenario("planar", [*overrides, "sim.duration=0.5"]))
    assert s["status"] == "diverged"
    _all_finite_or_none(s)


def test_a_run_stopped_early_has_no_settling_time():
    """Settling means staying in the band to the end of the schedule: a stopped run cannot say."""
    from visforce.experiment import run as _run
    from visforce.scenario import load_scenario as _load

    _, s = _run(_load("planar", ["task.force_mean=2", "task.force_amplitude=5",
                                 "noise.enabled=false", "sim.duration=3"]))  # fmt: skip
    assert s["status"] in ("surface_pulls", "contact_lost")  # the force reference dips below 0
    assert s["image_settling_time_s"] is None and s["force_settling_time_s"] is None
    assert s["image_error_final_px"] is not None  # the error where it stopped is still reported
