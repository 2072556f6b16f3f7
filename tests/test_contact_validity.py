"""Contact validity: the ``surface_pulls`` status (the true lambda < 0 for a cumulative time) and
the lambda < 0 figures of the summary; each case one that must trip and one that must not."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from visforce.analysis import monitors
from visforce.cli import main
from visforce.experiment import build, run
from visforce.runlog import RunLog
from visforce.scenario import SCHEMA, ScenarioError, load_scenario

# a plane tilted under the paper's straight path: lambda chatters around 0 (issue 12)
TILTED = ["surface.gamma_s=0.3", "surface.c=-0.5797"]
if "task.path_check" in SCHEMA:  # the pre-run path check would refuse the tilted plane
    TILTED = [*TILTED, "task.path_check=warn"]
# a force reference that dips below zero (2 + 5 sin(2 t) N) from ~1.7 s
DIPPING = ["task.force_mean=2", "task.force_amplitude=5"]
OTHERS = ("diverged", "contact_lost", "singular", "feature_lost", "rotation_singular")
ONLY_SURFACE_PULLS = [f"monitors.{m}=off" for m in OTHERS]


def _need(setup, seconds):
    return max(1, int(np.ceil(seconds / setup.dt - 1e-9)))


# --------------------------------------------------------------------------- the monitor alone
@settings(max_examples=100, deadline=None)
@given(
    st.lists(st.sampled_from([-1.0, 2.0, 10.0]), min_size=1, max_size=80),
    st.sampled_from([0.0, 0.001, 0.003, 0.02]),
)
def test_trips_at_the_sample_where_the_total_negative_time_is_reached(lam, limit):
    """The monitor on a hand-made lambda against a plain loop over the definition."""
    setup = build(load_scenario("planar", [*ONLY_SURFACE_PULLS, "sim.duration=0.1",
                                           f"monitors.surface_pulls_time={limit}"]))  # fmt: skip
    lam = np.array(lam)
    log = RunLog({"t": np.arange(lam.size) * setup.dt, "lam": lam})
    need, count, expected = _need(setup, limit), 0, None
    for k, x in enumerate(lam):
        count += x < 0
        if count >= need:
            expected = k
            break
    got = monitors.trips(log, setup).get("surface_pulls")
    assert (got[0] if got else None) == expected


def test_chattering_trips_surface_pulls_where_contact_lost_stays_silent():
    """Short stretches (the longest 3 samples), none of which lasts contact_lost_time."""
    both = [o for o in ONLY_SURFACE_PULLS if "contact_lost" not in o]  # contact_lost on too
    setup = build(load_scenario("planar", ["sim.duration=0.1", *both]))
    lam = np.tile([5.0, -1.0, -1.0, -1.0, 5.0], 20)  # 60 % negative, never 20 ms in a row
    log = RunLog({"t": np.arange(lam.size) * setup.dt, "lam": lam})
    found = monitors.trips(log, setup)
    assert "contact_lost" not in found
    # 20 negative samples: after 6 periods of 3, the 2nd of the 7th period (index 32)
    assert found["surface_pulls"][0] == 6 * 5 + 2
    assert "in 7 stretch(es)" in found["surface_pulls"][1]


def test_bad_keys_are_refused_naming_the_key():
    cases = [
        ("monitors.surface_pulls=maybe", "monitors.surface_pulls"),
        ("monitors.surface_pulls_time=-0.01", "monitors.surface_pulls_time"),
    ]
    for text, key in cases:
        with pytest.raises(ScenarioError) as exc:
            load_scenario("planar", [text])
        assert exc.value.key == key


# --------------------------------------------------------------------------- provoked runs
def test_tilted_plane_stops_with_surface_pulls_exit_3(tmp_path):
    args = ["run", "planar", *sum((["--set", o] for o in TILTED), []), "--set", "sim.duration=1",
            "--out", str(tmp_path / "o"), "--quiet", "--no-figures"]  # fmt: skip
    assert main(args) == 3
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["status"] == "surface_pulls" and s["complete"] is False
    log = RunLog.load(tmp_path / "o" / "log.npz")
    # it stopped on the sample at which lambda < 0 has lasted 20 ms in all, in several stretches
    neg = log["lam"] < 0
    assert neg[-1] and neg.sum() == 20
    assert 0 < s["lambda_negative_longest_s"] < 0.02  # contact_lost could not have caught it
    assert s["lambda_negative_fraction"] == pytest.approx(20 / len(log.t))


def test_tilted_plane_in_warn_mode_completes_and_reports_the_pulls():
    """The issue's case: lambda < 0 on ~9 % of samples, never 20 ms in a row."""
    _, s = run(load_scenario("planar", [*TILTED, "monitors.surface_pulls=warn"]))
    assert s["status"] == "completed"
    assert "surface_pulls" in [w["monitor"] for w in s["warnings"]]
    assert s["lambda_min_N"] < -20
    assert 0.05 < s["lambda_negative_fraction"] < 0.2
    assert s["lambda_negative_longest_s"] < 0.02 and s["lambda_negative_stretches"] > 100


