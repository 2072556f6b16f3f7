"""Run monitors: every named status provoked by a scenario, stopped runs keep a partial log."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from visforce.cli import main
from visforce.experiment import run
from visforce.runlog import RunLog
from visforce.scenario import load_scenario

# (scenario, overrides, expected status, stop time range [s]) - each provoked physically
CASES = [
    # the gain K x 1000: the first torque is beyond the 1000 N m bound
    ("planar", ["gains.K=0.3", "sim.duration=1"], "diverged", (0.0, 0.01)),
    # a desired force that pulls: lambda < 0 for 20 ms
    ("planar", ["task.force_mean=-3", "task.force_amplitude=0", "sim.duration=1"],
     "contact_lost", (0.015, 0.05)),
    # the arm stretched to the edge of its workspace: J_m_hat loses rank
    ("planar", ["sim.duration=30", "monitors.unreachable=off", "noise.enabled=false",
                "monitors.singular_task_min=0.05"], "singular", (25.0, 27.0)),
    # a smaller sensor: the feature leaves the image at y = 300 px
    ("planar", ["camera.image_size=[1280.0, 300.0]"], "feature_lost", (5.8, 5.9)),
    # the path leaves the workspace at ~24 s (SPEC 6): detected before the run
    ("planar", ["sim.duration=30"], "unreachable", (24.2, 24.4)),
    # the paper's curve flips R from ~0.07 s (SPEC 7)
    ("curve", ["noise.enabled=false", "monitors.rotation_singular=stop", "sim.duration=0.5"],
     "rotation_singular", (0.05, 0.08)),
]  # fmt: skip


@pytest.mark.parametrize("name, overrides, status, window", CASES, ids=[c[2] for c in CASES])
def test_each_status_is_provoked_and_reported(name, overrides, status, window, tmp_path):
    rc = main(["run", name, *sum((["--set", o] for o in overrides), []), "--out", str(tmp_path),
               "--quiet", "--no-figures"])  # fmt: skip
    assert rc == 3  # stopped: not 0 (completed), not 2 (refused)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == status
    assert summary["complete"] is False
    assert window[0] <= summary["t_end"] <= window[1], summary["message"]
    assert "t = " in summary["message"]  # when, and (after it) why
    log = RunLog.load(tmp_path / "log.npz")
    assert log.status == status
    assert len(log.t) == summary["samples"] and log.t[-1] == pytest.approx(summary["t_end"])


def test_paper_scenarios_still_complete_and_warn():
    _, s = run(load_scenario("planar"))
    assert s["status"] == "completed" and s["warnings"] == []
    _, s = run(load_scenario("curve", ["noise.enabled=false", "sim.duration=0.5"]))
    assert s["status"] == "completed"
    (w,) = s["warnings"]
    assert w["monitor"] == "rotation_singular" and 0.05 < w["t"] < 0.08


def test_the_loop_stops_on_non_finite_state_and_keeps_the_partial_log():
    # an image gain 3e6 times the paper's: the state overflows within a few samples; with every
    # bound-based monitor off, only the loop's own non-finite check can stop it
    off = ["monitors.diverged=off", "monitors.surface_pulls=off", "monitors.contact_lost=off",
           "monitors.singular=off", "monitors.feature_lost=off"]  # fmt: skip
    for engine in ("readable", "fast"):
        log, s = run(load_scenario("planar", ["gains.K=1e3", "noise.enabled=false", *off]),
                     engine=engine)  # fmt: skip
        assert s["status"] == "diverged" and "non-finite" in s["message"], s["message"]
        assert 0 < s["t_end"] < 0.1
        assert np.all(np.isfinite(log["q"])) and np.all(np.isfinite(log["tau"][:-1]))


def test_warn_mode_lets_the_run_complete():
    _, s = run(load_scenario("planar", ["camera.image_size=[1280.0, 300.0]",
                                        "monitors.feature_lost=warn"]))  # fmt: skip
    assert s["status"] == "completed"
    assert [w["monitor"] for w in s["warnings"]] == ["feature_lost"]


def _visforce() -> list[str]:
    return [sys.executable, "-m", "visforce.cli"]


def test_sigkill_leaves_no_corrupt_or_half_written_file(tmp_path):
    """Kill runs at many moments; every output that exists is complete and nothing else is."""
    for i, delay in enumerate(np.linspace(0.3, 2.5, 8)):
        out = tmp_path / str(i)
        p = subprocess.Popen(
            [*_visforce(), "run", "planar", "--duration", "2", "--out", str(out), "--quiet"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )  # fmt: skip
        time.sleep(delay)
        p.send_signal(signal.SIGKILL)
        p.wait()
        names = sorted(os.listdir(out)) if out.exists() else []
        # no stray temporary: the only dot files are the folder's manifest and lock (outdir.py)
        assert all(not n.startswith(".") or n in (".visforce.json", ".visforce.lock")
                   for n in names), names  # fmt: skip
        if "summary.json" in names:
            json.loads((out / "summary.json").read_text())
        if "log.npz" in names:
            assert len(RunLog.load(out / "log.npz").t) == 2000
        if "scenario.toml" in names:
            load_scenario(out / "scenario.toml")
        figs = out / "figures"
        for f in figs.iterdir() if figs.exists() else []:
            assert not f.name.startswith(".") and f.read_bytes()[:4] == b"\x89PNG"


def test_ctrl_c_saves_the_partial_log_marked_interrupted(tmp_path):
    """SIGINT during a run (600 s of a held target at 50 substeps: ~10 s of wall time) -> exit
    130, partial outputs."""
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    p = subprocess.Popen(
        [*_visforce(), "run", "planar", "--set", "noise.enabled=false", "--set",
         "task.image_velocity=[0.0, 0.0]", "--set", "sim.substeps=50", "--duration", "600",
         "--out", str(tmp_path),
         "--no-figures"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env, text=True,
    )  # fmt: skip
    # wait until the loop reports progress (it does after ~2 s of simulating), then interrupt
    deadline = time.monotonic() + 120
    for line in p.stdout:
        if line.startswith("planar [") or time.monotonic() > deadline:
            break
    p.send_signal(signal.SIGINT)
    p.communicate(timeout=60)
    assert p.returncode == 130
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["complete"] is False
    log = RunLog.load(Path(tmp_path) / "log.npz")
    assert 0 < len(log.t) < 600_000 and np.all(np.isfinite(log["tau"]))
