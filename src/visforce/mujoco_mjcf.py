"""The MJCF (MuJoCo XML) of a planar arm and its contact surface: :func:`planar_mjcf`, written from
the same :class:`~visforce.robot.PlanarArm` and surface as the rigid plant (the geometry and the
conventions are described in :mod:`visforce.mujoco_plant`, which builds its model from it).
Split from that module by concept: the model's description here, its simulation there.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from visforce.robot import PlanarArm
from visforce.surface import PlaneSurface, SineSurface, Surface

Array = NDArray[np.float64]

#: arc-length spacing of the sine chain's vertices, m
SINE_CHORD = 6.0e-3
#: half thickness of the sine chain's boxes and their half depth along z, m
_BOX_HALF = (2.0e-3, 0.05)


#: MuJoCo's integrators a model may name
INTEGRATORS = ("RK4", "Euler", "implicit", "implicitfast")


class Contact(NamedTuple):
    """The tool tip's contact options, validated: what :func:`contact_options` returns.

    tip_radius : float, m
        Radius of the tool-tip sphere (centre = the kinematic tool point).
    solref : (timeconst s, dampratio)
        MuJoCo's contact reference (standard form only: timeconst > 0, >= 2 timestep).
    solimp : (d0, dwidth, width m, mid, power)
        MuJoCo's contact impedance.
    friction : float
        Coulomb coefficient (>= 0); 0 gives a frictionless contact (condim 1), else condim 3.
    timestep : float, s
    integrator : one of :data:`INTEGRATORS`
    """

    tip_radius: float
    solref: tuple[float, float]
    solimp: tuple[float, float, float, float, float]
    friction: float
    timestep: float
    integrator: str


def contact_options(
    *,
    tip_radius: float = 0.005,
    solref: tuple[float, float] = (0.002, 1.0),
    solimp: tuple[float, float, float, float, float] = (0.99, 0.999, 0.001, 0.5, 2),
    friction: float = 0.0,
    timestep: float = 5e-4,
    integrator: str = "RK4",
) -> Contact:
    """The one home of the contact options' defaults and checks: the keyword arguments that
    :func:`planar_mjcf`, :class:`~visforce.mujoco_plant.MujocoPlant`,
    :func:`~visforce.spatial.mujoco_mjcf.spatial_mjcf` and
    :class:`~visforce.spatial.mujoco_plant.SpatialMujocoPlant` take (fields as :class:`Contact`).
    ValueError names a bad argument; an unknown one is a TypeError."""
    if not (math.isfinite(tip_radius) and tip_radius > 0):
        raise ValueError(f"tip_radius must be a positive length (m), got {tip_radius!r}")
    if not (math.isfinite(timestep) and timestep > 0):
        raise ValueError(f"timestep must be positive (s), got {timestep!r}")
    solref = tuple(float(x) for x in solref)
    if len(solref) != 2 or not all(math.isfinite(x) for x in solref):
        raise ValueError(f"solref must be (timeconst s, dampratio), got {solref!r}")
    if solref[0] <= 0:
        raise ValueError(f"solref time constant must be > 0 s, got {solref[0]!r}")
    if solref[0] < 2 * timestep:  # MuJoCo would silently clamp it
        raise ValueError(f"solref time constant {solref[0]} s is below 2 timestep {timestep} s")
    if solref[1] <= 0:
        raise ValueError(f"solref damping ratio must be > 0, got {solref[1]!r}")
    solimp = tuple(float(x) for x in solimp)
    if len(solimp) != 5 or not all(math.isfinite(x) for x in solimp):
        raise ValueError(f"solimp must have 5 entries (d0, dwidth, width, mid, power): {solimp}")
    d0, dw, width, mid, power = solimp
    if not (0 < d0 < 1 and 0 < dw < 1 and width > 0 and 0 < mid < 1 and power >= 1):
        raise ValueError(
            f"solimp needs 0 < d0, dwidth < 1, width > 0 m, 0 < mid < 1, power >= 1: {solimp}"
        )
    friction = float(friction)
    if not (math.isfinite(friction) and friction >= 0):
        raise ValueError(f"friction must be a finite coefficient >= 0, got {friction!r}")

    if integrator not in INTEGRATORS:
        raise ValueError(f"integrator must be one of {INTEGRATORS}, got {integrator!r}")
    return Contact(float(tip_radius), solref, solimp, friction, float(timestep), integrator)


def _check_marker(marker_rgb, marker_radius, cameras_xml) -> tuple | None:
    """Validated (rgb, radius) of the marker (None: no marker); ValueError naming the argument."""
    if not isinstance(cameras_xml, str):
        raise ValueError(f"cameras_xml must be a string of <camera> elements, got {cameras_xml!r}")
    if cameras_xml.strip() and not cameras_xml.strip().startswith("<camera"):
        raise ValueError(f"cameras_xml must be <camera> elements, got {cameras_xml[:40]!r}")
    if marker_rgb is None:
        return None
    rgb = np.asarray(marker_rgb, dtype=np.float64).reshape(-1)
    if rgb.shape != (3,) or not np.all(np.isfinite(rgb)) or np.any((rgb < 0) | (rgb > 1)):
        raise ValueError(f"marker_rgb must be (3,) RGB in [0, 1], got {marker_rgb!r}")
    if not (math.isfinite(marker_radius) and marker_radius > 0):
        raise ValueError(f"marker_radius must be a positive length (m), got {marker_radius!r}")
    return tuple(float(c) for c in rgb), float(marker_radius)


def _f(x: float) -> str:
    return repr(float(x))


def _sine_chain(surface: SineSurface, rho: float, reach: float) -> list[tuple[Array, Array]]:
    """Vertices (chord end points) of the parallel curve at distance rho on the Psi < 0 side."""
    a, b = surface.a, surface.b
    span = reach + 0.05
    x = np.linspace(-span, span, 400001)
    g = np.stack([a * np.cos(a * x + b), -np.ones_like(x)])  # grad Psi
    d = g / np.hypot(g[0], g[1])
    p = np.stack([x, np.sin(a * x + b)]) - rho * d  # into the solid (Psi < 0)
    seg = np.hypot(np.diff(p[0]), np.diff(p[1]))
    s = np.concatenate([[0.0], np.cumsum(seg)])
    knots = np.arange(0.0, s[-1], SINE_CHORD)
    px, py = np.interp(knots, s, p[0]), np.interp(knots, s, p[1])
    keep = np.hypot(px, py) <= span
    pts = np.stack([px, py], axis=1)
    return [(pts[i], pts[i + 1]) for i in range(knots.size - 1) if keep[i] or keep[i + 1]]


def planar_mjcf(
    arm: PlanarArm,
    surface: Surface,
    *,
    marker_rgb: tuple[float, float, float] | None = None,
    marker_radius: float = 0.004,
    cameras_xml: str = "",
    **contact,
) -> str:
    """MJCF (MuJoCo XML) of the planar arm and its contact surface.

    Parameters
    ----------
    arm : PlanarArm
        Its joint friction B must be diagonal (it becomes the hinges' damping).
    surface : PlaneSurface or SineSurface
    **contact
        ``tip_radius`` (m), ``solref``, ``solimp``, ``friction``, ``timestep`` (s),
        ``integrator``: :func:`contact_options` (defaults, units and checks there; the tip
        sphere is centred at the kinematic tool point h(q)).
    marker_rgb : (3,) RGB in [0, 1], optional
        When given: an emissive marker sphere (``name="marker"``, ``emission="1"``, no collision)
        of radius ``marker_radius`` (m) centred at the tip site (in the robot plane), the
        headlight off, and every other geom and the tip site moved to group 3 (hidden in a
        renderer's default options, so the tip sphere, the tip site and the link capsules that
        enclose the marker do not occlude it; the interactive viewer can show group 3). The
        physics is unchanged.
    cameras_xml : str
        ``<camera>`` elements (e.g. :func:`visforce.render.camera_to_mjcf`) for the worldbody.
        Both default to none: the MJCF is then exactly the one without them.

    Returns
    -------
    str
        The XML; ``mujoco.MjModel.from_xml_string`` compiles it.
    """
    tip_radius, solref, solimp, friction, timestep, integrator = contact_options(**contact)
    marker = _check_marker(marker_rgb, marker_radius, cameras_xml)
    B = arm.joint_friction_matrix
    if np.any(np.abs(B - np.diag(np.diag(B))) > 0):
        raise ValueError("arm.joint_friction must be diagonal for MuJoCo's joint damping")
    l, m, frac, inertia = arm.link_lengths, arm.link_masses, arm.com_fractions, arm.inertias
    n = arm.n
    condim = 1 if friction == 0.0 else 3
    contact = (
        f'condim="{condim}" friction="{_f(friction)} 0 0" '
        f'solref="{_f(solref[0])} {_f(solref[1])}" '
        f'solimp="{" ".join(_f(v) for v in solimp)}"'
    )
    out = [
        '<mujoco model="visforce_planar">',
        '  <compiler angle="radian" inertiafromgeom="false"/>',
        f'  <option timestep="{_f(timestep)}" gravity="0 {_f(-arm.gravity)} 0" '
        f'integrator="{integrator}" cone="pyramidal"/>',
        "  <worldbody>",
    ]
    if marker is not None:  # the feature camera sees the emissive marker alone
        contact = f'group="3" {contact}'
        rgb = " ".join(_f(c) for c in marker[0])
        out[3:3] = [
            '  <visual><headlight ambient="0 0 0" diffuse="0 0 0" specular="0 0 0"/></visual>',
            f'  <asset><material name="marker" rgba="{rgb} 1" emission="1"/></asset>',
        ]
    if cameras_xml:
        out.append(f"    {cameras_xml.strip()}")
    if isinstance(surface, PlaneSurface):
        g = np.array([1.0, surface.gamma_s])
        d = g / np.hypot(*g)
        p0 = -surface.c * g / (g @ g) - tip_radius * d  # the line Psi = 0, moved by rho into Psi<0
        out.append(
            f'    <geom name="surface" type="plane" size="2 2 0.01" '
            f'pos="{_f(p0[0])} {_f(p0[1])} 0" xyaxes="0 0 1 {_f(d[1])} {_f(-d[0])} 0" '
            f"{contact}/>"
        )
    elif isinstance(surface, SineSurface):
        hb, hz = _BOX_HALF
        for i, (p, q) in enumerate(_sine_chain(surface, tip_radius, float(l.sum()))):
            e = q - p
            half = 0.5 * np.hypot(*e)
            u = e / (2 * half)
            mid = 0.5 * (p + q)
            nrm = np.array([-u[1], u[0]])
            if nrm @ surface.normal(mid) < 0:  # the face's normal points to free space
                nrm = -nrm
            c = mid - hb * nrm  # the box lies below its top face (inside the solid)
            out.append(
                f'    <geom name="surface{i}" type="box" size="{_f(half)} {_f(hb)} {_f(hz)}" '
                f'pos="{_f(c[0])} {_f(c[1])} 0" xyaxes="{_f(u[0])} {_f(u[1])} 0 '
                f'{_f(nrm[0])} {_f(nrm[1])} 0" {contact}/>'
            )
    else:
        raise ValueError(f"surface must be a PlaneSurface or SineSurface, got {type(surface)}")
    indent = "    "
    hide = ' group="3"' if marker is not None else ""
    for k in range(n):
        pos = "0 0 0" if k == 0 else f"{_f(l[k - 1])} 0 0"
        eps = max(1e-3 * inertia[k], 1e-12)
        out += [
            f'{indent}<body name="link{k + 1}" pos="{pos}">',
            f'{indent}  <joint name="q{k + 1}" type="hinge" axis="0 0 1" '
            f'damping="{_f(B[k, k])}" armature="0"/>',
            f'{indent}  <inertial pos="{_f(frac[k] * l[k])} 0 0" mass="{_f(m[k])}" '
            f'diaginertia="{_f(eps)} {_f(inertia[k])} {_f(inertia[k])}"/>',
            f'{indent}  <geom name="rod{k + 1}" type="capsule" fromto="0 0 0 {_f(l[k])} 0 0" '
            f'size="0.01" contype="0" conaffinity="0"{hide}/>',
        ]
        indent += "  "
    out += [
        f'{indent}<geom name="tip" type="sphere" size="{_f(tip_radius)}" '
        f'pos="{_f(l[-1])} 0 0" contype="1" conaffinity="1" {contact}/>',
        f'{indent}<site name="tip" pos="{_f(l[-1])} 0 0"{hide}/>',
    ]
    if marker is not None:
        out.append(
            f'{indent}<geom name="marker" type="sphere" size="{_f(marker[1])}" '
            f'pos="{_f(l[-1])} 0 0" material="marker" contype="0" conaffinity="0" mass="0"/>'
        )
    for _ in range(n):
        indent = indent[:-2]
        out.append(f"{indent}</body>")
    out += ["  </worldbody>", "</mujoco>"]
    return "\n".join(out)
