"""``visforce sweep --scheduler``: a sweep on a Dask cluster (issue 13, item 1).

One 2-worker ``LocalCluster`` (processes, one thread each) serves the module. The table must be
byte-identical to the serial sweep's; a worker that dies loses only its chunk (retried); a chunk
that keeps failing becomes error rows; Ctrl-C keeps the rows done and cancels the rest; a bad
``--scheduler`` is refused (exit 2) before any run.
"""

from __future__ import annotations

import contextlib
import functools
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import cloudpickle
import pytest

import visforce.sweep_dask as sd
from visforce.cli import main
from visforce.scenario import load_scenario
from visforce.sweep import _failed, _one, run_sweep
from visforce.sweepplan import parse_vary

# the test's runners are defined here: send them to the workers by value
cloudpickle.register_pickle_by_value(sys.modules[__name__])

ARGS = ["--runs", "6", "--duration", "0.3", "--vary", "gains.alpha=uniform(0.2,4.2)"]
VARY = [parse_vary("gains.alpha=uniform(0.2,4.2)")]


def _base():
    return load_scenario("planar", ["sim.duration=0.3"])


@pytest.fixture(scope="module")
def client():
    with sd.connect("local", 2) as c:
        yield c


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    assert main(["sweep", "planar", *ARGS, "--workers", "1", "--out", str(out), "--quiet"]) == 0
    return out


def _jobs(runs=6):
    from visforce.sweepplan import plan  # noqa: PLC0415

    base = _base()
    return [(base.values, it) for it in plan(base, runs, VARY)]


def test_dask_table_is_byte_identical_to_serial(client, serial, tmp_path):
    rows = run_sweep(_base(), 6, VARY, tmp_path, progress=False, scheduler=client)
    assert [r["run"] for r in rows] == list(range(6))
    for name in ("sweep.csv", "sweep.parquet"):
        assert (tmp_path / name).read_bytes() == (serial / name).read_bytes(), name
    assert json.loads((tmp_path / "sweep.json").read_text())["status"] == "completed"


def test_cli_scheduler_local_starts_and_closes_a_local_cluster(serial, tmp_path):
    argv = ["sweep", "planar", *ARGS, "--workers", "2", "--scheduler", "local"]
    assert main([*argv, "--out", str(tmp_path), "--quiet", "--no-figures"]) == 0
    assert (tmp_path / "sweep.csv").read_bytes() == (serial / "sweep.csv").read_bytes()


@pytest.mark.parametrize(
    "addr", ["foo", "tcp://host", "http://127.0.0.1:8786", "tcp://127.0.0.1:99999", "tcp://:1"]
)
def test_a_malformed_scheduler_is_refused_before_any_run(addr, tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["sweep", "planar", *ARGS, "--scheduler", addr, "--out", str(out)]) == 2
    assert "--scheduler" in capsys.readouterr().err
    assert not out.exists()


