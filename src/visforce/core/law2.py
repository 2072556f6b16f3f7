"""The law for a 2-link planar arm with the structural belief, in scalars: a second version of
the mathematics of :mod:`visforce.core.law` and :mod:`visforce.core.law_planar`, kept for speed.

Why a second version
--------------------
The general law loops over run-time sizes (n joints, m task coordinates, kappa features) and
passes every intermediate through scratch arrays of ``LawData``: for n = m = kappa = 2 that is
loop control and array traffic around a few hundred flops, and it made the law the larger half
of a planar run (~5 ms of a 10 s run's ~10 ms on the 2-core development machine, against the
plant's ~3.4 ms), so a sweep of 10^4 planar runs paid for it directly. Here the same period -
the structural belief of Sec. IV, steps 1-9 of :mod:`visforce.core.law` and the directional
qr_ddot - is written out in scalars, in the same operations in the same order, so that every
output is the general law's bit for bit (up to the sign of an exact zero: a sum the general
code starts from ``0.0``).

:func:`visforce.core.law_planar.law_step` runs :func:`law_step2` wherever :func:`applies` (every
caller - the compiled loop, ``FastController``, ``Cheah2010Controller`` - gets it unchanged) and
the general stages otherwise (n > 2, an RBF or camera image model, an RBF normal model, region
control, the psi tangent correction). The general law stays the definition:
``tests/test_law2.py`` holds every output here to it at random states and options and along a
closed-loop run, bit for bit. An edit to either must keep them equal.

What is *not* transcribed but called: the angle cache (:func:`visforce.core.angles.angles`),
the surface normal, the rotation (36)-(38) (:func:`~visforce.core.law_rotation.rotate_normal_m`),
the dynamic regressor Y_d (structural or RBF) and the parameter projection.
"""

from __future__ import annotations

import math

import numpy as np

from visforce.core import planar
from visforce.core.jit import jit_inline, jit_stage
from visforce.core.law import _project_ball
from visforce.core.law_model import (
    DYN_RBF,
    IMAGE_STRUCTURAL,
    NORMAL_STRUCTURAL,
    OK,
    QRDD_DIFFERENCE,
    QRDD_DIRECTIONAL,
    QRDD_FILTERED,
    SG_DEADZONE,
    SG_PROJECTION,
    SG_SIGMA,
    SINGULAR,
)
from visforce.core.law_rotation import rotate_normal_m
from visforce.core.linalg import mtv, mv
from visforce.core.neural_dynamics import rbf_dynamics_regressor
from visforce.core.surface import surface_normal


@jit_inline
def applies(model):
    """True where :func:`law_step2` computes the model's law: n = m = kappa = 2, the structural
    image and normal-error models, no region marker, no psi tangent correction."""
    return (
        model.n == 2
        and model.m == 2
        and model.kappa == 2
        and model.image_kind == IMAGE_STRUCTURAL
        and model.normal_kind == NORMAL_STRUCTURAL
        and model.psi_tangent == 0
        and model.reg_k[0] <= 0.0
        and model.th0_ki.size == 4
        and model.th0_md.size == 4
        and model.th0_f.size == 2
    )


@jit_inline
def _rates4(L, u0, u1, u2, u3, out):
    """``out = L u`` for (4, 4) L, as :func:`visforce.core.linalg.mv`."""
    for i in range(4):
        out[i] = L[i, 0] * u0 + L[i, 1] * u1 + L[i, 2] * u2 + L[i, 3] * u3


