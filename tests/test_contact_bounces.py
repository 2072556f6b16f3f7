"""The ``contact_bounces`` monitor: on the one-sided MuJoCo plant, the tip off the surface
(lambda <= contact_lambda_min) for ``contact_bounces_time`` in total, however short each stretch;
inert on the rigid plant; the spatial summary's warning of the same test."""

from __future__ import annotations

import types
from itertools import groupby

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from visforce.analysis import monitors
from visforce.analysis.convergence import stretch_lengths
from visforce.experiment import build, run
from visforce.runlog import RunLog
from visforce.scenario import load_scenario
from visforce.spatial.contact import contact_bounces_warning

OTHERS = ("diverged", "contact_lost", "surface_pulls", "singular", "feature_lost",
          "rotation_singular")  # fmt: skip
ONLY_BOUNCES = [f"monitors.{m}=off" for m in OTHERS]


def _need(setup, seconds):
    return max(1, int(np.ceil(seconds / setup.dt - 1e-9)))


def _log(setup, lam):
    lam = np.asarray(lam, dtype=float)
    return RunLog({"t": np.arange(lam.size) * setup.dt, "lam": lam})


@pytest.fixture(scope="module")
def mujoco_setup():
    """contact_lost and surface_pulls on beside contact_bounces (the others read more columns)."""
    on = ("contact_lost", "surface_pulls")
    sets = [s for s in ONLY_BOUNCES if not s.startswith(tuple(f"monitors.{m}=" for m in on))]
    return build(load_scenario("planar-mujoco", ["sim.duration=0.1", *sets]))


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.sampled_from([0.0, 0.5, 2.0, 10.0]), min_size=1, max_size=80),
    st.sampled_from([0.0, 0.001, 0.004, 0.02]),
    st.sampled_from([0.0, 1.0]),
)
def test_trips_where_the_total_time_off_the_surface_is_reached(lam, limit, lam_min):
    """On a hand-made lambda, against a plain loop over the definition."""
    sets = [*ONLY_BOUNCES, "sim.duration=0.1", f"monitors.contact_bounces_time={limit}",
            f"monitors.contact_lambda_min={lam_min}"]  # fmt: skip
    setup = build(load_scenario("planar-mujoco", sets))
    need, count, expected = _need(setup, limit), 0, None
    for k, x in enumerate(lam):
        count += x <= lam_min
        if count >= need:
            expected = k
            break
    got = monitors.trips(_log(setup, lam), setup).get("contact_bounces")
    assert (got[0] if got else None) == expected


def test_bouncing_trips_contact_bounces_where_contact_lost_stays_silent(mujoco_setup):
    """Stretches of 3 samples off the surface, none of which lasts contact_lost_time."""
    lam = np.tile([5.0, 0.0, 0.0, 0.0, 5.0], 20)
    found = monitors.trips(_log(mujoco_setup, lam), mujoco_setup)
    assert "contact_lost" not in found and "surface_pulls" not in found
    # 20 samples off the surface: after 6 periods of 3, the 2nd of the 7th period (index 32)
    assert found["contact_bounces"][0] == 6 * 5 + 2
    assert "in 7 stretch(es)" in found["contact_bounces"][1]


def test_inert_on_the_rigid_plant():
    """The rigid plant reads lambda < 0 where a tip would leave: surface_pulls covers it."""
    sets = [s for s in ONLY_BOUNCES if s != "monitors.surface_pulls=off"]
    setup = build(load_scenario("planar", ["sim.duration=0.1", *sets]))
    found = monitors.trips(_log(setup, np.tile([5.0, 0.0, -1.0, 0.0], 25)), setup)
    assert "contact_bounces" not in found and "surface_pulls" in found


def test_a_sustained_loss_is_contact_lost_at_the_tie():
    """One unbroken stretch trips both at the same sample; contact_lost is reported."""
    sets = ["sim.duration=0.1", "monitors.contact_bounces=stop",
            *(f"monitors.{m}=off" for m in OTHERS if m != "contact_lost")]  # fmt: skip
    setup = build(load_scenario("planar-mujoco", sets))
    log = _log(setup, np.r_[np.full(10, 5.0), np.zeros(40)])
    found = monitors.trips(log, setup)
    assert found["contact_lost"][0] == found["contact_bounces"][0] == 10 + 19
    warnings = monitors.apply(log, setup)
    assert log.status == "contact_lost" and len(log.t) == 30
    assert [w["monitor"] for w in warnings] == ["contact_bounces"]


def test_a_sliding_tip_with_friction_warns_and_the_default_run_does_not():
    """planar-mujoco with Coulomb friction 0.3 leaves the surface on ~a quarter of the samples
    from ~1.6 s, each time for a few ms; without friction it stays on (lambda = 0 at t = 0 only)."""
    _, s = run(load_scenario("planar-mujoco", ["plant.friction=0.3", "sim.duration=2.5"]))
    assert s["status"] == "completed"
    bounces = [w for w in s["warnings"] if w["monitor"] == "contact_bounces"]
    assert len(bounces) == 1 and 1.6 <= bounces[0]["t"] <= 2.5
    assert "contact_lost" not in [w["monitor"] for w in s["warnings"]]
    _, s0 = run(load_scenario("planar-mujoco", ["sim.duration=2.5"]))
    assert "contact_bounces" not in [w["monitor"] for w in s0["warnings"]]


def test_the_spatial_warning_is_the_same_test():
    world = types.SimpleNamespace(values={"plant": {"kind": "mujoco"}}, dt=1e-3)
    t = np.arange(400) * 1e-3
    lam = np.where((np.arange(400) % 10) < 2, 0.0, 4.0)  # 2 of every 10 samples off
    w = contact_bounces_warning({"t": t, "lam": lam}, world)
    # 20 samples off after 0.1 s (t = 0.100, 0.101, 0.110, ...): the 20th at t = 0.191
    assert w is not None and w["t"] == pytest.approx(0.191) and "10 stretch(es)" in w["message"]
    rigid = types.SimpleNamespace(values={"plant": {"kind": "rigid"}}, dt=1e-3)
    assert contact_bounces_warning({"t": t, "lam": lam}, rigid) is None


@settings(max_examples=100, deadline=None)
@given(st.lists(st.booleans(), max_size=40))
def test_stretch_lengths_are_the_runs_of_true(mask):
    want = [len(list(g)) for v, g in groupby(mask) if v]
    assert stretch_lengths(np.array(mask, dtype=bool)).tolist() == want
