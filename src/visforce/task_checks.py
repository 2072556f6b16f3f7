"""Whole-scenario checks made before any run: the task (the run's length and its log's memory
are :mod:`visforce.log_budget`'s).

- :func:`check_consistency`: the cross-key checks (masses per link, what arms of n != 2 links
  cannot use, camera depths, the start point in view, in reach and on the surface, q_rest within
  the joint limits, a ``"surface"`` path that can be driven, the path).
- :func:`check_mujoco_keys`: the MuJoCo plant's and the rendered features' keys (planar and
  spatial).
- :func:`path_off_surface`: whether the desired image path x_d(t), back-projected through the true
  camera, stays on the true surface (within :data:`PATH_TOLERANCE`) over the whole run, sampled
  every :data:`PATH_CHECK_STEP` and at the end, up to where it leaves the camera's view or the
  arm's reach (the ``unreachable`` monitor's business). ``task.path_check = "refuse"`` turns a
  finding into a :class:`~visforce.scenario.ScenarioError` on ``task.image_path`` (exit code 2),
  ``"warn"`` into a run warning (monitor ``path_off_surface``, see :func:`path_warnings`),
  ``"off"`` skips it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from visforce.scenario_input import ScenarioError

#: Path check: sampling interval of x_d(t), s, and the allowed distance from the surface, m.
PATH_CHECK_STEP = 0.01
PATH_TOLERANCE = 1e-6
_CHUNK = 200_000  # path samples checked at once (bounded memory for long runs)


# --------------------------------------------------------------------------- the task
#: The most weights the neural dynamics (57) may have (its L_d is a dense p x p matrix)
MAX_DYNAMICS_WEIGHTS = 2000


def check_neural_dynamics(v: Mapping[str, Any]) -> None:
    """``estimates.dynamics = "rbf"``: the law only (the baselines need the structural
    regressor), a rate range with low < high, and at most :data:`MAX_DYNAMICS_WEIGHTS`
    weights."""
    from visforce.scenario_schema import theta_d_size  # noqa: PLC0415

    if v["controller"]["kind"] != "cheah2010":
        raise ScenarioError(
            "estimates.dynamics",
            f"rbf (the neural dynamics of eq. 57) is for the paper's law only; controller.kind "
            f"{v['controller']['kind']!r} needs the structural regressor (zero or true)",
        )
    lo, hi = v["dynamics_rbf"]["qd_range"]
    if not lo < hi:
        raise ScenarioError("dynamics_rbf.qd_range", f"needs low < high, got [{lo}, {hi}]")
    p = theta_d_size(v)
    if p > MAX_DYNAMICS_WEIGHTS:
        raise ScenarioError(
            "dynamics_rbf.counts",
            f"gives {p} weights (more than {MAX_DYNAMICS_WEIGHTS}, whose dense L_d costs "
            "p^2 per sample); use fewer units (dynamics_rbf.counts, dynamics_rbf.qd_counts)",
        )


def check_consistency(v: Mapping[str, Any]) -> None:
    """Cross-key checks: masses per link, camera, reachability, start on the surface, the path.

    Raises
    ------
    ScenarioError
        On the key at fault; ``task.image_path`` when x_d leaves the true surface
        (:func:`check_path`).
    """
    from visforce.world import true_camera, true_surface  # noqa: PLC0415 (light import)

    n = len(v["robot"]["link_lengths"])
    if len(v["robot"]["link_masses"]) != n:
        raise ScenarioError("robot.link_masses", f"must have {n} entries (one per link)")
    if v["estimates"]["dynamics"] == "rbf":
        check_neural_dynamics(v)
    check_mujoco_keys(v)
    if n != 2:
        check_n_links(v)
    cam = true_camera(v)
    est_f, est_z = v["estimates"]["focal_length"], v["estimates"]["depth"]
    if est_z <= est_f:
        raise ScenarioError("estimates.depth", "must exceed estimates.focal_length")
    if v["camera"]["depth"] <= v["camera"]["focal_length"]:
        raise ScenarioError("camera.depth", "must exceed camera.focal_length")
    try:
        r0 = cam.back_project(v["task"]["image_start"])
    except ZeroDivisionError:
        raise ScenarioError("task.image_start", "has no point of the robot plane") from None
    if not np.all(np.isfinite(r0)) or cam.lens_distance(r0) <= 0:
        raise ScenarioError("task.image_start", "is not in front of the camera")
    W, H = v["camera"]["image_size"]
    u0, v0 = v["task"]["image_start"]
    if not (0.0 <= u0 <= W and 0.0 <= v0 <= H):
        raise ScenarioError(
            "task.image_start",
            f"({u0:g}, {v0:g}) px is outside the {W:g} x {H:g} image (camera.image_size)",
        )
    inner, reach = reach_annulus(v["robot"]["link_lengths"])
    if math.hypot(*r0) > reach or math.hypot(*r0) < inner:
        raise ScenarioError(
            "task.image_start",
            f"back-projects to r = ({r0[0]:.4g}, {r0[1]:.4g}) m, outside the arm's reach",
        )
    dist = true_surface(v).distance(r0)
    if abs(dist) > 1e-6:
        raise ScenarioError(
            "task.image_start",
            f"back-projects to r = ({r0[0]:.4g}, {r0[1]:.4g}) m, {dist:.3g} m off the surface "
            "(the start point must lie on it; check surface.* and camera.*)",
        )
    check_joint_rest(v)
    if v["task"]["image_path"] == "surface":
        from visforce.world import image_path  # noqa: PLC0415

        try:
            image_path(v, cam)
        except ValueError as exc:
            raise ScenarioError("task.image_path", f'"surface": {exc}') from None
    check_path(v)  # x_d on the true surface over the whole run (task.path_check)


def check_times(duration: float, step: float = PATH_CHECK_STEP) -> np.ndarray:
    """The instants the path check samples: every ``step`` from 0, and the end : (N,) s."""
    t = np.arange(0.0, duration, step)
    return np.append(t, duration) if t.size == 0 or t[-1] < duration else t


def reach_annulus(lengths: Any) -> tuple[float, float]:
    """The radii ``(inner, outer)`` m that a planar arm's tool can reach: ``outer = sum l``,
    ``inner = max(0, l_max - (sum l - l_max))`` (``|l1 - l2|`` for two links).

    Parameters
    ----------
    lengths : (n,) m, the link lengths
    """
    lengths = [float(x) for x in lengths]
    outer = float(sum(lengths))
    if len(lengths) == 2:
        inner = abs(lengths[0] - lengths[1])
    else:  # as monitors.unreachable_time
        j = int(np.argmax(lengths))
        inner = max(0.0, lengths[j] - math.fsum(lengths[:j] + lengths[j + 1 :]))
        outer = math.fsum(lengths)
    return float(inner), outer


def check_n_links(v: Mapping[str, Any]) -> None:
    """What an arm of n != 2 links cannot use: the RBF models (their ``rbf.q1_range``,
    ``q2_range`` grid is two-dimensional) and the baselines (two-link closed forms).

    Raises
    ------
    ScenarioError
        On ``estimates.image_model``, ``estimates.normal_model`` or ``controller.kind``.
    """
    n = len(v["robot"]["link_lengths"])
    for key in ("image_model", "normal_model"):
        if v["estimates"][key] == "rbf":
            raise ScenarioError(
                f"estimates.{key}",
                f'"rbf" is for two-link arms (its centres span q1 and q2), not {n} links: '
                'use "structural"',
            )
    if v["controller"]["kind"] != "cheah2010":
        raise ScenarioError(
            "controller.kind",
            f'the baselines are two-link controllers, not {n} links: use "cheah2010"',
        )


def check_joint_rest(v: Mapping[str, Any]) -> None:
    """A ``controller.q_rest`` list must lie within ``robot.joint_limits``.

    Raises
    ------
    ScenarioError
        On ``controller.q_rest``, naming the joint and its limits.
    """
    rest = v["controller"]["q_rest"]
    if rest == "mid":
        return
    for i, (r, (lo, hi)) in enumerate(zip(rest, v["robot"]["joint_limits"], strict=True)):
        if not lo <= r <= hi:
            raise ScenarioError(
                "controller.q_rest",
                f"joint {i + 1}: {r:g} rad is outside robot.joint_limits [{lo:g}, {hi:g}] rad",
            )


def path_off_surface(
    values: Mapping[str, Any], tolerance: float = PATH_TOLERANCE
) -> tuple[float, float, str] | None:
    """Where the desired image path leaves the true surface, if it does.

    x_d(t) is sampled at :func:`check_times`, back-projected through the true camera, and its
    signed distance ``Psi / |grad Psi|`` to the true surface compared with ``tolerance``. The
    check covers the run up to the first sample that is behind the lens or outside the arm's
    reach (from there the ``unreachable`` monitor names the time). A ``"surface"`` path that
    cannot be continued inside the workspace (no surface point images on its image line: its
    Newton solve failed, x_d = NaN) is a finding too.

    Parameters
    ----------
    values : mapping, a scenario's nested values (fields checked, the start point on the surface)
    tolerance : float, m

    Returns
    -------
    None, or (t, distance, message)
        The first sample beyond the tolerance (s, m; NaN distance for a path that cannot be
        continued) and a message that also gives the largest distance found.
    """
    from visforce.trajectory import surface_terms  # noqa: PLC0415
    from visforce.world import image_path, true_camera, true_surface  # noqa: PLC0415

    cam = true_camera(values)
    surf = true_surface(values)
    path = image_path(values, cam)
    inner, outer = reach_annulus(values["robot"]["link_lengths"])
    times = check_times(values["sim"]["duration"])
    first = None  # (t, dist, x, r) of the first sample beyond the tolerance
    worst = (0.0, 0.0)  # (t, dist) of the largest distance checked
    lost_at = None  # t where a "surface" path could not be continued inside the workspace
    for lo in range(0, times.size, _CHUNK):
        t = times[lo : lo + _CHUNK]
        with np.errstate(all="ignore"):
            x, _, _ = path.samples(t)
            r = cam.back_project(x.T)
            den = cam.lens_distance(r)
            psi, gx, gy = surface_terms(surf, r[0], r[1])[:3]
            dist = np.abs(psi / np.hypot(gx, gy))
            rho = np.hypot(r[0], r[1])
        lost = ~np.all(np.isfinite(x), axis=1)
        inside = ~lost & (den > 0) & (rho <= outer) & (rho >= inner)
        end = t.size if np.all(inside) else int(np.argmin(inside))  # first sample not inside
        if end > 0:
            d = np.where(np.isfinite(dist[:end]), dist[:end], np.inf)
            k = int(np.argmax(d))
            if d[k] > worst[1]:
                worst = (float(t[k]), float(d[k]))
            bad = ~(dist[:end] <= tolerance)
            if first is None and np.any(bad):
                k = int(np.argmax(bad))
                first = (float(t[k]), float(dist[k]), x[k], r[:, k])
        if end < t.size:  # out of view or reach from here: the unreachable monitor's business
            lost_at = float(t[end]) if lost[end] and hasattr(path, "axis") else None
            break
    if first is not None:
        t_bad, d_bad, x_bad, r_bad = first
        msg = (
            f"x_d leaves the true surface at t = {t_bad:.3f} s: x_d = ({x_bad[0]:.1f}, "
            f"{x_bad[1]:.1f}) px back-projects to r = ({r_bad[0]:.4g}, {r_bad[1]:.4g}) m, "
            f"{d_bad:.3g} m off it (tolerance {tolerance:g} m; at most {worst[1]:.3g} m, at "
            f't = {worst[0]:.3f} s); set task.image_path = "surface" to follow the surface\'s '
            'image, or task.path_check = "warn" / "off"'
        )
        return t_bad, d_bad, msg
    if lost_at is not None:
        axis = getattr(path, "axis", 0)
        w = path.start[axis] + getattr(path, "rate", 0.0) * lost_at
        msg = (
            f"the path along the surface's image cannot be continued at t = {lost_at:.3f} s: "
            f"no point of the surface in front of the lens images at {'xy'[axis]} = {w:.1f} px "
            "(check task.image_velocity and sim.duration)"
        )
        return lost_at, float("nan"), msg
    return None


def check_path(values: Mapping[str, Any]) -> None:
    """``task.path_check = "refuse"``: refuse a path that leaves the true surface.

    Raises
    ------
    ScenarioError
        On key ``task.image_path``, saying when and by how much.
    """
    if values["task"].get("path_check", "refuse") != "refuse":
        return
    found = path_off_surface(values)
    if found is not None:
        raise ScenarioError("task.image_path", found[2])


def path_warnings(values: Mapping[str, Any]) -> list[dict[str, Any]]:
    """``task.path_check = "warn"``: the finding as a run warning (else an empty list).

    Returns
    -------
    list of dict
        ``[{"monitor": "path_off_surface", "t": s, "message": str}]`` or ``[]``.
    """
    if values["task"].get("path_check", "refuse") != "warn":
        return []
    found = path_off_surface(values)
    if found is None:
        return []
    return [{"monitor": "path_off_surface", "t": found[0], "message": found[2]}]


def check_mujoco_keys(v: Mapping[str, Any]) -> None:
    """The cross-key checks of ``plant.*`` and ``sensors.features``, for planar and spatial
    scenarios alike: rendered features need the MuJoCo plant, ``frames`` needs rendered
    features, the MuJoCo plant has no viscous B_t (``contact.friction = 0``) and its
    ``plant.timestep`` divides the control period (else the plant's time would drift from the
    controller's: ``round(dt / timestep)`` steps of ``timestep`` each period).

    Raises
    ------
    ScenarioError
        On the key at fault.
    """
    p, sens = v["plant"], v["sensors"]
    if sens["features"] == "rendered" and p["kind"] != "mujoco":
        raise ScenarioError(
            "sensors.features", "rendered features need the MuJoCo plant (plant.kind = mujoco)"
        )
    if sens["image_velocity"] == "frames" and sens["features"] != "rendered":
        raise ScenarioError(
            "sensors.image_velocity",
            "frames is the rendered features' velocity "
            "(sensors.features = rendered); use filtered, difference or true",
        )
    if p["kind"] != "mujoco":
        return
    if v["contact"]["friction"] != 0.0:
        raise ScenarioError(
            "contact.friction",
            f"{v['contact']['friction']} N s/m: the MuJoCo plant has no viscous tangential "
            "friction B_t; set contact.friction = 0 (its tangential friction is Coulomb's, "
            "plant.friction)",
        )
    dt = 1.0 / v["sim"]["control_rate"]
    steps = dt / p["timestep"]
    if round(steps) < 1 or abs(steps - round(steps)) > 1e-9 * steps:
        raise ScenarioError(
            "plant.timestep",
            f"{p['timestep']:g} s must divide the control period 1 / sim.control_rate = "
            f"{dt:g} s into whole steps (it gives {steps:.6g})",
        )
    from visforce.mujoco_mjcf import contact_options  # noqa: PLC0415 (the plants' own rule)

    try:
        contact_options(tip_radius=p["tip_radius"], solref=p["solref"], solimp=p["solimp"],
                        friction=p["friction"], timestep=p["timestep"])  # fmt: skip
    except ValueError as exc:  # the message starts with the argument's name
        raise ScenarioError(f"plant.{str(exc).split()[0]}", str(exc)) from None
