"""The Python side of the fast path: what it covers (:func:`supported`) and the flat arrays the
compiled kernels take, built from the readable objects."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

_VEL = {"filtered": 0, "difference": 1, "true": 2}
_QRDD = {"directional": 0, "difference": 1, "none": 2}
_SAFEGUARD = {"none": 0, "projection": 1, "sigma": 2, "deadzone": 3}


def controller_unsupported(c) -> str | None:
    """None when the compiled law reproduces the controller ``c``, else the reason it does not."""
    from visforce.control.cheah2010 import Cheah2010Controller  # noqa: PLC0415
    from visforce.estimators.kinematics import (  # noqa: PLC0415
        StructuralImageJacobian,
        StructuralNormalError,
    )
    from visforce.surface import PlaneSurface, SineSurface  # noqa: PLC0415

    if not isinstance(c, Cheah2010Controller):
        return "the fast path runs the paper's law only (not the baselines)"
    if not isinstance(c.image_model, StructuralImageJacobian) or c.image_model.n != 2:
        return "the fast path uses the 2-link structural image Jacobian (not RBF or camera models)"
    if not isinstance(c.normal_model, StructuralNormalError):
        return "the fast path uses the structural Y_md (not an RBF network)"
    if c.options.jacobian_inverse != "exact":
        return (
            f"the fast path uses the exact J_hat inverse, not controller.jacobian_inverse = "
            f"{c.options.jacobian_inverse!r} (damped least squares)"
        )
    if not isinstance(c.estimates.surface, PlaneSurface | SineSurface):
        return f"the fast path knows planes and sines, not {type(c.estimates.surface).__name__}"
    return None


def supported(setup) -> str | None:
    """None when the fast path covers this setup, else the reason it does not."""
    from visforce.surface import PlaneSurface, SineSurface  # noqa: PLC0415

    if setup.plant.n != 2:
        return "the fast path is for 2-link arms"
    why = controller_unsupported(setup.controller)
    if why:
        return why
    if not isinstance(setup.plant.surface, PlaneSurface | SineSurface):
        return f"the fast path knows planes and sines, not {type(setup.plant.surface).__name__}"
    return None


def _surface_code(s) -> tuple[int, float, float]:
    from visforce.surface import PlaneSurface  # noqa: PLC0415

    if isinstance(s, PlaneSurface):
        return 0, float(s.gamma_s), float(s.c)
    return 1, float(s.a), float(s.b)


def _camera_tuple(cam) -> Array:
    t = math.radians(cam.tilt_deg)
    return np.array(
        [
            cam.focal_length,
            cam.depth,
            cam.pixel_scale[0],
            cam.pixel_scale[1],
            cam.principal_point[0],
            cam.principal_point[1],
            cam.axis_point[0],
            cam.axis_point[1],
            math.cos(t),
            math.sin(t),
        ],
        dtype=float,
    )


def _plant_tuple(plant) -> Array:
    from visforce.plant import TwoLinkKernel  # noqa: PLC0415

    k = TwoLinkKernel(plant)
    return np.array([k.l1, k.l2, k.a1, k.a2, k.a3, k.ga4, k.ga5, *k.B, *k.Bt, k.w], dtype=float)


def controller_params(c) -> tuple:
    """The arrays :func:`controller_step` takes, from a Cheah2010Controller."""
    o, g = c.options, c.gains
    gp = np.array(
        [
            g.alpha,
            g.beta,
            g.gamma,
            c.dt,
            1.0 if o.rotation == "identity" else 0.0,
            float(_QRDD[o.qr_ddot]),
            1.0 if o.adapt else 0.0,
            o.gravity,
            math.cos(math.radians(o.rotation_safeguard_deg))
            if o.rotation_safeguard_deg > 0
            else -2.0,
        ]
    )
    sh = np.array(_surface_code(c.estimates.surface), dtype=float)
    mats = tuple(np.ascontiguousarray(m, dtype=float) for m in (g.K, g.L_ki, g.L_d, g.L_f, g.L_md))
    sg = np.array([float(_SAFEGUARD[o.safeguard]), o.sigma, o.deadzone_px, *o.radii])
    e = c.estimates
    th0 = np.concatenate([e.theta_ki, e.theta_f, e.theta_md, e.theta_d]).astype(float)
    return gp, *mats, np.asarray(e.link_lengths, float), sh, sg, th0
