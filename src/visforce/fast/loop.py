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
from collections import namedtuple

import numpy as np
from numpy.typing import NDArray

from visforce.core import law as _law
from visforce.core import planar
from visforce.core import plant as _plant
from visforce.core.camera import image_jacobian, project
from visforce.core.jit import jit
from visforce.core.linalg import copyto
from visforce.core.sensors import draw_noise, make_sensors, sensor_step
from visforce.core.surface import surface_eval
from visforce.fast.params import supported

Array = NDArray[np.float64]

#: loop codes -> status (1: non-finite torque or force, 2: non-finite joint state, 3: behind the
#: camera, 4: J_hat or J_m_hat J_hat^+ singular)
STATUS = {0: "completed", 1: "diverged", 2: "diverged", 3: "feature_lost", 4: "singular"}

#: simulated seconds per compiled call (0.25 s = 250 samples at 1 kHz, about 0.3 ms of wall time;
#: a call costs ~5 us more than the samples it runs), at most CHUNK_MAX samples
CHUNK_S = 0.25
CHUNK_MAX = 2000

#: the logged columns the compiled loop writes, in :class:`RunLog` order
LogArrays = namedtuple(
    "LogArrays",
    [
        "q", "qd", "x", "x_meas", "xdot", "xdot_meas", "lam", "lam_meas", "tau", "dF", "s",
        "R_angle", "psi_dist", "theta_d_hat", "theta_f_hat", "theta_md_hat", "theta_ki_hat",
    ],
)  # fmt: skip

#: the loop's own state that crosses samples (and chunks): tau the torque held over the last
#: period (it gives lambda_k); r, JI, Jm, v2, xt, xdt, xm, xdm, g, H scratch
LoopData = namedtuple(
    "LoopData", ["tau", "r", "JI", "Jm", "xt", "xdt", "xm", "xdm", "g", "H", "v2"]
)


@jit
def _loop(k0, k1, kst, dt, sub, pm, pd, cam, sm, sd, lm, ld, img_noise, f_noise,
          ref_x, ref_v, ref_a, ref_l, q, qd, w, out):  # fmt: skip
    """Samples k0 .. k1 - 1, in place; writes (rows logged, code) into kst (2,) int64.

    The same kernels as the Python loop (:func:`visforce.simulate.simulate`), in the same
    order: the plant's force under the held torque, the true image, the sensors, the law, the
    plant's RK4 period. State carried between calls: q, qd, ``w`` (:data:`LoopData`), the
    sensors' ``sd`` and the law's ``ld``. Codes as :data:`STATUS`; with 3 and 4 row k is not
    logged.
    """
    n = q.shape[0]
    tau = w.tau
    for k in range(k0, k1):
        lam = _plant.contact_force(pm, pd, q, qd, tau)
        planar.fk(pm.lengths, q, w.r)
        den = project(cam, w.r, w.xt)
        if not den > 0.0:
            kst[0], kst[1] = k, 3
            return
        image_jacobian(cam, w.r, w.JI)
        planar.jac(pm.lengths, q, w.Jm)
        for i in range(2):
            acc = 0.0
            for j in range(n):
                acc += w.Jm[i, j] * qd[j]
            w.v2[i] = acc
        for i in range(2):
            w.xdt[i] = w.JI[i, 0] * w.v2[0] + w.JI[i, 1] * w.v2[1]
        lmeas = sensor_step(sm, sd, w.xt, w.xdt, lam, ref_x[k], ref_v[k], img_noise[k],
                            f_noise[k], w.xm, w.xdm)  # fmt: skip
        # the estimates as they were before this sample's update
        copyto(out.theta_d_hat[k], ld.th_d)
        copyto(out.theta_f_hat[k], ld.th_f)
        copyto(out.theta_md_hat[k], ld.th_md)
        copyto(out.theta_ki_hat[k], ld.th_ki)
        out.dF[k] = ld.cs[0]
        code = _law.law_step(lm, ld, q, qd, w.xm, w.xdm, lmeas, ref_x[k], ref_v[k], ref_a[k],
                             ref_l[k], tau)  # fmt: skip
        if code != _law.OK:
            kst[0], kst[1] = k, 4
            return
        copyto(out.q[k], q)
        copyto(out.qd[k], qd)
        copyto(out.x[k], w.xt)
        copyto(out.x_meas[k], w.xm)
        copyto(out.xdot[k], w.xdt)
        copyto(out.xdot_meas[k], w.xdm)
        out.lam[k] = lam
        out.lam_meas[k] = lmeas
        copyto(out.tau[k], tau)
        copyto(out.s[k], ld.s)
        out.R_angle[k] = ld.R_angle[0]
        psi = surface_eval(pm.skind, pm.spar, w.r, w.g, w.H)
        out.psi_dist[k] = psi / math.hypot(w.g[0], w.g[1])
        finite = math.isfinite(lam)
        for j in range(n):
            finite = finite and math.isfinite(tau[j])
        if not finite:
            kst[0], kst[1] = k + 1, 1
            return
        _plant.step(pm, pd, q, qd, tau, dt, sub)
        for j in range(n):
            finite = finite and math.isfinite(q[j]) and math.isfinite(qd[j])
        if not finite:
            kst[0], kst[1] = k + 1, 2
            return
    kst[0], kst[1] = k1, 0


