"""One simulated run of a spatial scenario: the law on a URDF arm against the Pinocchio plant.

:func:`run_spatial` builds the world (:func:`visforce.spatial.world.build_world`), the belief
(:class:`~visforce.spatial.belief.SpatialBelief`, from the scenario's ``estimates`` only) and the
controller (:class:`~visforce.spatial.controller.SpatialController`), then runs the loop of
SPEC section 1 at the control rate::

    lam_k   = lambda(q_k, qd_k, tau_{k-1})          the true force (the sensor's one-sample lag)
    meas_k  = sensors(q_k, qd_k, lam_k)             noise, image-velocity mode
    tau_k   = law(meas_k, reference(t_k))
    (q, qd)_{k+1} = RK4 of the constrained plant under the held tau_k

``tau_{-1}`` is 0 (``controller.tau_init = "zero"``: lambda_0 is the force of the unpowered arm
resting on the surface) or the belief's gravity estimate ``g_hat(q_0)`` (``"gravity"``).
The analysis (:func:`lyapunov_spatial`, :func:`summarize_spatial`) uses the truth; the
controller never does. The controller variants (``controller.kind``) are in
:mod:`visforce.spatial.variants`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from visforce.camera import FeatureBehindCamera
from visforce.runlog import RunLog
from visforce.spatial.contact import (
    contact_bounces_warning,
    contact_lost_warning,
    contact_metrics,
)
from visforce.spatial.logcols import check_log_memory, log_columns, row_floats
from visforce.spatial.variants import build_controller

Array = NDArray[np.float64]

#: |qd| beyond this (rad/s) ends a run as diverged
QD_MAX = 50.0


def run_spatial(
    scenario: Any,
    progress: Callable[[float, float], None] | None = None,
    lyapunov_terms: bool = True,
) -> tuple[RunLog, dict[str, Any]]:
    """Simulate a spatial scenario.

    Parameters
    ----------
    scenario : Scenario
        A validated spatial scenario (``robot.urdf`` set).
    progress : callable(t, duration), optional
        Called every 0.1 s of simulated time and at the end.
    lyapunov_terms : bool
        Compute V and the right-hand side of (46) (``V``, ``V_rhs``; NaN where a true parameter
        vector does not exist).

    Returns
    -------
    (RunLog, summary dict)
        A Ctrl-C ends the loop early: the log holds the samples so far, status
        ``"interrupted"``.
    """
    from visforce.spatial.world import build_world  # noqa: PLC0415 (pinocchio)

    v = scenario.values
    t_wall = time.perf_counter()
    world = build_world(v)
    setup = build_controller(world, v)
    ctrl, plant, ref, sens = setup.controller, world.plant, world.reference, world.sensors
    n, kp, P = world.n, world.kappa, world.n_markers
    dt, N = world.dt, int(round(world.duration / world.dt))
    th = ctrl.data
    L = log_columns(n, kp, P, th.th_f.size, th.th_ki.size, th.th_md.size, th.th_d.size)
    check_log_memory(N, row_floats(L, kp), 1.0 / dt)  # the loader checked it already
    t = np.arange(N) * dt
    X_d, XD_d, XDD_d = ref.sample_many(t)
    LAM_d, _ = ref.force_many(t)
    sens.reset(int(v["sim"]["seed"]))
    ctrl.reset()
    log = {k: np.full((N, *shape), np.nan) for k, shape in L.items()}
    q, qd = world.q0.copy(), world.qd0.copy()
    tau_prev = setup.tau_init(q)
    status, message = "completed", ""
    k_done = 0
    next_report = 0.0
    try:
        for k in range(N):
            lam = plant.contact_force(q, qd, tau_prev)
            try:
                x_m, xd_m, lam_m = sens.measure(t[k], q, qd, lam, X_d[k], XD_d[k])
            except FeatureBehindCamera as exc:  # a rendered marker not found (MuJoCo plant)
                status, message = "feature_lost", f"at t = {t[k]:.4f} s: {exc}"
                break
            try:
                tau = ctrl.step(q, qd, x_m, xd_m, lam_m, X_d[k], XD_d[k], XDD_d[k], LAM_d[k])
            except np.linalg.LinAlgError as exc:
                status, message = "singular", f"at t = {t[k]:.4f} s: {exc}"
                break
            x, xdot = sens.last_true  # the true features the sensors just computed at (q, qd)
            mw = world.marker_positions(q)
            rec = log
            rec["q"][k], rec["qd"][k], rec["tau"][k] = q, qd, tau
            rec["x"][k], rec["xdot"][k], rec["x_meas"][k], rec["xdot_meas"][k] = x, xdot, x_m, xd_m
            rec["lam"][k], rec["lam_meas"][k] = lam, lam_m
            rec["markers_w"][k], rec["r"][k] = mw, mw[0]
            rec["chain"][k] = world.chain(q)
            rec["s"][k], rec["qr_dot"][k] = th.s, th.qr_dot
            rec["R_angle"][k], rec["dF"][k] = th.R_angle[0], th.cs[0]
            sb = getattr(th, "sb", None)  # (36)'s residual s_bar . R d_hat (the law's only)
            rec["sbar_Rd"][k] = float(sb @ th.Rd) if sb is not None else np.nan
            rec["constraint"][k] = plant.constraint_violation(q)
            rec["theta_f_hat"][k], rec["theta_ki_hat"][k] = th.th_f, th.th_ki
            rec["theta_md_hat"][k], rec["theta_d_hat"][k] = th.th_md, th.th_d
            k_done = k + 1
            if not np.all(np.isfinite(tau)):
                status, message = "diverged", f"non-finite torque at t = {t[k]:.4f} s"
                break
            q, qd = plant.step(q, qd, tau, dt, world.substeps)
            tau_prev = tau
            if not (np.all(np.isfinite(q)) and np.abs(qd).max() < QD_MAX):
                status = "diverged"
                message = f"|qd| > {QD_MAX} rad/s or non-finite state after t = {t[k]:.4f} s"
                break
            if progress is not None and t[k] >= next_report:
                progress(float(t[k]), world.duration)
                next_report += 0.1
    except KeyboardInterrupt:
        status, message = "interrupted", f"interrupted (Ctrl-C) after {k_done} samples"
    finally:
        close = getattr(sens, "close", None)  # rendered features: the GL contexts
        if close is not None:
            close()
    data: dict[str, Array] = {"t": t[:k_done]}
    for key in L:
        data[key] = log[key][:k_done]
    data["x_d"], data["xdot_d"], data["xddot_d"] = X_d[:k_done], XD_d[:k_done], XDD_d[:k_done]
    data["lam_d"] = LAM_d[:k_done]
    for key, val in setup.truth.items():
        data[key] = np.asarray(val, dtype=float)
    if progress is not None and status == "completed":
        progress(world.duration, world.duration)
    if lyapunov_terms and k_done > 0 and setup.kind == "cheah2010":
        V, rhs = lyapunov_spatial(data, world, setup)
    else:
        V, rhs = np.full(k_done, np.nan), np.full(k_done, np.nan)
    data["V"], data["V_rhs"] = V, rhs
    # V_dot = RHS(46) + s_bar^T R d_hat for any R: (36) makes the last term 0
    data["V_rhs36"] = rhs + data["sbar_Rd"]
    meta = figure_meta(world, v)
    run_log = RunLog(data, status, message, {"figures": meta, "controller": setup.kind})
    summary = summarize_spatial(run_log, world, setup)
    summary["wall_time_s"] = time.perf_counter() - t_wall
    return run_log, summary


def figure_meta(world: Any, v: dict) -> dict[str, Any]:
    """What the spatial figures need beyond the arrays (JSON-ready)."""
    return {
        "scenario": str(v.get("name", "scenario")),
        "n_cameras": int(world.n_cameras),
        "n_markers": int(world.n_markers),
        "marker_names": list(world.marker_names),
        "region": None if world.region is None else {
            "markers": [int(k) for k in world.region["markers"]],
            "rho_px": float(world.region["rho_px"]),
        },
        "image_size": [list(map(float, s)) for s in world.image_size],
        "surface": world.surface_meta,
        "noise": bool(v["noise"]["enabled"]),
        "joint_limits": np.asarray(world.joint_limits).tolist(),
        "camera_positions": np.asarray(world.camera_positions).tolist(),
    }  # fmt: skip


# --------------------------------------------------------------------------- analysis
def effective_error(dx: Array, reg_k: Array, reg_rho2: Array) -> tuple[Array, Array]:
    """The law's image error with region images (61): ``dxi_i = 2 k_i max(0, f_i) dx_i``
    where ``reg_k[i] > 0``, and the region potential ``P_i = k_i max(0, f_i)^2 / 2``.

    Parameters
    ----------
    dx : (N, kappa) px
    reg_k, reg_rho2 : (kappa / 2,)

    Returns
    -------
    dxe : (N, kappa), P : (N, kappa / 2) (0 on tracked images)
    """
    dxe = dx.copy()
    Pot = np.zeros((dx.shape[0], dx.shape[1] // 2))
    for j in np.flatnonzero(reg_k > 0.0):
        a = dx[:, 2 * j : 2 * j + 2]
        f = np.maximum(0.0, np.sum(a * a, axis=1) - reg_rho2[j])
        dxe[:, 2 * j : 2 * j + 2] = 2.0 * reg_k[j] * f[:, None] * a
        Pot[:, j] = 0.5 * reg_k[j] * f * f
    return dxe, Pot


def lyapunov_spatial(data: dict, world: Any, setup: Any) -> tuple[Array, Array]:
    """V (40) with the region potential (SPEC 8, V-C) and the right-hand side of (46), at
    every logged sample, from the truth (true x, xdot, M, J_m and parameters).

    ``V = 1/2 s^T M s + alpha (dx_b^T K_b dx_b + 2 k_a P) + 1/2 sum dtheta^T L^-1 dtheta
    + 1/2 beta dF^2``; ``RHS = -s^T (B + K_s + J_m^T B_t J_m) s - dxdot^T K dxdot
    - alpha^2 dx^T K dx - (Y_ki dtheta_ki)^T K (Y_ki dtheta_ki) - beta gamma dF^2`` with
    dx = [dx_b; dxi_a]. NaN when a true parameter vector does not exist (a pinhole truth has
    no theta_ki; an RBF normal model no theta_md).
    """
    m = setup.controller.model
    N = len(data["t"])
    parts = [
        ("theta_d", m.L_d), ("theta_f", m.L_f), ("theta_ki", m.L_ki), ("theta_md", m.L_md),
    ]  # fmt: skip
    if any(not np.all(np.isfinite(data[f"{p}_true"])) for p, _ in parts):
        nan = np.full(N, np.nan)
        return nan, nan.copy()
    with np.errstate(all="ignore"):
        K = m.K
        dx = data["x"] - data["x_d"]
        dxd = data["xdot"] - data["xdot_d"]
        dxe, Pot = effective_error(dx, m.reg_k, m.reg_rho2)
        reg_rows = np.repeat(m.reg_k > 0.0, 2)
        dxb = np.where(reg_rows[None, :], 0.0, dx)
        V = m.alpha * np.einsum("ki,ij,kj->k", dxb, K, dxb)
        Kd = np.diag(K)[0::2]  # k_a of each image (diagonal on region rows)
        V += m.alpha * 2.0 * np.sum(Kd[None, :] * Pot, axis=1)
        V += 0.5 * m.beta * data["dF"] ** 2
        for p, Lg in parts:
            d = data[f"{p}_true"][None, :] - data[f"{p}_hat"]
            V += 0.5 * np.einsum("ki,ij,kj->k", d, np.linalg.inv(Lg), d)
        rhs = (
            -np.einsum("ki,ij,kj->k", dxd, K, dxd)
            - m.alpha**2 * np.einsum("ki,ij,kj->k", dxe, K, dxe)
            - m.beta * m.gamma * data["dF"] ** 2
        )
        arm, plant, b = world.arm, world.plant, setup.controller.belief
        a = b.allocate()
        Bt = plant.contact_friction
        B = arm.B
        dth_ki = data["theta_ki_true"][None, :] - data["theta_ki_hat"]
        for k in range(N):
            q, qd, s = data["q"][k], data["qd"][k], data["s"][k]
            M = arm.mass_matrix(q)
            Jm = arm.tool_jacobian(q)
            V[k] += 0.5 * s @ M @ s
            rhs[k] -= s @ (B + m.K_s + Jm.T @ Bt @ Jm) @ s
            b.fill(q, qd, data["theta_f_hat"][k], data["theta_ki_hat"][k], a["Jh"], a["Jmh"],
                   a["d_hat"], a["Yf"], a["Ymd"], a["Yki"])  # fmt: skip
            y = a["Yki"] @ dth_ki[k]
            rhs[k] -= y @ K @ y
    return V, rhs


def _finite(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def _rms(a: Array) -> float | None:
    a = a[np.isfinite(a)]
    return float(np.sqrt(np.mean(a * a))) if a.size else None


def _max(a: Array) -> float | None:
    a = a[np.isfinite(a)]
    return float(np.max(a)) if a.size else None


def _min(a: Array) -> float | None:
    a = a[np.isfinite(a)]
    return float(np.min(a)) if a.size else None


def summarize_spatial(log: RunLog, world: Any, setup: Any) -> dict[str, Any]:
    """The run's figures, from the truth (JSON-ready; None where a figure does not exist).

    Keys: ``image_error_rms_px`` / ``_max_px`` (the tip in camera 1, last half of the scheduled
    duration), ``marker_errors`` (per marker and camera: RMS and max over the last half; for a
    region marker the distance outside its disc), ``force_error_rms_N`` / ``_max_N``
    (lambda - lambda_d over t >= 1 s), ``lambda_min_N`` / ``_max_N`` (t >= 0.1 s),
    ``lyapunov_ratio`` (integral |Vdot - RHS(46)| / integral |RHS|) and ``lyapunov_increases``,
    ``lyapunov_ratio_36`` (the same against RHS(46) + s_bar^T R d_hat, which V_dot equals for
    any R; (36) makes the residual 0) and ``rotation_residual_max`` (max |s_bar^T R d_hat|),
    ``R_angle_max_deg``, ``torque_max_Nm``, ``constraint_violation_max_m``, the contact figures
    of :func:`visforce.spatial.contact.contact_metrics` (penetration, slip, lost contact),
    ``status``, ``warnings`` (``{"monitor", "t", "message"}`` each, as the planar summary's;
    ``rotation_singular``, ``surface_pulls``, ``contact_lost``, ``contact_bounces``).
    """
    from visforce.analysis.metrics import lyapunov_check  # noqa: PLC0415

    d = log.data
    t = d["t"]
    C, P = world.n_cameras, world.n_markers
    half = t >= 0.5 * world.duration
    m = setup.controller.model
    dx = d["x"] - d["x_d"]
    errs = []
    for k in range(P):
        for c in range(C):
            j = k * C + c
            e = np.linalg.norm(dx[:, 2 * j : 2 * j + 2], axis=1)
            region = bool(m.reg_k[j] > 0.0)
            if region:
                e = np.maximum(0.0, e - math.sqrt(m.reg_rho2[j]))
            errs.append({
                "marker": world.marker_names[k], "camera": c + 1, "region": region,
                "rms_px": _rms(e[half]), "max_px": _max(e[half]),
            })  # fmt: skip
    ef = d["lam"] - d["lam_d"]
    late = t >= 1.0
    lam_late = d["lam"][t >= 0.1]
    finite = np.all(np.isfinite(d["V"])) and t.size > 1
    chk = lyapunov_check(t, d["V"], d["V_rhs"]) if finite else None
    chk36 = lyapunov_check(t, d["V"], d["V_rhs36"]) if finite else None
    warnings: list[dict[str, Any]] = []
    ang = np.degrees(np.abs(d["R_angle"]))
    rmax = _max(ang)
    if rmax is not None and rmax > 80.0:
        k = int(np.argmax(ang > 80.0))
        warnings.append(
            {
                "monitor": "rotation_singular",
                "t": float(t[k]),
                "message": f"R d_hat beyond 80 deg from d_hat (up to {rmax:.1f} deg; SPEC 7)",
            }
        )
    lmin = _min(lam_late)
    if lmin is not None and lmin < 0.0:
        k = int(np.argmax((d["lam"] < 0.0) & (t >= 0.1)))
        warnings.append(
            {
                "monitor": "surface_pulls",
                "t": float(t[k]),
                "message": f"lambda < 0 after 0.1 s (down to {lmin:.2f} N): the bilateral "
                "surface pulls",
            }
        )
    for found in (contact_lost_warning(d, world), contact_bounces_warning(d, world)):
        if found is not None:
            warnings.append(found)
    if setup.warning:
        warnings.append({"monitor": "features", "t": 0.0, "message": setup.warning})
    return {
        "scenario": str(world.values.get("name", "scenario")),
        "controller": setup.kind,
        "status": log.status,
        "message": log.message,
        "t_end": float(t[-1]) if t.size else None,
        "duration": float(world.duration),
        "samples": int(t.size),
        "image_error_rms_px": errs[0]["rms_px"],
        "image_error_max_px": errs[0]["max_px"],
        "marker_errors": errs,
        "force_error_rms_N": _rms(ef[late]),
        "force_error_max_N": _max(np.abs(ef[late])),
        "lambda_min_N": lmin,
        "lambda_max_N": _max(lam_late),
        "R_angle_max_deg": rmax,
        "torque_max_Nm": _max(np.abs(d["tau"]).reshape(-1)),
        "constraint_violation_max_m": _max(np.abs(d["constraint"])),
        "lyapunov_ratio": _finite(None if chk is None else chk["ratio"]),
        "lyapunov_increases": None if chk is None else chk["increases"],
        "lyapunov_ratio_36": _finite(None if chk36 is None else chk36["ratio"]),
        "rotation_residual_max": _max(np.abs(d["sbar_Rd"])),
        **contact_metrics(d, world),
        "noise_enabled": bool(world.values["noise"]["enabled"]),
        "warnings": warnings,
    }
