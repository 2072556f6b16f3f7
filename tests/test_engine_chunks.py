"""The compiled loop in chunks: the same log, progress, Ctrl-C; runtime faults as statuses.

Issue 14 items 1, 3 and 4, engine side. Every log comparison here is bit for bit (``array_equal``)
where the arithmetic is the same code (chunked against one call, a truncated run against the
first rows of a whole one) and to the existing 1e-9 relative tolerance against the readable loop.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from visforce import experiment
from visforce.camera import FeatureBehindCamera
from visforce.cli import main
from visforce.experiment import build, run
from visforce.fast import FastController, simulate_fast, supported
from visforce.runlog import RunLog
from visforce.scenario import load_scenario
from visforce.setup_faults import SetupFault, not_started
from visforce.simulate import simulate


def _readable(su, duration=None, progress=None):
    return simulate(
        su.plant, su.sensors, su.controller, su.reference, su.q0, su.qd0,
        su.duration if duration is None else duration, su.dt, su.substeps, progress=progress,
    )  # fmt: skip


def _bit_equal(a, b, rows=None):
    """Every column of b equals the first ``rows`` rows of a's, bit for bit (NaN == NaN)."""
    assert a.keys() == b.keys()
    for k in a.keys():
        x = a[k] if rows is None else a[k][:rows]
        assert x.shape == b[k].shape, k
        assert np.array_equal(x, b[k], equal_nan=True), k


def _close(a, b, rtol=1e-9):
    for k in a.keys():
        x, y = a[k], b[k]
        assert x.shape == y.shape, k
        atol = 1e-12 if k == "psi_dist" else rtol * max(np.max(np.abs(x)), 1e-300)
        np.testing.assert_allclose(x, y, rtol=0, atol=atol, err_msg=k)


class _Interrupt:
    """A progress callback that records its calls and raises KeyboardInterrupt at call ``at``."""

    def __init__(self, at: int | None = None) -> None:
        self.at = at
        self.calls: list[tuple[float, float]] = []

    def __call__(self, t: float, duration: float) -> None:
        self.calls.append((t, duration))
        if self.at is not None and len(self.calls) == self.at:
            raise KeyboardInterrupt


# --------------------------------------------------------------------------- chunks
@pytest.mark.parametrize(
    "name, overrides",
    [
        ("planar", ["sim.duration=0.6"]),  # noise on: the RNG draws cross every chunk boundary
        # spline path, tilted camera, image-error filter, rotation guard: every filter's state
        ("curve-robust", ["sim.duration=0.3", "estimates.normal_model=structural"]),
    ],
)
def test_chunked_log_is_bit_identical_to_one_call(name, overrides):
    sc = load_scenario(name, overrides)
    whole = simulate_fast(build(sc), chunk=10**9)  # a single compiled call
    for chunk in (1, 7, None):  # None: the default CHUNK_S
        _bit_equal(whole, simulate_fast(build(sc), chunk=chunk))


def test_chunked_log_matches_the_readable_engine():
    sc = load_scenario("planar", ["sim.duration=0.5"])
    _close(_readable(build(sc)), simulate_fast(build(sc), chunk=7))


def test_chunk_must_be_positive():
    with pytest.raises(ValueError, match="chunk"):
        simulate_fast(build(load_scenario("planar", ["sim.duration=0.1"])), chunk=0)


# --------------------------------------------------------------------------- progress
def test_fast_engine_reports_progress_between_chunks():
    sc = load_scenario("planar", ["sim.duration=3"])
    cb = _Interrupt()
    log, _ = run(sc, progress=cb)
    assert log.meta["engine"] == "fast" and log.completed
    ts = [t for t, _ in cb.calls]
    assert len(ts) >= 10  # 3 s in chunks of 0.25 s: 11 between chunks, 1 at the end
    assert all(d == 3.0 for _, d in cb.calls)
    assert all(b > a for a, b in zip(ts, ts[1:], strict=False))  # time moves forward
    assert ts[-1] == pytest.approx(3.0) and max(ts) <= 3.0


