"""The constrained plant of SPEC section 1 for a 2-link arm in closed form: a second version of
the mathematics of :mod:`visforce.core.plant`, kept for speed.

Why a second version
--------------------
The general kernels (:func:`visforce.core.planar.kinematics`, :func:`visforce.core.planar.dynamics`,
:func:`visforce.core.plant.contact_prepare`, :func:`~visforce.core.plant.contact_solve` and the
RK4 stage loop) loop over a run-time n and over (n, n) arrays, factor M by Cholesky (two square
roots and six divisions on the path from q to qdd) and run the four RK4 stages in one loop. For
n = 2 that is loop control, array traffic and a long chain of dependent divisions. The plant is
the larger half of a planar run (8 KKT solves a 1 ms period), so a sweep of 10^4 planar runs pays
for it directly. Here the same terms are written out in scalars, M is inverted by its adjugate
(one division), and the four RK4 stages are unrolled so that a stage's trigonometry (which needs
only the stage before last) overlaps the previous stage's solve. :mod:`visforce.core.plant`
dispatches to these kernels on ``PlantModel.kind == TWO_LINK`` (its ``make_plant`` sets it for
every 2-link arm), so every caller (the compiled loop, ``FastPlant``, ``ConstrainedPlant``) gets
them unchanged. The general kernels stay the definition: ``tests/test_plant2.py`` holds every
output here to them at random states (kinematics, M and the velocity terms bit for bit - the same
operations in the same order - lambda and qdd to rounding).

The compiled loop inlines these kernels; the on-disk cache is keyed by every kernel file's source
(:mod:`visforce.core.jit`), so an edit here recompiles its callers in other files too.

Terms
-----
With ``c1, s1, c12, s12`` the cosines and sines of the absolute angles ``phi_1 = q_1``,
``phi_2 = q_1 + q_2``, ``W_1 = qd_1``, ``W_2 = qd_1 + qd_2`` and ``theta_d = (A_1, A_2, Pi_12,
mu_1, mu_2, ...)`` (:mod:`visforce.core.planar_dynamics`)::

    r  = (l1 c1 + l2 c12, l1 s1 + l2 s12)
    J  = [[-l1 s1 - l2 s12, -l2 s12], [l1 c1 + l2 c12, l2 c12]]
    jd = -(l1 W1^2 c1 + l2 W2^2 c12, l1 W1^2 s1 + l2 W2^2 s12)
    M  = [[A1 + 2 Pi12 cos q2, A2 + Pi12 cos q2], [A2 + Pi12 cos q2, A2]]
    C qd + g = Pi12 sin q2 (W1^2 - W2^2, W1^2) + g (mu1 c1 + mu2 c12, mu2 c12)

with ``cos q2 = c12 c1 + s12 s1``, ``sin q2 = s12 c1 - c12 s1`` (no further trigonometric call),
``M^-1 = [[M22, -M12], [-M12, M11]] / det M``; then as the general solve: ``v = M^-1 D^T``,
``u = M^-1 (tau - n)``, ``lambda = (c - D u) / (D v)``, ``qdd = u + v lambda``.

For kind TWO_LINK the work array ``PlantData.K`` holds ``M^-1`` (entries [0, 0], [0, 1], [1, 1])
instead of the Cholesky factor; every other field of ``PlantData`` means what it means for the
general kernels (``qs``, ``V``, ``A`` are not used: the RK4 stages live in registers).
"""

from __future__ import annotations

import math

from visforce.core.jit import jit_inline, jit_stage
from visforce.core.surface import surface_eval


