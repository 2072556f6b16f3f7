"""One period of the paper's adaptive vision and force law, n-generic: :func:`law_step`.

This is the one home of the law (Cheah et al. 2010, eqs. (19)-(38), corrected as in SPEC
sections 4 and 8). :class:`~visforce.control.cheah2010.Cheah2010Controller` (the readable
object a user builds), :class:`~visforce.fast.FastController` (a user's own 1 kHz loop) and
both simulation engines call it. One period, all measured quantities (the controller never
reads the plant's truth)::

    1. Jh = J_hat(q; theta_ki), Jmh = J_m(q; theta_f), Jh+ = Jh^T (Jh Jh^T + mu^2 I)^-1
       (mu = 0: the exact right inverse), JI = (Jmh Jh+)^-1                       (53)-(54)
    2. dx = x - x_d, dx_dot = xdot - xd_d, dlam = lam - lam_d, v = xd_d - alpha dx,
       e = Jh qd - xd_d + alpha dx
    3. psi = -k_psi grad c(q), c = 1/2 sum ((q_i - q_rest_i) / q_span_i)^2; N = I - Jh+ Jh;
       s_m = Jmh (qd - Jh+ v - N psi)
    4. s_bar = beta dF JI^T K e + (dlam + gamma dF) s_m                                (37)
    5. R d_hat = (d_hat - (d_hat.u) u) / |...|, u = s_bar / |s_bar|: the smallest rotation
       of d_hat orthogonal to s_bar (36)-(38), SPEC 8; R = I where |s_bar| = 0
    6. xr_dot = v + beta dF JI R d_hat (19); qr_dot = Jh+ xr_dot + N psi (23); s = qd - qr_dot
    7. qr_ddot (24): the derivative of qr_dot along the known rates ("directional"), a
       backward difference of qr_dot ("difference"), or 0 ("none")
    8. tau = -Jh^T K e + Y_d theta_d - Y_md theta_md lam - Jmh^T d_hat lam
             + Jmh^T R d_hat (dlam + gamma dF)                                          (31)
    9. explicit Euler updates (32)-(35) after tau, then dF += dt dlam

For n = m = 2 with the exact inverse, Jh+ = Jh^-1, N = 0 and JI = Jh Jmh^-1: the paper's Sec. IV.
``d_hat`` is the estimated surface's unit normal at ``r_hat = h(q; l_hat)`` (fixed l_hat).

The directional qr_ddot differentiates every factor of step 6: with G = Jh Jh^T + mu^2 I,
``d(Jh+) = Jd^T G^-1 - Jh^T G^-1 (Jd Jh^T + Jh Jd^T) G^-1``,
``dJI = -JI (dJmh Jh+ + Jmh d(Jh+)) JI``,
``d(N psi) = -(d(Jh+) Jh + Jh+ Jd) psi + N psi_dot``, ``xr_ddot = xdd_d - alpha dx_dot +
beta (dlam JI Rd + dF dJI Rd + dF JI Rd_dot)`` with Rd_dot a backward difference and ``Jd``,
``dJmh`` including the estimates' own rates.

Image models (``image_kind``): 0 the structural J_hat of Sec. IV (theta_ki, 2n entries), 1 a
Gaussian RBF network per entry of J_hat (weights, 2 n N), 2 a known camera model
``J_I(h(q; l)) J_m(q; l)`` (no parameters). Normal-error models (``normal_kind``): 0 the
structural Y_md (2n), 1 an RBF network per joint (n N).
"""

from __future__ import annotations

import math

import numpy as np

from visforce.core import planar
from visforce.core.belief import image_jac, image_jac_dot, image_regressor, normal_regressor
from visforce.core.jit import jit_inline
from visforce.core.law_model import (  # noqa: F401 (the law's codes, re-exported)
    IMAGE_CAMERA,
    IMAGE_RBF,
    IMAGE_STRUCTURAL,
    NORMAL_RBF,
    NORMAL_STRUCTURAL,
    OK,
    QRDD_DIFFERENCE,
    QRDD_DIRECTIONAL,
    QRDD_NONE,
    SG_DEADZONE,
    SG_NONE,
    SG_PROJECTION,
    SG_SIGMA,
    SINGULAR,
    LawData,
    LawModel,
    law_reset,
    new_data,
)
from visforce.core.linalg import inv2
from visforce.core.surface import surface_normal