_ORDER = (
    "t", "q", "qd", "x", "x_meas", "xdot", "xdot_meas", "x_d", "xdot_d", "lam", "lam_meas",
    "lam_d", "tau", "dF", "s", "R_angle", "psi_dist", "theta_d_hat", "theta_f_hat",
    "theta_md_hat", "theta_ki_hat",
)  # fmt: skip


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
    setup.reset()  # as the Python engine: a rerun of the setup is the same run
    sens = setup.sensors
    t = np.arange(N) * dt
    ref_x, ref_v, ref_a = setup.reference.path.samples(t)
    ref_l = setup.reference.force.samples(t)
    img, fn = draw_noise(sens, N)
    n = setup.plant.n
    pm, pd = _plant.make_plant(setup.plant)
    sm, sd = make_sensors(sens)
    lm, ld = c.model, c.data
    widths = {"q": n, "qd": n, "x": 2, "x_meas": 2, "xdot": 2, "xdot_meas": 2, "lam": None,
              "lam_meas": None, "tau": n, "dF": None, "s": n, "R_angle": None, "psi_dist": None,
              "theta_d_hat": ld.th_d.size, "theta_f_hat": n, "theta_md_hat": ld.th_md.size,
              "theta_ki_hat": ld.th_ki.size}  # fmt: skip
    out = LogArrays(**{k: np.full(N if w is None else (N, w), np.nan) for k, w in widths.items()})
    q = np.array(setup.q0, dtype=float)
    qd = np.array(setup.qd0, dtype=float)
    z = np.zeros
    w = LoopData(z(n), z(2), z((2, 2)), z((2, n)), z(2), z(2), z(2), z(2), z(2), z((2, 2)), z(2))
    kst = np.zeros(2, dtype=np.int64)  # rows logged, loop code: written by the compiled loop
    cam = setup.camera.params
    args = (kst, dt, int(setup.substeps), pm, pd, cam, sm, sd, lm, ld, img, fn, ref_x, ref_v,
            ref_a, ref_l, q, qd, w, out)  # fmt: skip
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
    k_done, code = int(kst[0]), int(kst[1])  # the controller ends in the loop's state (ld)
    if status is None:
        status = STATUS[code]
        message = ""
        if code == 1:
            message = f"t = {(k_done - 1) * dt:.4f} s: non-finite torque or contact force"
        elif code == 2:
            message = f"t = {k_done * dt:.4f} s: non-finite joint state"
        elif code == 4:  # the Python loop's message
            message = (
                f"t = {k_done * dt:.4f} s: the controller's inverse of J_hat or J_m_hat failed "
                "(J_hat or J_m_hat J_hat^+ is singular)"
            )
        elif code == 3:  # the readable loop's message: Camera.project's, at q_k
            r = setup.plant.arm.forward_kinematics(q)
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
    for key, arr in out._asdict().items():
        data[key] = arr[:k_done]
    data = {k: data[k] for k in _ORDER}
    meta = {"dt": dt, "substeps": setup.substeps, "engine": "fast"}
    return RunLog(data, status=status, message=message, meta=meta)
