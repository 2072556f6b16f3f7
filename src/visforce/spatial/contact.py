"""Contact figures of a spatial run, from the truth: penetration, slip and lost contact.

The same keys as a planar run's (:data:`visforce.analysis.metrics.CONTACT_METRICS`, defined in
:func:`visforce.analysis.metrics.contact_metrics`), for a URDF arm on the rigid plant or on
MuJoCo's one-sided contact, and the ``contact_lost`` warning of a spatial summary. Both plants
report lambda the same way (N, > 0 pushing the tool into free space), so these compare them.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from visforce.analysis.convergence import consecutive_trip, cumulative_trip, stretch_lengths
from visforce.analysis.metrics import CONTACT_METRICS, LAMBDA_WINDOW_START, STICK_SPEED

Array = NDArray[np.float64]

#: lambda at or below 0 N (one-sided plant) or below 0 N (rigid) this long in a row: contact lost
CONTACT_LOST_TIME = 0.02  # s, the planar monitor's default
CONTACT_BOUNCES_TIME = 0.02  # s in total, the planar contact_bounces monitor's default


def one_sided(world: Any) -> bool:
    """Whether the world's plant is MuJoCo's one-sided contact (``plant.kind = "mujoco"``)."""
    return world.values.get("plant", {}).get("kind") == "mujoco"


def slip_speed(arm: Any, surface: Any, Q: Array, Qd: Array, tip_radius: float = 0.0) -> Array:
    """The speed of the tool's material point at the contact along the true surface : (N,) m/s.

    ``v_c = J_m(q) qd + omega x (-rho d)``, the velocity of the point ``h(q) - rho d`` of the
    tool's tip sphere (radius ``rho``; 0 for the rigid plant's point tool) that touches the
    surface, ``omega = J_w(q) qd`` the last body's angular velocity and ``d`` the unit normal at
    h(q); its tangential part ``|(I - d d^T) v_c|`` is what Coulomb friction opposes.

    Parameters
    ----------
    arm : SpatialArm (the true arm), surface : a spatial surface (the true one)
    Q, Qd : (N, n) rad, rad/s
    tip_radius : float, m
    """
    Q = np.asarray(Q, dtype=float)
    Qd = np.asarray(Qd, dtype=float)
    out = np.empty(Q.shape[0])
    for k in range(Q.shape[0]):
        q, qd = Q[k], Qd[k]
        d = surface.normal(arm.tool_position(q))
        v = arm.tool_jacobian(q) @ qd
        if tip_radius != 0.0:
            _, _, Jw = arm.flange_jacobians(q)
            v = v + np.cross(Jw @ qd, -tip_radius * d)
        out[k] = np.linalg.norm(v - (v @ d) * d)
    return out


def lost_mask(lam: Array, world: Any) -> Array:
    """(N,) bool: lambda <= 0 on the one-sided MuJoCo plant (the tip has left: it reads 0),
    lambda < 0 on the rigid plant (the surface would have to pull). NaN counts as not lost."""
    lam = np.asarray(lam, dtype=float)
    return lam <= 0.0 if one_sided(world) else lam < 0.0


def contact_metrics(data: dict, world: Any) -> dict[str, float | None]:
    """``penetration_max_m``, ``penetration_late_max_m`` (the deepest the tool point went below
    the true surface, over the run and over t >= 0.1 s, from the logged signed distance),
    ``slip_distance_m`` (``sum |v_c| dt`` over the samples with lambda > 0, :func:`slip_speed`),
    ``stick_fraction`` (in-contact samples slower than 1 mm/s) and ``contact_lost_fraction``
    (samples at t >= 0.1 s that :func:`lost_mask` counts as lost). None for a run without
    samples (and where no sample is in contact, for ``stick_fraction``)."""
    t = np.asarray(data["t"], dtype=float)
    if t.size == 0:
        return {k: None for k in CONTACT_METRICS}
    lam = np.asarray(data["lam"], dtype=float)
    rho = float(getattr(world.plant, "tip_radius", 0.0)) if one_sided(world) else 0.0
    touching = lam > 0.0
    with np.errstate(all="ignore"):
        v = slip_speed(world.arm, world.surface, data["q"][touching], data["qd"][touching], rho)
        depth = -np.asarray(data["constraint"], dtype=float)
        lw = t >= LAMBDA_WINDOW_START
        lost = lost_mask(lam, world)[lw]
        out = {
            "penetration_max_m": max(0.0, float(np.nanmax(depth))),
            "penetration_late_max_m": max(0.0, float(np.nanmax(depth[lw]))) if lw.any() else None,
            "slip_distance_m": float(np.sum(v) * world.dt),
            "stick_fraction": float(np.mean(v < STICK_SPEED)) if v.size else None,
            "contact_lost_fraction": float(np.mean(lost)) if lost.size else None,
        }
    return {k: (x if x is None or np.isfinite(x) else None) for k, x in out.items()}


def contact_lost_warning(data: dict, world: Any) -> dict[str, Any] | None:
    """The summary's ``contact_lost`` warning: :func:`lost_mask` on :data:`CONTACT_LOST_TIME`
    in a row after 0.1 s (``{"monitor", "t", "message"}``), or None."""
    t = np.asarray(data["t"], dtype=float)
    lam = np.asarray(data["lam"], dtype=float)
    lw = t >= LAMBDA_WINDOW_START
    need = max(1, int(round(CONTACT_LOST_TIME / world.dt)))
    k = consecutive_trip(lost_mask(lam, world) & lw, need)
    if k is None:
        return None
    what = "<= 0 N: the tool left the one-sided surface" if one_sided(world) else (
        "< 0 N: the surface would have to pull")  # fmt: skip
    return {"monitor": "contact_lost", "t": float(t[k]),
            "message": f"lambda {what} for {need * world.dt:.3g} s in a row"}  # fmt: skip


def contact_bounces_warning(data: dict, world: Any) -> dict[str, Any] | None:
    """The summary's ``contact_bounces`` warning, on the one-sided MuJoCo plant only:
    :func:`lost_mask` after 0.1 s on :data:`CONTACT_BOUNCES_TIME` in total, however short each
    stretch (the planar ``contact_bounces`` monitor's test; ``{"monitor", "t", "message"}``), or
    None. A tip that keeps bouncing off never trips ``contact_lost``, which needs a stretch."""
    if not one_sided(world):
        return None
    t = np.asarray(data["t"], dtype=float)
    lost = lost_mask(np.asarray(data["lam"], dtype=float), world) & (t >= LAMBDA_WINDOW_START)
    need = max(1, int(round(CONTACT_BOUNCES_TIME / world.dt)))
    k = cumulative_trip(lost, need)
    if k is None:
        return None
    starts = stretch_lengths(lost[: k + 1]).size
    msg = (f"lambda <= 0 N on {need * world.dt:.3g} s in total after 0.1 s, in {starts} "
           "stretch(es): the tip keeps leaving the one-sided surface")  # fmt: skip
    return {"monitor": "contact_bounces", "t": float(t[k]), "message": msg}
