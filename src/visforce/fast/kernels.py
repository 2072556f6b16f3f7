"""The compiled kernels of the fast path: geometry, the constrained 2-link plant (KKT solve, RK4)
and one period of the paper's law (:func:`controller_step`), as scalar Numba code.

Each is a transcription of the readable module it names - :class:`~visforce.plant.TwoLinkKernel`,
:class:`~visforce.camera.Camera`, :class:`~visforce.control.cheah2010.Cheah2010Controller` - and
the tests hold them to it (``tests/test_fast.py``).
"""

from __future__ import annotations

import math

import numba as nb

jit = nb.njit(cache=True, nogil=True, error_model="numpy")


# --------------------------------------------------------------------------- geometry
@jit
def _surface_terms(kind, p1, p2, rx, ry):
    """(psi, gx, gy, hxx, hxy, hyy): kind 0 plane (gamma_s, c), 1 sine (a, b)."""
    if kind == 0:
        return rx + p1 * ry + p2, 1.0, p1, 0.0, 0.0, 0.0
    arg = p1 * rx + p2
    sn = math.sin(arg)
    return sn - ry, p1 * math.cos(arg), -1.0, -p1 * p1 * sn, 0.0, 0.0


@jit
def _surface_normal(kind, p1, p2, rx, ry):
    _, gx, gy, _, _, _ = _surface_terms(kind, p1, p2, rx, ry)
    gn = math.hypot(gx, gy)
    return gx / gn, gy / gn


@jit
def _project(cam, rx, ry):
    """cam = (f, depth, bu, bv, u0, v0, px, py, ct, st); returns (u, v, lens distance)."""
    f, depth, bu, bv, u0, v0, px, py, ct, st = cam
    u = rx - px
    v = ry - py
    den = depth + st * u - f
    return bu * f * ct * u / den + u0, bv * f * v / den + v0, den


@jit
def _cam_jac(cam, rx, ry):
    f, depth, bu, bv, u0, v0, px, py, ct, st = cam
    u = rx - px
    v = ry - py
    den = depth + st * u - f
    return bu * f * ct * (den - st * u) / den**2, 0.0, -bv * f * v * st / den**2, bv * f / den


# --------------------------------------------------------------------------- plant
@nb.njit(cache=True, nogil=True, inline="always", error_model="numpy")
def _accel(pl, skind, sp1, sp2, q1, q2, w1, w2, t1, t2):
    """pl = (l1, l2, a1, a2, a3, ga4, ga5, B00, B01, B10, B11, T00, T01, T10, T11, w)."""
    l1, l2, A1, A2, a3, ga4, ga5 = pl[0], pl[1], pl[2], pl[3], pl[4], pl[5], pl[6]
    B00, B01, B10, B11 = pl[7], pl[8], pl[9], pl[10]
    T00, T01, T10, T11, w = pl[11], pl[12], pl[13], pl[14], pl[15]
    c1, s1 = math.cos(q1), math.sin(q1)
    c2, s2 = math.cos(q2), math.sin(q2)
    c12, s12 = c1 * c2 - s1 * s2, s1 * c2 + c1 * s2  # 4 trig calls instead of 6
    J00 = -l1 * s1 - l2 * s12
    J01 = -l2 * s12
    J10 = l1 * c1 + l2 * c12
    J11 = l2 * c12
    rx = l1 * c1 + l2 * c12
    ry = l1 * s1 + l2 * s12
    rdx = J00 * w1 + J01 * w2
    rdy = J10 * w1 + J11 * w2
    M11 = A1 + 2.0 * a3 * c2
    M12 = A2 + a3 * c2
    M22 = A2
    h = -a3 * s2
    fx = T00 * rdx + T01 * rdy
    fy = T10 * rdx + T11 * rdy
    n1 = h * (2.0 * w1 * w2 + w2 * w2) + B00 * w1 + B01 * w2 + J00 * fx + J10 * fy
    n2 = -h * w1 * w1 + B10 * w1 + B11 * w2 + J01 * fx + J11 * fy
    if ga4 != 0.0 or ga5 != 0.0:
        n1 += ga4 * c1 + ga5 * c12
        n2 += ga5 * c12
    psi, gx, gy, hxx, hxy, hyy = _surface_terms(skind, sp1, sp2, rx, ry)
    gn = math.hypot(gx, gy)
    W12 = w1 + w2
    jdx = -(l1 * w1 * w1 * c1 + l2 * W12 * W12 * c12)
    jdy = -(l1 * w1 * w1 * s1 + l2 * W12 * W12 * s12)
    psid = gx * rdx + gy * rdy
    c = (
        -(
            rdx * (hxx * rdx + hxy * rdy)
            + rdy * (hxy * rdx + hyy * rdy)
            + gx * jdx
            + gy * jdy
            + 2.0 * w * psid
            + w * w * psi
        )
        / gn
    )
    dx_, dy_ = gx / gn, gy / gn
    D1 = dx_ * J00 + dy_ * J10
    D2 = dx_ * J01 + dy_ * J11
    b1 = t1 - n1
    b2 = t2 - n2
    det = M11 * M22 - M12 * M12
    mb1 = (M22 * b1 - M12 * b2) / det
    mb2 = (M11 * b2 - M12 * b1) / det
    md1 = (M22 * D1 - M12 * D2) / det
    md2 = (M11 * D2 - M12 * D1) / det
    lam = (c - (D1 * mb1 + D2 * mb2)) / (D1 * md1 + D2 * md2)
    return mb1 + md1 * lam, mb2 + md2 * lam, lam


