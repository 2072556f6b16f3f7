"""qr_ddot (24), step 7 of the law: the directional derivative of qr_dot, its backward difference
(plain or low-passed) or 0 (:func:`law_qr_ddot`; the formulas are in :mod:`visforce.core.law`'s
docstring). Split from :mod:`visforce.core.law` by concept; the law's stages call it. The
directional derivative is a stage of its own (:data:`visforce.core.jit.jit_stage`).
"""

from __future__ import annotations

from visforce.core.jit import jit_inline, jit_stage
from visforce.core.law_model import QRDD_DIFFERENCE, QRDD_DIRECTIONAL, QRDD_FILTERED
from visforce.core.linalg import mv


@jit_stage
def _qr_ddot_directional(model, d, qd, xdd_d):
    """The directional qr_ddot (24) into ``d.qa``, with the belief's rates ``d.Jhd``,
    ``d.Jmd`` (estimates' rates included) of this period. See the module docstring."""
    n, m, kp = model.n, model.m, model.kappa
    alpha, beta, dt = model.alpha, model.beta, model.dt
    Jh, Jmh, Jp, Gi, JI, P = d.Jh, d.Jmh, d.Jp, d.Gi, d.JI, d.P
    Jhd, Jmd, dJp, T, TG, dP, dJI = d.Jhd, d.Jmd, d.dJp, d.T, d.TG, d.dP, d.dJI
    dlam, dF = d.sc[0], d.cs[0]
    # d(Jh+) = Jhd^T Gi - Jp (Jhd Jh^T + Jh Jhd^T) Gi
    for i in range(kp):
        for j in range(kp):
            acc = 0.0
            for k in range(n):
                acc += Jhd[i, k] * Jh[j, k] + Jh[i, k] * Jhd[j, k]
            T[i, j] = acc
    for i in range(kp):
        for j in range(kp):
            acc = 0.0
            for a in range(kp):
                acc += T[i, a] * Gi[a, j]
            TG[i, j] = acc
    for k in range(n):
        for j in range(kp):
            a0 = 0.0
            a1 = 0.0
            for i in range(kp):
                a0 += Jhd[i, k] * Gi[i, j]
                a1 += Jp[k, i] * TG[i, j]
            dJp[k, j] = a0 - a1
    # dP = Jmd Jp + Jmh dJp
    for i in range(m):
        for j in range(kp):
            acc = 0.0
            for k in range(n):
                acc += Jmd[i, k] * Jp[k, j] + Jmh[i, k] * dJp[k, j]
            dP[i, j] = acc
    if kp == m:  # dJI = -JI (dP JI)
        for i in range(m):
            for j in range(m):
                acc = 0.0
                for a in range(kp):
                    acc += dP[i, a] * JI[a, j]
                d.Sm[i, j] = acc
        for i in range(kp):
            for j in range(m):
                acc = 0.0
                for a in range(m):
                    acc += JI[i, a] * d.Sm[a, j]
                dJI[i, j] = -acc
    elif kp > m:  # dJI = dP^T H - JI (dP P^T + P dP^T) H
        for i in range(m):
            for j in range(m):
                acc = 0.0
                for a in range(kp):
                    acc += dP[i, a] * P[j, a] + P[i, a] * dP[j, a]
                d.Sm[i, j] = acc
        for i in range(m):
            for j in range(m):
                acc = 0.0
                for a in range(m):
                    acc += d.Sm[i, a] * d.Hm[a, j]
                d.SHm[i, j] = acc
        for i in range(kp):
            for j in range(m):
                a0 = 0.0
                a1 = 0.0
                for a in range(m):
                    a0 += dP[a, i] * d.Hm[a, j]
                    a1 += JI[i, a] * d.SHm[a, j]
                dJI[i, j] = a0 - a1
    else:  # dJI = H dP^T - H (dP^T P + P^T dP) JI
        for i in range(kp):
            for j in range(kp):
                acc = 0.0
                for a in range(m):
                    acc += dP[a, i] * P[a, j] + P[a, i] * dP[a, j]
                T[i, j] = acc
        for i in range(kp):
            for j in range(kp):
                acc = 0.0
                for a in range(kp):
                    acc += d.Hk[i, a] * T[a, j]
                TG[i, j] = acc
        for i in range(kp):
            for j in range(m):
                a0 = 0.0
                a1 = 0.0
                for a in range(kp):
                    a0 += d.Hk[i, a] * dP[j, a]
                    a1 += TG[i, a] * JI[a, j]
                dJI[i, j] = a0 - a1
    rd = d.rd
    for i in range(m):
        rd[i] = (d.Rd[i] - d.prev_Rd[i]) / dt if d.cs[1] != 0.0 else 0.0
    mv(dJI, d.Rd, d.bb)
    mv(JI, rd, d.cc)
    for i in range(kp):
        d.xa[i] = xdd_d[i] - alpha * d.dxr[i] + beta * (dlam * d.g[i] + dF * d.bb[i]
                                                        + dF * d.cc[i])  # fmt: skip
    # d(N psi) = -(dJp (Jh psi) + Jp (Jhd psi)) + psi_dot - Jp (Jh psi_dot)
    pdot = d.vn2
    kpsi = model.k_psi
    for k in range(n):
        pdot[k] = -kpsi * qd[k] / (model.q_span[k] * model.q_span[k])
    mv(Jhd, d.psi, d.hd)
    mv(Jh, pdot, d.pd)
    for k in range(n):
        a0 = 0.0
        for j in range(kp):
            a0 += dJp[k, j] * d.hp[j] + Jp[k, j] * d.hd[j] + Jp[k, j] * d.pd[j]
        dnp = pdot[k] - a0
        acc = 0.0
        for j in range(kp):
            acc += dJp[k, j] * d.xr[j] + Jp[k, j] * d.xa[j]
        d.qa[k] = acc + dnp


@jit_inline
def law_qr_ddot(model, data, qd, xdd_d):
    """Step 7, qr_ddot (24) into ``data.qa``: directional (the belief's ``Jhd``, ``Jmd`` of
    this period filled), a backward difference of qr_dot, that difference low-passed (first
    order, coefficient ``qrdd_a``; it keeps its state in ``data.qa``: not the paper's), or 0.
    ``xdd_d`` (kappa,) px/s^2."""
    d = data
    if model.qrdd == QRDD_DIRECTIONAL:
        _qr_ddot_directional(model, d, qd, xdd_d)
    elif model.qrdd == QRDD_DIFFERENCE and d.cs[1] != 0.0:
        for k in range(model.n):
            d.qa[k] = (d.qr_dot[k] - d.prev_qr[k]) / model.dt
    elif model.qrdd == QRDD_FILTERED and d.cs[1] != 0.0:
        a = model.qrdd_a
        for k in range(model.n):
            d.qa[k] += a * ((d.qr_dot[k] - d.prev_qr[k]) / model.dt - d.qa[k])
    else:
        d.qa[:] = 0.0
