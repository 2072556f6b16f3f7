"""Vectorised geometry of the desired image path: the surface and the camera at many points.

:func:`surface_terms` (Psi, its gradient and Hessian) and :func:`projection_terms` (the thin-lens
projection, its Jacobian and Hessians), each evaluated at N plane points at once; used by
:class:`visforce.trajectory.SurfaceImagePath` (its Newton solve and its exact derivatives) and by
the task checks. Re-exported from :mod:`visforce.trajectory`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from visforce.surface import PlaneSurface, SineSurface, Surface

Array = NDArray[np.float64]


def surface_terms(
    surface: Surface, rx: Array, ry: Array
) -> tuple[Array, Array, Array, Array, Array, Array]:
    """Psi, its gradient and Hessian at many points, vectorised : each (N,).

    Returns ``(psi, g_x, g_y, H_xx, H_xy, H_yy)`` as :meth:`Surface.terms` does for one point
    (planes and sines in closed form, any other surface point by point).
    """
    rx = np.asarray(rx, float)
    ry = np.asarray(ry, float)
    one, zero = np.ones_like(rx), np.zeros_like(rx)
    if isinstance(surface, PlaneSurface):
        g = surface.gamma_s
        return rx + g * ry + surface.c, one, g * one, zero, zero, zero
    if isinstance(surface, SineSurface):
        arg = surface.a * rx + surface.b
        sn = np.sin(arg)
        return sn - ry, surface.a * np.cos(arg), -one, -(surface.a**2) * sn, zero, zero
    terms = np.vectorize(surface.terms, otypes=[float] * 6)
    return tuple(np.broadcast_to(x, rx.shape) for x in terms(rx, ry))  # type: ignore[return-value]


def projection_terms(camera: Any, rx: Array, ry: Array) -> tuple[Array, Array, Array]:
    """The camera's projection, its Jacobian and its Hessians at many plane points.

    The thin-lens model of :class:`visforce.camera.Camera` (``D = depth - f + sin(tilt) u``,
    ``u = r_x - p_x``, ``v = r_y - p_y``)::

        P_0 = beta_u f cos(tilt) u / D + u_0,   P_1 = beta_v f v / D + v_0

    Returns
    -------
    P : (2, N) px
    J : (2, 2, N) px/m, ``J[i, j] = dP_i / dr_j``
    H : (2, 3, N) px/m^2, ``H[i] = (d2P_i/dr_x2, d2P_i/dr_x dr_y, d2P_i/dr_y2)``
    """
    t = math.radians(camera.tilt_deg)
    ct, st = math.cos(t), math.sin(t)
    f = camera.focal_length
    bu, bv = camera.pixel_scale
    E = camera.depth - f
    u = np.asarray(rx, float) - camera.axis_point[0]
    v = np.asarray(ry, float) - camera.axis_point[1]
    D = E + st * u
    zero = np.zeros_like(u)
    P = np.array([bu * f * ct * u / D + camera.principal_point[0],
                  bv * f * v / D + camera.principal_point[1]])  # fmt: skip
    J = np.array([[bu * f * ct * E / D**2, zero], [-bv * f * v * st / D**2, bv * f / D]])
    H = np.array(
        [
            [-2.0 * bu * f * ct * E * st / D**3, zero, zero],
            [2.0 * bv * f * v * st**2 / D**3, -bv * f * st / D**2, zero],
        ]
    )
    return P, J, H
