"""The compiled closed loop (plant, sensors, controller, logging), run in chunks.

:func:`_loop` runs the samples ``[k0, k1)`` and keeps every piece of state that crosses a sample -
joint state, held torque, image-velocity and image-error filters, the controller's integrator and
estimates, the RNG draws (drawn once, before the loop, in the readable order) - in arrays that
outlive the call. So a run split into chunks of any size is bit-identical to one call over all
samples (``tests/test_engine_chunks.py`` checks chunks of 1, 7 and the default). Between chunks
:func:`simulate_fast` reports progress and lets a ``KeyboardInterrupt`` (Ctrl-C) end the run with
status ``"interrupted"`` and the rows done, as :func:`visforce.simulate.simulate` does.

:func:`simulate_fast` is :func:`prepare` (the inputs, noise and log arrays, in Python),
:func:`advance` (the compiled chunks) and :func:`finish` (the RunLog); the batch path of a sweep
(:mod:`visforce.fast.batch`) calls the same three, with reused log arrays and only the columns
its summary reads, so both run the one loop body.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numpy.typing import NDArray

from visforce.core import law as _law
from visforce.core import plant as _plant
from visforce.core.camera import image_jacobian, project
from visforce.core.jit import entry, jit
from visforce.core.law_planar import law_step
from visforce.core.linalg import copyto
from visforce.core.sensors import draw_noise, make_sensors, sensor_step
from visforce.core.surface import surface_eval
from visforce.fast.params import supported

Array = NDArray[np.float64]

#: loop codes -> status (1: non-finite torque or force, 2: non-finite joint state, 3: behind the
#: camera, 4: J_hat or J_m_hat J_hat^+ singular)
STATUS = {0: "completed", 1: "diverged", 2: "diverged", 3: "feature_lost", 4: "singular"}

#: simulated seconds per compiled call (0.25 s = 250 samples at 1 kHz, about 0.5 ms of wall time;
#: a call costs ~4 us more than the samples it runs), at most CHUNK_MAX samples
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
#: period (it gives lambda_k); r, JI, v2, xt, xdt, xm, xdm, g, H scratch
LoopData = namedtuple("LoopData", ["tau", "r", "JI", "xt", "xdt", "xm", "xdm", "g", "H", "v2"])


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
        _plant.prepare(pm, pd, q, qd)  # kept for the period's first RK4 stage
        lam = _plant.solve(pm, pd, tau, pd.a4)  # under the torque held since the last sample
        # the tool's true position r = h(q) and velocity J_m qd, as prepare() computed them
        copyto(w.r, pd.r)
        copyto(w.v2, pd.rd)
        den = project(cam, w.r, w.xt)
        if not den > 0.0:
            kst[0], kst[1] = k, 3
            return
        image_jacobian(cam, w.r, w.JI)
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
        code = law_step(lm, ld, q, qd, w.xm, w.xdm, lmeas, ref_x[k], ref_v[k], ref_a[k],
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
        _plant.step_prepared(pm, pd, q, qd, tau, dt, sub)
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


class Prepared:
    """A run ready for the compiled loop: its inputs, its log arrays and its progress.

    Made by :func:`prepare`; advanced by :func:`advance`; turned into a RunLog by :func:`finish`.
    ``kst`` (2,) int64 holds (rows logged, loop code), written by the compiled loop.
    """

    __slots__ = ("args", "N", "step", "dt", "duration", "t", "ref_x", "ref_v", "ref_l", "out",
                 "kept", "kst", "q")  # fmt: skip


def prepare(setup, duration: float | None = None, chunk: int | None = None, columns=None,
            buffers: dict | None = None, inputs: dict | None = None) -> Prepared:  # fmt: skip
    """Everything the compiled loop needs for one run of ``setup`` (Python, before the loop).

    Parameters as :func:`simulate_fast`, and

    columns : sequence of str, optional
        The :data:`LogArrays` fields :func:`finish` puts in the log (default all; the loop
        writes every column either way, so the kept ones are bit-identical whatever is kept).
    buffers : dict, optional
        A cache of log arrays to reuse, keyed by shape (a thread's own, run after run): the
        rows are written before they are read, so a reused array needs no filling. A log made
        with it is only valid until the next run that uses the same ``buffers``.
    inputs : dict, optional
        A cache of the inputs that do not depend on the noise seed - the sample times and the
        reference's samples (kept for the setup's reference and duration), the plant kernels'
        model and work arrays (for its plant) - for a setup built once and rerun with new
        seeds (:class:`visforce.fast.batch.RowCache`, one per thread). The samples are read
        only, by the loop and the log: shared run after run.
    """
    why = supported(setup)
    if why:
        raise ValueError(why)
    p = Prepared()
    p.dt = dt = setup.dt
    p.duration = setup.duration if duration is None else duration
    N = p.N = int(round(p.duration / dt))
    step = max(1, min(CHUNK_MAX, int(round(CHUNK_S / dt)))) if chunk is None else int(chunk)
    if step < 1:
        raise ValueError(f"chunk must be >= 1 sample, got {chunk}")
    if N < 1:  # as the readable loop
        raise ValueError("duration must cover at least one control period")
    p.step = step
    c = setup.controller
    setup.reset()  # as the Python engine: a rerun of the setup is the same run
    sens = setup.sensors
    p.t, p.ref_x, p.ref_v, ref_a, p.ref_l = _reference(setup, N, dt, inputs)
    img, fn = draw_noise(sens, N)
    n = setup.plant.n
    pm, pd = _plant_of(setup, inputs)
    sm, sd = make_sensors(sens)
    lm, ld = c.model, c.data
    widths = {"q": n, "qd": n, "x": 2, "x_meas": 2, "xdot": 2, "xdot_meas": 2, "lam": None,
              "lam_meas": None, "tau": n, "dF": None, "s": n, "R_angle": None, "psi_dist": None,
              "theta_d_hat": ld.th_d.size, "theta_f_hat": n, "theta_md_hat": ld.th_md.size,
              "theta_ki_hat": ld.th_ki.size}  # fmt: skip
    p.kept = tuple(LogArrays._fields if columns is None else columns)
    shapes = {k: (N,) if w is None else (N, w) for k, w in widths.items()}
    if buffers is None:
        p.out = LogArrays(**{k: np.full(sh, np.nan) for k, sh in shapes.items()})
    else:
        key = tuple(shapes.values())
        if key not in buffers:
            buffers.clear()  # one shape at a time: a sweep's runs mostly share it
            buffers[key] = LogArrays(**{k: np.empty(sh) for k, sh in shapes.items()})
        p.out = buffers[key]
    p.q = q = np.array(setup.q0, dtype=float)
    qd = np.array(setup.qd0, dtype=float)
    z = np.zeros
    w = LoopData(z(n), z(2), z((2, 2)), z(2), z(2), z(2), z(2), z(2), z((2, 2)), z(2))
    p.kst = np.zeros(2, dtype=np.int64)
    cam = setup.camera.params
    p.args = (p.kst, dt, int(setup.substeps), pm, pd, cam, sm, sd, lm, ld, img, fn, p.ref_x,
              p.ref_v, ref_a, p.ref_l, q, qd, w, p.out)  # fmt: skip
    return p


def _reference(setup, N: int, dt: float, inputs: dict | None) -> tuple[Array, ...]:
    """(t (N,) s, x_d (N, 2) px, xdot_d (N, 2) px/s, xddot_d (N, 2) px/s^2, lambda_d (N,) N):
    the sample times and the reference there, from ``inputs`` when it holds them for this
    setup's reference, N and dt (else computed, and kept there)."""
    key = (setup.reference, N, dt)
    if inputs is not None:
        got = inputs.get("reference")
        if got is not None and got[0][0] is key[0] and got[0][1:] == key[1:]:
            return got[1]
    t = np.arange(N) * dt
    # C order for every path (a surface path's samples come F-ordered): one compiled signature
    x, v, a = (np.ascontiguousarray(r, dtype=float) for r in setup.reference.path.samples(t))
    out = (t, x, v, a, setup.reference.force.samples(t))
    if inputs is not None:
        inputs["reference"] = (key, out)
    return out