# --------------------------------------------------------------------------- Ctrl-C
@pytest.mark.parametrize("engine", ["fast", "readable"])
def test_ctrl_c_in_progress_keeps_a_truncated_log_marked_interrupted(engine):
    """A KeyboardInterrupt raised inside the progress callback (a deterministic Ctrl-C)."""
    sc = load_scenario("planar", ["sim.duration=1.0" if engine == "fast" else "sim.duration=0.3"])
    whole, _ = run(sc, engine=engine)
    cb = _Interrupt(at=3)
    log, summary = run(sc, engine=engine, progress=cb)
    t_int = cb.calls[2][0]  # the time reported by the call that raised
    assert log.status == summary["status"] == "interrupted" and summary["complete"] is False
    assert "interrupted" in log.message
    dt = 1.0 / sc.get("sim.control_rate")
    # the fast loop reports the rows done, the readable one the time of the row just done
    assert len(log.t) == round(t_int / dt) + (engine == "readable") < len(whole.t)
    # the rows done are exactly the first rows of the uninterrupted run: a truncation
    for k in ("q", "qd", "x", "x_meas", "tau", "lam", "lam_meas", "theta_d_hat", "dF"):
        assert np.array_equal(whole[k][: len(log.t)], log[k], equal_nan=True), k
    assert np.all(np.isfinite(log["tau"])) and np.all(np.isfinite(log["q"]))
    assert cb.calls[-1][0] == pytest.approx(len(log.t) * dt)  # the final report


def test_ctrl_c_on_the_fast_engine_truncates_at_the_chunk_boundary():
    sc = load_scenario("planar", ["sim.duration=1.0"])
    whole = simulate_fast(build(sc))
    cb = _Interrupt(at=2)
    log = simulate_fast(build(sc), progress=cb, chunk=100)
    assert log.status == "interrupted" and len(log.t) == 200  # two chunks of 100 done
    _bit_equal(whole, log, rows=200)


def test_ctrl_c_after_a_stop_monitor_tripped_stays_interrupted():
    """Ctrl-C wins (exit 130); what a monitor saw before it is a warning, not the status."""
    sc = load_scenario("planar", ["camera.image_size=[1280.0, 300.0]", "sim.duration=8"])
    _, s = run(sc)
    assert s["status"] == "feature_lost" and 5.8 < s["t_end"] < 5.9  # the monitor, uninterrupted
    cb = _Interrupt(at=28)  # ~7 s: after the feature left the image
    log, s = run(sc, progress=cb)
    assert s["status"] == "interrupted" and 6.5 < s["t_end"] < 7.5
    assert [w["monitor"] for w in s["warnings"]] == ["feature_lost"]


def test_ctrl_c_during_the_analysis_keeps_the_whole_log(monkeypatch):
    def interrupted(log, setup):
        raise KeyboardInterrupt

    monkeypatch.setattr(experiment, "lyapunov", interrupted)
    log, s = run(load_scenario("planar", ["sim.duration=0.5"]))
    assert s["status"] == "interrupted" and "analysis" in s["message"]
    assert len(log.t) == 500 and np.all(np.isnan(log["V"]))


# --------------------------------------------------------------------------- faults
def _behind_camera_setup(sc, gap_m):
    """The true camera swapped for one tilted by -80 deg whose lens plane lies ``gap_m`` beyond
    the start along +x (the direction the curve's path moves): the arm reaches it mid-run."""
    su = build(sc)
    cam = dataclasses.replace(
        su.camera,
        tilt_deg=-80.0,
        axis_point=(0.52, 0.2),
        depth=su.camera.focal_length + math.sin(math.radians(80.0)) * gap_m,
    )
    su.camera = cam
    su.sensors.camera = cam
    return su


def test_feature_behind_the_camera_is_the_same_status_on_both_engines():
    sc = load_scenario("curve-robust", ["noise.enabled=false", "sim.duration=1",
                                        "estimates.normal_model=structural"])  # fmt: skip
    a = simulate_fast(_behind_camera_setup(sc, 0.01))
    b = _readable(_behind_camera_setup(sc, 0.01))
    assert a.status == b.status == "feature_lost"
    assert 10 < len(a.t) == len(b.t) < 1000 and a.t[-1] == b.t[-1]  # measured: 55 rows
    assert a.message == b.message and "behind the camera" in a.message
    _close(b, a, rtol=1e-7)  # measured 2e-9 at the last row: the image gain grows as 1/den