@jit_stage
def law_step2(model, d, q, qd, x, xdot, lam, x_d, xd_d, xdd_d, lam_d, tau):
    """One period of the law where :func:`applies` (arguments and return value as
    :func:`visforce.core.law_planar.law_step`)."""
    alpha, beta, gamma = model.alpha, model.beta, model.gamma
    K = model.K
    th_ki, th_f = d.th_ki, d.th_f
    # ---- the structural belief (law_planar._planar_belief)
    cp, sp = d.cp, d.sp
    planar.angles(q, cp, sp)
    c0, c1, s0, s1 = cp[0], cp[1], sp[0], sp[1]
    Jh, Jmh = d.Jh, d.Jmh
    h01 = -th_ki[1] * s1
    h11 = th_ki[3] * c1
    h00 = -th_ki[0] * s0 + h01
    h10 = th_ki[2] * c0 + h11
    Jh[0, 0], Jh[0, 1], Jh[1, 0], Jh[1, 1] = h00, h01, h10, h11
    m01 = -th_f[1] * s1
    m11 = th_f[1] * c1
    m00 = -th_f[0] * s0 + m01
    m10 = th_f[0] * c0 + m11
    Jmh[0, 0], Jmh[0, 1], Jmh[1, 0], Jmh[1, 1] = m00, m01, m10, m11
    lh = model.lhat
    d.r2[0] = lh[0] * c0 + lh[1] * c1
    d.r2[1] = lh[0] * s0 + lh[1] * s1
    dh = d.d_hat
    surface_normal(model.skind, model.spar, d.r2, dh)
    dh0, dh1 = dh[0], dh[1]
    yf0 = -s0 * dh0 + c0 * dh1  # Y_f = [[yf0, yf1], [0, yf1]]
    yf1 = -s1 * dh0 + c1 * dh1
    # Y_md = [[-s0, -s1, c0, c1], [0, -s1, 0, c1]]; Y_ki = [[-s0 W1, -s1 W2, 0, 0],
    # [0, 0, c0 W1, c1 W2]]
    w1 = qd[0]
    w2 = w1 + qd[1]
    # the belief's regressors, left in data as the general law leaves them (read by tests and
    # diagnostics, not by the rest of this period)
    Yf, Ymd, Yki = d.Yf, d.Ymd, d.Yki
    Yf[0, 0], Yf[0, 1], Yf[1, 0], Yf[1, 1] = yf0, yf1, 0.0, yf1
    Ymd[0, 0], Ymd[0, 1], Ymd[0, 2], Ymd[0, 3] = -s0, -s1, c0, c1
    Ymd[1, 0], Ymd[1, 1], Ymd[1, 2], Ymd[1, 3] = 0.0, -s1, 0.0, c1
    Yki[0, 0], Yki[0, 1], Yki[0, 2], Yki[0, 3] = -s0 * w1, -s1 * w2, 0.0, 0.0
    Yki[1, 0], Yki[1, 1], Yki[1, 2], Yki[1, 3] = 0.0, 0.0, c0 * w1, c1 * w2
    # ---- 1. inverses
    mu2 = model.mu * model.mu
    g00 = mu2 + h00 * h00 + h01 * h01
    g01 = h00 * h10 + h01 * h11
    g11 = mu2 + h10 * h10 + h11 * h11
    det = g00 * g11 - g01 * g01
    if not (det != 0.0 and math.isfinite(det)):
        tau[0] = tau[1] = np.nan
        return SINGULAR
    i00, i01, i11 = g11 / det, -g01 / det, g00 / det
    p00 = h00 * i00 + h10 * i01
    p01 = h00 * i01 + h10 * i11
    p10 = h01 * i00 + h11 * i01
    p11 = h01 * i01 + h11 * i11
    Jp = d.Jp
    Jp[0, 0], Jp[0, 1], Jp[1, 0], Jp[1, 1] = p00, p01, p10, p11
    P00 = m00 * p00 + m01 * p10
    P01 = m00 * p01 + m01 * p11
    P10 = m10 * p00 + m11 * p10
    P11 = m10 * p01 + m11 * p11
    pdet = P00 * P11 - P01 * P10
    j00, j01, j10, j11 = P11 / pdet, -P01 / pdet, -P10 / pdet, P00 / pdet
    JI = d.JI
    JI[0, 0], JI[0, 1], JI[1, 0], JI[1, 1] = j00, j01, j10, j11
    if not (pdet != 0.0 and math.isfinite(pdet)):
        tau[0] = tau[1] = np.nan
        return SINGULAR
    # ---- 2. errors
    dx0, dx1 = x[0] - x_d[0], x[1] - x_d[1]
    dd0, dd1 = xdot[0] - xd_d[0], xdot[1] - xd_d[1]
    dlam = lam - lam_d
    dF = d.cs[0]
    v0, v1 = xd_d[0] - alpha * dx0, xd_d[1] - alpha * dx1
    e0 = alpha * dx0 - xd_d[0] + h00 * qd[0] + h01 * qd[1]
    e1 = alpha * dx1 - xd_d[1] + h10 * qd[0] + h11 * qd[1]
    # ---- 3. psi and its null-space part
    kpsi = model.k_psi
    qs0, qs1 = model.q_span[0], model.q_span[1]
    ps0 = -kpsi * (q[0] - model.q_rest[0]) / (qs0 * qs0)
    ps1 = -kpsi * (q[1] - model.q_rest[1]) / (qs1 * qs1)
    jv0 = p00 * v0 + p01 * v1
    jv1 = p10 * v0 + p11 * v1
    hp0 = h00 * ps0 + h01 * ps1
    hp1 = h10 * ps0 + h11 * ps1
    np0 = ps0 - (p00 * hp0 + p01 * hp1)
    np1 = ps1 - (p10 * hp0 + p11 * hp1)
    d.psi[0], d.psi[1], d.Np[0], d.Np[1] = ps0, ps1, np0, np1
    a0, a1 = qd[0] - jv0 - np0, qd[1] - jv1 - np1
    sm0 = m00 * a0 + m01 * a1
    sm1 = m10 * a0 + m11 * a1
    # ---- 4. s_bar (37)
    ft = dlam + gamma * dF
    ke0 = K[0, 0] * e0 + K[0, 1] * e1
    ke1 = K[1, 0] * e0 + K[1, 1] * e1
    sb = d.sb
    sb[0] = beta * dF * (j00 * ke0 + j10 * ke1) + ft * sm0
    sb[1] = beta * dF * (j01 * ke0 + j11 * ke1) + ft * sm1
    # ---- 5. rotation (36)-(38)
    Rd = d.Rd
    rotate_normal_m(sb, dh, model.rot_identity, model.guard_cos, model.rot_eps, Rd)
    r0, r1 = Rd[0], Rd[1]
    # ---- 6. (19), (23), (25)
    g0 = j00 * r0 + j01 * r1
    g1 = j10 * r0 + j11 * r1
    xr0 = v0 + beta * dF * g0
    xr1 = v1 + beta * dF * g1
    qr0 = p00 * xr0 + p01 * xr1 + np0
    qr1 = p10 * xr0 + p11 * xr1 + np1
    s0_, s1_ = qd[0] - qr0, qd[1] - qr1
    d.qr_dot[0], d.qr_dot[1] = qr0, qr1
    d.s[0], d.s[1] = s0_, s1_
    # the update laws' rates
    adapt = model.adapt != 0
    sgc = model.safeguard
    if sgc == SG_DEADZONE and math.sqrt(dx0 * dx0 + dx1 * dx1) < model.deadzone_px:
        adapt = False
    sig = model.sigma if sgc == SG_SIGMA else 0.0
    tf, tmd, tki = d.tf, d.tmd, d.tki
    if adapt:
        uf0 = yf0 * s0_
        uf1 = yf1 * s0_ + yf1 * s1_
        L = model.L_f
        tf[0] = (L[0, 0] * uf0 + L[0, 1] * uf1) * lam - sig * (th_f[0] - model.th0_f[0])
        tf[1] = (L[1, 0] * uf0 + L[1, 1] * uf1) * lam - sig * (th_f[1] - model.th0_f[1])
        _rates4(model.L_md, -s0 * s0_, -s1 * s0_ + -s1 * s1_, c0 * s0_, c1 * s0_ + c1 * s1_,
                tmd)  # fmt: skip
        for i in range(4):
            tmd[i] = tmd[i] * lam - sig * (d.th_md[i] - model.th0_md[i])
        b0, b1 = dd0 + alpha * dx0, dd1 + alpha * dx1
        k0 = K[0, 0] * b0 + K[0, 1] * b1
        k1 = K[1, 0] * b0 + K[1, 1] * b1
        _rates4(model.L_ki, -s0 * w1 * k0, -s1 * w2 * k0, c0 * w1 * k1, c1 * w2 * k1, tki)
        for i in range(4):
            tki[i] = 2.0 * tki[i] - sig * (th_ki[i] - model.th0_ki[i])
    d.sc[0], d.sc[1], d.sc[2] = dlam, ft, 1.0 if adapt else 0.0
    # ---- 7. qr_ddot (24)
    qa = d.qa
    dt = model.dt
    if model.qrdd == QRDD_DIRECTIONAL:
        # the belief's rates (law_planar._planar_rates), estimates' own rates included
        hd01 = -th_ki[1] * w2 * c1
        hd11 = -th_ki[3] * w2 * s1
        hd00 = -th_ki[0] * w1 * c0 + hd01
        hd10 = -th_ki[2] * w1 * s0 + hd11
        md01 = -th_f[1] * w2 * c1
        md11 = -th_f[1] * w2 * s1
        md00 = -th_f[0] * w1 * c0 + md01
        md10 = -th_f[0] * w1 * s0 + md11
        if adapt:
            t01 = -tki[1] * s1
            t11 = tki[3] * c1
            hd00 += -tki[0] * s0 + t01
            hd01 += t01
            hd10 += tki[2] * c0 + t11
            hd11 += t11
            f01 = -tf[1] * s1
            f11 = tf[1] * c1
            md00 += -tf[0] * s0 + f01
            md01 += f01
            md10 += tf[0] * c0 + f11
            md11 += f11
        # d(Jh+) = Jhd^T Gi - Jp (Jhd Jh^T + Jh Jhd^T) Gi
        T00 = (hd00 * h00 + h00 * hd00) + (hd01 * h01 + h01 * hd01)
        T01 = (hd00 * h10 + h00 * hd10) + (hd01 * h11 + h01 * hd11)
        T10 = (hd10 * h00 + h10 * hd00) + (hd11 * h01 + h11 * hd01)
        T11 = (hd10 * h10 + h10 * hd10) + (hd11 * h11 + h11 * hd11)
        G00 = T00 * i00 + T01 * i01
        G01 = T00 * i01 + T01 * i11
        G10 = T10 * i00 + T11 * i01
        G11 = T10 * i01 + T11 * i11
        q00 = (hd00 * i00 + hd10 * i01) - (p00 * G00 + p01 * G10)
        q01 = (hd00 * i01 + hd10 * i11) - (p00 * G01 + p01 * G11)
        q10 = (hd01 * i00 + hd11 * i01) - (p10 * G00 + p11 * G10)
        q11 = (hd01 * i01 + hd11 * i11) - (p10 * G01 + p11 * G11)
        # dP = Jmd Jp + Jmh dJp; dJI = -JI (dP JI)
        D00 = (md00 * p00 + m00 * q00) + (md01 * p10 + m01 * q10)
        D01 = (md00 * p01 + m00 * q01) + (md01 * p11 + m01 * q11)
        D10 = (md10 * p00 + m10 * q00) + (md11 * p10 + m11 * q10)
        D11 = (md10 * p01 + m10 * q01) + (md11 * p11 + m11 * q11)
        S00 = D00 * j00 + D01 * j10
        S01 = D00 * j01 + D01 * j11
        S10 = D10 * j00 + D11 * j10
        S11 = D10 * j01 + D11 * j11
        I00 = -(j00 * S00 + j01 * S10)
        I01 = -(j00 * S01 + j01 * S11)
        I10 = -(j10 * S00 + j11 * S10)
        I11 = -(j10 * S01 + j11 * S11)
        if d.cs[1] != 0.0:
            rd0 = (r0 - d.prev_Rd[0]) / dt
            rd1 = (r1 - d.prev_Rd[1]) / dt
        else:
            rd0 = rd1 = 0.0
        bb0 = I00 * r0 + I01 * r1
        bb1 = I10 * r0 + I11 * r1
        cc0 = j00 * rd0 + j01 * rd1
        cc1 = j10 * rd0 + j11 * rd1
        xa0 = xdd_d[0] - alpha * dd0 + beta * (dlam * g0 + dF * bb0 + dF * cc0)
        xa1 = xdd_d[1] - alpha * dd1 + beta * (dlam * g1 + dF * bb1 + dF * cc1)
        # d(N psi) = -(dJp (Jh psi) + Jp (Jhd psi)) + psi_dot - Jp (Jh psi_dot)
        pt0 = -kpsi * qd[0] / (qs0 * qs0)
        pt1 = -kpsi * qd[1] / (qs1 * qs1)
        hh0 = hd00 * ps0 + hd01 * ps1
        hh1 = hd10 * ps0 + hd11 * ps1
        pq0 = h00 * pt0 + h01 * pt1
        pq1 = h10 * pt0 + h11 * pt1
        dn0 = pt0 - ((q00 * hp0 + p00 * hh0 + p00 * pq0) + (q01 * hp1 + p01 * hh1 + p01 * pq1))
        dn1 = pt1 - ((q10 * hp0 + p10 * hh0 + p10 * pq0) + (q11 * hp1 + p11 * hh1 + p11 * pq1))
        qa[0] = (q00 * xr0 + p00 * xa0) + (q01 * xr1 + p01 * xa1) + dn0
        qa[1] = (q10 * xr0 + p10 * xa0) + (q11 * xr1 + p11 * xa1) + dn1
    elif model.qrdd == QRDD_DIFFERENCE and d.cs[1] != 0.0:
        qa[0] = (qr0 - d.prev_qr[0]) / dt
        qa[1] = (qr1 - d.prev_qr[1]) / dt
    elif model.qrdd == QRDD_FILTERED and d.cs[1] != 0.0:
        fa = model.qrdd_a
        qa[0] += fa * ((qr0 - d.prev_qr[0]) / dt - qa[0])
        qa[1] += fa * ((qr1 - d.prev_qr[1]) / dt - qa[1])
    else:
        qa[0] = qa[1] = 0.0
    # ---- 8. Y_d and the torque (31)
    if model.dyn_kind == DYN_RBF:
        rbf_dynamics_regressor(model.dyn_cq, model.dyn_wq, model.dyn_cv, model.dyn_wv, q, qd,
                               d.qr_dot, qa, d.Yd, d.phi_dq, d.phi_dv)  # fmt: skip
    else:
        planar.regressor_d_c(cp, sp, qd, d.qr_dot, qa, model.gravity, d.Yd)
    Yd, th_d, th_md = d.Yd, d.th_d, d.th_md
    # Y_md th_md, row by row
    ymd0 = -s0 * th_md[0] + -s1 * th_md[1] + c0 * th_md[2] + c1 * th_md[3]
    ymd1 = -s1 * th_md[1] + c1 * th_md[3]
    Ks = model.K_s
    for k in range(2):
        if k == 0:
            acc = -(h00 * ke0 + h10 * ke1)
        else:
            acc = -(h01 * ke0 + h11 * ke1)
        for j in range(th_d.size):
            acc += Yd[k, j] * th_d[j]
        if k == 0:
            acc -= ymd0 * lam
            acc -= (m00 * dh0 + m10 * dh1) * lam
            acc += (m00 * r0 + m10 * r1) * ft
        else:
            acc -= ymd1 * lam
            acc -= (m01 * dh0 + m11 * dh1) * lam
            acc += (m01 * r0 + m11 * r1) * ft
        tau[k] = acc - (Ks[k, 0] * s0_ + Ks[k, 1] * s1_)
    d.R_angle[0] = math.atan2(dh0 * r1 - dh1 * r0, dh0 * r0 + dh1 * r1)
    d.prev_Rd[0], d.prev_Rd[1] = r0, r1
    d.prev_qr[0], d.prev_qr[1] = qr0, qr1
    d.cs[1] = 1.0
    # ---- 9. updates (32)-(35)
    if adapt:
        mtv(Yd, d.s, d.u_d)
        mv(model.L_d, d.u_d, d.vd)
        for i in range(th_d.size):
            th_d[i] -= dt * (d.vd[i] + sig * (th_d[i] - model.th0_d[i]))
        th_f[0] += dt * tf[0]
        th_f[1] += dt * tf[1]
        for i in range(4):
            th_md[i] += dt * tmd[i]
        for i in range(4):
            th_ki[i] += dt * tki[i]
        if sgc == SG_PROJECTION:
            _project_ball(th_d, model.th0_d, model.radii[0])
            _project_ball(th_f, model.th0_f, model.radii[1])
            _project_ball(th_md, model.th0_md, model.radii[2])
            _project_ball(th_ki, model.th0_ki, model.radii[3])
    d.cs[0] = dF + dt * dlam
    return OK