@jit_stage
def _terms2(model, data, q1, q2, W1, w2):
    """Every torque-independent term at (q, qd) = ((q1, q2), (W1, w2)) rad, rad/s into ``data``
    (r, J, jd, cp, sp, M, nv = n(q, qd), g, H, rd, fr, D, Dv, K = M^-1, cd), and those the solve
    needs as scalars: (code, n1, n2, Mi00, Mi01, Mi11, D0, D1, v0, v1, c, dv). code is 0, or 1
    when M is not numerically positive definite (the scalars and ``cd`` are then NaN)."""
    l1 = model.lengths[0]
    l2 = model.lengths[1]
    th = model.theta
    # kinematics: angles(), then the bodies of _fk, _suffix_jac and _jdot_qd
    p2 = q1 + q2
    c1 = math.cos(q1)
    s1 = math.sin(q1)
    c12 = math.cos(p2)
    s12 = math.sin(p2)
    data.cp[0] = c1
    data.sp[0] = s1
    data.cp[1] = c12
    data.sp[1] = s12
    rx = l1 * c1 + l2 * c12
    ry = l1 * s1 + l2 * s12
    J01 = -l2 * s12
    J11 = l2 * c12
    J00 = -l1 * s1 + J01  # the suffix sums from the tip
    J10 = l1 * c1 + J11
    W2 = W1 + w2
    a1 = l1 * W1 * W1
    a2 = l2 * W2 * W2
    jdx = -(a1 * c1) - a2 * c12
    jdy = -(a1 * s1) - a2 * s12
    r = data.r
    r[0] = rx
    r[1] = ry
    J = data.J
    J[0, 0] = J00
    J[0, 1] = J01
    J[1, 0] = J10
    J[1, 1] = J11
    data.jd[0] = jdx
    data.jd[1] = jdy
    # dynamics(): M from A_1, A_2 and the one pair Pi_12; C qd + g
    A2 = th[1]
    pi = th[2]
    cdk = c12 * c1 + s12 * s1  # cos q2
    sdk = s12 * c1 - c12 * s1  # sin q2
    v = pi * cdk
    M00 = (th[0] + v) + v
    M10 = A2 + v
    M = data.M
    M[0, 0] = M00
    M[0, 1] = M10
    M[1, 0] = M10
    M[1, 1] = A2
    grav = model.gravity
    if grav != 0.0:
        n2 = grav * th[4] * c12
        n1 = grav * th[3] * c1 + n2
    else:
        n1 = 0.0
        n2 = 0.0
    sg = pi * sdk
    n1 += sg * (W1 * W1 - W2 * W2)
    n2 += sg * W1 * W1
    # the surface
    psi = surface_eval(model.skind, model.spar, r, data.g, data.H)
    gx = data.g[0]
    gy = data.g[1]
    H = data.H
    # contact_prepare(): the tool velocity, the friction terms, the constraint row
    rdx = J00 * W1 + J01 * w2
    rdy = J10 * W1 + J11 * w2
    Bt = model.Bt
    frx = Bt[0, 0] * rdx + Bt[0, 1] * rdy
    fry = Bt[1, 0] * rdx + Bt[1, 1] * rdy
    B = model.B
    n1 = n1 + B[0, 0] * W1 + B[0, 1] * w2 + J00 * frx + J10 * fry
    n2 = n2 + B[1, 0] * W1 + B[1, 1] * w2 + J01 * frx + J11 * fry
    data.rd[0] = rdx
    data.rd[1] = rdy
    data.fr[0] = frx
    data.fr[1] = fry
    data.nv[0] = n1
    data.nv[1] = n2
    gn = math.sqrt(gx * gx + gy * gy)
    psid = gx * rdx + gy * rdy
    gjd = gx * jdx + gy * jdy
    quad = rdx * (H[0, 0] * rdx + H[0, 1] * rdy) + rdy * (H[1, 0] * rdx + H[1, 1] * rdy)
    ign = 1.0 / gn
    D0 = (gx * J00 + gy * J10) * ign
    D1 = (gx * J01 + gy * J11) * ign
    data.D[0] = D0
    data.D[1] = D1
    # M^-1 by the adjugate: M is positive definite iff M11 > 0 and det M > 0
    cd = data.cd
    det = M00 * A2 - M10 * M10
    nan = math.nan
    if not (M00 > 0.0 and det > 0.0 and det < math.inf):
        cd[0] = nan
        cd[1] = nan
        return 1, n1, n2, nan, nan, nan, D0, D1, nan, nan, nan, nan
    idet = 1.0 / det
    Mi00 = A2 * idet
    Mi01 = -M10 * idet
    Mi11 = M00 * idet
    K = data.K
    K[0, 0] = Mi00
    K[0, 1] = Mi01
    K[1, 1] = Mi11
    v0 = Mi00 * D0 + Mi01 * D1
    v1 = Mi01 * D0 + Mi11 * D1
    data.Dv[0] = v0
    data.Dv[1] = v1
    w = model.baumgarte
    c = -(quad + gjd + 2.0 * w * psid + w * w * psi) * ign
    dv = D0 * v0 + D1 * v1
    cd[0] = c
    cd[1] = dv
    return 0, n1, n2, Mi00, Mi01, Mi11, D0, D1, v0, v1, c, dv


@jit_inline
def _solve2(u, t1, t2, n1, n2, Mi00, Mi01, Mi11, D0, D1, v0, v1, c, dv):
    """(lambda : N, qdd1, qdd2 : rad/s^2) under the torque (t1, t2) N m from the scalars of
    :func:`_terms2`; u (>= 2,) out, ``M^-1 (tau - n)``."""
    b1 = t1 - n1
    b2 = t2 - n2
    u1 = Mi00 * b1 + Mi01 * b2
    u2 = Mi01 * b1 + Mi11 * b2
    u[0] = u1
    u[1] = u2
    lam = (c - (D0 * u1 + D1 * u2)) / dv
    return lam, u1 + v0 * lam, u2 + v1 * lam


