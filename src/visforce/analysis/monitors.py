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

from visforce.analysis.convergence import consecutive_trip, cumulative_trip, negative_stretches
from visforce.core.jit import jit
from visforce.core.planar import image_jac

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
# alphabetical order the ties always had, with surface_pulls last (a sustained pull is
# contact_lost, a diverging run that also pulls is diverged)
PRECEDENCE = (
    "contact_lost",
    "diverged",
    "feature_lost",
    "rotation_singular",
    "singular",
    "surface_pulls",
)


def trips(log: RunLog, setup: Setup) -> dict[str, tuple[int, str]]:
    """For each active monitor that trips: (first sample index, reason).

    Never warns or raises on huge or non-finite samples (a diverged run's last ones).
    """
    with np.errstate(all="ignore"):
        return _trips(log, setup)


def _trips(log: RunLog, setup: Setup) -> dict[str, tuple[int, str]]:
    from visforce.estimators.kinematics import StructuralImageJacobian  # noqa: PLC0415

    m = setup.scenario.values["monitors"]
    out: dict[str, tuple[int, str]] = {}
    N = len(log.t)
    if N == 0:
        return out
    if m["diverged"] != "off":
        qd_max = np.max(np.abs(log["qd"]), axis=1)
        tau_max = np.max(np.abs(log["tau"]), axis=1)
        k = _first((qd_max > m["diverged_qd_max"]) | (tau_max > m["diverged_tau_max"]))
        if k is not None:
            out["diverged"] = (
                k,
                f"|qd| = {qd_max[k]:.4g} rad/s, |tau| = {tau_max[k]:.4g} N m beyond the bounds "
                f"({m['diverged_qd_max']:g} rad/s, {m['diverged_tau_max']:g} N m)",
            )
    lam = log["lam"]
    if m["contact_lost"] != "off":
        need = _samples(m["contact_lost_time"], setup.dt)
        k = consecutive_trip(contact_lost_mask(lam, setup), need)
        if k is not None:
            lim = m["contact_lambda_min"]
            out["contact_lost"] = (
                k,
                f"lambda <= {lim:g} N for {need * setup.dt:.3g} s in a row (lambda = "
                f"{lam[k]:.4g} N): the tool left the one-sided surface"
                if one_sided(setup)
                else f"lambda < {lim:g} N for {need * setup.dt:.3g} s in a row "
                f"(lambda = {lam[k]:.4g} N): the surface would have to pull",
            )
    if m["surface_pulls"] != "off":
        need = _samples(m["surface_pulls_time"], setup.dt)
        neg = lam < 0.0
        k = cumulative_trip(neg, need)
        if k is not None:
            st = negative_stretches(lam[: k + 1], setup.dt)
            out["surface_pulls"] = (
                k,
                f"lambda < 0 on {need * setup.dt:.3g} s in total, in {st['stretches']} "
                f"stretch(es) (lambda = {lam[k]:.4g} N, min {float(np.min(lam[: k + 1])):.4g} N): "
                "the two-sided surface pulls, a real one would let go",
            )
    if m["singular"] != "off":
        c = setup.controller
        Q = log["q"]
        th_ki = log["theta_ki_hat"]
        model = getattr(c, "image_model", None)
        if th_ki.shape[1] == 0 or model is None:  # no estimated image Jacobian (baselines)
            s_img = np.full(N, np.inf)
        elif isinstance(model, StructuralImageJacobian):
            s_img = _sigma_min(_structural_jacobians(Q, th_ki))
        else:
            J = np.array([model.jacobian(q, th) for q, th in zip(Q, th_ki, strict=True)])
            s_img = _sigma_min(J)
        tf = log["theta_f_hat"]
        s_task = _sigma_min(_structural_jacobians(Q, np.hstack([tf, tf])))
        bad_img = s_img < m["singular_image_min"]
        bad_task = s_task < m["singular_task_min"]
        k = _first(bad_img | bad_task)
        if k is not None:
            what = (
                f"sigma_min(J_hat) = {s_img[k]:.4g} px/rad"
                if bad_img[k]
                else f"sigma_min(J_m_hat) = {s_task[k]:.4g} m/rad"
            )
            out["singular"] = (k, f"{what} below its threshold")
    if m["feature_lost"] != "off":
        W, H = setup.scenario.values["camera"]["image_size"]
        x = log["x"]
        k = _first((x[:, 0] < 0) | (x[:, 0] > W) | (x[:, 1] < 0) | (x[:, 1] > H))
        if k is not None:
            out["feature_lost"] = (
                k,
                f"the feature at ({x[k, 0]:.1f}, {x[k, 1]:.1f}) px left the {W:g} x {H:g} image",
            )
    if m["rotation_singular"] != "off":
        a = log["R_angle"]
        jump = np.zeros(N)
        jump[1:] = np.abs(np.angle(np.exp(1j * np.diff(a))))
        big = np.abs(a)
        k = _first(
            (jump > math.radians(m["rotation_jump_deg"]))
            | (big > math.radians(m["rotation_max_deg"]))
        )
        if k is not None:
            out["rotation_singular"] = (
                k,
                f"R d_hat at {math.degrees(a[k]):.1f} deg from d_hat "
                f"(changed {math.degrees(jump[k]):.1f} deg in one sample)",
            )
    return out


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
