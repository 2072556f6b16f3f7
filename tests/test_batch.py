"""The batched compiled path of a sweep (visforce.fast.batch): the same rows as the current path,
each run's reduced log bit-identical to its single-run log, the setup shared by the rows that
differ only in their seed, Ctrl-C, the fallback for baselines (the monitors' compiled pass:
``tests/test_batch_monitors.py``)."""

from __future__ import annotations

import json
import threading

import numpy as np
import pytest

from visforce import experiment
from visforce.analysis import monitors
from visforce.analysis.metrics import summarize
from visforce.experiment import build
from visforce.fast import batch, loop, simulate_fast
from visforce.scenario import load_scenario
from visforce.sweep import _failed, _one, parse_grid, parse_vary, plan, run_sweep

#: varied keys that give every kind of row: completed, refused (gamma < 0), diverged, contact
#: lost and surface pulls (a small or negative force), unreachable (a fast path), a baseline
VARIES = [
    "gains.alpha=uniform(0.2, 2.0)",
    "gains.gamma=normal(15, 20)",
    "task.force_mean=uniform(-3, 20)",
    "gains.K=uniform(1e-5, 3e-2)",
    "task.image_velocity=choice([0.0, 20.0], [0.0, 400.0])",
    "controller.kind=choice('cheah2010', 'cheah2010', 'cheah2010', 'arimoto')",
]


@pytest.fixture(scope="module")
def base():
    return load_scenario("planar").with_overrides({"sim.duration": 1.5})


def _setup(seed=3, **over):
    sc = load_scenario("planar").with_overrides({"sim.duration": 1.0, "sim.seed": seed, **over})
    return build(sc)


def test_reduced_log_is_the_single_run_log_bit_for_bit():
    """Runs through one thread's reused buffers (two different seeds, then the first again):
    every kept column equals simulate_fast's, bit for bit, and only the kept ones are there."""
    buffers = {}
    for seed in (3, 4, 3):
        p = loop.prepare(_setup(seed), chunk=700, columns=batch.KEPT, buffers=buffers)
        assert loop.advance(p)
        log = loop.finish(p, _setup(seed))
        ref = simulate_fast(_setup(seed))
        assert set(log.keys()) == {"t", "x_d", "xdot_d", "lam_d", *batch.KEPT}
        for key in log.keys():
            assert np.array_equal(log[key], ref[key]), key
        assert (log.status, log.message) == (ref.status, ref.message)
    assert len(buffers) == 1  # reused, not reallocated


def test_monitors_and_summary_read_only_the_kept_columns():
    """A stopping run (surface pulls): apply + summarize on the reduced log equal the full's
    (a column they read and the batch dropped would be a KeyError)."""
    full = simulate_fast(_setup(5, **{"task.force_mean": -2.0}))
    reduced = type(full)({k: v for k, v in full.data.items()
                          if k in {"t", "x_d", "xdot_d", "lam_d", *batch.KEPT}},
                         status=full.status, message=full.message)  # fmt: skip
    setup = _setup(5, **{"task.force_mean": -2.0})
    w_full, w_red = monitors.apply(full, setup), monitors.apply(reduced, setup)
    assert full.status == reduced.status != "completed"
    assert w_full == w_red
    assert summarize(full, setup) == summarize(reduced, setup)


def test_rows_equal_the_current_path_for_a_sample(base):
    """One thread's cache through rows whose values all differ (a miss at every row)."""
    items = plan(base, 24, [parse_vary(v) for v in VARIES])
    paths = set()
    cache = batch.RowCache()
    for it in items:
        row, how = batch.row(base.values, it, _failed, cache)
        paths.add(how)
        assert row == _one((base.values, it))
    assert paths == {batch.BATCH, batch.FALLBACK}


def test_rows_that_differ_only_in_their_seed_share_one_setup(base, monkeypatch):
    """A grid (refused, completed, contact-lost, setup-fault points) with 3 runs a point
    through one RowCache: each point is validated and built once, every row equals _one's."""
    base = base.with_overrides({"sim.duration": 0.4})
    grids = [parse_grid("task.force_mean=[-3.0, 15.0]"), parse_grid("gains.gamma=[-1.0, 15.0]"),
             parse_grid("rbf.width=[1e-200, 0.3]")]  # fmt: skip
    base = base.with_overrides({"estimates.image_model": "rbf"})  # 1e-200: its fit fails
    items = plan(base, 3, [], grids)
    want = [_one((base.values, it)) for it in items]
    builds, validations = [], []
    real_build, real_with = experiment.build, type(base).with_overrides
    monkeypatch.setattr(experiment, "build", lambda sc: builds.append(1) or real_build(sc))
    monkeypatch.setattr(type(base), "with_overrides",
                        lambda self, o: validations.append(1) or real_with(self, o))  # fmt: skip
    cache = batch.RowCache()
    got = [batch.row(base.values, it, _failed, cache)[0] for it in items]
    assert got == want
    assert len(validations) == 8 and len(builds) == 4  # 8 points, 4 of them refused
    assert {r["status"] for r in got} == {"refused", "completed", "contact_lost", "singular"}
    assert len({r["seed"] for r in got}) == len(got)