@jit_stage
def _accel2(model, data, q1, q2, w1, w2, t1, t2):
    """(lambda, qdd1, qdd2) at the state ((q1, q2), (w1, w2)) under the torque (t1, t2)."""
    _, n1, n2, Mi00, Mi01, Mi11, D0, D1, v0, v1, c, dv = _terms2(model, data, q1, q2, w1, w2)
    return _solve2(data.b, t1, t2, n1, n2, Mi00, Mi01, Mi11, D0, D1, v0, v1, c, dv)


@jit_inline
def prepare2(model, data, q, qd):
    """:func:`visforce.core.plant.prepare` for a 2-link arm (q (2,) rad, qd (2,) rad/s): every
    output of the general pass into ``data`` (``K`` = M^-1). Returns 0, or 1 when M is not
    positive definite (:func:`solve2` then gives NaN)."""
    return _terms2(model, data, q[0], q[1], qd[0], qd[1])[0]


@jit_inline
def solve2(model, data, tau, qdd):
    """:func:`visforce.core.plant.solve` for a 2-link arm: lambda : N and qdd (2,) rad/s^2 out
    under tau (2,) N m at the state :func:`prepare2` prepared. NaN when it failed."""
    K = data.K
    nv = data.nv
    D = data.D
    Dv = data.Dv
    cd = data.cd
    lam, a1, a2 = _solve2(data.b, tau[0], tau[1], nv[0], nv[1], K[0, 0], K[0, 1], K[1, 1],
                          D[0], D[1], Dv[0], Dv[1], cd[0], cd[1])  # fmt: skip
    qdd[0] = a1
    qdd[1] = a2
    return lam


@jit_inline
def accel2(model, data, q, qd, tau, qdd):
    """:func:`visforce.core.plant.accel` for a 2-link arm: qdd (2,) rad/s^2 out, lambda : N
    returned, at q (2,) rad, qd (2,) rad/s under tau (2,) N m."""
    lam, a1, a2 = _accel2(model, data, q[0], q[1], qd[0], qd[1], tau[0], tau[1])
    qdd[0] = a1
    qdd[1] = a2
    return lam


@jit_stage
def rk4_2(model, data, q, qd, tau, dt, substeps, prepared):
    """The RK4 period of :func:`visforce.core.plant.step` for a 2-link arm, the four stages
    unrolled in scalars (the same operations as the general stage loop).

    Parameters
    ----------
    model : PlantModel
    data : PlantData
    q : (2,) rad, in/out
    qd : (2,) rad/s, in/out
    tau : (2,) N m, held
    dt : float, s
    substeps : int
    prepared : bool
        The caller ran :func:`prepare2` at (q, qd): the first stage reuses it.
    """
    h = dt / substeps
    hh = 0.5 * h
    h6 = h / 6.0
    t1 = tau[0]
    t2 = tau[1]
    x1 = q[0]
    x2 = q[1]
    w1 = qd[0]
    w2 = qd[1]
    qdd = data.A[0]
    for sub in range(substeps):
        if prepared and sub == 0:
            solve2(model, data, tau, qdd)
            a1 = qdd[0]
            a2 = qdd[1]
        else:
            _, a1, a2 = _accel2(model, data, x1, x2, w1, w2, t1, t2)
        v21 = w1 + hh * a1
        v22 = w2 + hh * a2
        _, b1, b2 = _accel2(model, data, x1 + hh * w1, x2 + hh * w2, v21, v22, t1, t2)
        v31 = w1 + hh * b1
        v32 = w2 + hh * b2
        _, c1, c2 = _accel2(model, data, x1 + hh * v21, x2 + hh * v22, v31, v32, t1, t2)
        v41 = w1 + h * c1
        v42 = w2 + h * c2
        _, d1, d2 = _accel2(model, data, x1 + h * v31, x2 + h * v32, v41, v42, t1, t2)
        x1 = x1 + h6 * (w1 + 2.0 * v21 + 2.0 * v31 + v41)
        x2 = x2 + h6 * (w2 + 2.0 * v22 + 2.0 * v32 + v42)
        w1 = w1 + h6 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
        w2 = w2 + h6 * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
    q[0] = x1
    q[1] = x2
    qd[0] = w1
    qd[1] = w2
