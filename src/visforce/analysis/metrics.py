"""Figures of merit and the Lyapunov function of eq. (40) (analysis: it may read the truth).

All errors use the simulator's true image position and true contact force (SPEC section 1):
image figures over the last half of the run, force figures over t >= 1 s, lambda_min over
t >= 0.1 s; the convergence and contact-validity figures over the whole run. Nothing here
raises, overflows or warns on a diverged run's huge or non-finite samples: every summary value
is finite or None.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from visforce.analysis.convergence import negative_stretches, safe_rms, settling
from visforce.analysis.monitors import contact_lost_mask
from visforce.core import surface as _surface
from visforce.core.jit import jit
from visforce.estimators.kinematics import StructuralImageJacobian

if TYPE_CHECKING:
    from visforce.runlog import RunLog
    from visforce.world import Setup

Array = NDArray[np.float64]

FORCE_WINDOW_START = 1.0  # s
LAMBDA_WINDOW_START = 0.1  # s

#: the summary keys every results table (sweep rows, compare rows) carries, in column order;
#: a summary without one (a run that never started) gives None
TABLE_METRICS = (
    "t_end",
    "image_error_rms_px",
    "image_error_max_px",
    "force_error_rms_N",
    "force_error_max_N",
    "lambda_min_N",
    "constraint_violation_max_m",
    "torque_max_Nm",
    "R_angle_max_deg",
    "lambda_max_N",
    "lambda_negative_fraction",
    "lambda_negative_longest_s",
    "image_settling_time_s",
    "image_overshoot_px",
    "image_within_band_fraction",
    "image_error_final_px",
    "force_settling_time_s",
    "force_overshoot_N",
    "force_within_band_fraction",
    "force_error_final_N",
)


#: the contact figures of :func:`contact_metrics`, in the order of the plant comparison's table
CONTACT_METRICS = (
    "penetration_max_m",
    "penetration_late_max_m",
    "slip_distance_m",
    "stick_fraction",
    "contact_lost_fraction",
)

#: m/s: an in-contact sample whose |slip speed| is below this sticks (:func:`contact_metrics`)
STICK_SPEED = 1e-3


@jit
def _normals_along(kind, par, R, out):
    """``out[k] = d(R[k])``, the surface's unit normal at each point (N, 2)."""
    for k in range(R.shape[0]):
        _surface.surface_normal(kind, par, R[k], out[k])


def slip_speed(arm: Any, surface: Any, Q: Array, Qd: Array, tip_radius: float = 0.0) -> Array:
    """The tangential speed of the tool's contact point over the true surface : (N,) m/s.

    ``v_s = t . J_m(q) qd - rho (qd_1 + ... + qd_n)`` with ``t = (-d_y, d_x)`` (the unit
    normal d at the tool point h(q), turned +90 degrees: the contact's tangential direction, as
    the MuJoCo plant's tangential force) and ``rho`` the radius of the tip sphere (0 for the
    rigid plant's point tool): the velocity of the tool's material point at the contact,
    ``h - rho d``, along t (the sphere turns with the last link at ``sum qd``). Coulomb friction
    acts against this speed; without contact it is only a tangential speed.

    Parameters
    ----------
    arm : PlanarArm (the true arm), surface : Surface (the true surface)
    Q, Qd : (N, n) rad, rad/s
    tip_radius : float, m
    """
    Q = np.asarray(Q, dtype=float)
    Qd = np.asarray(Qd, dtype=float)
    phi = np.cumsum(Q, axis=1)  # absolute link angles
    w = np.cumsum(Qd, axis=1)  # their rates
    L = np.asarray(arm.link_lengths, dtype=float)
    c, s = np.cos(phi) * L, np.sin(phi) * L
    R = np.ascontiguousarray(np.stack([c.sum(axis=1), s.sum(axis=1)], axis=1))  # h(q)
    d = np.empty_like(R)
    _normals_along(surface.kind, surface.params, R, d)
    vx, vy = -np.sum(s * w, axis=1), np.sum(c * w, axis=1)  # J_m(q) qd
    return -d[:, 1] * vx + d[:, 0] * vy - tip_radius * w[:, -1]