def _plant_of(setup, inputs: dict | None):
    """The plant kernels' (model, work arrays) of ``setup.plant``, kept in ``inputs`` for
    it: the work arrays are written before they are read at every sample (as
    :class:`~visforce.fast.FastPlant` reuses them across resets), the model is read only."""
    if inputs is None:
        return _plant.make_plant(setup.plant)
    got = inputs.get("plant")
    if got is None or got[0] is not setup.plant:
        got = inputs["plant"] = (setup.plant, _plant.make_plant(setup.plant))
    return got[1]


def advance(p: Prepared, progress=None, stop=None) -> bool:
    """Run ``p``'s loop in chunks to its end, a loop stop, or ``stop()`` returning True.

    ``progress(t, duration)`` is called between chunks. Returns True when the run ended by
    itself (completed or stopped by the loop), False when ``stop()`` ended it. A
    ``KeyboardInterrupt`` raised between chunks propagates (``p.kst`` holds the rows done).
    """
    kst, N, step = p.kst, p.N, p.step
    # the compiled entry point for these argument types (kept by their fingerprints: ~25 us a
    # run): the dispatcher's type resolution of the many-array tuples would cost ~30 us a chunk
    call = entry(_loop, (0, 1, *p.args))
    while kst[0] < N and kst[1] == 0:
        if stop is not None and stop():
            return False
        k0 = int(kst[0])
        call(k0, min(N, k0 + step), *p.args)
        if progress is not None and kst[0] < N and kst[1] == 0:
            progress(float(kst[0]) * p.dt, p.duration)
    return True


def finish(p: Prepared, setup, status: str | None = None, message: str | None = None):
    """The RunLog of a prepared run after :func:`advance` (``status`` given: it overrides the
    loop's, e.g. ``"interrupted"``); only the kept columns are in it."""
    from visforce.runlog import RunLog  # noqa: PLC0415

    k_done, code = int(p.kst[0]), int(p.kst[1])
    dt = p.dt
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
            r = setup.plant.arm.forward_kinematics(p.q)
            message = (
                f"t = {k_done * dt:.4f} s: point ({r[0]:.4g}, {r[1]:.4g}) m is behind the camera"
            )
    data = {"t": p.t[:k_done], "x_d": p.ref_x[:k_done], "xdot_d": p.ref_v[:k_done],
            "lam_d": p.ref_l[:k_done]}  # fmt: skip
    for key in p.kept:
        data[key] = getattr(p.out, key)[:k_done]
    data = {k: data[k] for k in _ORDER if k in data}
    meta = {"dt": dt, "substeps": setup.substeps, "engine": "fast"}
    return RunLog(data, status=status, message=message or "", meta=meta)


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
    p = prepare(setup, duration, chunk)
    status = message = None
    try:
        advance(p, progress)
    except KeyboardInterrupt:  # Ctrl-C: keep the rows done (kst is set before each return)
        status = "interrupted"
        message = f"t = {int(p.kst[0]) * p.dt:.4f} s: interrupted (Ctrl-C)"
    if progress is not None:
        try:
            progress(int(p.kst[0]) * p.dt, p.duration)
        except KeyboardInterrupt:  # a second Ctrl-C while reporting: the log is already whole
            pass
    return finish(p, setup, status, message)
