"""Constraint surfaces Psi(r) = 0 in R^3 by kind code (SPEC section 8, "Surface in 3-D").

A surface is a kind code (an int) and a parameter array ``par`` (float64). Free space is
``Psi > 0``; the unit normal ``d = grad Psi / |grad Psi|`` points into it (SPEC section 1). For
the plane, the sphere and the cylinder ``|grad Psi| = 1``, so Psi is the signed distance (m).

Kinds
-----
``PLANE3`` (0)
    ``par = [n_x, n_y, n_z, c]``: ``Psi = n.r + c`` (n unit: :class:`Plane3` normalises it).
``SPHERE`` (1)
    ``par = [c_x, c_y, c_z, R]``: ``Psi = |r - c| - R``; the outside is free space.
``CYLINDER`` (2)
    ``par = [p_x, p_y, p_z, a_x, a_y, a_z, R]``: ``Psi = |(I - a a^T)(r - p)| - R``, the distance
    to the axis line through p along the unit a, minus R; the outside is free space.
``SINE_FIELD`` (3)
    ``par = [z0, A, k_x, k_y, phi]``: ``Psi = z - (z0 + A sin(k_x x + k_y y + phi))``; above the
    height field is free space (``|grad Psi| >= 1``: Psi is the vertical height above it).

Undefined points (the sphere's centre, the cylinder's axis, an unknown kind) give NaN.

The Python classes :class:`~visforce.spatial.surfaces.Plane3`, ``Sphere``, ``Cylinder`` and
``SineField`` (:mod:`visforce.spatial.surfaces`) are thin validated wrappers over the kernels.
"""

from __future__ import annotations

import math

from visforce.core.jit import jit, jit_inline

#: the plane ``Psi = n.r + c``, params ``[n_x, n_y, n_z, c]``
PLANE3 = 0
#: the sphere ``Psi = |r - c| - R``, params ``[c_x, c_y, c_z, R]``
SPHERE = 1
#: the cylinder ``Psi = dist(r, axis) - R``, params ``[p (3), a (3), R]``
CYLINDER = 2
#: the height field ``Psi = z - z0 - A sin(k_x x + k_y y + phi)``, params ``[z0, A, k_x, k_y, phi]``
SINE_FIELD = 3

#: the length of ``par`` of each kind
NPARAMS = {PLANE3: 4, SPHERE: 4, CYLINDER: 7, SINE_FIELD: 5}

#: the largest number of samples of the sine field's projection search
_SINE_SAMPLES = 2048


@jit_inline
def _radial(kind, par, r):
    """Sphere/cylinder: (u = r - b (3 floats), b (3 floats), R), b the centre or the nearest
    axis point to r, so that Psi = |u| - R."""
    if kind == SPHERE:
        bx, by, bz, R = par[0], par[1], par[2], par[3]
    else:
        s = (r[0] - par[0]) * par[3] + (r[1] - par[1]) * par[4] + (r[2] - par[2]) * par[5]
        bx, by, bz, R = par[0] + s * par[3], par[1] + s * par[4], par[2] + s * par[5], par[6]
    return r[0] - bx, r[1] - by, r[2] - bz, bx, by, bz, R


@jit_inline
def _gradient(kind, par, r):
    """grad Psi at r as three floats; NaN for an unknown kind or an undefined point."""
    if kind == PLANE3:
        return par[0], par[1], par[2]
    if kind == SPHERE or kind == CYLINDER:
        ux, uy, uz, _bx, _by, _bz, _R = _radial(kind, par, r)
        rho = math.sqrt(ux * ux + uy * uy + uz * uz)
        return ux / rho, uy / rho, uz / rho
    if kind == SINE_FIELD:
        c = par[1] * math.cos(par[2] * r[0] + par[3] * r[1] + par[4])
        return -par[2] * c, -par[3] * c, 1.0
    return math.nan, math.nan, math.nan


