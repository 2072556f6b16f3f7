"""The columns of a spatial run's log and the memory they take: one home for both.

:func:`visforce.spatial.run.run_spatial` allocates its log from :func:`log_columns`, and the
loader refuses a spatial scenario whose log would not fit the memory budget
(:func:`check_log_memory`, called by :func:`visforce.spatial.checks.check_world`): the same
budget as a planar run's (:func:`visforce.log_budget.max_log_bytes`, 4 GiB unless
``VISFORCE_MAX_LOG_BYTES`` says otherwise) and the same count of analysis copies.
"""

from __future__ import annotations

import math

from visforce.log_budget import ANALYSIS_COPIES, _fmt_bytes, max_log_bytes
from visforce.scenario_input import ScenarioError

#: columns added after the loop (reference, Lyapunov terms), floats per sample by kind
_SCALARS_AFTER = ("t", "lam_d", "V", "V_rhs", "V_rhs36")


def log_columns(n: int, kappa: int, P: int, p_f: int, p_ki: int, p_md: int,
                p_d: int) -> dict[str, tuple[int, ...]]:  # fmt: skip
    """The per-sample shape of every column the run loop records.

    Parameters
    ----------
    n : int, joints;  kappa : int, image features (2 per marker per camera)
    P : int, markers on the tool (the tip first)
    p_f, p_ki, p_md, p_d : int, lengths of theta_f, theta_ki, theta_md, theta_d

    Returns
    -------
    dict
        Column name -> shape of one sample (``()`` for a scalar).
    """
    return {
        "q": (n,), "qd": (n,), "tau": (n,), "x": (kappa,), "xdot": (kappa,),
        "x_meas": (kappa,), "xdot_meas": (kappa,), "lam": (), "lam_meas": (), "r": (3,),
        "markers_w": (P, 3), "chain": (n + 3, 3), "s": (n,), "qr_dot": (n,), "R_angle": (),
        "dF": (), "sbar_Rd": (), "constraint": (), "theta_f_hat": (p_f,),
        "theta_ki_hat": (p_ki,), "theta_md_hat": (p_md,), "theta_d_hat": (p_d,),
    }  # fmt: skip


def row_floats(columns: dict[str, tuple[int, ...]], kappa: int) -> int:
    """Floats per sample of the whole log: the loop's ``columns`` plus the reference
    (``x_d``, ``xdot_d``, ``xddot_d``: kappa each) and the scalars added after the loop."""
    loop = sum(math.prod(shape) for shape in columns.values())
    return loop + 3 * kappa + len(_SCALARS_AFTER)


def check_log_memory(samples: int, per_row: int, rate: float) -> None:
    """Refuse a run whose log and its analysis copies would not fit the memory budget.

    Parameters
    ----------
    samples : int, control samples of the run
    per_row : int, floats per sample (:func:`row_floats`)
    rate : float, Hz, the control rate (to state the longest duration allowed)

    Raises
    ------
    ScenarioError
        On ``sim.duration``, stating the estimate, the budget and the longest duration allowed.
    """
    need = samples * per_row * 8 * ANALYSIS_COPIES
    budget = max_log_bytes()
    if need > budget:
        longest = math.floor(budget / (per_row * 8 * ANALYSIS_COPIES)) / rate
        raise ScenarioError(
            "sim.duration",
            f"{samples:.4g} samples at {rate:g} Hz: the log ({per_row} floats a sample) and "
            f"its analysis copies need about {_fmt_bytes(need)}, over the "
            f"{_fmt_bytes(budget)} budget (VISFORCE_MAX_LOG_BYTES); at most {longest:.4g} s",
        )
