"""The run's length and its log's memory, checked before any run.

- :func:`log_bytes_estimate`: the memory a planar run's log and its analysis copies would take
  (:func:`log_row_floats`: the floats per sample, by column);
- :func:`check_duration` refuses a run shorter than one control period or one whose estimate is
  over the budget (:func:`max_log_bytes`: :data:`DEFAULT_MAX_LOG_BYTES`, or the environment
  variable ``VISFORCE_MAX_LOG_BYTES``). A spatial run's log is sized by
  :mod:`visforce.spatial.logcols`, against the same budget.

Split from :mod:`visforce.task_checks` (the task's checks) by concept.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from typing import Any

import numpy as np

from visforce.scenario_input import ScenarioError, show

#: Default budget for the log's estimated memory, bytes (4 GiB).
DEFAULT_MAX_LOG_BYTES = 4 * 2**30
#: The environment variable that overrides the budget (a number of bytes).
MAX_LOG_BYTES_ENV = "VISFORCE_MAX_LOG_BYTES"
#: The log is copied about this many times by the analysis (truncation, metrics, saving).
ANALYSIS_COPIES = 3


# --------------------------------------------------------------------------- log memory
def _rbf_units(v: Mapping[str, Any]) -> int:
    return int(np.prod([int(c) for c in v["rbf"]["counts"]]))


def log_row_floats(values: Mapping[str, Any]) -> dict[str, int]:
    """Floats per logged row, by column (the simulator's ``cols`` plus the analysis columns).

    Parameters
    ----------
    values : mapping, a validated scenario's nested values

    Returns
    -------
    dict
        Column name -> number of float64 entries per control sample.
    """
    from visforce.scenario_schema import theta_d_size  # noqa: PLC0415

    n = len(values["robot"]["link_lengths"])
    est = values["estimates"]
    units = _rbf_units(values) if "rbf" in (est["image_model"], est["normal_model"]) else 0
    ki = {"structural": 2 * n, "rbf": 2 * n * units, "camera": 0}[est["image_model"]]
    md = {"structural": 2 * n, "rbf": n * units}[est["normal_model"]]
    scalars = ("t", "lam", "lam_meas", "lam_d", "dF", "R_angle", "psi_dist", "V", "V_rhs")
    cols = {k: 1 for k in scalars}
    cols.update({k: n for k in ("q", "qd", "tau", "s")})
    cols.update({k: 2 for k in ("x", "x_meas", "xdot", "xdot_meas", "x_d", "xdot_d")})
    cols.update({"theta_d_hat": theta_d_size(values), "theta_f_hat": n, "theta_md_hat": md})
    cols.update({"theta_ki_hat": ki, "theta_ki_norm": 1, "theta_md_norm": 1})
    return cols


def log_rows(values: Mapping[str, Any]) -> int:
    """Control samples of the run, ``round(duration / dt)`` with ``dt = 1 / control_rate``
    (as the simulator counts them), capped at 10^30 for durations beyond any memory."""
    rows = values["sim"]["duration"] / (1.0 / values["sim"]["control_rate"])
    if not math.isfinite(rows) or rows > 1e30:
        return 10**30
    return int(round(rows))


def log_bytes_estimate(values: Mapping[str, Any]) -> int:
    """Estimated memory of a run's log and its analysis copies, bytes.

    ``rows x 8 bytes x (floats per row) x ANALYSIS_COPIES``, with the floats per row of
    :func:`log_row_floats` (the RBF models' weight vectors included).

    Parameters
    ----------
    values : mapping, a scenario's nested values (their fields already checked)

    Returns
    -------
    int, bytes
    """
    per_row = 8 * sum(log_row_floats(values).values())
    return log_rows(values) * per_row * ANALYSIS_COPIES


def max_log_bytes() -> int:
    """The log memory budget, bytes: ``VISFORCE_MAX_LOG_BYTES`` when set, else 4 GiB.

    Raises
    ------
    ScenarioError
        On key ``sim.duration`` when the variable is not a positive number.
    """
    text = os.environ.get(MAX_LOG_BYTES_ENV)
    if text is None or not text.strip():
        return DEFAULT_MAX_LOG_BYTES
    try:
        budget = float(text)
    except ValueError:
        budget = float("nan")
    if not (math.isfinite(budget) and budget > 0):
        raise ScenarioError(
            "sim.duration",
            f"the environment variable {MAX_LOG_BYTES_ENV} must be a positive number of bytes, "
            f"got {show(text)}",
        )
    return int(budget)


def _fmt_bytes(b: float) -> str:
    for unit, size in (("PiB", 2**50), ("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20)):
        if b >= size:
            return f"{b / size:.3g} {unit}"
    return f"{b / 1024:.3g} KiB"


def check_duration(values: Mapping[str, Any]) -> None:
    """Refuse a run with no control sample, or whose log would not fit the memory budget.

    Raises
    ------
    ScenarioError
        On key ``sim.duration``, stating the control period or the estimated memory, the budget
        and the longest duration the budget allows at this rate.
    """
    duration = values["sim"]["duration"]
    rate = values["sim"]["control_rate"]
    dt = 1.0 / rate
    rows = log_rows(values)
    if rows < 1:
        raise ScenarioError(
            "sim.duration",
            f"{duration:g} s is shorter than one control period ({dt:g} s at "
            f"sim.control_rate = {rate:g} Hz): the run would have no sample",
        )
    need = log_bytes_estimate(values)
    budget = max_log_bytes()
    if need > budget:
        per_row = need / rows
        longest = math.floor(budget / per_row) * dt
        raise ScenarioError(
            "sim.duration",
            f"{duration:g} s at {rate:g} Hz is {rows:.4g} samples: its log and analysis copies "
            f"need about {_fmt_bytes(need)}, over the {_fmt_bytes(budget)} budget "
            f"({MAX_LOG_BYTES_ENV}); at this rate at most {longest:.4g} s",
        )
