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