@pytest.mark.parametrize(
    "overrides",
    [
        ["gains.K=0.3", "sim.duration=0.2"],  # diverged (|tau| > 1000 N m) at t = 0
        ["camera.image_size=[1280.0, 204.0]", "sim.duration=1.5"],  # feature_lost at 0.70 s
    ],
)
def test_both_engines_give_the_same_status_and_t_end(overrides):
    sc = load_scenario("planar", overrides)
    (la, a), (lb, b) = run(sc, engine="fast"), run(sc, engine="readable")
    assert la.meta["engine"] == "fast" and lb.meta.get("engine") != "fast"
    assert a["status"] == b["status"] != "completed"
    assert a["t_end"] == b["t_end"] and a["samples"] == b["samples"]
    assert a["message"] == b["message"]


def test_start_behind_the_camera_gives_feature_lost_with_no_rows():
    sc = load_scenario("planar", ["sim.duration=0.1", "noise.enabled=false"])
    for sim in (simulate_fast, _readable):
        su = build(sc)
        cam = dataclasses.replace(su.camera, depth=0.5 * su.camera.focal_length)  # Z_c < f
        su.camera = su.sensors.camera = cam
        log = sim(su)
        assert log.status == "feature_lost" and len(log.t) == 0


def test_an_image_path_behind_the_camera_is_feature_lost_before_the_run(monkeypatch):
    """Building the desired path projects the true curve; a point behind the lens is a status."""

    def behind(v, cam):  # what Camera.project raises for a curve point behind the lens
        raise FeatureBehindCamera("point (0, -1) m is behind the camera")

    sc = load_scenario("planar", ["sim.duration=0.1"])  # (validation checks the path too)
    monkeypatch.setattr(experiment, "image_path", behind)
    with pytest.raises(SetupFault) as info:
        build(sc)
    assert info.value.status == "feature_lost"
    assert "before the run" in info.value.message and "behind the camera" in info.value.message
    log, s = not_started(sc, info.value)  # what run() returns for it
    assert s["status"] == "feature_lost" and s["samples"] == 0 and s["complete"] is False
    assert s["message"] == info.value.message and len(log.t) == 0


def test_a_non_finite_rbf_fit_is_status_singular_before_the_run(tmp_path):
    """width**2 underflows: the fit's design is NaN. A run of 0 samples, status singular."""
    over = ["estimates.image_model=rbf", "rbf.width=1e-200", "sim.duration=0.1"]
    log, s = run(load_scenario("curve-robust", over))
    assert s["status"] == "singular" and s["complete"] is False and s["samples"] == 0
    assert "rbf.width" in s["message"] and "before the run" in s["message"]
    rc = main(["run", "curve-robust", *sum((["--set", o] for o in over), []), "--out",
               str(tmp_path), "--quiet", "--no-figures"])  # fmt: skip
    assert rc == 3
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == "singular"
    saved = RunLog.load(tmp_path / "log.npz")
    assert saved.status == "singular" and len(saved.t) == 0 and saved["q"].shape == (0, 2)


def test_an_rbf_jacobian_that_vanishes_is_status_singular_at_t0():
    """width = 1e-9 rad: phi(q0) = 0, so J_hat(q0) = 0 and cannot be inverted."""
    log, s = run(load_scenario("curve-robust", ["estimates.image_model=rbf", "rbf.width=1e-9",
                                                "sim.duration=0.1"]))  # fmt: skip
    assert s["status"] == "singular" and s["samples"] == 0 and s["t_end"] == 0.0
    assert "J_hat" in s["message"]


# --------------------------------------------------------------------------- dls
def test_damped_least_squares_runs_on_both_engines_alike():
    """Issue 9: one law - the compiled loop honours jacobian_inverse = "dls" as the Python loop
    does (it used to refuse it), and the two logs agree."""
    sc = load_scenario("planar", ["controller.jacobian_inverse=dls", "controller.dls_damping=20",
                                  "noise.enabled=false", "sim.duration=0.5"])  # fmt: skip
    su = build(sc)
    assert supported(su) is None
    FastController(su.controller)  # accepted
    fast = simulate_fast(su)
    slow, _ = run(sc, engine="readable")
    exact, _ = run(load_scenario("planar", ["noise.enabled=false", "sim.duration=0.5"]))
    for key in ("q", "tau", "theta_d_hat"):
        np.testing.assert_allclose(fast[key], slow[key], rtol=1e-9, atol=1e-12)
    assert np.max(np.abs(fast["tau"] - exact["tau"])) > 1e-6  # the damping acts
