"""A spatial scenario's world: the truth, the sensors, the desired paths and the belief's inputs.

:func:`build_world` turns the validated values of a spatial scenario
(:data:`visforce.spatial.schema.SPATIAL_SCHEMA`) into a :class:`SpatialWorld`: the TRUE arm
(with the grasped tool), plant, surface and cameras; the start posture q0 (damped Newton IK: the
tip on the true surface at ``robot.start_tip`` projected on it, the tool axis along
``robot.tool_direction``); the reference (:mod:`visforce.spatial.reference`); the sensors
(:mod:`visforce.spatial.sensors`); and what the controller may know, built from ``estimates.*``
only (plus the structure: URDF, flange, gravity, the marker count, the camera count and image
size, and the measured q0). Geometric problems are ScenarioErrors naming the key at fault.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from visforce.core.camera3 import AffineCamera, PinholeCamera
from visforce.scenario_input import ScenarioError
from visforce.spatial.arm import SpatialArm
from visforce.spatial.plant import SpatialPlant
from visforce.spatial.plant_keys import check_plant_keys
from visforce.spatial.reference import SpatialReference, SurfacePath, stack_features
from visforce.spatial.schema import IK_TOL
from visforce.spatial.sensors import SpatialSensors
from visforce.spatial.surfaces import Cylinder, Plane3, SineField, Sphere
from visforce.spatial.urdf import load_arm

Array = NDArray[np.float64]


def _unit(key: str, v: Any) -> Array:
    a = np.asarray(v, dtype=float)
    nrm = float(np.linalg.norm(a))
    if not nrm > 1e-9:
        raise ScenarioError(key, f"must be a nonzero direction, got {a.tolist()}")
    return a / nrm


def make_surface(kind: str, p: Mapping[str, Any], prefix: str) -> tuple[Any, dict]:
    """A surface object and its meta dict from plain parameters.

    ``p`` holds ``normal, point, centre, radius, axis`` (and the sine keys for the truth) as in
    the ``surface`` table; ``prefix`` names the keys in errors (``"surface."`` or
    ``"estimates.surface_"``).
    """
    if kind == "plane":
        nkey = "surface.normal" if prefix == "surface." else "estimates.normal"
        n = _unit(nkey, p["normal"])
        point = np.asarray(p["point"], dtype=float)
        meta = {"kind": "plane", "normal": n.tolist(), "point": point.tolist()}
        return Plane3(tuple(n), -float(n @ point)), meta
    if kind == "sphere":
        meta = {"kind": "sphere", "centre": list(p["centre"]), "radius": float(p["radius"])}
        return Sphere(tuple(p["centre"]), p["radius"]), meta
    if kind == "cylinder":
        a = _unit(prefix + "axis", p["axis"])
        meta = {"kind": "cylinder", "point": list(p["point"]), "axis": a.tolist(),
                "radius": float(p["radius"])}  # fmt: skip
        return Cylinder(tuple(p["point"]), tuple(a), p["radius"]), meta
    names = ("z0", "amplitude", "kx", "ky", "phase")
    meta = {"kind": "sine", **{k: float(p[k]) for k in names}}
    return SineField(*(p[k] for k in names)), meta


def _believed_params(e: Mapping[str, Any]) -> dict[str, Any]:
    return {"normal": e["normal"], "point": e["surface_point"], "centre": e["surface_centre"],
            "radius": e["surface_radius"], "axis": e["surface_axis"]}  # fmt: skip


def _per(value: Any, count: int) -> list[float]:
    return [float(value)] * count if np.ndim(value) == 0 else [float(x) for x in value]


def true_pinholes(v: Mapping[str, Any]) -> list[PinholeCamera]:
    """The true pinhole cameras (before any affine linearisation)."""
    c = v["camera"]
    C = c["count"]
    fx, fy, cx, cy = (_per(c[k], C) for k in ("fx", "fy", "cx", "cy"))
    cams = []
    for i in range(C):
        try:
            cams.append(
                PinholeCamera(
                    fx[i],
                    fy[i],
                    cx[i],
                    cy[i],
                    c["image_size"],
                    c["positions"][i],
                    look_at=c["look_at"][i],
                    up=c["up"],
                )
            )
        except ValueError as exc:  # fmt: skip
            raise ScenarioError("camera.look_at", f"camera {i}: {exc}") from None
    return cams


def believed_pinholes(v: Mapping[str, Any]) -> list[PinholeCamera]:
    """The estimated pinholes, from ``estimates.camera_*`` and the structure (``camera.count``,
    ``camera.image_size``, ``camera.up``) only."""
    c, e = v["camera"], v["estimates"]
    C = c["count"]
    fx, fy, cx, cy = (_per(e["camera_" + k], C) for k in ("fx", "fy", "cx", "cy"))
    roll = _per(e["camera_roll_deg"], C)
    cams = []
    for i in range(C):
        pos, look = e["camera_positions"][i], e["camera_look_at"][i]
        try:
            base = PinholeCamera(fx[i], fy[i], cx[i], cy[i], c["image_size"], pos, look_at=look,
                                 up=c["up"])  # fmt: skip
        except ValueError as exc:
            raise ScenarioError("estimates.camera_look_at", f"camera {i}: {exc}") from None
        a = math.radians(roll[i])
        Rz = np.array([[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0],
                       [0.0, 0.0, 1.0]])  # fmt: skip
        cams.append(PinholeCamera(base.fx, base.fy, base.cx, base.cy, c["image_size"], pos,
                                  rotation=Rz @ base.R))  # fmt: skip
    return cams


def solve_ik(arm: SpatialArm, target: Array, axis: Array, seed: Array, tol: float = IK_TOL,
             iters: int = 300) -> tuple[Array, float, float]:  # fmt: skip
    """Joint angles putting the tool point at ``target`` (3,) m with the flange z axis along
    the unit ``axis`` (3,): damped Newton steps ``dq = J^T (J J^T + mu^2 I)^-1 e`` on the
    stacked position and angular Jacobians from ``seed`` (n,) rad.

    Returns
    -------
    q : (n,) rad
    pos_err : float, m
    axis_err : float, rad (angle between the flange z axis and ``axis``)
    """
    q = np.array(seed, dtype=float)
    o = arm.tool_offset
    for _ in range(iters):
        R, Jf, Jw = arm.flange_jacobians(q)
        pf = arm.data.oMf[arm.flange_id].translation
        ro = R @ o
        e = np.concatenate([target - (pf + ro), np.cross(R[:, 2], axis)])
        if np.linalg.norm(e[:3]) < 1e-3 * tol and np.linalg.norm(e[3:]) < 1e-3 * tol:
            break
        skew = np.array([[0.0, -ro[2], ro[1]], [ro[2], 0.0, -ro[0]], [-ro[1], ro[0], 0.0]])
        J = np.vstack([Jf - skew @ Jw, Jw])
        mu2 = 1e-8 + 1e-4 * min(1.0, float(e @ e))
        dq = J.T @ np.linalg.solve(J @ J.T + mu2 * np.eye(6), e)
        big = float(np.abs(dq).max())
        q = q + (dq * (0.3 / big) if big > 0.3 else dq)
    R, p = arm.flange_pose(q)
    pos_err = float(np.linalg.norm(p + R @ o - target))
    axis_err = float(math.atan2(np.linalg.norm(np.cross(R[:, 2], axis)), R[:, 2] @ axis))
    return q, pos_err, axis_err


@dataclass
class SpatialWorld:
    """Everything a spatial run needs (see the module docstring; shapes in the comments)."""

    values: dict
    arm: SpatialArm  # the TRUE arm (with the tool mass)
    plant: SpatialPlant
    surface: Any
    surface_meta: dict
    cameras: list  # C true PinholeCamera / AffineCamera
    camera_positions: Array  # (C, 3) m
    image_size: list  # C [w, h] px
    markers: Array  # (P, 3) m TRUE offsets in the flange frame, row 0 the tip
    marker_names: list
    q0: Array  # (n,) rad
    qd0: Array  # (n,) rad/s
    p0: Array  # (3,) m the true start tip (on the true surface)
    kappa: int
    n_cameras: int
    n_markers: int
    region: dict | None
    reference: SpatialReference
    sensors: SpatialSensors
    belief_arm: SpatialArm
    markers_hat: Array  # (P, 3) m
    cameras_hat: list  # C PinholeCamera
    cameras_hat_affine: list  # C AffineCamera, linearised at r_hat0
    r_hat0: Array  # (3,) m believed tip at q0
    normal_hat: Array | None
    surface_hat: Any
    surface_hat_meta: dict
    rbf_centres: Array | None  # (N, 3) m
    rbf_width: float  # m
    axes: tuple
    dt: float
    duration: float
    substeps: int
    joint_limits: Array  # (n, 2) rad
    q_rest: Array  # (n,) rad
    q_span: Array  # (n,) rad
    truth_meta: dict
    _cache: dict = field(default_factory=dict, repr=False)

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.arm.n

    def marker_positions(self, q: Array) -> Array:
        """World positions (P, 3) m of the true markers (row 0 the tip) at q."""
        R, p = self.arm.flange_pose(np.asarray(q, dtype=float))
        return p + self.markers @ R.T

    def marker_states(self, q: Array, qd: Array) -> tuple[Array, Array]:
        """World positions (P, 3) m and velocities (P, 3) m/s of the true markers."""
        arm = self.arm
        R, Jf, Jw = arm.flange_jacobians(np.asarray(q, dtype=float))
        pf = arm.data.oMf[arm.flange_id].translation
        qd = np.asarray(qd, dtype=float)
        rel = self.markers @ R.T
        w = Jw @ qd
        vel = np.empty_like(rel)  # (Jf qd) + w x rel, the products of np.cross, unrolled
        x, y, z = rel[:, 0], rel[:, 1], rel[:, 2]
        vel[:, 0] = w[1] * z - w[2] * y
        vel[:, 1] = w[2] * x - w[0] * z
        vel[:, 2] = w[0] * y - w[1] * x
        vel += Jf @ qd
        return pf + rel, vel

    def features(self, q: Array, qd: Array) -> tuple[Array, Array]:
        """The TRUE image features x (kappa,) px and velocities xdot (kappa,) px/s (no noise),
        marker-major (row ``2 (k C + c) + {0 u, 1 v}``)."""
        P, V = self.marker_states(q, qd)
        x, xd = stack_features(self.cameras, P[:, None, :], V[:, None, :])
        return x[0], xd[0]

    def chain(self, q: Array) -> Array:
        """World positions (n + 3, 3) m: the base origin, the n joint origins, the flange and
        the tip (for the 3-D figure)."""
        arm = self.arm
        model, data = arm.model, arm.data
        pin.forwardKinematics(model, data, np.asarray(q, dtype=float))
        nj = model.njoints
        pts = np.zeros((nj + 2, 3))
        oMi = data.oMi
        for j in range(1, nj):
            pts[j] = oMi[j].translation
        pts[nj] = pin.updateFramePlacement(model, data, arm.flange_id).translation
        pts[nj + 1] = pin.updateFramePlacement(model, data, arm.tool_id).translation
        return pts


def _start(v: Mapping[str, Any], arm: SpatialArm, surface: Any) -> tuple[Array, Array]:
    """(p0, q0): the start tip on the true surface and the posture that reaches it."""
    r = v["robot"]
    try:
        p0 = surface.project(r["start_tip"])
    except ValueError as exc:
        msg = f"cannot be projected on the surface: {exc}"
        raise ScenarioError("robot.start_tip", msg) from None
    axis = _unit("robot.tool_direction", r["tool_direction"])
    q0, pe, ae = solve_ik(arm, p0, axis, np.asarray(r["start_posture"], dtype=float))
    if not (pe < IK_TOL and ae < IK_TOL):
        raise ScenarioError(
            "robot.start_tip",
            f"unreachable: the IK from robot.start_posture stops {pe:.3g} m and {ae:.3g} rad "
            f"from {np.round(p0, 4).tolist()} m with the tool along {np.round(axis, 3).tolist()}",
        )
    lim = np.asarray(r["joint_limits"], dtype=float)
    out = np.flatnonzero((q0 < lim[:, 0]) | (q0 > lim[:, 1]))
    if out.size:
        raise ScenarioError(
            "robot.start_tip",
            f"reached only outside robot.joint_limits (joints {(out + 1).tolist()} at "
            f"{np.round(q0[out], 3).tolist()} rad); move it or change robot.start_posture",
        )
    return p0, q0


def _path_kind(believed_kind: str, task_path: str) -> str:
    return {"plane": "line", "sphere": "arc"}.get(believed_kind, task_path)


def true_arm(v: Mapping[str, Any]) -> SpatialArm:
    """The TRUE arm of spatial scenario values: the URDF with the grasped tool (its offset, mass
    and centre of mass), the joint friction and gravity of ``robot.*``."""
    r = v["robot"]
    com = None if r["tool_com"] == "half" else r["tool_com"]
    return load_arm(r["urdf"], tool_offset=r["tool_offset"], tool_mass=r["tool_mass"],
                    tool_com=com, flange=r["flange"], damping=r["joint_friction"],
                    gravity=r["gravity"])  # fmt: skip


def true_marker_offsets(v: Mapping[str, Any]) -> Array:
    """(P, 3) m: the TRUE marker offsets in the flange frame, row 0 the tool point."""
    return np.array([v["robot"]["tool_offset"], *v["markers"]["offsets"]], dtype=float)


def build_world(values: Any) -> SpatialWorld:
    """The world of a validated spatial scenario (its ``values`` or the Scenario itself).

    Raises
    ------
    ScenarioError
        An unreachable start (``robot.start_tip``), a camera that cannot be built, a path the
        surface does not have (``task.path``) or one normal to it (``task.direction``).
    """
    v = values if isinstance(values, Mapping) else values.values
    r, s, c, mk, t, e = (v[k] for k in ("robot", "surface", "camera", "markers", "task",
                                        "estimates"))  # fmt: skip
    arm = true_arm(v)
    surface, meta = make_surface(s["kind"], s, "surface.")
    check_plant_keys(v)
    p0, q0 = _start(v, arm, surface)

    pinholes = true_pinholes(v)
    markers = true_marker_offsets(v)
    if v["plant"]["kind"] == "mujoco":  # the same arm, surface, markers on MuJoCo's contact
        from visforce.spatial.mujoco_plant import world_plant  # noqa: PLC0415 (mujoco: lazy)

        plant: Any = world_plant(v, arm, surface, pinholes, markers)
    else:
        plant = SpatialPlant(arm, surface, v["contact"]["friction"], v["contact"]["baumgarte"])
    cameras = pinholes if c["model"] == "pinhole" else [AffineCamera.from_pinhole(cam, p0)
                                                        for cam in pinholes]  # fmt: skip
    P, C = markers.shape[0], len(cameras)
    names = ["tip", *mk["names"]]

    R0, pf0 = arm.flange_pose(q0)
    W = (pf0 + markers @ R0.T) - p0
    try:
        path = SurfacePath(meta, p0, np.asarray(t["direction"], float), t["speed"], t["path"])
    except ValueError as exc:
        key = "task.direction" if "direction" in str(exc) else "task.path"
        raise ScenarioError(key, str(exc)) from None
    reference = SpatialReference(path, W, cameras, t["force_mean"], t["force_amplitude"],
                                 t["force_frequency"])  # fmt: skip

    # ---- the belief: estimates.* only (and structure)
    belief_arm = load_arm(r["urdf"], tool_offset=e["tool_offset"], tool_mass=0.0,
                          flange=r["flange"], damping=e["joint_friction"],
                          gravity=r["gravity"])  # fmt: skip
    markers_hat = np.array([e["tool_offset"], *e["marker_offsets"]], dtype=float)
    r_hat0 = belief_arm.tool_position(q0)
    cams_hat = believed_pinholes(v)
    try:
        cams_hat_aff = [cam.affine_at(r_hat0) for cam in cams_hat]
    except ValueError as exc:
        raise ScenarioError("estimates.camera_positions", str(exc)) from None
    surface_hat, meta_hat = make_surface(e["surface_kind"], _believed_params(e),
                                         "estimates.surface_")  # fmt: skip
    normal_hat = np.asarray(meta_hat["normal"]) if e["surface_kind"] == "plane" else None
    centres = None
    if e["normal_model"] == "rbf":
        key = "estimates.surface_centre" if e["surface_kind"] != "plane" else "estimates.normal"
        try:
            start_hat = surface_hat.project(r_hat0)
            bpath = SurfacePath(
                meta_hat,
                start_hat,
                np.asarray(t["direction"], float),
                t["speed"],
                _path_kind(e["surface_kind"], t["path"]),
            )
        except ValueError as exc:  # fmt: skip
            raise ScenarioError(key, f"no believed path for the RBF centres: {exc}") from None
        tc = np.linspace(0.0, v["sim"]["duration"], v["rbf"]["count"])
        centres = bpath.state(tc)[0]

    dt = 1.0 / v["sim"]["control_rate"]
    noise = v["noise"]
    on = noise["enabled"]
    lim = np.asarray(r["joint_limits"], dtype=float)
    qr = v["controller"]["q_rest"]
    q_rest = lim.mean(axis=1) if qr == "mid" else np.asarray(qr, dtype=float)
    region = None
    if mk["mode"] == "region":
        region = {"markers": list(range(1, P)), "rho_px": v["region"]["rho"],
                  "k": v["region"]["k"]}  # fmt: skip

    world = SpatialWorld(
        values=v, arm=arm, plant=plant, surface=surface, surface_meta=meta, cameras=cameras,
        camera_positions=np.array([cam.position for cam in pinholes]),
        image_size=[list(map(int, c["image_size"]))] * C, markers=markers, marker_names=names,
        q0=q0, qd0=np.zeros(arm.n), p0=p0, kappa=2 * P * C, n_cameras=C, n_markers=P,
        region=region, reference=reference, sensors=None,  # type: ignore[arg-type]
        belief_arm=belief_arm, markers_hat=markers_hat, cameras_hat=cams_hat,
        cameras_hat_affine=cams_hat_aff, r_hat0=r_hat0, normal_hat=normal_hat,
        surface_hat=surface_hat, surface_hat_meta=meta_hat, rbf_centres=centres,
        rbf_width=float(v["rbf"]["width"]), axes=tuple(int(a) for a in e["axes"]), dt=dt,
        duration=float(v["sim"]["duration"]), substeps=int(v["sim"]["substeps"]),
        joint_limits=lim, q_rest=q_rest, q_span=lim[:, 1] - lim[:, 0],
        truth_meta={
            "tool_offset": list(r["tool_offset"]), "tool_mass": r["tool_mass"],
            "tool_com": (np.asarray(r["tool_offset"]) / 2).tolist() if r["tool_com"] == "half"
            else r["tool_com"],
            "normal": meta["normal"] if meta["kind"] == "plane" else None, "surface": meta,
            "joint_friction": arm.damping.tolist(), "contact_friction": v["contact"]["friction"],
            "markers": markers.tolist(), "camera_model": c["model"],
        },
    )  # fmt: skip
    sens = v["sensors"]
    if v["plant"]["kind"] == "mujoco":
        from visforce.spatial.rendered import world_sensors  # noqa: PLC0415 (mujoco: lazy)

        world.sensors = world_sensors(v, world, pinholes)
        return world
    world.sensors = SpatialSensors(
        world.features, world.kappa, dt, noise["image_sigma"] if on else 0.0,
        noise["force_sigma"] if on else 0.0, noise["force_bias"], sens["image_velocity"],
        sens["image_velocity_cutoff"], sens["image_error_cutoff"], v["sim"]["seed"],
    )  # fmt: skip
    return world
