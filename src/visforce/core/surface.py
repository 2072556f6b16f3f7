"""Constraint surfaces Psi(r) = 0 by kind code: the one home of their mathematics.

A surface is a kind code (an int) and a parameter array ``par`` (float64). Free space is
``Psi > 0``; the unit normal ``d = grad Psi / |grad Psi|`` points into it (SPEC section 1).

Kinds
-----
``PLANE`` (0)
    ``par = [gamma_s, c]``: ``Psi = r_x + gamma_s r_y + c`` (Sec. IV-A).
``SINE`` (1)
    ``par = [a, b]``: ``Psi = sin(a r_x + b) - r_y`` (Sec. IV-B).

The readable classes :class:`~visforce.surface.PlaneSurface` and
:class:`~visforce.surface.SineSurface` are thin wrappers over these kernels.
"""

from __future__ import annotations

import math

from visforce.core.jit import jit, jit_inline

#: the straight line ``Psi = r_x + gamma_s r_y + c``, params ``[gamma_s, c]``
PLANE = 0
#: the curve ``Psi = sin(a r_x + b) - r_y``, params ``[a, b]``
SINE = 1


@jit_inline
def _gradient(kind, par, rx, ry):
    """grad Psi at (rx, ry) m as two floats; NaN for an unknown kind."""
    if kind == PLANE:
        return 1.0, par[0]
    if kind == SINE:
        return par[0] * math.cos(par[0] * rx + par[1]), -1.0
    return math.nan, math.nan


@jit
def surface_eval(kind, par, r, g, H):
    """Psi(r), its gradient and its Hessian.

    Parameters
    ----------
    kind : int
        ``PLANE`` or ``SINE``.
    par : (2,) float64
        The kind's parameters (see the module docstring).
    r : (2,) m
        Tool position.
    g : (2,) out
        grad Psi (1/m times Psi's unit).
    H : (2, 2) out
        Hessian of Psi.

    Returns
    -------
    float
        Psi(r); NaN (and NaN outputs) for an unknown kind.
    """
    rx = r[0]
    ry = r[1]
    if kind == PLANE:
        g[0] = 1.0
        g[1] = par[0]
        H[0, 0] = 0.0
        H[0, 1] = 0.0
        H[1, 0] = 0.0
        H[1, 1] = 0.0
        return rx + par[0] * ry + par[1]
    if kind == SINE:
        a = par[0]
        arg = a * rx + par[1]
        sn = math.sin(arg)
        g[0] = a * math.cos(arg)
        g[1] = -1.0
        H[0, 0] = -a * a * sn
        H[0, 1] = 0.0
        H[1, 0] = 0.0
        H[1, 1] = 0.0
        return sn - ry
    for i in range(2):
        g[i] = math.nan
        for j in range(2):
            H[i, j] = math.nan
    return math.nan


@jit
def surface_normal(kind, par, r, d):
    """Unit normal ``d = grad Psi / |grad Psi|`` pointing into free space.

    Parameters
    ----------
    kind : int
    par : (2,) float64
    r : (2,) m
    d : (2,) out
        Unit normal (dimensionless).
    """
    gx, gy = _gradient(kind, par, r[0], r[1])
    gn = math.hypot(gx, gy)
    d[0] = gx / gn
    d[1] = gy / gn