@jit
def _rk4(pl, skind, sp1, sp2, q1, q2, w1, w2, t1, t2, dt, sub):
    h = dt / sub
    hh = 0.5 * h
    for _ in range(sub):
        a1, b1, _l = _accel(pl, skind, sp1, sp2, q1, q2, w1, w2, t1, t2)
        v1, u1 = w1 + hh * a1, w2 + hh * b1
        a2, b2, _l = _accel(pl, skind, sp1, sp2, q1 + hh * w1, q2 + hh * w2, v1, u1, t1, t2)
        v2, u2 = w1 + hh * a2, w2 + hh * b2
        a3, b3, _l = _accel(pl, skind, sp1, sp2, q1 + hh * v1, q2 + hh * u1, v2, u2, t1, t2)
        v3, u3 = w1 + h * a3, w2 + h * b3
        a4, b4, _l = _accel(pl, skind, sp1, sp2, q1 + h * v2, q2 + h * u2, v3, u3, t1, t2)
        q1 += (h / 6.0) * (w1 + 2.0 * v1 + 2.0 * v2 + v3)
        q2 += (h / 6.0) * (w2 + 2.0 * u1 + 2.0 * u2 + u3)
        w1 += (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        w2 += (h / 6.0) * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
    return q1, q2, w1, w2


# --------------------------------------------------------------------------- controller
@jit
def _project_ball(theta, centre, radius):
    """In place: theta onto the ball |theta - centre| <= radius."""
    n2 = 0.0
    for i in range(theta.size):
        n2 += (theta[i] - centre[i]) ** 2
    n = math.sqrt(n2)
    if n > radius:
        for i in range(theta.size):
            theta[i] = centre[i] + (theta[i] - centre[i]) * (radius / n)


@jit
def _mv(A, x0, x1):
    return A[0, 0] * x0 + A[0, 1] * x1, A[1, 0] * x0 + A[1, 1] * x1


@nb.njit(cache=True, nogil=True, inline="always", error_model="numpy")
def controller_step(
    q,
    qd,
    x,
    xdot,
    lam,
    x_d,
    xd_d,
    xdd_d,
    lam_d,
    gp,
    K,
    L_ki,
    L_d,
    L_f,
    L_md,
    lhat,
    sh,
    sg,
    th0,
    th_ki,
    th_f,
    th_md,
    th_d,
    cs,
    tau,
    diag,
    work,
):
    """One period of the paper's law (cheah2010, structural regressors, n = 2), in place.

    gp = (alpha, beta, gamma, dt, rotation (0 paper, 1 identity), qr_ddot (0 directional,
    1 difference, 2 none), adapt (0/1), gravity, guard_cos (-2: off)); sh = (kind, p1, p2) of the
    estimated surface; cs = (dF, prev Rd x, y, prev qr_dot 1, 2, has_prev) is updated; tau (2,)
    and diag = (s1, s2, R_angle) are written; work (>= 36,) is scratch space. sg = (safeguard
    (0 none, 1 projection, 2 sigma, 3 dead-zone), sigma, dead-zone px, radius d, f, md, ki) and
    th0 = the initial estimates (ki 4, f 2, md 4, d 10) define the update-law safeguards.
    """
    alpha, beta, gamma, dt = gp[0], gp[1], gp[2], gp[3]
    rot_identity = gp[4] == 1.0
    qrdd = int(gp[5])
    adapt = gp[6] != 0.0
    grav = gp[7]
    sgc = int(sg[0])
    sig = sg[1] if sgc == 2 else 0.0
    guard_cos = gp[8]
    q1, q2 = q[0], q[1]
    w1, w12 = qd[0], qd[0] + qd[1]
    s1, c1 = math.sin(q1), math.cos(q1)
    s12, c12 = math.sin(q1 + q2), math.cos(q1 + q2)
    # 1. Jacobians
    Jh00 = -th_ki[0] * s1 - th_ki[1] * s12
    Jh01 = -th_ki[1] * s12
    Jh10 = th_ki[2] * c1 + th_ki[3] * c12
    Jh11 = th_ki[3] * c12
    Jm00 = -th_f[0] * s1 - th_f[1] * s12
    Jm01 = -th_f[1] * s12
    Jm10 = th_f[0] * c1 + th_f[1] * c12
    Jm11 = th_f[1] * c12
    dh = Jh00 * Jh11 - Jh01 * Jh10
    Hi00, Hi01, Hi10, Hi11 = Jh11 / dh, -Jh01 / dh, -Jh10 / dh, Jh00 / dh
    dm = Jm00 * Jm11 - Jm01 * Jm10
    Mi00, Mi01, Mi10, Mi11 = Jm11 / dm, -Jm01 / dm, -Jm10 / dm, Jm00 / dm
    # JI = Jh Jm^{-1}
    JI00 = Jh00 * Mi00 + Jh01 * Mi10
    JI01 = Jh00 * Mi01 + Jh01 * Mi11
    JI10 = Jh10 * Mi00 + Jh11 * Mi10
    JI11 = Jh10 * Mi01 + Jh11 * Mi11
    rhx = lhat[0] * c1 + lhat[1] * c12
    rhy = lhat[0] * s1 + lhat[1] * s12
    dhx, dhy = _surface_normal(int(sh[0]), sh[1], sh[2], rhx, rhy)
    # 2. errors
    dx0, dx1 = x[0] - x_d[0], x[1] - x_d[1]
    dxd0, dxd1 = xdot[0] - xd_d[0], xdot[1] - xd_d[1]
    dlam = lam - lam_d
    dF = cs[0]
    if sgc == 3 and math.hypot(dx0, dx1) < sg[2]:
        adapt = False  # dead-zone
    v0, v1 = xd_d[0] - alpha * dx0, xd_d[1] - alpha * dx1
    e0 = Jh00 * qd[0] + Jh01 * qd[1] - xd_d[0] + alpha * dx0
    e1 = Jh10 * qd[0] + Jh11 * qd[1] - xd_d[1] + alpha * dx1
    # 3.-5. rotation
    Jv0 = Hi00 * v0 + Hi01 * v1
    Jv1 = Hi10 * v0 + Hi11 * v1
    sm0 = Jm00 * (qd[0] - Jv0) + Jm01 * (qd[1] - Jv1)
    sm1 = Jm10 * (qd[0] - Jv0) + Jm11 * (qd[1] - Jv1)
    ft = dlam + gamma * dF
    Ke0, Ke1 = _mv(K, e0, e1)
    sb0 = beta * dF * (JI00 * Ke0 + JI10 * Ke1) + ft * sm0
    sb1 = beta * dF * (JI01 * Ke0 + JI11 * Ke1) + ft * sm1
    Rdx, Rdy = dhx, dhy
    if not rot_identity:
        ns = math.hypot(sb0, sb1)
        if ns != 0.0 and math.isfinite(ns):
            rx_, ry_ = -sb1 / ns, sb0 / ns
            ca = rx_ * dhx + ry_ * dhy
            if ca < 0.0:
                rx_, ry_, ca = -rx_, -ry_, -ca
            if not (guard_cos > -2.0 and ca < guard_cos):
                Rdx, Rdy = rx_, ry_
    # 6. reference velocity
    ww0 = Mi00 * Rdx + Mi01 * Rdy
    ww1 = Mi10 * Rdx + Mi11 * Rdy
    qr0 = Jv0 + beta * dF * ww0
    qr1 = Jv1 + beta * dF * ww1
    sv0 = qd[0] - qr0
    sv1 = qd[1] - qr1
    # regressors
    Yf00 = -s1 * dhx + c1 * dhy
    Yf01 = -s12 * dhx + c12 * dhy
    Yf11 = Yf01
    Yki00, Yki01 = -s1 * w1, -s12 * w12
    Yki12, Yki13 = c1 * w1, c12 * w12
    # rates (work[0:2] f, work[2:6] md, work[6:10] ki)
    tf = work[0:2]
    tmd = work[2:6]
    tki = work[6:10]
    if adapt:
        g0 = Yf00 * sv0
        g1 = Yf01 * sv0 + Yf11 * sv1
        for i in range(2):
            tf[i] = (L_f[i, 0] * g0 + L_f[i, 1] * g1) * lam - sig * (th_f[i] - th0[4 + i])
        u = work[10:14]
        u[0] = -s1 * sv0
        u[1] = -s12 * sv0 - s12 * sv1
        u[2] = c1 * sv0
        u[3] = c12 * sv0 + c12 * sv1
        for i in range(4):
            acc = 0.0
            for j in range(4):
                acc += L_md[i, j] * u[j]
            tmd[i] = acc * lam - sig * (th_md[i] - th0[6 + i])
        k0, k1 = _mv(K, dxd0 + alpha * dx0, dxd1 + alpha * dx1)
        u[0] = Yki00 * k0
        u[1] = Yki01 * k0
        u[2] = Yki12 * k1
        u[3] = Yki13 * k1
        for i in range(4):
            acc = 0.0
            for j in range(4):
                acc += L_ki[i, j] * u[j]
            tki[i] = 2.0 * acc - sig * (th_ki[i] - th0[i])
    # 7. qr_ddot
    if qrdd == 0:
        if cs[5] != 0.0:
            Rdd0, Rdd1 = (Rdx - cs[1]) / dt, (Rdy - cs[2]) / dt
        else:
            Rdd0, Rdd1 = 0.0, 0.0
        Hd00 = -th_ki[0] * c1 * w1 - th_ki[1] * c12 * w12
        Hd01 = -th_ki[1] * c12 * w12
        Hd10 = -th_ki[2] * s1 * w1 - th_ki[3] * s12 * w12
        Hd11 = -th_ki[3] * s12 * w12
        Md00 = -th_f[0] * c1 * w1 - th_f[1] * c12 * w12
        Md01 = -th_f[1] * c12 * w12
        Md10 = -th_f[0] * s1 * w1 - th_f[1] * s12 * w12
        Md11 = -th_f[1] * s12 * w12
        if adapt:
            Hd00 += -tki[0] * s1 - tki[1] * s12
            Hd01 += -tki[1] * s12
            Hd10 += tki[2] * c1 + tki[3] * c12
            Hd11 += tki[3] * c12
            Md00 += -tf[0] * s1 - tf[1] * s12
            Md01 += -tf[1] * s12
            Md10 += tf[0] * c1 + tf[1] * c12
            Md11 += tf[1] * c12
        vd0 = xdd_d[0] - alpha * dxd0
        vd1 = xdd_d[1] - alpha * dxd1
        a0 = vd0 - (Hd00 * Jv0 + Hd01 * Jv1)
        a1 = vd1 - (Hd10 * Jv0 + Hd11 * Jv1)
        b0 = Rdd0 * dF + Rdx * dlam - (Md00 * ww0 + Md01 * ww1) * dF
        b1 = Rdd1 * dF + Rdy * dlam - (Md10 * ww0 + Md11 * ww1) * dF
        qa0 = Hi00 * a0 + Hi01 * a1 + beta * (Mi00 * b0 + Mi01 * b1)
        qa1 = Hi10 * a0 + Hi11 * a1 + beta * (Mi10 * b0 + Mi11 * b1)
    elif qrdd == 1:
        if cs[5] != 0.0:
            qa0, qa1 = (qr0 - cs[3]) / dt, (qr1 - cs[4]) / dt
        else:
            qa0, qa1 = 0.0, 0.0
    else:
        qa0, qa1 = 0.0, 0.0
    # 8. torque
    c2, s2 = math.cos(q2), math.sin(q2)
    Y = work[14:34]  # (2, 10) row-major
    for i in range(20):
        Y[i] = 0.0
    Y[0] = qa0
    Y[1] = qa1
    Y[2] = c2 * (2.0 * qa0 + qa1) - s2 * (qd[1] * qr0 + (qd[0] + qd[1]) * qr1)
    Y[3] = grav * c1
    Y[4] = grav * c12
    Y[5] = qr0
    Y[7] = qr0
    Y[8] = qr0 + qr1
    Y[9] = c2 * (2.0 * qr0 + qr1)
    Y[11] = qa0 + qa1
    Y[12] = c2 * qa0 + s2 * qd[0] * qr0
    Y[14] = grav * c12
    Y[16] = qr1
    Y[18] = qr0 + qr1
    Y[19] = c2 * qr0
    yd0 = 0.0
    yd1 = 0.0
    for j in range(10):
        yd0 += Y[j] * th_d[j]
        yd1 += Y[10 + j] * th_d[j]
    ymd0 = -s1 * th_md[0] - s12 * th_md[1] + c1 * th_md[2] + c12 * th_md[3]
    ymd1 = -s12 * th_md[1] + c12 * th_md[3]
    tau[0] = (
        -(Jh00 * Ke0 + Jh10 * Ke1)
        + yd0
        - ymd0 * lam
        - (Jm00 * dhx + Jm10 * dhy) * lam
        + (Jm00 * Rdx + Jm10 * Rdy) * ft
    )
    tau[1] = (
        -(Jh01 * Ke0 + Jh11 * Ke1)
        + yd1
        - ymd1 * lam
        - (Jm01 * dhx + Jm11 * dhy) * lam
        + (Jm01 * Rdx + Jm11 * Rdy) * ft
    )
    diag[0] = sv0
    diag[1] = sv1
    diag[2] = math.atan2(dhx * Rdy - dhy * Rdx, dhx * Rdx + dhy * Rdy)
    cs[1], cs[2], cs[3], cs[4], cs[5] = Rdx, Rdy, qr0, qr1, 1.0
    # 9. updates
    if adapt:
        for i in range(10):
            acc = 0.0
            for j in range(10):
                acc += L_d[i, j] * (Y[j] * sv0 + Y[10 + j] * sv1)
            th_d[i] -= dt * (acc + sig * (th_d[i] - th0[10 + i]))
        for i in range(2):
            th_f[i] += dt * tf[i]
        for i in range(4):
            th_md[i] += dt * tmd[i]
            th_ki[i] += dt * tki[i]
        if sgc == 1:
            _project_ball(th_d, th0[10:20], sg[3])
            _project_ball(th_f, th0[4:6], sg[4])
            _project_ball(th_md, th0[6:10], sg[5])
            _project_ball(th_ki, th0[0:4], sg[6])
    cs[0] = dF + dt * dlam
