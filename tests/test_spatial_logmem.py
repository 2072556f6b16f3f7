"""The spatial log's memory bound: the loader refuses a run whose log would not fit, and the
estimate it uses counts exactly the columns the run records."""

from __future__ import annotations

import math

import numpy as np
import pytest

from visforce.log_budget import ANALYSIS_COPIES, MAX_LOG_BYTES_ENV
from visforce.scenario import ScenarioError, load_scenario
from visforce.spatial.logcols import row_floats
from visforce.spatial.run import run_spatial


def test_the_estimate_counts_every_logged_float(monkeypatch):
    """row_floats of the columns equals the floats per sample of the log the run returns."""
    sc = load_scenario("panda-table", ["sim.duration=0.005"])  # 5 samples: no truth vector of 5
    log, _ = run_spatial(sc, lyapunov_terms=True)
    per_sample = sum(
        math.prod(np.asarray(a).shape[1:]) for k, a in log.data.items()
        if np.ndim(a) >= 1 and np.shape(a)[0] == len(log.t)
    )  # fmt: skip
    from visforce.spatial import logcols

    seen = {}
    real = logcols.check_log_memory

    def spy(samples, per_row, rate):
        seen["per_row"] = per_row
        return real(samples, per_row, rate)

    monkeypatch.setattr("visforce.spatial.run.check_log_memory", spy)
    run_spatial(sc, lyapunov_terms=False)
    assert seen["per_row"] == per_sample
    assert row_floats({"a": (2, 3), "b": ()}, kappa=4) == 7 + 12 + 5


def test_a_log_over_the_budget_is_refused_at_load(monkeypatch):
    sc = load_scenario("panda-table", ["sim.duration=1"])  # fits the default budget
    assert sc.get("sim.duration") == 1.0
    monkeypatch.setenv(MAX_LOG_BYTES_ENV, str(50 * 2**20))  # 50 MiB
    with pytest.raises(ScenarioError) as exc:
        load_scenario("panda-table", ["sim.duration=100"])
    msg = str(exc.value)
    assert exc.value.key == "sim.duration"
    assert "budget" in msg and "at most" in msg
    longest = float(msg.rsplit("at most ", 1)[1].split(" s")[0])
    per_row = 50 * 2**20 / (ANALYSIS_COPIES * 8) / (longest * 1000.0)
    assert 200 < per_row < 2000  # a Panda's row is a few hundred floats
    load_scenario("panda-table", [f"sim.duration={0.9 * longest:.3f}"])  # just under: loads
