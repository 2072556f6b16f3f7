"""The MJCF (MuJoCo XML) of a spatial world: :func:`spatial_mjcf` writes the URDF arm of a
:class:`~visforce.spatial.arm.SpatialArm` (its Pinocchio model, the truth) and its contact
surface (``visible=True``: lit links and the tool too, the scene of
:func:`visforce.spatial.video_scene.spatial_video_scene`).

The tree is Pinocchio's, not the URDF's: a body per joint of the reduced model (the Panda's locked
fingers merged into link 7), placed at the joint's placement in its parent joint's frame, with
the joint's own axis (its motion subspace) and an explicit inertial equal to Pinocchio's (mass,
centre of mass, full rotational inertia about it via ``fullinertia``; the grasped tool's inertia
is in the last body as in the truth). So MuJoCo's mass matrix and bias forces are Pinocchio's
CRBA and RNEA (tests/test_spatial_mujoco.py: to ~1e-12 relative). The hinges' damping is the
diagonal joint friction B; the joint limits are not written (the rigid plant has none either:
``robot.joint_limits`` are for psi and the figures only). Gravity is the arm's.

Only the tool tip collides: a sphere of radius ``tip_radius`` centred at the tool point (the
``visforce_tool`` frame) against the surface geometry, whose every point is moved by
``tip_radius`` into the solid (``Psi < 0``), so the sphere touches it exactly when ``Psi(h(q)) =
0``: a :class:`~visforce.spatial.surfaces.Plane3` is a MuJoCo plane (a half-space for collision)
with its z axis along the normal; a :class:`~visforce.spatial.surfaces.Sphere` (free space
outside) a sphere geom of radius ``radius - tip_radius`` (the tip presses on it from outside).
Other surfaces are refused (ValueError). Sites ``tip`` and ``marker<k>`` mark the tool point
and the markers (flange-frame offsets, row 0 the tip), for the analytic features.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from visforce.mujoco_mjcf import contact_options
from visforce.spatial.arm import SpatialArm
from visforce.spatial.surfaces import Plane3, Sphere

Array = NDArray[np.float64]

#: the markers' colours, one per marker (emission 1 renders them pure on black)
MARKER_COLORS = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (1.0, 1.0, 0.0),
                 (1.0, 0.0, 1.0), (0.0, 1.0, 1.0))  # fmt: skip
#: marker radius of the video scene, m: wider than the 6 mm tool shaft that passes through them
VIDEO_MARKER_RADIUS = 0.009


def _f(v: ArrayLike) -> str:
    return " ".join(repr(float(x)) for x in np.asarray(v, dtype=np.float64).reshape(-1))


def _tangents(n: Array) -> tuple[Array, Array]:
    """Unit e1, e2 with e1 x e2 = n (unit n)."""
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(a, n)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(n, e1)


def _joint_axis(arm: SpatialArm, j: int) -> Array:
    """The unit rotation axis of joint j in its own frame (ValueError for a non-revolute one)."""
    d = arm.model.createData()
    pin.forwardKinematics(arm.model, d, pin.neutral(arm.model))
    S = np.asarray(d.joints[j].S, dtype=float).reshape(6)
    w = S[3:]
    if np.linalg.norm(S[:3]) > 1e-12 or not abs(np.linalg.norm(w) - 1.0) < 1e-9:
        raise ValueError(f"arm: joint {arm.model.names[j]!r} is not a revolute joint")
    return w


def marker_placements(arm: SpatialArm, markers: ArrayLike | None) -> Array:
    """Marker offsets (P, 3) m in the flange frame -> positions (P, 3) m in the frame of the
    flange's parent joint (the last body); None: the tool point alone."""
    fr = arm.model.frames[arm.flange_id]
    P = np.atleast_2d(arm.tool_offset if markers is None else np.asarray(markers, dtype=float))
    if P.ndim != 2 or P.shape[1] != 3 or P.shape[0] < 1 or not np.all(np.isfinite(P)):
        raise ValueError(f"markers must be (P, 3) finite flange-frame offsets (m), got {P.shape}")
    return P @ fr.placement.rotation.T + fr.placement.translation