# --------------------------------------------------------------------------- small algebra
@jit_inline
def _mv(A, x, out):
    """out = A x."""
    for i in range(A.shape[0]):
        acc = 0.0
        for j in range(A.shape[1]):
            acc += A[i, j] * x[j]
        out[i] = acc


@jit_inline
def _mtv(A, x, out):
    """out = A^T x."""
    for j in range(A.shape[1]):
        acc = 0.0
        for i in range(A.shape[0]):
            acc += A[i, j] * x[i]
        out[j] = acc


@jit_inline
def _project_ball(theta, centre, radius):
    """In place: theta onto the ball ``|theta - centre| <= radius``."""
    n2 = 0.0
    for i in range(theta.size):
        n2 += (theta[i] - centre[i]) ** 2
    nrm = math.sqrt(n2)
    if nrm > radius:
        for i in range(theta.size):
            theta[i] = centre[i] + (theta[i] - centre[i]) * (radius / nrm)


# --------------------------------------------------------------------------- rotation
@jit_inline
def rotate_normal(sb0, sb1, d0, d1, rot_identity, guard_cos):
    """R d_hat (36)-(38): the smallest rotation of the unit d_hat orthogonal to s_bar.

    ``R d_hat = (d_hat - (d_hat.u) u) / |d_hat - (d_hat.u) u|``, ``u = s_bar / |s_bar|``
    (SPEC 8; in 2-D the perpendicular of s_bar on d_hat's side). ``R = I`` (d_hat returned)
    when ``rot_identity``, when s_bar is zero or not finite, or when ``guard_cos > -2`` and the
    rotated normal's cosine to d_hat is below it (the optional rotation safeguard). Returns the
    two components.
    """
    if rot_identity != 0:
        return d0, d1
    ns = math.hypot(sb0, sb1)
    if ns == 0.0 or not math.isfinite(ns):
        return d0, d1
    # in 2-D, d_hat - (d_hat.u) u = (d_hat.p) p with p = (-u_y, u_x): R d_hat = sign(d_hat.p) p,
    # computed so (no cancellation near s_bar || d_hat; p itself where d_hat.p = 0)
    r0, r1 = -sb1 / ns, sb0 / ns
    if r0 * d0 + r1 * d1 < 0.0:
        r0, r1 = -r0, -r1
    if guard_cos > -2.0 and r0 * d0 + r1 * d1 < guard_cos:
        return d0, d1
    return r0, r1