def contact_metrics(log: RunLog, setup: Setup) -> dict[str, float | None]:
    """Penetration, slip and lost contact of a planar run, from the truth (both plants).

    Keys
    ----
    penetration_max_m : m, the deepest the tool point went below the true surface,
        ``max(0, -psi_dist)`` over the run (``psi_dist = Psi / |grad Psi|``, first order: exact
        for a plane). The MuJoCo contact's depth (on planar-mujoco its largest is the start-up
        transient of the first ms); the rigid plant's constraint drift.
    penetration_late_max_m : m, the same over t >= 0.1 s (the window of lambda_min_N)
    slip_distance_m : m, the distance the tool's contact point slid over the surface while in
        contact: ``sum |v_s| dt`` over the samples with the true lambda > 0, ``v_s`` of
        :func:`slip_speed` (the MuJoCo plant's tip radius, 0 for the rigid plant). On this task
        the tool is meant to slide: compare it with another plant's run of the same scenario.
    stick_fraction : the fraction of the in-contact samples with ``|v_s| <`` :data:`STICK_SPEED`
        (Coulomb friction's sticking; None without contact)
    contact_lost_fraction : the fraction of the samples at t >= 0.1 s whose contact the
        ``contact_lost`` monitor's test counts as lost
        (:func:`visforce.analysis.monitors.contact_lost_mask`: lambda below
        ``monitors.contact_lambda_min``, at or below it on the one-sided MuJoCo plant), however
        short (the monitor itself needs ``contact_lost_time`` in a row)

    Every value is None for a run without samples.
    """
    t = log.t
    if len(t) == 0:
        return {k: None for k in CONTACT_METRICS}
    plant = setup.plant
    lam = np.asarray(log["lam"], dtype=float)
    with np.errstate(all="ignore"):
        v = slip_speed(plant.arm, plant.surface, log["q"], log["qd"],
                       float(getattr(plant, "tip_radius", 0.0)))  # fmt: skip
        touching = lam > 0.0
        speed = np.abs(v[touching])
        lw = t >= LAMBDA_WINDOW_START
        lost = contact_lost_mask(lam, setup)[lw]
        depth = -np.asarray(log["psi_dist"], dtype=float)
        out = {
            "penetration_max_m": max(0.0, float(np.max(depth))),
            "penetration_late_max_m": max(0.0, float(np.max(depth[lw]))) if lw.any() else None,
            "slip_distance_m": float(np.sum(speed) * setup.dt),
            "stick_fraction": float(np.mean(speed < STICK_SPEED)) if speed.size else None,
            "contact_lost_fraction": float(np.mean(lost)) if lost.size else None,
        }
    return {k: _json_value(x) for k, x in out.items()}


def _max(a: Array) -> float:
    return float(np.max(a)) if a.size else float("nan")


def lyapunov(log: RunLog, setup: Setup) -> tuple[Array, Array]:
    """V of eq. (40) and the right-hand side of eq. (46) at every logged sample.

    ``V = 1/2 s^T M s + alpha dx^T K dx + 1/2 sum_j dtheta_j^T L_j^{-1} dtheta_j + 1/2 beta dF^2``
    and ``RHS = -s^T (B + J_m^T B_t J_m) s - dx_dot^T K dx_dot - alpha^2 dx^T K dx
    - (Y_ki dtheta_ki)^T K (Y_ki dtheta_ki) - beta gamma dF^2``, with the true x, xdot and the
    true parameters (dtheta = true - estimate). NaN when a true vector does not exist.

    Returns
    -------
    V : (N,)
    rhs : (N,) 1/s units of V

    Huge or non-finite samples (a diverged run) give inf or NaN entries, never a warning.
    """
    with np.errstate(all="ignore"):
        return _lyapunov(log, setup)


