"""The cross-key checks of a spatial scenario (:func:`check_world`), run by the loader after every
key is valid: they build the world once (:func:`visforce.spatial.world.build_world`) and look at
the start. Split from :mod:`visforce.spatial.world` by concept.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from visforce.scenario_input import ScenarioError
from visforce.spatial.belief_kernels import BLOCK
from visforce.spatial.logcols import check_log_memory, log_columns, row_floats
from visforce.spatial.regressor import n_theta_d
from visforce.spatial.schema import arm_info
from visforce.spatial.world import build_world, true_marker_offsets


def _feature_dof(offsets: np.ndarray) -> int:
    """Independent coordinates of P points rigid on the tool: 3 (one), 5 (collinear), 6."""
    if offsets.shape[0] == 1:
        return 3
    rel = offsets[1:] - offsets[0]
    return 5 if np.linalg.matrix_rank(rel, tol=1e-9) <= 1 else 6


def check_world(values: Mapping[str, Any]) -> None:
    """Cross-key consistency of a spatial scenario whose keys are each valid.

    Checks: the URDF loads (``robot.urdf``) and has ``robot.flange``; ``estimates.axes`` are
    distinct whole numbers; the features fit the arm, kappa = 2 (1 + markers) cameras <= n
    (``markers.offsets``) and no more than the tool's points can give independently
    (``camera.count``, ``markers.offsets``); region mode has markers (``markers.mode``); a
    structural normal model has a believed plane (``estimates.normal_model``); at least one
    control period (``sim.duration``); then the world is built
    (:func:`visforce.spatial.world.build_world`: the start reachable, ``robot.start_tip``;
    the path defined on the surface, ``task.path``) and at q0 every marker is in front of every
    camera and inside its image (``camera.positions``), the believed tip in front of every
    believed camera (``estimates.camera_position_error``) and the true feature Jacobian of full
    row rank (``markers.offsets``).

    Raises
    ------
    ScenarioError
        Naming the key at fault.
    """
    v = values
    info = arm_info(v)
    r, mk, e = v["robot"], v["markers"], v["estimates"]
    if r["flange"] not in info["frames"]:
        raise ScenarioError("robot.flange", f"unknown frame {r['flange']!r} of {info['name']}")
    axes = e["axes"]
    if any(a != int(a) for a in axes) or len(set(axes)) != len(axes):
        raise ScenarioError("estimates.axes", f"must be distinct whole numbers 0..2, got {axes}")
    n, C = info["n"], v["camera"]["count"]
    offsets = true_marker_offsets(v)
    P = offsets.shape[0]
    kappa = 2 * P * C
    if kappa > n:
        raise ScenarioError(
            "markers.offsets",
            f"kappa = 2 x {P} points x {C} cameras = {kappa} features exceed the arm's {n} "
            "joints (J_hat must have full row rank kappa <= n)",
        )
    dof = _feature_dof(offsets)
    if kappa > dof:
        raise ScenarioError(
            "camera.count" if C > 1 else "markers.offsets",
            f"kappa = {kappa} features of {P} point(s) rigid on the tool have at most {dof} "
            "independent coordinates: J is rank deficient (SPEC 8)",
        )
    for key, given in (
        ("markers.names", mk["names"]),
        ("estimates.marker_offsets", e["marker_offsets"]),
    ):
        if len(given) != P - 1:
            raise ScenarioError(key, f"must have {P - 1} entries (one per markers.offsets), "
                                f"got {len(given)}")  # fmt: skip
    if mk["mode"] == "region" and P == 1:
        raise ScenarioError("markers.mode", "region needs markers beyond the tip (markers.offsets)")
    if e["normal_model"] == "structural" and e["surface_kind"] != "plane":
        raise ScenarioError(
            "estimates.normal_model",
            f'structural needs a believed plane (estimates.surface_kind = "plane"), not a '
            f"{e['surface_kind']}: use rbf",
        )
    if v["sim"]["duration"] * v["sim"]["control_rate"] < 1.0:
        raise ScenarioError("sim.duration", "must last at least one control period")
    w = build_world(v)
    _check_log_memory(v, w, axes, P, C)
    P_true = w.marker_positions(w.q0)
    for ci, cam in enumerate(w.cameras):
        if not np.all(cam.in_image(P_true)):
            raise ScenarioError(
                "camera.positions", f"camera {ci} does not see every marker at the start"
            )
    for ci, cam in enumerate(w.cameras_hat):
        if not cam.depth(w.r_hat0) > 0.0:
            raise ScenarioError(
                "estimates.camera_positions",
                f"the believed tip is behind believed camera {ci} at the start",
            )
    J = np.empty((kappa, n))
    for j in range(n):
        dq = np.zeros(n)
        dq[j] = 1.0
        J[:, j] = w.features(w.q0, dq)[1]
    sv = np.linalg.svd(J, compute_uv=False)
    if not sv[-1] > 1e-6 * sv[0]:
        raise ScenarioError(
            "markers.offsets",
            f"the features are not independent at the start (singular values of J "
            f"{sv[-1]:.3g} to {sv[0]:.3g} px/rad)",
        )


def _check_log_memory(v: Mapping[str, Any], w: Any, axes: list, P: int, C: int) -> None:
    """The run's log within the memory budget (:func:`visforce.spatial.logcols.check_log_memory`),
    its columns sized as the belief sizes its parameter vectors."""
    p_f = len(axes)
    if v["estimates"]["normal_model"] == "structural":
        p_md = 3 + 3 * p_f
    else:
        p_md = 3 * (0 if w.rbf_centres is None else int(np.asarray(w.rbf_centres).shape[0]))
    cols = log_columns(w.n, w.kappa, P, p_f, BLOCK * P * C, p_md, n_theta_d(w.belief_arm, axes))
    rate = float(v["sim"]["control_rate"])
    check_log_memory(int(round(v["sim"]["duration"] * rate)), row_floats(cols, w.kappa), rate)