# --------------------------------------------------------------------------- qr_ddot
@jit_inline
def _qr_ddot(model, d, q, qd, dxd0, dxd1, dlam, dF, xdd_d, adapt, Rdx, Rdy, g0, g1):
    """The directional qr_ddot (24) into ``d.qa``: the derivative of step 6 along the known
    rates (qd, the estimates' rates, xdd_d, the measured dx_dot and dlam; R by a backward
    difference). See the module docstring for the formulas."""
    n = model.n
    alpha, beta, dt = model.alpha, model.beta, model.dt
    Jh, Jmh, Jp, Gi, JI = d.Jh, d.Jmh, d.Jp, d.Gi, d.JI
    Jhd, Jmd, dJp = d.Jhd, d.Jmd, d.dJp
    image_jac_dot(model, d, q, qd, d.th_ki, Jhd)
    planar.jac_dot_c(d.th_f, d.cp, d.sp, qd, Jmd)
    if adapt:
        if d.tki.size > 0:
            image_jac(model, d, q, d.tki, d.cJ)
            for i in range(2):
                for k in range(n):
                    Jhd[i, k] += d.cJ[i, k]
        planar.jac_c(d.tf, d.cp, d.sp, d.cJ2)
        for i in range(2):
            for k in range(n):
                Jmd[i, k] += d.cJ2[i, k]
    # d(Jh+) = Jhd^T Gi - Jp (Jhd Jh^T + Jh Jhd^T) Gi
    t00 = t01 = t10 = t11 = 0.0
    for k in range(n):
        t00 += 2.0 * Jhd[0, k] * Jh[0, k]
        t01 += Jhd[0, k] * Jh[1, k] + Jh[0, k] * Jhd[1, k]
        t11 += 2.0 * Jhd[1, k] * Jh[1, k]
    t10 = t01
    tg00 = t00 * Gi[0, 0] + t01 * Gi[1, 0]
    tg01 = t00 * Gi[0, 1] + t01 * Gi[1, 1]
    tg10 = t10 * Gi[0, 0] + t11 * Gi[1, 0]
    tg11 = t10 * Gi[0, 1] + t11 * Gi[1, 1]
    for k in range(n):
        a0 = Jhd[0, k] * Gi[0, 0] + Jhd[1, k] * Gi[1, 0]
        a1 = Jhd[0, k] * Gi[0, 1] + Jhd[1, k] * Gi[1, 1]
        dJp[k, 0] = a0 - (Jp[k, 0] * tg00 + Jp[k, 1] * tg10)
        dJp[k, 1] = a1 - (Jp[k, 0] * tg01 + Jp[k, 1] * tg11)
    # dJI = -JI (Jmd Jp + Jmh dJp) JI
    q00 = q01 = q10 = q11 = 0.0
    for k in range(n):
        q00 += Jmd[0, k] * Jp[k, 0] + Jmh[0, k] * dJp[k, 0]
        q01 += Jmd[0, k] * Jp[k, 1] + Jmh[0, k] * dJp[k, 1]
        q10 += Jmd[1, k] * Jp[k, 0] + Jmh[1, k] * dJp[k, 0]
        q11 += Jmd[1, k] * Jp[k, 1] + Jmh[1, k] * dJp[k, 1]
    m00 = q00 * JI[0, 0] + q01 * JI[1, 0]
    m01 = q00 * JI[0, 1] + q01 * JI[1, 1]
    m10 = q10 * JI[0, 0] + q11 * JI[1, 0]
    m11 = q10 * JI[0, 1] + q11 * JI[1, 1]
    dJI00 = -(JI[0, 0] * m00 + JI[0, 1] * m10)
    dJI01 = -(JI[0, 0] * m01 + JI[0, 1] * m11)
    dJI10 = -(JI[1, 0] * m00 + JI[1, 1] * m10)
    dJI11 = -(JI[1, 0] * m01 + JI[1, 1] * m11)
    if d.cs[1] != 0.0:
        rd0, rd1 = (Rdx - d.prev_Rd[0]) / dt, (Rdy - d.prev_Rd[1]) / dt
    else:
        rd0, rd1 = 0.0, 0.0
    # xr_ddot
    c0 = JI[0, 0] * rd0 + JI[0, 1] * rd1
    c1 = JI[1, 0] * rd0 + JI[1, 1] * rd1
    b0 = dJI00 * Rdx + dJI01 * Rdy
    b1 = dJI10 * Rdx + dJI11 * Rdy
    xa0 = xdd_d[0] - alpha * dxd0 + beta * (dlam * g0 + dF * b0 + dF * c0)
    xa1 = xdd_d[1] - alpha * dxd1 + beta * (dlam * g1 + dF * b1 + dF * c1)
    xr0, xr1 = d.xr[0], d.xr[1]
    # d(N psi) = -(dJp (Jh psi) + Jp (Jhd psi)) + psi_dot - Jp (Jh psi_dot)
    psi = d.psi
    kp = model.k_psi
    hp0 = hp1 = hd0 = hd1 = pd0 = pd1 = 0.0
    pdot = d.vn2
    for k in range(n):
        pdot[k] = -kp * qd[k] / (model.q_span[k] * model.q_span[k])
        hp0 += Jh[0, k] * psi[k]
        hp1 += Jh[1, k] * psi[k]
        hd0 += Jhd[0, k] * psi[k]
        hd1 += Jhd[1, k] * psi[k]
        pd0 += Jh[0, k] * pdot[k]
        pd1 += Jh[1, k] * pdot[k]
    for k in range(n):
        dnp = (
            -(dJp[k, 0] * hp0 + dJp[k, 1] * hp1)
            - (Jp[k, 0] * hd0 + Jp[k, 1] * hd1)
            + pdot[k]
            - (Jp[k, 0] * pd0 + Jp[k, 1] * pd1)
        )
        d.qa[k] = dJp[k, 0] * xr0 + dJp[k, 1] * xr1 + Jp[k, 0] * xa0 + Jp[k, 1] * xa1 + dnp