def _lyapunov(log: RunLog, setup: Setup) -> tuple[Array, Array]:
    from visforce.control.cheah2010 import Cheah2010Controller  # noqa: PLC0415

    N = len(log.t)
    if not isinstance(setup.controller, Cheah2010Controller):  # V is the paper's law's
        return np.full(N, np.nan), np.full(N, np.nan)
    g = setup.controller.gains
    tr = setup.truth
    plant = setup.plant
    arm = plant.arm
    kin = setup.controller.image_model
    if N == 0:
        return np.zeros(0), np.zeros(0)
    parts = [
        (tr.theta_d, log["theta_d_hat"], g.L_d),
        (tr.theta_f, log["theta_f_hat"], g.L_f),
        (tr.theta_ki, log["theta_ki_hat"], g.L_ki),
        (tr.theta_md, log["theta_md_hat"], g.L_md),
    ]
    if any(not np.all(np.isfinite(p[0])) for p in parts):
        nan = np.full(N, np.nan)
        return nan, nan.copy()
    K = g.K
    dx = log["x"] - log["x_d"]
    dxd = log["xdot"] - log["xdot_d"]
    V = g.alpha * np.einsum("ki,ij,kj->k", dx, K, dx) + 0.5 * g.beta * log["dF"] ** 2
    for true, hat, L in parts:
        d = true[None, :] - hat
        V += 0.5 * np.einsum("ki,ij,kj->k", d, np.linalg.inv(L), d)
    rhs = (
        -np.einsum("ki,ij,kj->k", dxd, K, dxd)
        - g.alpha**2 * np.einsum("ki,ij,kj->k", dx, K, dx)
        - g.beta * g.gamma * log["dF"] ** 2
    )
    dth_ki = tr.theta_ki[None, :] - log["theta_ki_hat"]
    Q, Qd, S = log["q"], log["qd"], log["s"]
    M = arm.mass_matrices(Q)
    Jm = arm.jacobians(Q)
    F = arm.joint_friction_matrix[None] + np.einsum(
        "kai,ab,kbj->kij", Jm, plant.contact_friction, Jm
    )
    V += 0.5 * np.einsum("ki,kij,kj->k", S, M, S)
    rhs -= np.einsum("ki,kij,kj->k", S, F, S)
    if isinstance(kin, StructuralImageJacobian):
        # Y_ki(q, qd) dtheta = J_hat(q; dtheta) qd, row by row (vectorised over samples)
        n = arm.n
        phi = np.cumsum(Q, axis=1)
        w = np.cumsum(Qd, axis=1)
        y = np.column_stack(
            [
                np.sum(-np.sin(phi) * w * dth_ki[:, :n], axis=1),
                np.sum(np.cos(phi) * w * dth_ki[:, n:], axis=1),
            ]
        )
    else:
        y = np.array([kin.Y(q, qd) @ d for q, qd, d in zip(Q, Qd, dth_ki, strict=True)])
    rhs -= np.einsum("ki,ij,kj->k", y, K, y)
    return V, rhs


def lyapunov_check(t: Array, V: Array, rhs: Array) -> dict[str, float]:
    """Compare the numerical rate of V with eq. (46).

    ``Vdot_k = (V_{k+1} - V_k) / dt`` is compared with the trapezoidal mean of RHS over the step.

    Returns
    -------
    dict with ``ratio`` (= integral |Vdot - RHS| / integral |RHS|), ``increases`` (steps where V
    grew by more than round-off: 1e-12 relative to V), ``steps``.
    """
    if len(t) < 2 or not np.all(np.isfinite(V)):
        return {"ratio": float("nan"), "increases": -1, "steps": 0}
    with np.errstate(all="ignore"):  # a diverged run: inf / NaN ratio (None in the summary)
        dt = np.diff(t)
        vdot = np.diff(V) / dt
        r = 0.5 * (rhs[1:] + rhs[:-1])
        ratio = float(np.sum(np.abs(vdot - r) * dt) / np.sum(np.abs(r) * dt))
        tol = 1e-12 * np.abs(V[:-1]) + 1e-300
        increases = int(np.sum(np.diff(V) > tol))
    return {"ratio": ratio, "increases": increases, "steps": int(len(dt))}


def summarize(log: RunLog, setup: Setup) -> dict[str, Any]:
    """The run's figures (all from the truth), as plain JSON-ready values.

    Every float is finite or None (NaN, inf and a missing figure are None), whatever the run did.
    ``e_x = |x - x_d|`` (px, the true image position) and ``e_F = |lambda - lambda_d|`` (N, the
    true contact force) at each control sample.

    Keys
    ----
    scenario, status, message : str
    t_end : s, the last logged sample; duration : s, the scheduled duration; samples : int
    image_error_rms_px, image_error_max_px : px, e_x over the last half of the scheduled duration
    image_error_final_px : px, e_x at the last sample
    force_error_rms_N, force_error_max_N : N, lambda - lambda_d over t >= 1 s
    lambda_min_N, lambda_max_N : N, the true lambda over t >= 0.1 s
    lambda_negative_fraction : the fraction of all samples (whole run) with the true lambda < 0
        (the two-sided surface pulls; see the ``surface_pulls`` monitor)
    lambda_negative_longest_s : s, the longest unbroken stretch of lambda < 0 (0 when none)
    lambda_negative_stretches : int, how many such stretches
    image_settling_time_s : s, the first sample time after which e_x stays within
        ``analysis.image_band_px`` to the end of the (logged) run, as python-control's
        ``step_info``; 0 if always inside, None if the last sample is outside or the run did not
        complete (a run stopped early says nothing of the rest of the schedule)
    image_overshoot_px : px, the largest e_x from the first sample inside the band on (how far
        the error leaves the band again once it has reached it; <= the band if it never leaves);
        None if it never enters
    image_within_band_fraction : the fraction of samples with e_x <= the band
    force_settling_time_s, force_overshoot_N, force_error_final_N, force_within_band_fraction :
        the same for e_F against ``analysis.force_band_N`` (N); force_error_final_N is e_F at the
        last sample (the sample at t = 0 has lambda = 0 by design, so e_F starts outside)
    image_band_px, force_band_N : the bands used (px, N)
    constraint_violation_max_m : m, max |psi_dist|; torque_max_Nm : N m, max |tau|
    R_angle_max_deg : deg, max |angle of R|
    lyapunov_ratio, lyapunov_increases : :func:`lyapunov_check` (where V was computed)
    noise_seed : int; noise_enabled : bool
    """
    with np.errstate(all="ignore"):
        out = _summarize(log, setup)
    return {k: _json_value(v) for k, v in out.items()}