def test_force_reference_below_zero_stops_with_surface_pulls():
    log, s = run(load_scenario("planar", [*DIPPING, "sim.duration=2.5"]))
    assert s["status"] == "surface_pulls"
    assert 1.6 < s["t_end"] < 2.0  # lambda_d = 2 + 5 sin(2 t) < 0 from t = 1.78 s
    assert np.count_nonzero(log["lam"] < 0) == 20


def test_sustained_pull_is_contact_lost_and_surface_pulls_only_warns():
    """One unbroken stretch trips both at the same sample: contact_lost takes precedence."""
    pull = ["task.force_mean=-3", "task.force_amplitude=0", "sim.duration=0.2"]
    _, s = run(load_scenario("planar", pull))
    assert s["status"] == "contact_lost" and s["t_end"] == pytest.approx(0.02)
    assert [w["monitor"] for w in s["warnings"]] == ["surface_pulls"]
    _, s2 = run(load_scenario("planar", [*pull, "monitors.contact_lost=off"]))
    assert s2["status"] == "surface_pulls" and s2["t_end"] == pytest.approx(0.02)


def test_surface_pulls_time_zero_stops_at_the_first_negative_sample():
    off = ["monitors.surface_pulls=off", "monitors.contact_lost=off"]
    free, _ = run(load_scenario("planar", [*DIPPING, "sim.duration=2.5", *off]))
    first = int(np.flatnonzero(free["lam"] < 0)[0])
    log, s = run(load_scenario("planar", [*DIPPING, "sim.duration=2.5",
                                          "monitors.surface_pulls_time=0"]))  # fmt: skip
    assert s["status"] == "surface_pulls" and len(log.t) == first + 1


@pytest.mark.parametrize(
    "overrides",
    [[*TILTED, "sim.duration=0.4"], [*DIPPING, "task.force_frequency=6", "sim.duration=1"]],
    ids=["tilted-plane", "dipping-force"],
)
def test_stop_sample_is_the_same_on_both_engines(overrides):
    logs = {e: run(load_scenario("planar", overrides), engine=e) for e in ("fast", "readable")}
    (lf, sf), (lr, sr) = logs["fast"], logs["readable"]
    assert sf["status"] == sr["status"] == "surface_pulls"
    assert len(lf.t) == len(lr.t) and sf["t_end"] == sr["t_end"]
    np.testing.assert_allclose(lf["lam"], lr["lam"], rtol=1e-8, atol=1e-8)


@pytest.mark.skipif("task.path_check" not in SCHEMA, reason="the path check is not in yet")
def test_issue_12_acceptance_tilted_plane_with_path_check_warn(tmp_path):
    args = ["run", "planar", "--set", "surface.gamma_s=0.3", "--set", "surface.c=-0.5797",
            "--set", "task.path_check=warn", "--out", str(tmp_path / "o"), "--quiet",
            "--no-figures"]  # fmt: skip
    assert main(args) == 3
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["status"] == "surface_pulls"


# --------------------------------------------------------------------------- must not trip
@pytest.mark.parametrize(
    "name, overrides",
    [
        ("planar", []),
        ("planar", ["noise.enabled=false"]),
        ("curve-robust", []),
        # the tilted plane with a path that follows it: the same surface, no pull
        ("planar", ["surface.gamma_s=0.3", "surface.c=-0.5797", "task.image_path=surface"]),
    ],
    ids=["planar-noisy", "planar-noise-free", "curve-robust", "tilted-plane-on-path"],
)
def test_the_papers_runs_never_pull(name, overrides):
    _, s = run(load_scenario(name, overrides))
    assert s["status"] == "completed"
    assert "surface_pulls" not in [w["monitor"] for w in s["warnings"]]
    assert s["lambda_negative_fraction"] == 0.0 and s["lambda_negative_longest_s"] == 0.0
    assert s["lambda_min_N"] > 4.0  # README: 9.38 (noisy planar), 4.84 N (curve-robust)
