"""Run monitors: named statuses for runs that break what the simulation or the theory promises.

Each monitor is ``"stop"``, ``"warn"`` or ``"off"`` (keys ``monitors.*``):

- ``diverged``: joint speed or torque beyond set bounds (a non-finite state or torque always stops
  the loop itself with this status);
- ``contact_lost``: lambda below ``contact_lambda_min`` for ``contact_lost_time`` IN A ROW
  (a sustained pull: a real tool would have lifted off the surface); on the one-sided MuJoCo
  plant (``plant.kind = "mujoco"``) lambda at or below it (the tip has left: lambda = 0);
- ``surface_pulls``: the true lambda < 0 on ``surface_pulls_time`` of the run IN TOTAL (the
  rigid constraint is two-sided, so it can pull where a real surface cannot: the model is no
  longer valid). The time is cumulative because a chattering lambda, negative on many short
  stretches none of which lasts ``contact_lost_time``, breaks the model as much as one long
  pull and would pass ``contact_lost`` silently. The two split the cases: with the defaults
  (both 20 ms, ``contact_lambda_min = 0``) a pull that is one unbroken stretch trips both at the
  same sample and is reported as ``contact_lost`` (it takes precedence at a tie), a pull spread
  over several stretches trips ``surface_pulls`` first. ``contact_lost`` with a positive
  ``contact_lambda_min`` is a "contact too light" check that ``surface_pulls`` does not cover;
- ``contact_bounces``: on the one-sided MuJoCo plant only, lambda <= ``contact_lambda_min``
  (the tip off the surface) on ``contact_bounces_time`` of the run IN TOTAL: the
  ``surface_pulls`` of a one-sided contact. A tip that keeps bouncing off (with Coulomb friction
  a sliding sphere can leave the surface on a quarter of the samples, each time for a few ms)
  never trips ``contact_lost``, which needs ``contact_lost_time`` in a row, yet the force the law
  tracks is gone each time. A loss that is one unbroken stretch trips both at the same sample with
  the defaults and is reported as ``contact_lost``. ``"warn"`` by default;
- ``singular``: the smallest singular value of J_hat (px/rad) or of J_m_hat (m/rad) below its
  threshold (the inverses of (19) and (23) blow up);
- ``feature_lost``: the true image leaves ``camera.image_size`` (behind the camera stops the loop);
- ``unreachable``: the desired path leaves the workspace - checked before the run, from the path
  alone; with ``"stop"`` the run is simulated only up to the first infeasible time;
- ``rotation_singular``: R d_hat flips (its angle changes by more than ``rotation_jump_deg``
  between consecutive samples) or lies more than ``rotation_max_deg`` from d_hat (SPEC 7).

The monitors are evaluated on the log, which is causal: truncating a finished log at the first
sample that trips a "stop" monitor gives exactly the log of a run stopped there, for both engines
(every test here decides sample k from samples 0..k only). A diverged run's huge or non-finite
samples never raise or warn here: a comparison with NaN is false (the monitor does not trip on
it).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from visforce.analysis.convergence import (
    BOUNCES,
    DIVERGED,
    LOST,
    OUTSIDE,
    PULLS,
    ROTATED,
    first_trips,
    negative_stretches,
    stretch_lengths,
)
from visforce.core.jit import jit
from visforce.core.planar import angles, image_jac, image_jac_c

if TYPE_CHECKING:
    from visforce.runlog import RunLog
    from visforce.world import Setup

Array = NDArray[np.float64]


def _samples(duration: float, dt: float) -> int:
    """How many samples make ``duration`` (at least one)."""
    return max(1, int(math.ceil(duration / dt - 1e-9)))


def _first(mask: Array) -> int | None:
    idx = np.flatnonzero(mask)
    return int(idx[0]) if idx.size else None


def _sigma_min(J: Array) -> Array:
    """Smallest singular value of each (2, n) matrix in J : (N, 2, n), n >= 2."""
    if J.shape[2] == 2:  # through det J: no cancellation in det(J J^T) = det(J)^2
        F = np.einsum("kij,kij->k", J, J)
        det = J[:, 0, 0] * J[:, 1, 1] - J[:, 0, 1] * J[:, 1, 0]
        det2 = det * det
    else:
        G = np.einsum("kij,klj->kil", J, J)
        F = G[:, 0, 0] + G[:, 1, 1]
        det2 = G[:, 0, 0] * G[:, 1, 1] - G[:, 0, 1] * G[:, 1, 0]
    disc = np.sqrt(np.maximum(F * F - 4.0 * det2, 0.0))
    return np.sqrt(np.maximum(0.5 * (F - disc), 0.0))


@jit
def _jacobians_along(Q, theta, out):
    """``out[k] = J(Q[k]; theta[k])`` (:func:`visforce.core.planar.image_jac`) for every k."""
    for k in range(Q.shape[0]):
        image_jac(Q[k], theta[k], out[k])


@jit
def _clear_of(J, lim2):
    """Whether ``sigma_min(J)`` as :func:`_sigma_min` computes it is surely >= sqrt(lim2), for
    J (2, n): ``sigma_2^2 >= det(J J^T) / |J|_F^2`` (as ``sigma_1^2 <= |J|_F^2``), less a margin
    of ``1e-6 |J|_F^2`` that covers the rounding of both computations (that of
    :func:`_sigma_min` is at most ~1e-7 |J|_F^2: the square root of its discriminant's
    ~16 eps |J|_F^4). False for a non-finite J."""
    g00 = 0.0
    g11 = 0.0
    g01 = 0.0
    for j in range(J.shape[1]):
        g00 += J[0, j] * J[0, j]
        g11 += J[1, j] * J[1, j]
        g01 += J[0, j] * J[1, j]
    F = g00 + g11
    return (g00 * g11 - g01 * g01) / F - 1e-6 * F > lim2 * (1.0 + 1e-6)


@jit
def _both_jacobians_along(Q, theta_ki, theta_f, cp, sp, th, J_img, J_task, lim_img, lim_task):
    """``J_img[k] = J_hat(Q[k]; theta_ki[k])`` and ``J_task[k] = J_m(Q[k]; theta_f[k])`` (the
    structural form with the parameters ``[theta_f[k], theta_f[k]]``, built in ``th`` (2n,)),
    from one angle cache ``cp``, ``sp`` (n,) a sample: :func:`~visforce.core.planar.image_jac_c`
    gives :func:`~visforce.core.planar.image_jac`'s values from the same angles. Returns
    whether every sample is :func:`_clear_of` ``lim_img`` and ``lim_task`` (squared bounds)."""
    n = Q.shape[1]
    store = J_img.shape[0] == Q.shape[0]  # else J_img, J_task (1, 2, n): the bound only
    clear = True
    for k in range(Q.shape[0]):
        i = k if store else 0
        angles(Q[k], cp, sp)
        image_jac_c(cp, sp, theta_ki[k], J_img[i])
        for j in range(n):
            th[j] = theta_f[k, j]
            th[n + j] = theta_f[k, j]
        image_jac_c(cp, sp, th, J_task[i])
        if clear:
            clear = _clear_of(J_img[i], lim_img) and _clear_of(J_task[i], lim_task)
        elif not store:
            return False
    return clear


def _structural_jacobians(Q: Array, theta: Array) -> Array:
    """J(q; theta) of the planar n-link structural form (16) for many samples : (N, 2, n).

    Parameters
    ----------
    Q : (N, n) rad, relative joint angles
    theta : (N, 2n), the structural parameters (x factors, then y factors); the link lengths
        twice give the task Jacobian J_m
    """
    Q = np.ascontiguousarray(Q, dtype=float)
    theta = np.ascontiguousarray(theta, dtype=float)
    J = np.empty((Q.shape[0], 2, Q.shape[1]))
    _jacobians_along(Q, theta, J)
    return J


def _both_jacobians(Q: Array, theta_ki: Array, theta_f: Array, lim_img: float = 0.0,
                    lim_task: float = 0.0, store: bool = True
                    ) -> tuple[Array | None, Array | None, bool]:  # fmt: skip
    """(J_hat, J_m_hat, clear): (N, 2, n) each, bit for bit ``_structural_jacobians(Q,
    theta_ki)`` and ``_structural_jacobians(Q, np.hstack([theta_f, theta_f]))``, in one pass
    (each sample's sines and cosines computed once, no stacked copy); ``clear``: no sample's
    :func:`_sigma_min` can be below ``lim_img`` (px/rad) or ``lim_task`` (m/rad). With
    ``store=False`` only ``clear`` is computed (the Jacobians are None; the pass ends at the
    first sample not clear).

    Parameters
    ----------
    Q : (N, n) rad, relative joint angles
    theta_ki : (N, 2n) px, the image parameters
    theta_f : (N, n) m, the estimated link lengths
    """
    Q = np.ascontiguousarray(Q, dtype=float)
    N, n = Q.shape
    rows = N if store else 1
    J_img, J_task = np.empty((rows, 2, n)), np.empty((rows, 2, n))
    clear = _both_jacobians_along(
        Q, np.ascontiguousarray(theta_ki, dtype=float), np.ascontiguousarray(theta_f, dtype=float),
        np.empty(n), np.empty(n), np.empty(2 * n), J_img, J_task, float(lim_img) ** 2,
        float(lim_task) ** 2,
    )  # fmt: skip
    return (J_img, J_task, bool(clear)) if store else (None, None, bool(clear))


def one_sided(setup: Setup) -> bool:
    """Whether the run's plant is the one-sided MuJoCo contact (``plant.kind = "mujoco"``)."""
    return setup.scenario.values.get("plant", {}).get("kind") == "mujoco"


def contact_lost_mask(lam: Array, setup: Setup) -> Array:
    """(N,) bool: the samples the ``contact_lost`` test counts as lost.

    ``lambda < monitors.contact_lambda_min`` (N) on the rigid, two-sided plant; ``lambda <=
    contact_lambda_min`` on the one-sided MuJoCo plant, whose normal force is never negative and
    exactly 0 once the tip has left the surface (with the default minimum 0, ``<`` could never
    trip there). NaN counts as not lost.
    """
    lim = setup.scenario.values["monitors"]["contact_lambda_min"]
    lam = np.asarray(lam, dtype=float)
    return lam <= lim if one_sided(setup) else lam < lim


# at a tie (two "stop" monitors tripping at one sample) the earlier name here is reported: the
# alphabetical order the ties always had, with surface_pulls and contact_bounces last (a
# sustained pull or loss is contact_lost, a diverging run that also pulls is diverged)
PRECEDENCE = (
    "contact_lost",
    "diverged",
    "feature_lost",
    "rotation_singular",
    "singular",
    "surface_pulls",
    "contact_bounces",
)


def trips(log: RunLog, setup: Setup) -> dict[str, tuple[int, str]]:
    """For each active monitor that trips: (first sample index, reason).

    Never warns or raises on huge or non-finite samples (a diverged run's last ones).
    """
    with np.errstate(all="ignore"):
        return _trips(log, setup)


def _trips(log: RunLog, setup: Setup) -> dict[str, tuple[int, str]]:
    m = setup.scenario.values["monitors"]
    out: dict[str, tuple[int, str]] = {}
    N = len(log.t)
    if N == 0:
        return out
    lam = log["lam"]
    # every elementwise test in one compiled pass; the messages read the tripping sample
    W, H = setup.scenario.values["camera"]["image_size"]
    on = {k: m[k] != "off" for k in PRECEDENCE}

    def col(key: str, monitor: str) -> Array | None:  # a column the monitor reads, if it is on
        return log[key] if on[monitor] else None

    first, jump_max = first_trips(
        N, col("qd", "diverged"), col("tau", "diverged"), m["diverged_qd_max"],
        m["diverged_tau_max"], lam, m["contact_lambda_min"], one_sided(setup),
        _samples(m["contact_lost_time"], setup.dt) if on["contact_lost"] else None,
        _samples(m["surface_pulls_time"], setup.dt) if on["surface_pulls"] else None,
        col("x", "feature_lost"), (W, H), col("R_angle", "rotation_singular"),
        math.radians(m["rotation_max_deg"]),
        _samples(m["contact_bounces_time"], setup.dt)
        if on["contact_bounces"] and one_sided(setup) else None,
    )  # fmt: skip
    k = first[DIVERGED]
    if k is not None:
        qd_max, tau_max = np.max(np.abs(log["qd"][k])), np.max(np.abs(log["tau"][k]))
        out["diverged"] = (
            k,
            f"|qd| = {qd_max:.4g} rad/s, |tau| = {tau_max:.4g} N m beyond the bounds "
            f"({m['diverged_qd_max']:g} rad/s, {m['diverged_tau_max']:g} N m)",
        )
    k = first[LOST]
    if k is not None:
        need = _samples(m["contact_lost_time"], setup.dt)
        lim = m["contact_lambda_min"]
        out["contact_lost"] = (
            k,
            f"lambda <= {lim:g} N for {need * setup.dt:.3g} s in a row (lambda = "
            f"{lam[k]:.4g} N): the tool left the one-sided surface"
            if one_sided(setup)
            else f"lambda < {lim:g} N for {need * setup.dt:.3g} s in a row "
            f"(lambda = {lam[k]:.4g} N): the surface would have to pull",
        )
    k = first[PULLS]
    if k is not None:
        need = _samples(m["surface_pulls_time"], setup.dt)
        st = negative_stretches(lam[: k + 1], setup.dt)
        out["surface_pulls"] = (
            k,
            f"lambda < 0 on {need * setup.dt:.3g} s in total, in {st['stretches']} "
            f"stretch(es) (lambda = {lam[k]:.4g} N, min {float(np.min(lam[: k + 1])):.4g} N): "
            "the two-sided surface pulls, a real one would let go",
        )
    k = first[BOUNCES]
    if k is not None:
        need = _samples(m["contact_bounces_time"], setup.dt)
        starts = stretch_lengths(contact_lost_mask(lam[: k + 1], setup)).size
        out["contact_bounces"] = (
            k,
            f"lambda <= {m['contact_lambda_min']:g} N on {need * setup.dt:.3g} s in total, in "
            f"{starts} stretch(es) since t = 0: the tip keeps leaving the one-sided surface",
        )
    if m["singular"] != "off":
        found = _singular(log, setup, m)
        if found is not None:
            out["singular"] = found
    k = first[OUTSIDE]
    if k is not None:
        x = log["x"]
        out["feature_lost"] = (
            k,
            f"the feature at ({x[k, 0]:.1f}, {x[k, 1]:.1f}) px left the {W:g} x {H:g} image",
        )
    if m["rotation_singular"] != "off":
        a = log["R_angle"]
        lim_jump = math.radians(m["rotation_jump_deg"])
        k = first[ROTATED]
        # the wrapped jump |angle(exp(i da))| is never above |da| (to a few ulps): below the
        # limit with a margin, no jump trips and the complex exponential waits for a message
        maybe = not jump_max < lim_jump * (1.0 - 1e-9)
        if maybe or k is not None:
            jump = np.zeros(N)
            jump[1:] = np.abs(np.angle(np.exp(1j * np.diff(a))))
            if maybe:
                k = _first((jump > lim_jump) | (np.abs(a) > math.radians(m["rotation_max_deg"])))
        if k is not None:
            out["rotation_singular"] = (
                k,
                f"R d_hat at {math.degrees(a[k]):.1f} deg from d_hat "
                f"(changed {math.degrees(jump[k]):.1f} deg in one sample)",
            )
    return out


def _singular(log: RunLog, setup: Setup, m: dict[str, Any]) -> tuple[int, str] | None:
    """The ``singular`` monitor's first trip (sample, reason), or None."""
    from visforce.estimators.kinematics import StructuralImageJacobian  # noqa: PLC0415

    N = len(log.t)
    Q = log["q"]
    th_ki = log["theta_ki_hat"]
    model = getattr(setup.controller, "image_model", None)
    tf = log["theta_f_hat"]
    lim_img, lim_task = m["singular_image_min"], m["singular_task_min"]
    if isinstance(model, StructuralImageJacobian) and th_ki.shape[1] != 0:
        # a bound on sigma_min first: where no sample can trip, neither the Jacobians nor
        # their singular values are needed (the common case)
        if _both_jacobians(Q, th_ki, tf, lim_img, lim_task, store=False)[2]:
            return None
        J_img, J_task, _ = _both_jacobians(Q, th_ki, tf)  # one pass over the log's angles
        s_img, s_task = _sigma_min(J_img), _sigma_min(J_task)
    else:
        if th_ki.shape[1] == 0 or model is None:  # no estimated image Jacobian (baselines)
            s_img = np.full(N, np.inf)
        else:
            J = np.array([model.jacobian(q, th) for q, th in zip(Q, th_ki, strict=True)])
            s_img = _sigma_min(J)
        s_task = _sigma_min(_structural_jacobians(Q, np.hstack([tf, tf])))
    bad_img = s_img < lim_img
    bad_task = s_task < lim_task
    k = _first(bad_img | bad_task)
    if k is None:
        return None
    what = (
        f"sigma_min(J_hat) = {s_img[k]:.4g} px/rad"
        if bad_img[k]
        else f"sigma_min(J_m_hat) = {s_task[k]:.4g} m/rad"
    )
    return k, f"{what} below its threshold"


def unreachable_time(setup: Setup) -> tuple[float, str] | None:
    """The first control instant at which the desired path leaves the workspace, if any.

    The path is back-projected through the true camera; a point is infeasible when it is behind
    the lens or outside the annulus the planar n-link arm can reach,
    ``max(0, l_max - sum of the other lengths) <= |r| <= sum l_j`` (``|l1 - l2| .. l1 + l2``
    for two links).
    """
    N = int(round(setup.duration / setup.dt))
    t = np.arange(N) * setup.dt
    x_d, _, _ = setup.reference.path.samples(t)
    cam = setup.camera
    with np.errstate(all="ignore"):
        r = cam.back_project(x_d.T)
        den = cam.lens_distance(r)
    lengths = [float(v) for v in setup.plant.arm.link_lengths]
    outer = math.fsum(lengths)  # correctly rounded: l1 + l2 to the bit for two links
    j = int(np.argmax(lengths))
    inner = max(0.0, lengths[j] - math.fsum(lengths[:j] + lengths[j + 1 :]))  # |l1 - l2|
    rho = np.hypot(r[0], r[1])
    bad = ~np.isfinite(rho) | (den <= 0) | (rho > outer) | (rho < inner)
    k = _first(bad)
    if k is None:
        return None
    return float(t[k]), (
        f"the desired path leaves the workspace at t = {t[k]:.3f} s "
        f"(x_d = ({x_d[k, 0]:.1f}, {x_d[k, 1]:.1f}) px -> |r| = {rho[k]:.4f} m, "
        f"reach {inner:.3f}..{outer:.3f} m)"
    )


def apply(log: RunLog, setup: Setup) -> list[dict[str, Any]]:
    """Stop the log at the first "stop" monitor that trips; return every other trip as a warning.

    A stopped log is truncated after the tripping sample and its status and message are set. A
    run the loop already stopped (non-finite state, feature behind the camera) is relabelled only
    when a monitor tripped strictly earlier.
    """
    modes = setup.scenario.values["monitors"]
    found = trips(log, setup)
    rank = {name: i for i, name in enumerate(PRECEDENCE)}
    stops = [
        (k, rank.get(name, len(rank)), name, why)
        for name, (k, why) in found.items()
        if modes[name] == "stop"
    ]
    if stops:
        k, _, name, why = min(stops)
        if log.status == "completed" or k < len(log.t) - 1:
            n_rows = len(log.t)
            for key, v in list(log.data.items()):
                if isinstance(v, np.ndarray) and v.ndim >= 1 and v.shape[0] == n_rows:
                    log.data[key] = v[: k + 1]
            log.status = name
            log.message = f"t = {log.t[-1]:.4f} s: {why}"
    end = len(log.t) - 1
    return [
        {"monitor": name, "t": float(k * setup.dt), "message": why}
        for name, (k, why) in sorted(found.items(), key=lambda kv: kv[1][0])
        if k <= end and name != log.status
    ]