@jit
def surface3_eval(kind, par, r, g, H):
    """Psi(r), its gradient and its Hessian.

    Parameters
    ----------
    kind : int
        ``PLANE3``, ``SPHERE``, ``CYLINDER`` or ``SINE_FIELD``.
    par : (NPARAMS[kind],) float64
        The kind's parameters (see the module docstring).
    r : (3,) m
        Tool position.
    g : (3,) out
        grad Psi (dimensionless for these kinds: Psi is in m).
    H : (3, 3) out
        Hessian of Psi, 1/m: 0 (plane), ``(I - u u^T) / rho`` (sphere, u the unit radial,
        rho the distance to the centre), ``(I - a a^T - u u^T) / rho`` (cylinder).

    Returns
    -------
    float
        Psi(r), m; NaN (and NaN outputs) for an unknown kind; at the sphere's centre or on the
        cylinder's axis g and H are NaN (Psi = -R is still returned).
    """
    gx, gy, gz = _gradient(kind, par, r)
    g[0] = gx
    g[1] = gy
    g[2] = gz
    for i in range(3):
        for j in range(3):
            H[i, j] = 0.0
    if kind == PLANE3:
        return par[0] * r[0] + par[1] * r[1] + par[2] * r[2] + par[3]
    if kind == SPHERE or kind == CYLINDER:
        ux, uy, uz, _bx, _by, _bz, R = _radial(kind, par, r)
        rho = math.sqrt(ux * ux + uy * uy + uz * uz)
        for i in range(3):
            for j in range(3):
                H[i, j] = ((1.0 if i == j else 0.0) - g[i] * g[j]) / rho
                if kind == CYLINDER:
                    H[i, j] -= par[3 + i] * par[3 + j] / rho
        return rho - R
    if kind == SINE_FIELD:
        A = par[1]
        arg = par[2] * r[0] + par[3] * r[1] + par[4]
        sn = math.sin(arg)
        H[0, 0] = A * par[2] * par[2] * sn
        H[0, 1] = H[1, 0] = A * par[2] * par[3] * sn
        H[1, 1] = A * par[3] * par[3] * sn
        return r[2] - par[0] - A * sn
    for i in range(3):
        for j in range(3):
            H[i, j] = math.nan
    return math.nan


@jit
def surface3_normal(kind, par, r, d):
    """Unit normal ``d = grad Psi / |grad Psi|`` pointing into free space (Psi > 0).

    Parameters
    ----------
    kind : int
    par : (NPARAMS[kind],) float64
    r : (3,) m
    d : (3,) out
        Unit normal (dimensionless); NaN where undefined.
    """
    gx, gy, gz = _gradient(kind, par, r)
    gn = math.sqrt(gx * gx + gy * gy + gz * gz)
    d[0] = gx / gn
    d[1] = gy / gn
    d[2] = gz / gn


@jit_inline
def _sine_dF(t, s0, kn, c0, A):
    """(F'(t), the Newton curvature, F(t)) of the sine projection; the curvature is F'' where
    that is safely positive, else the Gauss-Newton ``1 + h'^2`` (always >= 1)."""
    s = s0 + kn * t
    sn = math.sin(s)
    h = c0 + A * sn
    hp = A * kn * math.cos(s)
    gn = 1.0 + hp * hp
    Fpp = gn - h * A * kn * kn * sn
    if Fpp < 1e-3 * gn:
        Fpp = gn
    return t + h * hp, Fpp, 0.5 * (t * t + h * h)