def _surface_geom(surface, rho: float, attrs: str) -> str:
    if isinstance(surface, Plane3):
        n = np.asarray(surface.n, dtype=float)
        p0 = -(surface.c + rho) * n  # the plane Psi = -rho
        e1, e2 = _tangents(n)
        return (f'<geom name="surface" type="plane" size="3 3 0.01" pos="{_f(p0)}" '
                f'xyaxes="{_f(e1)} {_f(e2)}" {attrs}/>')  # fmt: skip
    if isinstance(surface, Sphere):
        if not surface.radius > rho:
            raise ValueError(f"tip_radius {rho} m must be below the sphere's radius "
                             f"{surface.radius} m")  # fmt: skip
        return (f'<geom name="surface" type="sphere" size="{_f(surface.radius - rho)}" '
                f'pos="{_f(surface.centre)}" {attrs}/>')  # fmt: skip
    raise ValueError(
        f"surface: the MuJoCo plant has plane and sphere surfaces, not {type(surface).__name__}"
    )


def _colors(marker_colors: ArrayLike | None, P: int) -> Array | None:
    if marker_colors is None:
        return None
    c = np.asarray(marker_colors, dtype=float)
    if c.shape != (P, 3) or not np.all(np.isfinite(c)) or np.any((c < 0) | (c > 1)):
        raise ValueError(f"marker_colors must be ({P}, 3) RGB in [0, 1] (one per marker), "
                         f"got shape {c.shape}")  # fmt: skip
    return c