def test_an_unreachable_scheduler_is_refused_quickly(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(sd, "CONNECT_TIMEOUT_S", 1.0)
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = tmp_path / "o"
    t0 = time.perf_counter()
    rc = main(
        ["sweep", "planar", *ARGS, "--scheduler", f"tcp://127.0.0.1:{port}", "--out", str(out)]
    )
    assert rc == 2 and time.perf_counter() - t0 < 8.0
    err = capsys.readouterr().err
    assert "--scheduler" in err and "cannot reach" in err
    assert not out.exists()


def _dies_once(marker: str, chunk: list) -> list:
    """Kill the worker process the first time any chunk runs; then run normally."""
    if not os.path.exists(marker):
        Path(marker).touch()
        os._exit(1)
    return sd.run_chunk(_one, chunk)


def _always_fails(log: str, chunk: list) -> list:
    with open(log, "a") as fh:
        fh.write(f"{chunk[0][1]['run']}\n")
    raise RuntimeError("boom")


def test_a_chunk_whose_worker_dies_is_retried(client, serial, tmp_path):
    marker = str(tmp_path / "died")
    got: dict[int, dict] = {}
    sd.run_dask(_jobs(), client, lambda r: got.setdefault(r["run"], r),
                functools.partial(_dies_once, marker), _failed)  # fmt: skip
    assert os.path.exists(marker)  # a worker did die
    assert sorted(got) == list(range(6))
    assert all(r["status"] == "completed" for r in got.values())
    want = [_one(j) for j in _jobs()]
    assert [repr(got[i]) for i in range(6)] == [repr(w) for w in want]
    client.wait_for_workers(2, timeout=30)  # the nanny restarted it, for the next tests


def test_a_chunk_that_keeps_failing_gives_error_rows(client, tmp_path):
    log = tmp_path / "attempts"
    got = []
    sd.run_dask(_jobs(2), client, got.append, functools.partial(_always_fails, str(log)), _failed)
    assert sorted(r["run"] for r in got) == [0, 1]
    assert {r["status"] for r in got} == {"error: RuntimeError"}
    assert all(
        r["message"] == "on the Dask cluster: boom" and r["image_error_rms_px"] is None for r in got
    )
    attempts = log.read_text().split()
    assert sorted(set(attempts)) == ["0", "1"]  # 2 runs on 2 threads: 2 chunks of 1 run
    assert len(attempts) == 2 * (1 + sd.RETRIES)


def test_ctrl_c_writes_the_rows_done_and_cancels_the_rest(client, tmp_path):
    seen = []

    def on_row(row):
        seen.append(row["run"])
        if len(seen) == 3:
            raise KeyboardInterrupt

    base = _base()
    with pytest.raises(KeyboardInterrupt):
        run_sweep(base, 60, VARY, tmp_path, progress=False, figures=False, on_row=on_row,
                  scheduler=client)  # fmt: skip
    meta = json.loads((tmp_path / "sweep.json").read_text())
    assert meta["status"] == "interrupted" and meta["runs"] == 60
    assert meta["runs_done"] == 3 and meta["status_counts"] == {"completed": 3}
    deadline = time.monotonic() + 10
    while any(client.processing().values()) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(client.processing().values())  # nothing left running on the cluster


def test_chunks_cover_every_job_in_order():
    jobs = list(range(1000))
    chunks = sd.chunked(jobs, 2)
    assert [j for c in chunks for j in c] == jobs and len(chunks) == 16
    assert sd.chunked([1, 2], 4) == [[1], [2]]
    assert sd.check_scheduler("tcp://10.0.0.5:8786") is None
    assert sd.check_scheduler("tcp://[::1]:8786") is None
    assert sd.check_scheduler("local") is None


def _descendants(pid: int) -> list[int]:
    out, todo = [], [pid]
    while todo:
        for task in Path(f"/proc/{todo.pop()}/task").glob("*"):
            with contextlib.suppress(OSError):
                kids = [int(c) for c in (task / "children").read_text().split()]
                out += kids
                todo += kids
    return out


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


def test_ctrl_c_on_the_terminal_exits_130_and_closes_the_local_cluster(tmp_path):
    """SIGINT to the whole process group, as Ctrl-C sends it: only visforce handles it."""
    p = subprocess.Popen(
        [sys.executable, "-m", "visforce.cli", "sweep", "planar", "--runs", "800", "--workers",
         "2", "--scheduler", "local", "--out", str(tmp_path), "--no-figures"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True,
        env=dict(os.environ, PYTHONUNBUFFERED="1"),
    )  # fmt: skip
    for line in p.stdout:  # the first progress line with runs done
        if line.startswith("sweep [") and not line.split("] ")[1].startswith("0/"):
            break
    kids = _descendants(p.pid)
    assert len(kids) >= 2  # the Dask worker processes
    os.killpg(p.pid, signal.SIGINT)
    rest, _ = p.communicate(timeout=30)
    assert p.returncode == 130, rest
    assert "Traceback" not in rest  # the workers ignored it; visforce closed them
    meta = json.loads((tmp_path / "sweep.json").read_text())
    assert meta["status"] == "interrupted" and 0 < meta["runs_done"] < 800
    time.sleep(0.5)
    assert not [k for k in kids if _alive(k)]  # no worker left running