def _json_value(v: Any) -> Any:
    if isinstance(v, np.bool_):
        return bool(v)
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, float | np.floating):
        return float(v) if math.isfinite(float(v)) else None
    return v


def _summarize(log: RunLog, setup: Setup) -> dict[str, Any]:
    t = log.t
    n = len(t)
    duration = setup.duration
    out: dict[str, Any] = {
        "scenario": setup.scenario.name,
        "status": log.status,
        "message": log.message,
        "t_end": float(t[-1]) if n else 0.0,
        "duration": duration,
        "samples": int(n),
    }
    e_img = np.hypot(*(log["x"] - log["x_d"]).T) if n else np.zeros(0)
    half = t >= 0.5 * duration
    out["image_error_rms_px"] = safe_rms(e_img[half])
    out["image_error_max_px"] = _max(e_img[half])
    out["image_error_final_px"] = float(e_img[-1]) if n else float("nan")
    e_f = log["lam"] - log["lam_d"]
    abs_ef = np.abs(e_f)  # once: the window's max and the settling figures read it
    fw = t >= FORCE_WINDOW_START
    out["force_error_rms_N"] = safe_rms(e_f[fw])
    out["force_error_max_N"] = _max(abs_ef[fw])
    lam = log["lam"]
    late = lam[t >= LAMBDA_WINDOW_START]
    out["lambda_min_N"] = float(np.min(late)) if late.size else float("nan")
    out["lambda_max_N"] = float(np.max(late)) if late.size else float("nan")
    neg = negative_stretches(lam, setup.dt)
    out["lambda_negative_fraction"] = neg["fraction"]
    out["lambda_negative_longest_s"] = neg["longest"]
    out["lambda_negative_stretches"] = neg["stretches"]
    bands = setup.scenario.values["analysis"]
    img = settling(t, e_img, bands["image_band_px"])
    out["image_settling_time_s"] = img["settling_time"]
    out["image_overshoot_px"] = img["overshoot"]
    out["image_within_band_fraction"] = img["within_band_fraction"]
    frc = settling(t, abs_ef, bands["force_band_N"])
    out["force_settling_time_s"] = frc["settling_time"]
    out["force_overshoot_N"] = frc["overshoot"]
    out["force_error_final_N"] = frc["final"]
    out["force_within_band_fraction"] = frc["within_band_fraction"]
    if log.status != "completed":  # "stays within the band to the end" needs the whole run
        for key in ("image_settling_time_s", "force_settling_time_s"):
            out[key] = None
    out["image_band_px"] = bands["image_band_px"]
    out["force_band_N"] = bands["force_band_N"]
    out["constraint_violation_max_m"] = (
        float(np.max(np.abs(log["psi_dist"]))) if n else float("nan")
    )
    out["torque_max_Nm"] = float(np.max(np.abs(log["tau"]))) if n else float("nan")
    out["R_angle_max_deg"] = (
        float(np.degrees(np.max(np.abs(log["R_angle"])))) if n else float("nan")
    )
    if "V" in log:
        chk = lyapunov_check(t, log["V"], log["V_rhs"])
        out["lyapunov_ratio"] = chk["ratio"]
        out["lyapunov_increases"] = chk["increases"]
    out["noise_seed"] = int(setup.scenario.get("sim.seed"))
    out["noise_enabled"] = bool(setup.scenario.get("noise.enabled"))
    return out