def test_a_cached_setup_reruns_as_a_fresh_build(base):
    """Seeds 3, 4, 3 through one cache, then another base: the summaries are a fresh build's."""
    cache = batch.RowCache()
    other = base.with_overrides({"gains.alpha": 0.5})
    for sc in (*(base.with_overrides({"sim.seed": s}) for s in (3, 4, 3)), other):
        got, how = batch.summary_of(sc, cache)
        assert how == batch.BATCH and got == batch.summary_of(sc)[0]
        full = experiment.run(sc, lyapunov_terms=False)[1]
        assert got == {k: full[k] for k in got}  # each key as run gives it


def test_sweep_table_row_for_row_identical(base, tmp_path):
    """run_sweep, 50 runs: the batch path (2 threads) and the current one (serial) give the same
    rows, value for value; sweep.json says which path ran."""
    varies = [parse_vary(v) for v in VARIES]
    kw = {"progress": False, "figures": False}
    new = run_sweep(base, 50, varies, tmp_path / "new", workers=2, batch=True, **kw)
    old = run_sweep(base, 50, varies, tmp_path / "old", workers=1, batch=False, **kw)
    assert new == old
    assert len({r["status"] for r in new}) >= 5
    path = json.loads((tmp_path / "new" / "sweep.json").read_text())["path"]
    assert path["kind"] == "batch" and path["workers"] == 2
    assert path["rows_batch"] + path["rows_run"] == 50 and path["rows_run"] > 0
    assert json.loads((tmp_path / "old" / "sweep.json").read_text())["path"]["kind"] == "serial"
    csv_new, csv_old = ((tmp_path / d / "sweep.csv").read_text() for d in ("new", "old"))
    assert csv_new == csv_old


def test_batch_rows_in_processes_are_the_same(base, tmp_path, monkeypatch):
    """The batch rows in 2 processes (the default) and in 2 threads
    (VISFORCE_SWEEP_BATCH_WORKERS=threads): the same table."""
    varies = [parse_vary(v) for v in VARIES[:3]]
    kw = {"progress": False, "figures": False, "workers": 2, "batch": True}
    monkeypatch.setenv("VISFORCE_SWEEP_BATCH_WORKERS", "threads")
    threads = run_sweep(base, 12, varies, tmp_path / "t", **kw)
    assert json.loads((tmp_path / "t" / "sweep.json").read_text())["path"]["workers_are"] == (
        "threads"
    )
    monkeypatch.delenv("VISFORCE_SWEEP_BATCH_WORKERS")
    procs = run_sweep(base, 12, varies, tmp_path / "p", **kw)
    assert procs == threads
    path = json.loads((tmp_path / "p" / "sweep.json").read_text())["path"]
    assert path["workers_are"] == "processes" and path["rows_batch"] == 12

    def stop_at_3(row):
        if len(seen) == 2:
            raise KeyboardInterrupt
        seen.append(row["run"])

    seen: list = []
    with pytest.raises(KeyboardInterrupt):  # Ctrl-C: the rows done are written, interrupted
        run_sweep(base, 40, varies, tmp_path / "c", on_row=stop_at_3, **kw)
    meta = json.loads((tmp_path / "c" / "sweep.json").read_text())
    assert meta["status"] == "interrupted" and meta["runs_done"] == 3


def test_baseline_scenario_runs_the_current_path(tmp_path):
    sc = load_scenario("planar").with_overrides(
        {"sim.duration": 0.2, "controller.kind": "naive-image"}
    )
    assert "paper's law only" in batch.applies(sc)
    assert batch.applies(load_scenario("planar")) is None
    run_sweep(sc, 2, [], tmp_path, progress=False, figures=False, batch=True)
    path = json.loads((tmp_path / "sweep.json").read_text())["path"]
    assert path["kind"] == "serial" and "paper's law only" in path["why"]


def test_ctrl_c_keeps_the_rows_done_and_leaves_no_thread(base):
    items = plan(base, 40, [])
    got = []

    def handle(row, how):
        got.append(row["run"])
        if len(got) == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        batch.run_rows([(base.values, it) for it in items], 2, handle, _failed)
    assert len(got) == 3
    assert not [t for t in threading.enumerate() if t.name.startswith("visforce-batch")]


def test_stop_flag_ends_a_run_between_chunks():
    setup = _setup(3)
    summary, how = batch.summary_of(setup.scenario, stop=lambda: True)
    assert summary is None and how == batch.BATCH


def test_loop_python_equals_compiled():
    """The kernel's pure-Python version (what NUMBA_DISABLE_JIT=1 runs) over 40 samples."""
    py = getattr(loop._loop, "py_func", loop._loop)  # NUMBA_DISABLE_JIT=1: already Python
    logs = []
    for fn in (loop._loop, py):
        p = loop.prepare(_setup(7), duration=0.04, columns=batch.KEPT)
        fn(0, p.N, *p.args)
        assert int(p.kst[0]) == p.N and int(p.kst[1]) == 0
        logs.append(loop.finish(p, _setup(7)))
    for key in logs[0].keys():
        np.testing.assert_allclose(logs[1][key], logs[0][key], rtol=1e-12, atol=1e-12)
