"""One period of the paper's adaptive vision and force law, for any arm: the one home of the law.

Cheah et al. 2010, eqs. (19)-(38), corrected and generalised as in SPEC sections 4 and 8: n
joints, a task point in R^m (m = 2 planar, 3 spatial), kappa image features (the images of
one or more markers in one or more cameras, the tip first), region control (V-C, eq. 61) for
any marker image. :class:`~visforce.control.cheah2010.Cheah2010Controller` (the readable object
a user builds), :class:`~visforce.fast.FastController` (a user's own 1 kHz loop), both
simulation engines and :class:`~visforce.spatial.controller.SpatialController` call it.

A period has three stages around the controller's *belief* (its Jacobians and regressors,
evaluated from the measured q, qd and the current estimates only; never the plant's truth):

- the belief fills ``Jh`` (kappa, n), ``Jmh`` (m, n), ``d_hat`` (m,), ``Yf``, ``Ymd``, ``Yki``
  (planar: :mod:`visforce.core.law_planar`);
- :func:`law_begin`: steps 1-6 below and the update laws' rates;
- (directional qr_ddot only) the belief fills the rates ``Jhd``, ``Jmd`` including the
  estimates' own rates; :func:`law_qr_ddot`: step 7;
- the belief fills ``Yd`` at (q, qd, qr_dot, qr_ddot); :func:`law_end`: steps 8-9.

The stages are compiled once each and inlined by LLVM into their compiled callers
(:data:`~visforce.core.jit.jit_stage`). Numba's own inlining (``inline="always"``) types and
lowers a stage again at every call site: the first compilation of the compiled loop took ~160 s.
Plain calls compile in ~55 s but pass the model and data namedtuples flattened, one machine
argument per array member (~870 for :func:`law_begin`) at every call: a 10 s planar run took
37 ms instead of 20 ms. Inlined by LLVM, the first compilation is as with calls (~59 s of CPU for
the first planar run from an empty cache, both ways) and the run back at ~20 ms (measured on
the 2-core development machine; CPU time). :func:`visforce.core.law_planar.law_step` is the
whole period for the planar belief, compiled into one kernel (for a 2-link arm with the
structural belief it runs :mod:`visforce.core.law2`, this module's mathematics written out in
scalars, held bit for bit to these stages by ``tests/test_law2.py``: an edit here needs the same
edit there); a spatial arm's belief runs in Python (Pinocchio) between the compiled stages,
called through :func:`law_begin_k`, :func:`law_qr_ddot_k` and :func:`law_end_k`.

::

    1. Jh+ = Jh^T (Jh Jh^T + mu^2 I)^-1 (mu = 0: the exact right inverse), P = Jmh Jh+ (m x
       kappa), JI = P^-1 (kappa = m), P^T (P P^T)^-1 (kappa > m, (53)-(54)) or (P^T P)^-1 P^T
       (kappa < m, (56): no proof)
    2. dx = x - x_d (a region marker image i: dxi_i = 2 k_i max(0, f_i) dx_i, f_i = |dx_i|^2 -
       rho_i^2, eq. (61)), dx_dot = xdot - xd_d, dlam = lam - lam_d, v = xd_d - alpha dx,
       e = Jh qd - xd_d + alpha dx
    3. psi = -k_psi grad c(q), c = 1/2 sum ((q_i - q_rest_i) / q_span_i)^2 (plus, as an option,
       the tangent correction of :func:`_psi_tangent`); N = I - Jh+ Jh;
       s_m = Jmh (qd - Jh+ v - N psi)
    4. s_bar = beta dF JI^T K e + (dlam + gamma dF) s_m                                (37)
    5. R d_hat = (d_hat - (d_hat.u) u) / |...|, u = s_bar / |s_bar|: the smallest rotation
       of d_hat orthogonal to s_bar (36)-(38), SPEC 8; R = I where |s_bar| = 0
    6. xr_dot = v + beta dF JI R d_hat (19); qr_dot = Jh+ xr_dot + N psi (23); s = qd - qr_dot
    7. qr_ddot (24): the derivative of qr_dot along the known rates ("directional"), a
       backward difference of qr_dot ("difference"), or 0 ("none")
    8. tau = -Jh^T K e + Y_d theta_d - Y_md theta_md lam - Jmh^T d_hat lam
             + Jmh^T R d_hat (dlam + gamma dF) - K_s s                                  (31)
       (K_s = 0 in the paper; an option: the joint damping that (46) lacks where the joint
       friction B is small and n > kappa leaves null-space directions undamped)
    9. explicit Euler updates (32)-(35) after tau, then dF += dt dlam

For n = m = kappa = 2 with the exact inverse, Jh+ = Jh^-1, N = 0 and JI = Jh Jmh^-1: the
paper's Sec. IV. The planar ``d_hat`` is the estimated surface's unit normal at
``r_hat = h(q; l_hat)`` (fixed l_hat).

The directional qr_ddot differentiates every factor of step 6: with G = Jh Jh^T + mu^2 I,
``d(Jh+) = Jd^T G^-1 - Jh^T G^-1 (Jd Jh^T + Jh Jd^T) G^-1``, ``dP = dJmh Jh+ + Jmh d(Jh+)``,
``dJI = -JI dP JI`` (square), ``dP^T H - JI (dP P^T + P dP^T) H`` with ``H = (P P^T)^-1``
(right inverse) or ``H dP^T - H (dP^T P + P^T dP) JI`` with ``H = (P^T P)^-1`` (left),
``d(N psi) = -(d(Jh+) Jh + Jh+ Jd) psi + N psi_dot``, ``xr_ddot = xdd_d - alpha d(dx)/dt +
beta (dlam JI Rd + dF dJI Rd + dF JI Rd_dot)`` with Rd_dot a backward difference, ``Jd``,
``dJmh`` including the estimates' own rates and ``d(dxi_i)/dt = 2 k_i (f_i dx_dot_i +
2 (dx_i . dx_dot_i) dx_i)`` where f_i > 0.

Planar dynamics (``dyn_kind``): the structural Y_d of SPEC 8, or the Gaussian RBF networks of
eq. (57) for M, C and g (their weights are theta_d).

Planar image models (``image_kind``): 0 the structural J_hat of Sec. IV (theta_ki, 2n
entries), 1 a Gaussian RBF network per entry of J_hat (weights, 2 n N), 2 a known camera model
``J_I(h(q; l)) J_m(q; l)`` (no parameters); 3 external (the caller's belief). Normal-error
models (``normal_kind``): 0 the structural Y_md (2n), 1 an RBF network per joint (n N).
"""

