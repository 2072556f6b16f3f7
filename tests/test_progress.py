"""Progress of long commands: the step in progress is printed, and the bar does not double up."""

from __future__ import annotations

import time

from visforce import cli_support as cs


def test_phase_prints_the_current_step_once_it_has_taken_a_while(capsys):
    with cs.Phase("planar", delay=0.05) as phase:
        phase.set("writing log.npz (600000 samples)")
        time.sleep(0.2)
    err = capsys.readouterr().err
    assert "planar: writing log.npz (600000 samples)" in err and "elapsed" in err


def test_phase_is_silent_for_quick_steps_and_while_told_so(capsys):
    with cs.Phase("planar", delay=0.5) as phase:
        phase.set("simulating")
    assert capsys.readouterr().err == ""
    with cs.Phase("planar", delay=0.05) as phase:
        phase.quiet = lambda: True
        time.sleep(0.2)
    assert capsys.readouterr().err == ""
    with cs.Phase("planar", delay=0.05, enabled=False):
        time.sleep(0.2)
    assert capsys.readouterr().err == ""


def test_eta_is_the_rate_since_the_first_report(capsys, monkeypatch):
    """A 60 s compile before the first report (0.25 of 10 simulated s) must not inflate the ETA:
    1 s of wall time per simulated second after it leaves 8.75 s for the last 8.75 s."""
    bar = cs.Progress("planar")
    bar.start = 0.0
    clock = [60.0, 61.0]
    monkeypatch.setattr(cs.time, "perf_counter", lambda: clock.pop(0) if len(clock) > 1 else 61.0)
    bar(0.25, 10.0)
    bar.last = 0.0  # no minimum gap between the two lines
    bar(1.25, 10.0)
    lines = [ln.strip("\r") for ln in capsys.readouterr().err.replace("\r", "\n").split("\n")]
    lines = [ln for ln in lines if ln]
    assert lines[0].endswith("eta ?")
    assert lines[1].endswith("elapsed  61.0 s  eta  8.8 s")
    assert bar.eta(62.0, 1.25, 10.0) == 8.75 * 2.0  # stalled for 1 s: half the rate
