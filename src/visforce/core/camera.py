"""The thin-lens camera with a pose (SPEC section 2): the one home of its mathematics.

A camera is a parameter array ``cam`` of 10 float64::

    cam = [f, depth, beta_u, beta_v, u0, v0, p_x, p_y, cos(tilt), sin(tilt)]

(m, m, px/m, px/m, px, px, m, m, -, -). A plane point r (m) is taken relative to the axis point,
``u = r_x - p_x``, ``v = r_y - p_y``; then ``X_c = cos(tilt) u``, ``Y_c = v``,
``Z_c = depth + sin(tilt) u`` and it images at::

    x = beta_u f X_c / (Z_c - f) + u0,   y = beta_v f Y_c / (Z_c - f) + v0   (px).

:class:`~visforce.camera.Camera` is a thin wrapper over these kernels.
"""

from __future__ import annotations

from visforce.core.jit import jit, jit_inline


@jit_inline
def _frame(cam, r):
    """(f, cos tilt, sin tilt, u, v, Z_c - f) of the plane point r: the camera's geometry."""
    f = cam[0]
    st = cam[9]
    u = r[0] - cam[6]
    return f, cam[8], st, u, r[1] - cam[7], cam[1] + st * u - f


@jit
def project(cam, r, x):
    """Image position of the plane point r.

    Parameters
    ----------
    cam : (10,) float64
        Camera parameters (see the module docstring).
    r : (2,) m
    x : (2,) px out
        Image position (inf/NaN when the point is on the lens plane).

    Returns
    -------
    float
        ``Z_c - f`` : m, the lens distance (``<= 0``: the point is behind the camera).
    """
    f, ct, st, u, v, den = _frame(cam, r)
    x[0] = cam[2] * f * ct * u / den + cam[4]
    x[1] = cam[3] * f * v / den + cam[5]
    return den


@jit
def image_jacobian(cam, r, JI):
    """Image Jacobian ``J_I(r) = dx/dr``.

    Parameters
    ----------
    cam : (10,) float64
    r : (2,) m
    JI : (2, 2) px/m out
    """
    f, ct, st, u, v, den = _frame(cam, r)
    JI[0, 0] = cam[2] * f * ct * (den - st * u) / den**2
    JI[0, 1] = 0.0
    JI[1, 0] = -cam[3] * f * v * st / den**2
    JI[1, 1] = cam[3] * f / den


@jit
def lens_distances(cam, R, out):
    """``Z_c - f`` : m at many plane points.

    Parameters
    ----------
    cam : (10,) float64
    R : (2, N) m
        Points, one a column (NaN columns give NaN).
    out : (N,) m out
    """
    for k in range(R.shape[1]):
        out[k] = cam[1] + cam[9] * (R[0, k] - cam[6]) - cam[0]