# --------------------------------------------------------------------------- the law
@jit_inline
def law_step(model, data, q, qd, x, xdot, lam, x_d, xd_d, xdd_d, lam_d, tau):
    """One period of the law, in place: writes ``tau`` (n,) N m and advances ``data``.

    Parameters
    ----------
    model : LawModel
    data : LawData
    q, qd : (n,) rad, rad/s, measured joint state
    x, xdot : (2,) px, px/s, measured image position and velocity
    lam : float, N, measured contact force
    x_d, xd_d, xdd_d : (2,) px, px/s, px/s^2, the desired image path at this sample
    lam_d : float, N, the desired force
    tau : (n,) out

    Returns
    -------
    int
        :data:`OK`, or :data:`SINGULAR` when ``Jh Jh^T + mu^2 I`` or ``Jmh Jh+`` is exactly
        singular (nothing is updated then, tau is NaN).
    """
    n = model.n
    dt, alpha, beta, gamma = model.dt, model.alpha, model.beta, model.gamma
    K = model.K
    d = data
    Jh, Jmh, Jp, Gi, JI, P = d.Jh, d.Jmh, d.Jp, d.Gi, d.JI, d.P
    # 1. Jacobians and inverses
    planar.angles(q, d.cp, d.sp)  # one cos/sin per joint for every kernel of this period
    image_jac(model, d, q, d.th_ki, Jh)
    planar.jac_c(d.th_f, d.cp, d.sp, Jmh)
    mu2 = model.mu * model.mu
    for i in range(2):
        for j in range(2):
            acc = mu2 if i == j else 0.0
            for k in range(n):
                acc += Jh[i, k] * Jh[j, k]
            P[i, j] = acc
    det = inv2(P, Gi)
    if det == 0.0 or not math.isfinite(det):
        tau[:] = np.nan
        return SINGULAR
    for k in range(n):  # Jp = Jh^T Gi
        for j in range(2):
            Jp[k, j] = Jh[0, k] * Gi[0, j] + Jh[1, k] * Gi[1, j]
    for i in range(2):  # P = Jmh Jp, JI = P^-1
        for j in range(2):
            acc = 0.0
            for k in range(n):
                acc += Jmh[i, k] * Jp[k, j]
            P[i, j] = acc
    det = inv2(P, JI)
    if det == 0.0 or not math.isfinite(det):
        tau[:] = np.nan
        return SINGULAR
    planar.fk_c(model.lhat, d.cp, d.sp, d.r2)
    surface_normal(model.skind, model.spar, d.r2, d.d_hat)
    dh = d.d_hat
    # 2. errors
    dx0, dx1 = x[0] - x_d[0], x[1] - x_d[1]
    dxd0, dxd1 = xdot[0] - xd_d[0], xdot[1] - xd_d[1]
    dlam = lam - lam_d
    dF = d.cs[0]
    v0, v1 = xd_d[0] - alpha * dx0, xd_d[1] - alpha * dx1
    e0, e1 = alpha * dx0 - xd_d[0], alpha * dx1 - xd_d[1]
    for k in range(n):
        e0 += Jh[0, k] * qd[k]
        e1 += Jh[1, k] * qd[k]
    # 3. redundancy: psi and its null-space part N psi = psi - Jp (Jh psi)
    psi, Np = d.psi, d.Np
    kp = model.k_psi
    for k in range(n):
        psi[k] = -kp * (q[k] - model.q_rest[k]) / (model.q_span[k] * model.q_span[k])
    h0, h1 = 0.0, 0.0
    for k in range(n):
        h0 += Jh[0, k] * psi[k]
        h1 += Jh[1, k] * psi[k]
    for k in range(n):
        Np[k] = psi[k] - (Jp[k, 0] * h0 + Jp[k, 1] * h1)
        d.Jv[k] = Jp[k, 0] * v0 + Jp[k, 1] * v1
    sm0, sm1 = 0.0, 0.0
    for k in range(n):
        w = qd[k] - d.Jv[k] - Np[k]
        sm0 += Jmh[0, k] * w
        sm1 += Jmh[1, k] * w
    # 4. s_bar (37)
    ft = dlam + gamma * dF
    Ke0 = K[0, 0] * e0 + K[0, 1] * e1
    Ke1 = K[1, 0] * e0 + K[1, 1] * e1
    sb0 = beta * dF * (JI[0, 0] * Ke0 + JI[1, 0] * Ke1) + ft * sm0
    sb1 = beta * dF * (JI[0, 1] * Ke0 + JI[1, 1] * Ke1) + ft * sm1
    # 5. rotation (36)-(38)
    Rdx, Rdy = rotate_normal(sb0, sb1, dh[0], dh[1], model.rot_identity, model.guard_cos)
    d.Rd[0], d.Rd[1] = Rdx, Rdy
    # 6. reference velocity (19), (23) and the sliding vector (25)
    g0 = JI[0, 0] * Rdx + JI[0, 1] * Rdy  # JI R d_hat
    g1 = JI[1, 0] * Rdx + JI[1, 1] * Rdy
    xr0, xr1 = v0 + beta * dF * g0, v1 + beta * dF * g1
    d.xr[0], d.xr[1] = xr0, xr1
    qr, s = d.qr_dot, d.s
    for k in range(n):
        qr[k] = Jp[k, 0] * xr0 + Jp[k, 1] * xr1 + Np[k]
        s[k] = qd[k] - qr[k]
    # regressors and the update-law rates
    planar.Y_f_c(d.cp, d.sp, dh, d.Yf)
    normal_regressor(model, d, q, d.Ymd)
    image_regressor(model, d, q, qd, d.Yki)
    adapt = model.adapt != 0
    sgc = model.safeguard
    if sgc == SG_DEADZONE and math.hypot(dx0, dx1) < model.deadzone_px:
        adapt = False
    sig = model.sigma if sgc == SG_SIGMA else 0.0
    tf, tmd, tki = d.tf, d.tmd, d.tki
    if adapt:
        _mtv(d.Yf, s, d.vn)
        _mv(model.L_f, d.vn, tf)
        for i in range(n):
            tf[i] = tf[i] * lam - sig * (d.th_f[i] - model.th0_f[i])
        _mtv(d.Ymd, s, d.u_md)
        _mv(model.L_md, d.u_md, tmd)
        for i in range(tmd.size):
            tmd[i] = tmd[i] * lam - sig * (d.th_md[i] - model.th0_md[i])
        k0 = K[0, 0] * (dxd0 + alpha * dx0) + K[0, 1] * (dxd1 + alpha * dx1)
        k1 = K[1, 0] * (dxd0 + alpha * dx0) + K[1, 1] * (dxd1 + alpha * dx1)
        for j in range(tki.size):
            d.u_ki[j] = d.Yki[0, j] * k0 + d.Yki[1, j] * k1
        _mv(model.L_ki, d.u_ki, tki)
        for i in range(tki.size):
            tki[i] = 2.0 * tki[i] - sig * (d.th_ki[i] - model.th0_ki[i])
    # 7. qr_ddot (24)
    qa = d.qa
    if model.qrdd == QRDD_DIRECTIONAL:
        _qr_ddot(model, d, q, qd, dxd0, dxd1, dlam, dF, xdd_d, adapt, Rdx, Rdy, g0, g1)
    elif model.qrdd == QRDD_DIFFERENCE and d.cs[1] != 0.0:
        for k in range(n):
            qa[k] = (qr[k] - d.prev_qr[k]) / dt
    else:
        qa[:] = 0.0
    # 8. torque (31)
    planar.regressor_d_c(d.cp, d.sp, qd, qr, qa, model.gravity, d.Yd)
    for k in range(n):
        acc = -(Jh[0, k] * Ke0 + Jh[1, k] * Ke1)
        for j in range(d.th_d.size):
            acc += d.Yd[k, j] * d.th_d[j]
        ymd = 0.0
        for j in range(d.th_md.size):
            ymd += d.Ymd[k, j] * d.th_md[j]
        acc -= ymd * lam
        acc -= (Jmh[0, k] * dh[0] + Jmh[1, k] * dh[1]) * lam
        acc += (Jmh[0, k] * Rdx + Jmh[1, k] * Rdy) * ft
        tau[k] = acc
    d.R_angle[0] = math.atan2(dh[0] * Rdy - dh[1] * Rdx, dh[0] * Rdx + dh[1] * Rdy)
    d.prev_Rd[0], d.prev_Rd[1] = Rdx, Rdy
    for k in range(n):
        d.prev_qr[k] = qr[k]
    d.cs[1] = 1.0
    # 9. updates (32)-(35)
    if adapt:
        _mtv(d.Yd, s, d.u_d)
        _mv(model.L_d, d.u_d, d.vd)
        for i in range(d.th_d.size):
            d.th_d[i] -= dt * (d.vd[i] + sig * (d.th_d[i] - model.th0_d[i]))
        for i in range(n):
            d.th_f[i] += dt * tf[i]
        for i in range(tmd.size):
            d.th_md[i] += dt * tmd[i]
        for i in range(tki.size):
            d.th_ki[i] += dt * tki[i]
        if sgc == SG_PROJECTION:
            _project_ball(d.th_d, model.th0_d, model.radii[0])
            _project_ball(d.th_f, model.th0_f, model.radii[1])
            _project_ball(d.th_md, model.th0_md, model.radii[2])
            _project_ball(d.th_ki, model.th0_ki, model.radii[3])
    d.cs[0] = dF + dt * dlam
    return OK