def spatial_mjcf(
    arm: SpatialArm,
    surface,
    *,
    markers: ArrayLike | None = None,
    marker_colors: ArrayLike | None = None,
    marker_radius: float = 0.004,
    cameras_xml: str = "",
    visible: bool = False,
    **contact,
) -> str:
    """MJCF of the arm (the truth, with its grasped tool) and its contact surface.

    Parameters
    ----------
    arm : SpatialArm
        Its revolute joints, placements, inertias, B (must be diagonal) and gravity are used.
    surface : Plane3 or Sphere
    markers : (P, 3) m, optional
        Flange-frame offsets of the markers, row 0 the tool point (default: the tool point
        alone); sites ``marker0`` .. ``marker<P-1>``.
    **contact
        ``tip_radius`` (m, the tool-tip sphere, centred at the tool point), ``solref``,
        ``solimp``, ``friction``, ``timestep`` (s), ``integrator``:
        :func:`visforce.mujoco_mjcf.contact_options` (defaults, units and checks there).
    marker_colors : (P, 3) RGB in [0, 1], optional
        Emissive marker spheres (``marker<k>`` geoms, radius ``marker_radius`` m, no collision)
        at the markers, the headlight off and the tip and surface geoms in group 3 (hidden by a
        renderer's default options: nothing occludes a marker, the background is black). The
        physics is unchanged.
    cameras_xml : str
        ``<camera>`` elements (:func:`visforce.render.camera_to_mjcf`) for the worldbody.
    visible : bool
        Lit, coloured link capsules, tool shaft and surface (no collision) for a video; for
        the feature cameras leave it False.

    Returns
    -------
    str
        The XML (``mujoco.MjModel.from_xml_string`` compiles it). ValueError names a bad
        argument (a non-diagonal B, a surface kind MuJoCo is not given, a non-revolute joint).
    """
    tip_radius, solref, solimp, friction, timestep, integrator = contact_options(**contact)
    if not isinstance(cameras_xml, str) or (
        cameras_xml.strip() and not cameras_xml.strip().startswith("<camera")
    ):
        raise ValueError("cameras_xml must be a string of <camera> elements")
    if not (math.isfinite(marker_radius) and marker_radius > 0):
        raise ValueError(f"marker_radius must be a positive length (m), got {marker_radius!r}")
    B = arm.B
    if np.any(np.abs(B - np.diag(np.diag(B))) > 0):
        raise ValueError("arm: the joint friction B must be diagonal for MuJoCo's joint damping")
    model = arm.model
    mk = marker_placements(arm, markers)
    colors = _colors(marker_colors, mk.shape[0])
    hide = ' group="3"' if colors is not None or visible else ""
    condim = 1 if friction == 0.0 else 3
    contact = (f'contype="1" conaffinity="1" condim="{condim}" friction="{_f(friction)} 0 0" '
               f'solref="{_f(solref)}" solimp="{_f(solimp)}"{hide}')  # fmt: skip
    g = arm.gravity_vector
    out = [
        '<mujoco model="visforce_spatial">',
        '  <compiler angle="radian" inertiafromgeom="false" autolimits="false"/>',
        f'  <option timestep="{_f(timestep)}" gravity="{_f(g)}" integrator="{integrator}" '
        'cone="pyramidal"/>',
    ]
    assets = []
    if visible:
        out.append('  <visual><global offwidth="1920" offheight="1080"/></visual>')
    if colors is not None:
        if not visible:  # the feature cameras see the emissive markers alone
            out.append('  <visual><headlight ambient="0 0 0" diffuse="0 0 0" specular="0 0 0"/>'
                       "</visual>")  # fmt: skip
        assets += [f'    <material name="marker{k}" rgba="{_f(c)} 1" emission="1"/>'
                   for k, c in enumerate(colors)]  # fmt: skip
    if visible:
        assets += ['    <material name="link" rgba="0.85 0.85 0.88 1"/>',
                   '    <material name="tool" rgba="0.2 0.35 0.8 1"/>',
                   '    <material name="table" rgba="0.55 0.42 0.3 1"/>']  # fmt: skip
    if assets:
        out += ["  <asset>", *assets, "  </asset>"]
    out.append("  <worldbody>")
    if visible:
        out.append('    <light pos="0.5 -1 2.5" dir="-0.2 0.4 -1" directional="true"/>')
    if cameras_xml.strip():
        out.append(f"    {cameras_xml.strip()}")
    out.append(f"    {_surface_geom(surface, tip_radius, contact)}")
    if visible:
        show = 'contype="0" conaffinity="0" material="table"'
        out.append(f"    {_surface_geom(surface, 0.0, show).replace('surface', 'surface_vis')}")
    children: dict[int, list[int]] = {}
    for j in range(1, model.njoints):
        children.setdefault(int(model.parents[j]), []).append(j)
    last = arm.last_joint
    tool = model.frames[arm.tool_id].placement.translation
    flange = model.frames[arm.flange_id].placement.translation

    def body(j: int, indent: str) -> None:
        M = model.jointPlacements[j]
        quat = pin.Quaternion(M.rotation).coeffs()  # x, y, z, w
        I = model.inertias[j]
        C = np.asarray(I.inertia, dtype=float)
        full = [C[0, 0], C[1, 1], C[2, 2], C[0, 1], C[0, 2], C[1, 2]]
        out.append(f'{indent}<body name="link{j}" pos="{_f(M.translation)}" '
                   f'quat="{_f([quat[3], quat[0], quat[1], quat[2]])}">')  # fmt: skip
        ind = indent + "  "
        out.append(f'{ind}<joint name="{model.names[j]}" type="hinge" '
                   f'axis="{_f(_joint_axis(arm, j))}" damping="{_f(B[j - 1, j - 1])}" '
                   'armature="0" limited="false"/>')  # fmt: skip
        out.append(f'{ind}<inertial pos="{_f(I.lever)}" mass="{_f(I.mass)}" '
                   f'fullinertia="{_f(full)}"/>')  # fmt: skip
        kids = children.get(j, [])
        if visible:  # a capsule to each child joint (or the flange), and the tool shaft
            ends = [model.jointPlacements[c].translation for c in kids]
            ends += [flange] if j == last else []
            for e, end in enumerate(ends):
                if np.linalg.norm(end) > 1e-6:
                    out.append(f'{ind}<geom name="rod{j}_{e}" type="capsule" size="0.035" '
                               f'fromto="0 0 0 {_f(end)}" contype="0" conaffinity="0" '
                               'material="link"/>')  # fmt: skip
            if j == last:
                out.append(f'{ind}<geom name="shaft" type="capsule" size="0.006" '
                           f'fromto="{_f(flange)} {_f(tool)}" contype="0" conaffinity="0" '
                           'material="tool"/>')  # fmt: skip
        if j == last:
            out.append(f'{ind}<geom name="tip" type="sphere" size="{_f(tip_radius)}" '
                       f'pos="{_f(tool)}" {contact}/>')  # fmt: skip
            out.append(f'{ind}<site name="tip" pos="{_f(tool)}"{hide}/>')
            for k, p in enumerate(mk):
                out.append(f'{ind}<site name="marker{k}" pos="{_f(p)}"{hide}/>')
                if colors is not None:
                    out.append(f'{ind}<geom name="marker{k}" type="sphere" '
                               f'size="{_f(marker_radius)}" pos="{_f(p)}" material="marker{k}" '
                               'contype="0" conaffinity="0" mass="0"/>')  # fmt: skip
        for c in kids:
            body(c, ind)
        out.append(f"{indent}</body>")

    for j in children.get(0, []):
        body(j, "    ")
    out += ["  </worldbody>", "</mujoco>"]
    return "\n".join(out)
