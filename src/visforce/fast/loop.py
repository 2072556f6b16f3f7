"""The compiled closed loop (plant, sensors, controller, logging), run in chunks.

:func:`_loop` runs the samples ``[k0, k1)`` and keeps every piece of state that crosses a sample -
joint state, held torque, image-velocity and image-error filters, the controller's integrator and
estimates, the RNG draws (drawn once, before the loop, in the readable order) - in arrays that
outlive the call. So a run split into chunks of any size is bit-identical to one call over all
samples (``tests/test_engine_chunks.py`` checks chunks of 1, 7 and the default). Between chunks
:func:`simulate_fast` reports progress and lets a ``KeyboardInterrupt`` (Ctrl-C) end the run with
status ``"interrupted"`` and the rows done, as :func:`visforce.simulate.simulate` does.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from visforce.fast.kernels import (
    _accel,
    _cam_jac,
    _project,
    _rk4,
    _surface_terms,
    controller_step,
    jit,
)
from visforce.fast.params import (
    _VEL,
    _camera_tuple,
    _plant_tuple,
    _surface_code,
    controller_params,
    supported,
)

Array = NDArray[np.float64]

#: loop codes -> status (1: non-finite torque or force, 2: non-finite joint state)
STATUS = {0: "completed", 1: "diverged", 2: "diverged", 3: "feature_lost"}

#: simulated seconds per compiled call (0.25 s = 250 samples at 1 kHz, about 0.3 ms of wall time;
#: a call costs ~5 us more than the samples it runs), at most CHUNK_MAX samples
CHUNK_S = 0.25
CHUNK_MAX = 2000


@jit
def _loop(
    k0, k1, kst, dt, sub, pl, skind, sp1, sp2, cam, vel_mode, a_vel, a_err,
    img_noise, f_noise, ref_x, ref_v, ref_a, ref_l,
    q, qd, tau, diag, work, cs, vel, prev_err, err_f,
    gp, K, L_ki, L_d, L_f, L_md, lhat, sh, sg, th0, th_ki, th_f, th_md, th_d,
    out_q, out_qd, out_x, out_xm, out_xdot, out_xdm, out_lam, out_lm, out_tau,
    out_dF, out_s, out_R, out_psi, out_thd, out_thf, out_thmd, out_thki,
):  # fmt: skip
    """Samples k0 .. k1 - 1, in place; writes (rows logged, code) into kst (2,) int64.

    State carried between calls: q, qd (2,) joint state; tau (2,) the torque held over the last
    period (it gives lambda_k); diag (3,), work (40,) controller scratch; cs (6,) controller
    integrator state; vel, prev_err, err_f (2,) the image-velocity and image-error filters;
    th_* the estimates. Code 0 ran to k1; 1 non-finite torque or force; 2 non-finite joint
    state; 3 the feature is behind the camera (row k not logged).
    """
    xm = np.empty(2)
    xdm = np.empty(2)
    l1, l2 = pl[0], pl[1]
    for k in range(k0, k1):
        _a, _b, lam = _accel(pl, skind, sp1, sp2, q[0], q[1], qd[0], qd[1], tau[0], tau[1])
        c1, s1 = math.cos(q[0]), math.sin(q[0])
        c12, s12 = math.cos(q[0] + q[1]), math.sin(q[0] + q[1])
        rx = l1 * c1 + l2 * c12
        ry = l1 * s1 + l2 * s12
        u, v, den = _project(cam, rx, ry)
        if not den > 0.0:
            kst[0], kst[1] = k, 3
            return
        J00, J01, J10, J11 = _cam_jac(cam, rx, ry)
        rdx = (-l1 * s1 - l2 * s12) * qd[0] - l2 * s12 * qd[1]
        rdy = (l1 * c1 + l2 * c12) * qd[0] + l2 * c12 * qd[1]
        xt0, xt1 = u, v
        xdt0, xdt1 = J00 * rdx + J01 * rdy, J10 * rdx + J11 * rdy
        # sensors
        xm[0] = xt0 + img_noise[k, 0]
        xm[1] = xt1 + img_noise[k, 1]
        if a_err > 0.0:
            e0, e1 = xm[0] - ref_x[k, 0], xm[1] - ref_x[k, 1]
            if k == 0:
                err_f[0], err_f[1] = e0, e1
            else:
                err_f[0] += a_err * (e0 - err_f[0])
                err_f[1] += a_err * (e1 - err_f[1])
            xm[0] = ref_x[k, 0] + err_f[0]
            xm[1] = ref_x[k, 1] + err_f[1]
        lm = lam + f_noise[k]
        if vel_mode == 2:
            xdm[0], xdm[1] = xdt0, xdt1
        else:
            e0, e1 = xm[0] - ref_x[k, 0], xm[1] - ref_x[k, 1]
            if k == 0:
                d0, d1 = 0.0, 0.0
            else:
                d0, d1 = (e0 - prev_err[0]) / dt, (e1 - prev_err[1]) / dt
            prev_err[0], prev_err[1] = e0, e1
            if vel_mode == 1:
                xdm[0], xdm[1] = ref_v[k, 0] + d0, ref_v[k, 1] + d1
            else:
                vel[0] += a_vel * (d0 - vel[0])
                vel[1] += a_vel * (d1 - vel[1])
                xdm[0], xdm[1] = ref_v[k, 0] + vel[0], ref_v[k, 1] + vel[1]
        # log the estimates before their update
        out_thd[k, :] = th_d
        out_thf[k, :] = th_f
        out_thmd[k, :] = th_md
        out_thki[k, :] = th_ki
        out_dF[k] = cs[0]
        controller_step(
            q, qd, xm, xdm, lm, ref_x[k], ref_v[k], ref_a[k], ref_l[k],
            gp, K, L_ki, L_d, L_f, L_md, lhat, sh, sg, th0, th_ki, th_f, th_md, th_d, cs, tau,
            diag, work,
        )  # fmt: skip
        out_q[k, 0], out_q[k, 1] = q[0], q[1]
        out_qd[k, 0], out_qd[k, 1] = qd[0], qd[1]
        out_x[k, 0], out_x[k, 1] = xt0, xt1
        out_xm[k, 0], out_xm[k, 1] = xm[0], xm[1]
        out_xdot[k, 0], out_xdot[k, 1] = xdt0, xdt1
        out_xdm[k, 0], out_xdm[k, 1] = xdm[0], xdm[1]
        out_lam[k] = lam
        out_lm[k] = lm
        out_tau[k, 0], out_tau[k, 1] = tau[0], tau[1]
        out_s[k, 0], out_s[k, 1] = diag[0], diag[1]
        out_R[k] = diag[2]
        psi, gx, gy, _h1, _h2, _h3 = _surface_terms(skind, sp1, sp2, rx, ry)
        out_psi[k] = psi / math.hypot(gx, gy)
        if not (math.isfinite(tau[0]) and math.isfinite(tau[1]) and math.isfinite(lam)):
            kst[0], kst[1] = k + 1, 1
            return
        q1, q2, w1, w2 = _rk4(
            pl, skind, sp1, sp2, q[0], q[1], qd[0], qd[1], tau[0], tau[1], dt, sub
        )
        q[0], q[1], qd[0], qd[1] = q1, q2, w1, w2
        if not (
            math.isfinite(q1) and math.isfinite(q2) and math.isfinite(w1) and math.isfinite(w2)
        ):
            kst[0], kst[1] = k + 1, 2
            return
    kst[0], kst[1] = k1, 0


_ORDER = (
    "t", "q", "qd", "x", "x_meas", "xdot", "xdot_meas", "x_d", "xdot_d", "lam", "lam_meas",
    "lam_d", "tau", "dF", "s", "R_angle", "psi_dist", "theta_d_hat", "theta_f_hat",
    "theta_md_hat", "theta_ki_hat",
)  # fmt: skip


def _noise(sens, N: int) -> tuple[Array, Array]:
    """Image (N, 2) px and force (N,) N noise: the same draws, in the same order, as
    :meth:`visforce.sensors.Sensors.measure` (bias included)."""
    m = (2 if sens.image_sigma > 0 else 0) + (1 if sens.force_sigma > 0 else 0)
    z = sens.rng.standard_normal(m * N).reshape(N, m) if m else np.zeros((N, 0))
    img = sens.image_sigma * z[:, :2] if sens.image_sigma > 0 else np.zeros((N, 2))
    fn = sens.force_sigma * z[:, -1] if sens.force_sigma > 0 else np.zeros(N)
    if sens.force_bias:
        fn = fn + sens.force_bias  # lam + noise + bias, as Sensors.measure adds them
    return np.ascontiguousarray(img), np.ascontiguousarray(fn)


def simulate_fast(setup, duration: float | None = None, progress=None, chunk: int | None = None):
    """Run a built setup through the compiled loop; returns a RunLog like :func:`simulate`.

    Parameters
    ----------
    setup : visforce.world.Setup
    duration : float, s, optional
        Defaults to the setup's.
    progress : callable(t, duration), optional
        Called between chunks with the simulated time done (s), and once at the end.
    chunk : int, optional
        Samples per compiled call (>= 1); default ``CHUNK_S / dt`` (at most ``CHUNK_MAX``).
        The log does not depend on it, bit for bit.

    Returns
    -------
    RunLog
        Status ``"completed"``, ``"diverged"`` (non-finite torque, force or state),
        ``"feature_lost"`` (behind the camera) or ``"interrupted"`` (a ``KeyboardInterrupt``
        - Ctrl-C - arrived, in the progress callback or between chunks: the rows done are
        kept). ``meta["engine"] = "fast"``.

    Raises
    ------
    ValueError
        When :func:`supported` says the setup is not covered, ``chunk < 1``, or the duration
        is shorter than half a control period (as :func:`visforce.simulate.simulate`).
    """
    from visforce.runlog import RunLog  # noqa: PLC0415

    why = supported(setup)
    if why:
        raise ValueError(why)
    dt = setup.dt
    duration = setup.duration if duration is None else duration
    N = int(round(duration / dt))
    step = max(1, min(CHUNK_MAX, int(round(CHUNK_S / dt)))) if chunk is None else int(chunk)
    if step < 1:
        raise ValueError(f"chunk must be >= 1 sample, got {chunk}")
    if N < 1:  # as the readable loop
        raise ValueError("duration must cover at least one control period")
    c = setup.controller
    c.reset()
    sens = setup.sensors
    t = np.arange(N) * dt
    ref_x, ref_v, ref_a = setup.reference.path.samples(t)
    ref_l = setup.reference.force.samples(t)
    img, fn = _noise(sens, N)
    skind, sp1, sp2 = _surface_code(setup.plant.surface)
    th = [np.array(a, dtype=float) for a in (c.theta_ki, c.theta_f, c.theta_md, c.theta_d)]
    shapes = {
        "q": 2, "qd": 2, "x": 2, "x_meas": 2, "xdot": 2, "xdot_meas": 2, "lam": 0,
        "lam_meas": 0, "tau": 2, "dF": 0, "s": 2, "R_angle": 0, "psi_dist": 0,
        "theta_d_hat": th[3].size, "theta_f_hat": 2, "theta_md_hat": th[2].size,
        "theta_ki_hat": th[0].size,
    }  # fmt: skip
    out = {k: np.full((N, w) if w else N, np.nan) for k, w in shapes.items()}
    state = {
        "q": np.array(setup.q0, dtype=float),
        "qd": np.array(setup.qd0, dtype=float),
        "tau": np.zeros(2),  # tau_{-1} = 0
        "diag": np.zeros(3),
        "work": np.zeros(40),
        "cs": np.zeros(6),
        "vel": np.zeros(2),
        "prev_err": np.zeros(2),
        "err_f": np.zeros(2),
    }
    kst = np.zeros(2, dtype=np.int64)  # rows logged, loop code: written by the compiled loop
    args = (
        kst, dt, setup.substeps, _plant_tuple(setup.plant), skind, sp1, sp2,
        _camera_tuple(setup.camera), _VEL[sens.image_velocity], sens._a,
        getattr(sens, "_a_err", 0.0), img, fn, ref_x, ref_v, ref_a, ref_l, *state.values(),
        *controller_params(c), th[0], th[1], th[2], th[3], *out.values(),
    )  # fmt: skip
    status = message = None
    try:
        while kst[0] < N and kst[1] == 0:
            k0 = int(kst[0])
            _loop(k0, min(N, k0 + step), *args)
            if progress is not None and kst[0] < N and kst[1] == 0:
                progress(float(kst[0]) * dt, duration)
    except KeyboardInterrupt:  # Ctrl-C: keep the rows done (kst is set before each return)
        status = "interrupted"
        message = f"t = {int(kst[0]) * dt:.4f} s: interrupted (Ctrl-C)"
    k_done, code = int(kst[0]), int(kst[1])
    # the controller object ends in the state the loop left it in
    c.theta_ki, c.theta_f, c.theta_md, c.theta_d = th
    if status is None:
        status = STATUS[code]
        message = ""
        if code == 1:
            message = f"t = {(k_done - 1) * dt:.4f} s: non-finite torque or contact force"
        elif code == 2:
            message = f"t = {k_done * dt:.4f} s: non-finite joint state"
        elif code == 3:  # the readable loop's message: Camera.project's, at q_k
            r = setup.plant.arm.forward_kinematics(state["q"])
            message = (
                f"t = {k_done * dt:.4f} s: point ({r[0]:.4g}, {r[1]:.4g}) m is behind the camera"
            )
    if progress is not None:
        try:
            progress(k_done * dt, duration)
        except KeyboardInterrupt:  # a second Ctrl-C while reporting: the log is already whole
            pass
    data = {"t": t[:k_done], "x_d": ref_x[:k_done], "xdot_d": ref_v[:k_done],
            "lam_d": ref_l[:k_done]}  # fmt: skip
    for key, arr in out.items():
        data[key] = arr[:k_done]
    data = {k: data[k] for k in _ORDER}
    meta = {"dt": dt, "substeps": setup.substeps, "engine": "fast"}
    return RunLog(data, status=status, message=message, meta=meta)