from __future__ import annotations

import math

from visforce.core.jit import jit, jit_inline, jit_stage
from visforce.core.law_model import (  # noqa: F401 (the law's codes, re-exported)
    DYN_RBF,
    DYN_STRUCTURAL,
    IMAGE_CAMERA,
    IMAGE_EXTERNAL,
    IMAGE_RBF,
    IMAGE_STRUCTURAL,
    NORMAL_RBF,
    NORMAL_STRUCTURAL,
    OK,
    QRDD_DIFFERENCE,
    QRDD_DIRECTIONAL,
    QRDD_FILTERED,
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
from visforce.core.law_qrdd import law_qr_ddot
from visforce.core.law_rotation import rotate_normal, rotate_normal_m  # noqa: F401 (re-exported)
from visforce.core.linalg import abt, atb, inv_small, mtv, mv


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


# --------------------------------------------------------------------------- redundancy
@jit_inline
def _psi_tangent(model, d):
    """In place: ``psi += mu N a`` with ``a = Jmh^T n_hat`` and mu such that
    ``n_hat^T Jmh (Jh+ v + N psi) = 0``: the null-space motion that keeps the believed tip
    velocity of the image motion in the believed tangent plane (``d.Jv = Jh+ v`` given).

    With more features than the task needs (kappa > m, one camera) the image does not fix the
    tip's depth, and the least-norm ``Jh+ v`` moves the tip along the viewing rays, into the
    surface, which the constraint blocks: s keeps a normal part, s_bar turns towards d_hat and
    R d_hat towards the tangent plane (the rotation hazard). psi is free in (23) (bounded, with a
    bounded rate), so the proof holds. Nothing is added where ``a^T N a`` is below 1e-9 |a|^2
    (the null space cannot move the tip along n_hat)."""
    n, kp = model.n, model.kappa
    Jh, Jmh, Jp, dh = d.Jh, d.Jmh, d.Jp, d.d_hat
    a, Na = d.vn, d.Na
    mtv(Jmh, dh, a)
    mv(Jh, a, d.hd)
    for k in range(n):
        acc = 0.0
        for j in range(kp):
            acc += Jp[k, j] * d.hd[j]
        Na[k] = a[k] - acc
    aNa = 0.0
    a2 = 0.0
    num = 0.0
    for k in range(n):
        aNa += a[k] * Na[k]
        a2 += a[k] * a[k]
        num += a[k] * d.Jv[k] + Na[k] * d.psi[k]
    if aNa > 1e-9 * a2:
        mu = -num / aNa
        for k in range(n):
            d.psi[k] += mu * Na[k]


# --------------------------------------------------------------------------- stage 1-6
@jit_stage
def law_begin(model, data, q, qd, x, xdot, lam, x_d, xd_d, lam_d):
    """Steps 1-6 and the update laws' rates, with the belief's ``Jh``, ``Jmh``, ``d_hat``,
    ``Yf``, ``Ymd``, ``Yki`` of this period already in ``data``.

    Parameters
    ----------
    q, qd : (n,) rad, rad/s, measured joint state
    x, xdot : (kappa,) px, px/s, measured image features and their velocity
    lam : float, N, measured contact force
    x_d, xd_d : (kappa,) px, px/s, the desired features (a region marker: the region's centre)
    lam_d : float, N

    Returns
    -------
    int
        :data:`OK`, or :data:`SINGULAR` when ``Jh Jh^T + mu^2 I`` or ``Jmh Jh+`` is exactly
        singular (nothing is updated then).
    """
    n, m, kp = model.n, model.m, model.kappa
    alpha, beta, gamma = model.alpha, model.beta, model.gamma
    K = model.K
    d = data
    Jh, Jmh, Jp, Gi, JI, P = d.Jh, d.Jmh, d.Jp, d.Gi, d.JI, d.P
    # 1. inverses
    mu2 = model.mu * model.mu
    for i in range(kp):
        for j in range(kp):
            acc = mu2 if i == j else 0.0
            for k in range(n):
                acc += Jh[i, k] * Jh[j, k]
            d.Gk[i, j] = acc
    if not inv_small(d.Gk, Gi, d.W):
        return SINGULAR
    for k in range(n):  # Jp = Jh^T Gi
        for j in range(kp):
            acc = 0.0
            for i in range(kp):
                acc += Jh[i, k] * Gi[i, j]
            Jp[k, j] = acc
    for i in range(m):  # P = Jmh Jp
        for j in range(kp):
            acc = 0.0
            for k in range(n):
                acc += Jmh[i, k] * Jp[k, j]
            P[i, j] = acc
    if kp == m:
        if not inv_small(P, JI, d.W):
            return SINGULAR
    elif kp > m:  # JI = P^T (P P^T)^-1
        abt(P, P, d.Sm)
        if not inv_small(d.Sm, d.Hm, d.W):
            return SINGULAR
        atb(P, d.Hm, JI)
    else:  # JI = (P^T P)^-1 P^T
        atb(P, P, d.T)
        if not inv_small(d.T, d.Hk, d.W):
            return SINGULAR
        abt(d.Hk, P, JI)
    dh = d.d_hat
    # 2. errors (region images: dxi of (61) in place of dx, and its rate)
    dx, dxd, dxr, v, e = d.dx, d.dxd, d.dxr, d.v, d.e
    for i in range(kp):
        dx[i] = x[i] - x_d[i]
        dxd[i] = xdot[i] - xd_d[i]
        dxr[i] = dxd[i]
    for j in range(kp // 2):
        kr = model.reg_k[j]
        if kr > 0.0:
            a0, a1 = dx[2 * j], dx[2 * j + 1]
            b0, b1 = dxd[2 * j], dxd[2 * j + 1]
            f = a0 * a0 + a1 * a1 - model.reg_rho2[j]
            if f > 0.0:
                ab = a0 * b0 + a1 * b1
                dx[2 * j], dx[2 * j + 1] = 2.0 * kr * f * a0, 2.0 * kr * f * a1
                dxr[2 * j] = 2.0 * kr * (f * b0 + 2.0 * ab * a0)
                dxr[2 * j + 1] = 2.0 * kr * (f * b1 + 2.0 * ab * a1)
            else:
                dx[2 * j], dx[2 * j + 1] = 0.0, 0.0
                dxr[2 * j], dxr[2 * j + 1] = 0.0, 0.0
    dlam = lam - lam_d
    dF = d.cs[0]
    for i in range(kp):
        v[i] = xd_d[i] - alpha * dx[i]
        acc = alpha * dx[i] - xd_d[i]
        for k in range(n):
            acc += Jh[i, k] * qd[k]
        e[i] = acc
    # 3. redundancy: psi and its null-space part N psi = psi - Jp (Jh psi)
    psi, Np = d.psi, d.Np
    kpsi = model.k_psi
    for k in range(n):
        psi[k] = -kpsi * (q[k] - model.q_rest[k]) / (model.q_span[k] * model.q_span[k])
    mv(Jp, v, d.Jv)
    if model.psi_tangent != 0:
        _psi_tangent(model, d)
    mv(Jh, psi, d.hp)
    for k in range(n):
        acc = 0.0
        for j in range(kp):
            acc += Jp[k, j] * d.hp[j]
        Np[k] = psi[k] - acc
    for i in range(m):
        acc = 0.0
        for k in range(n):
            acc += Jmh[i, k] * (qd[k] - d.Jv[k] - Np[k])
        d.sm[i] = acc
    # 4. s_bar (37)
    ft = dlam + gamma * dF
    mv(K, e, d.Ke)
    for i in range(m):
        acc = 0.0
        for j in range(kp):
            acc += JI[j, i] * d.Ke[j]
        d.sb[i] = beta * dF * acc + ft * d.sm[i]
    # 5. rotation (36)-(38)
    rotate_normal_m(d.sb, dh, model.rot_identity, model.guard_cos, model.rot_eps, d.Rd)
    # 6. reference velocity (19), (23) and the sliding vector (25)
    mv(JI, d.Rd, d.g)  # JI R d_hat
    for i in range(kp):
        d.xr[i] = v[i] + beta * dF * d.g[i]
    qr, s = d.qr_dot, d.s
    for k in range(n):
        acc = 0.0
        for j in range(kp):
            acc += Jp[k, j] * d.xr[j]
        qr[k] = acc + Np[k]
        s[k] = qd[k] - qr[k]
    # the update laws' rates
    adapt = model.adapt != 0
    sgc = model.safeguard
    if sgc == SG_DEADZONE:
        e2 = 0.0
        for i in range(kp):
            e2 += dx[i] * dx[i]
        if math.sqrt(e2) < model.deadzone_px:
            adapt = False
    sig = model.sigma if sgc == SG_SIGMA else 0.0
    tf, tmd, tki = d.tf, d.tmd, d.tki
    if adapt:
        mtv(d.Yf, s, d.u_f)
        mv(model.L_f, d.u_f, tf)
        for i in range(tf.size):
            tf[i] = tf[i] * lam - sig * (d.th_f[i] - model.th0_f[i])
        mtv(d.Ymd, s, d.u_md)
        mv(model.L_md, d.u_md, tmd)
        for i in range(tmd.size):
            tmd[i] = tmd[i] * lam - sig * (d.th_md[i] - model.th0_md[i])
        for i in range(kp):
            d.bb[i] = dxd[i] + alpha * dx[i]
        mv(K, d.bb, d.kk)
        mtv(d.Yki, d.kk, d.u_ki)
        mv(model.L_ki, d.u_ki, tki)
        for i in range(tki.size):
            tki[i] = 2.0 * tki[i] - sig * (d.th_ki[i] - model.th0_ki[i])
    d.sc[0], d.sc[1], d.sc[2] = dlam, ft, 1.0 if adapt else 0.0
    return OK


# --------------------------------------------------------------------------- stage 8-9
@jit_stage
def law_end(model, data, lam, tau):
    """Steps 8-9 with the belief's ``Yd`` at (q, qd, qr_dot, qr_ddot) in ``data``: writes
    ``tau`` (n,) N m, the diagnostics, and advances the estimates and dF."""
    n, m, kp = model.n, model.m, model.kappa
    dt = model.dt
    d = data
    Jh, Jmh, dh, Rd = d.Jh, d.Jmh, d.d_hat, d.Rd
    dlam, ft = d.sc[0], d.sc[1]
    adapt = d.sc[2] != 0.0
    dF = d.cs[0]
    for k in range(n):
        a0 = 0.0
        for i in range(kp):
            a0 += Jh[i, k] * d.Ke[i]
        acc = -a0
        for j in range(d.th_d.size):
            acc += d.Yd[k, j] * d.th_d[j]
        ymd = 0.0
        for j in range(d.th_md.size):
            ymd += d.Ymd[k, j] * d.th_md[j]
        acc -= ymd * lam
        a1 = 0.0
        a2 = 0.0
        for i in range(m):
            a1 += Jmh[i, k] * dh[i]
            a2 += Jmh[i, k] * Rd[i]
        acc -= a1 * lam
        acc += a2 * ft
        a3 = 0.0
        for j in range(n):
            a3 += model.K_s[k, j] * d.s[j]
        tau[k] = acc - a3
    if m == 2:
        d.R_angle[0] = math.atan2(dh[0] * Rd[1] - dh[1] * Rd[0], dh[0] * Rd[0] + dh[1] * Rd[1])
    else:
        c0 = dh[1] * Rd[2] - dh[2] * Rd[1]
        c1 = dh[2] * Rd[0] - dh[0] * Rd[2]
        c2 = dh[0] * Rd[1] - dh[1] * Rd[0]
        dot = 0.0
        for i in range(m):
            dot += dh[i] * Rd[i]
        d.R_angle[0] = math.atan2(math.sqrt(c0 * c0 + c1 * c1 + c2 * c2), dot)
    for i in range(m):
        d.prev_Rd[i] = Rd[i]
    for k in range(n):
        d.prev_qr[k] = d.qr_dot[k]
    d.cs[1] = 1.0
    # 9. updates (32)-(35)
    if adapt:
        sig = model.sigma if model.safeguard == SG_SIGMA else 0.0
        mtv(d.Yd, d.s, d.u_d)
        mv(model.L_d, d.u_d, d.vd)
        for i in range(d.th_d.size):
            d.th_d[i] -= dt * (d.vd[i] + sig * (d.th_d[i] - model.th0_d[i]))
        for i in range(d.th_f.size):
            d.th_f[i] += dt * d.tf[i]
        for i in range(d.th_md.size):
            d.th_md[i] += dt * d.tmd[i]
        for i in range(d.th_ki.size):
            d.th_ki[i] += dt * d.tki[i]
        if model.safeguard == SG_PROJECTION:
            _project_ball(d.th_d, model.th0_d, model.radii[0])
            _project_ball(d.th_f, model.th0_f, model.radii[1])
            _project_ball(d.th_md, model.th0_md, model.radii[2])
            _project_ball(d.th_ki, model.th0_ki, model.radii[3])
    d.cs[0] = dF + dt * dlam


# --------------------------------------------------------------------------- entry kernels
@jit
def law_begin_k(model, data, q, qd, x, xdot, lam, x_d, xd_d, lam_d):
    """:func:`law_begin` as a compiled kernel (an external belief's first stage)."""
    return law_begin(model, data, q, qd, x, xdot, lam, x_d, xd_d, lam_d)


@jit
def law_qr_ddot_k(model, data, qd, xdd_d):
    """:func:`law_qr_ddot` as a compiled kernel."""
    law_qr_ddot(model, data, qd, xdd_d)


@jit
def law_end_k(model, data, lam, tau):
    """:func:`law_end` as a compiled kernel."""
    law_end(model, data, lam, tau)
