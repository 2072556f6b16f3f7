"""Long runs on the default (compiled) engine: progress while it runs, Ctrl-C keeps the work.

The memory and time of a 600 s run are measured by ``benchmarks/bench_long_run.py``, not here.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np

from visforce.runlog import RunLog

# 60 s of planar on the compiled loop takes ~50 ms; 500 RK4 substeps a period (the same
# physics, finer integration) make it take a few seconds, so that the ~2 s progress threshold
# passes mid-run. The path at 5 px/s stays in the workspace for the whole minute.
SLOW = ["--set", "sim.substeps=500", "--set", "task.image_velocity=[0.0, 5.0]"]


def test_sigint_on_the_default_engine_keeps_a_partial_log_and_exits_130(tmp_path):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    p = subprocess.Popen(
        [sys.executable, "-m", "visforce.cli", "run", "planar", "--duration", "60", *SLOW,
         "--out", str(tmp_path), "--no-figures"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env, text=True,
    )  # fmt: skip
    deadline = time.monotonic() + 120
    seen = []
    for line in p.stderr:  # the compiled loop reports between chunks once ~2 s have passed
        seen.append(line)
        if line.startswith("planar [") or time.monotonic() > deadline:
            break
    assert seen and seen[-1].startswith("planar ["), seen
    p.send_signal(signal.SIGINT)
    p.communicate(timeout=60)
    assert p.returncode == 130
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["complete"] is False
    assert "interrupted" in summary["message"]
    log = RunLog.load(tmp_path / "log.npz")
    assert log.status == "interrupted" and log.meta["engine"] == "fast"
    assert 0 < len(log.t) < 60000 and len(log.t) == summary["samples"]
    assert np.all(np.isfinite(log["tau"])) and np.all(np.isfinite(log["q"]))
    assert np.all(np.diff(log.t) > 0)
