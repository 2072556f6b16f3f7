"""Ctrl-C and SIGTERM keep the work done (issue 14, "Ctrl-C loses work"), and exit 130.

Subprocess tests wait for a progress line before they send the signal (as
tests/test_monitors.py's Ctrl-C test does), so the signal lands while the work is running.
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import visforce.experiment as experiment
from visforce.cli import main
from visforce.outdir import MANIFEST
from visforce.runlog import RunLog
from visforce.scenario import load_scenario
from visforce.sweep import run_sweep

# the curve of Sec. IV-B, noise-free
CURVE = ["curve", "--set", "noise.enabled=false"]
# a run that lasts: 600 s of a held target at 50 RK4 substeps a period, ~10 s of wall time even
# on the compiled loop (the first progress line comes after 2 s), with a 600 s log's memory
HELD = [
    "planar",
    "--set",
    "noise.enabled=false",
    "--set",
    "task.image_velocity=[0.0, 0.0]",
    "--set",
    "sim.substeps=50",
    "--duration",
    "600",
]


def _start(args: list[str], **extra_env: str) -> subprocess.Popen:
    env = dict(os.environ, PYTHONUNBUFFERED="1", **extra_env)
    return subprocess.Popen(
        [sys.executable, "-m", "visforce.cli", *args],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env, text=True,
    )  # fmt: skip


def _wait_for(p: subprocess.Popen, ok, timeout: float = 60.0) -> list[str]:
    """Read lines until ``ok(line)``; returns the lines read."""
    lines, deadline = [], time.monotonic() + timeout
    for line in p.stdout:
        lines.append(line)
        if ok(line) or time.monotonic() > deadline:
            break
    return lines


def _children(pid: int) -> list[int]:
    out = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        out += [int(c) for c in (task / "children").read_text().split()]
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _csv_rows(path: Path) -> list[dict]:
    with path.open() as fh:
        return list(csv.DictReader(fh))


def test_sigterm_on_run_keeps_the_partial_log(tmp_path):
    p = _start(["run", *HELD, "--out", str(tmp_path), "--no-figures"])
    _wait_for(p, lambda line: line.startswith("planar ["))
    p.send_signal(signal.SIGTERM)
    p.communicate(timeout=60)
    assert p.returncode == 130
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["interrupted"] is True
    assert 0 < len(RunLog.load(tmp_path / "log.npz").t) < 600_000
    assert json.loads((tmp_path / MANIFEST).read_text())["status"] == "interrupted"


def test_a_stopped_run_interrupted_exits_130_not_3(tmp_path):
    """contact_lost trips at 0.02 s, but the loop runs on; Ctrl-C then wins over the status."""
    p = _start(["run", *HELD, "--set", "task.force_mean=-3", "--set", "task.force_amplitude=0",
                "--out", str(tmp_path), "--no-figures"])  # fmt: skip
    _wait_for(p, lambda line: line.startswith("planar ["))
    p.send_signal(signal.SIGINT)
    p.communicate(timeout=60)
    assert p.returncode == 130
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["interrupted"] is True
    assert summary["status"] in ("interrupted", "contact_lost")


def test_an_interrupt_escaping_the_engine_still_leaves_a_summary(tmp_path, monkeypatch):
    """The compiled engine (until it keeps a partial log) lets KeyboardInterrupt through."""

    def interrupted_run(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(experiment, "run", interrupted_run)
    rc = main(["run", "planar", "--out", str(tmp_path), "--quiet"])
    assert rc == 130
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["complete"] is False
    assert load_scenario(tmp_path / "scenario.toml").name == "planar"
    m = json.loads((tmp_path / MANIFEST).read_text())
    assert m["status"] == "interrupted" and set(m["files"]) == {"scenario.toml", "summary.json"}


@pytest.mark.parametrize(
    "workers, sig, batch",
    [(1, signal.SIGINT, "1"), (2, signal.SIGINT, "1"), (2, signal.SIGTERM, "0")],
)
def test_sweep_interrupt_writes_the_rows_done_and_stops_the_workers(tmp_path, workers, sig, batch):
    """Ctrl-C / SIGTERM on a sweep, on the batched compiled path (threads) and on the process
    pool (VISFORCE_SWEEP_BATCH=0): the rows done are written, nothing is left running."""
    p = _start(["sweep", *CURVE, "--duration", "0.3", "--runs", "2000", "--workers", str(workers),
                "--out", str(tmp_path), "--no-figures"], VISFORCE_SWEEP_BATCH=batch)  # fmt: skip
    _wait_for(p, lambda line: line.startswith("sweep [") and not line.split("] ")[1][0] == "0")
    kids = _children(p.pid)
    assert len(kids) >= (workers if batch == "0" and workers > 1 else 0)
    t0 = time.monotonic()
    p.send_signal(sig)
    p.communicate(timeout=30)
    assert time.monotonic() - t0 < 10  # prompt: the pool does not hang
    assert p.returncode == 130
    meta = json.loads((tmp_path / "sweep.json").read_text())
    assert meta["status"] == "interrupted" and meta["runs"] == 2000
    assert meta["path"]["kind"] == ("batch" if batch == "1" else "pool")
    rows = _csv_rows(tmp_path / "sweep.csv")
    assert 0 < meta["runs_done"] == len(rows) < 2000
    assert all(r["status"] == "completed" for r in rows)
    assert [int(r["run"]) for r in rows] == sorted(int(r["run"]) for r in rows)
    time.sleep(0.5)
    assert not [k for k in kids if _alive(k)]  # no worker left running


def test_sweep_streams_its_table_while_it_runs(tmp_path):
    sc = load_scenario("planar", ["sim.duration=0.05"])
    seen = []

    def on_row(row):  # called before the table is (re)written for this row
        f = tmp_path / "sweep.csv"
        seen.append(len(_csv_rows(f)) if f.exists() else 0)
        meta = json.loads((tmp_path / "sweep.json").read_text()) if seen[-1] else None
        if meta:
            assert meta["status"] == "running" and meta["runs_done"] == seen[-1]

    run_sweep(sc, 4, [], tmp_path, progress=False, figures=False, on_row=on_row, stream_s=0.0)
    assert seen == [0, 1, 2, 3]
    assert json.loads((tmp_path / "sweep.json").read_text())["status"] == "completed"


def test_compare_interrupt_stops_the_comparison(tmp_path, monkeypatch):
    real = experiment.run

    def second_is_interrupted(sc, *a, **k):
        if not sc.get("controller.adapt"):  # "fixed"
            raise KeyboardInterrupt
        return real(sc, *a, **k)

    monkeypatch.setattr(experiment, "run", second_is_interrupted)
    rc = main(["compare", "planar", "--duration", "0.05", "--controllers",
               "cheah2010,fixed,exact", "--out", str(tmp_path), "--quiet"])  # fmt: skip
    assert rc == 130
    rows = json.loads((tmp_path / "compare.json").read_text())
    assert [r["status"] for r in rows] == ["completed", "interrupted", "not run"]
    assert (tmp_path / "cheah2010" / "summary.json").is_file()
    assert not (tmp_path / "exact").exists()
    md = (tmp_path / "compare.md").read_text()
    assert "| exact | not run" in md and "| fixed | interrupted" in md


def test_compare_ctrl_c_in_a_subprocess(tmp_path):
    p = _start(["compare", *CURVE, "--duration", "4", "--controllers", "fixed,cheah2010,exact",
                "--out", str(tmp_path), "--no-figures"])  # fmt: skip
    _wait_for(p, lambda line: line.startswith("curve [") or line.startswith("[2/3]"))
    p.send_signal(signal.SIGINT)
    p.communicate(timeout=60)
    assert p.returncode == 130
    rows = json.loads((tmp_path / "compare.json").read_text())
    assert "interrupted" in [r["status"] for r in rows]
    assert rows[-1]["status"] == "not run"