@jit
def surface3_project(kind, par, r, out):
    """The closest point of the surface to r.

    Plane, sphere and cylinder: closed form (the exact closest point). Sine field: the closest
    point moves from r only along the wave direction k = (k_x, k_y) (the field is constant
    across it), so with t the horizontal offset along k/|k| it minimises the one-dimensional
    ``F(t) = (t^2 + h(t)^2) / 2``, ``h(t) = z0 + A sin(s0 + |k| t) - r_z``. The global minimum
    lies in ``|t| <= |h(0)|`` (F(t) > F(0) beyond); that interval is sampled (spacing at most a
    quarter of the wave's half-period, at most 2048 samples) and Newton's method on F' = 0 (with
    a Gauss-Newton fallback where F'' is small, steps limited to one sample spacing and halved
    until they lower F or |F'|) refines the best sample. This is the global closest point unless
    the sampling is capped, i.e. unless r is more than ~128 wavelengths from the field
    (``|h(0)| |k| > 804``; then it is a local one). The result lies on
    the surface to rounding (|Psi| ~ 1e-16 |A| |argument|).

    Parameters
    ----------
    kind : int
    par : (NPARAMS[kind],) float64
    r : (3,) m
    out : (3,) m out
        The closest point (NaN where undefined).

    Returns
    -------
    int
        The number of Newton iterations (0 for the closed forms); -1 where the closest point is
        undefined or not unique (unknown kind, the sphere's centre, the cylinder's axis, NaN).
    """
    if kind == PLANE3:
        nn = par[0] * par[0] + par[1] * par[1] + par[2] * par[2]
        psi = par[0] * r[0] + par[1] * r[1] + par[2] * r[2] + par[3]
        for i in range(3):
            out[i] = r[i] - psi * par[i] / nn
        return 0 if psi == psi and nn > 0.0 else -1
    if kind == SPHERE or kind == CYLINDER:
        ux, uy, uz, bx, by, bz, R = _radial(kind, par, r)
        rho = math.sqrt(ux * ux + uy * uy + uz * uz)
        ok = rho > 0.0
        out[0] = bx + R * ux / rho if ok else math.nan
        out[1] = by + R * uy / rho if ok else math.nan
        out[2] = bz + R * uz / rho if ok else math.nan
        return 0 if ok else -1
    if kind == SINE_FIELD:
        return _sine_project(par, r, out)
    for i in range(3):
        out[i] = math.nan
    return -1


@jit_inline
def _sine_project(par, r, out):
    """The sine field's closest point (see :func:`surface3_project`)."""
    z0, A, kx, ky, phi = par[0], par[1], par[2], par[3], par[4]
    kn = math.hypot(kx, ky)
    s0 = kx * r[0] + ky * r[1] + phi
    c0 = z0 - r[2]
    L = abs(c0 + A * math.sin(s0))
    if not (L == L and kn == kn and s0 == s0):
        for i in range(3):
            out[i] = math.nan
        return -1
    if kn == 0.0 or A == 0.0 or L == 0.0:  # a horizontal plane, or r already on the field
        out[0] = r[0]
        out[1] = r[1]
        out[2] = z0 + A * math.sin(s0)
        return 0
    n = int(min(float(_SINE_SAMPLES), max(16.0, math.ceil(8.0 * L * kn / math.pi))))
    dt = 2.0 * L / n
    t = 0.0
    best = 0.5 * L * L  # F(0)
    for i in range(n + 1):
        ti = -L + i * dt
        Fi = _sine_dF(ti, s0, kn, c0, A)[2]
        if Fi < best:
            best = Fi
            t = ti
    it = 0
    Fp, Fpp, F = _sine_dF(t, s0, kn, c0, A)
    while it < 60 and Fp != 0.0:
        it += 1
        step = -Fp / Fpp
        if step > dt:
            step = dt
        elif step < -dt:
            step = -dt
        for _k in range(60):  # accept a step that lowers F or |F'| (the latter near the minimum)
            Fp1, Fpp1, F1 = _sine_dF(t + step, s0, kn, c0, A)
            if F1 < F or abs(Fp1) < abs(Fp):
                break
            step *= 0.5
        t += step
        Fp, Fpp, F = Fp1, Fpp1, F1
        if abs(step) <= 1e-15 * (1.0 + abs(t)):
            break
    out[0] = r[0] + t * kx / kn
    out[1] = r[1] + t * ky / kn
    out[2] = z0 + A * math.sin(s0 + kn * t)
    return it
