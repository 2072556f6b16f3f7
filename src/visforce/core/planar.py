"""n-link planar arms, compiled: kinematics, the exact dynamic regressor, the belief regressors.

Conventions (as :class:`visforce.robot.PlanarArm`): relative joint angles q (n,), absolute
angles ``phi_j = q_1 + ... + q_j``, link directions ``t_j = (-sin phi_j, cos phi_j)``, tool
``h(q; l) = sum_j l_j (cos phi_j, sin phi_j)``, ``J_m`` column k ``= sum_{j>=k} l_j t_j``.
Prefix sums of joint vectors appear everywhere: ``W_j = qd_1 + ... + qd_j`` is the absolute
angular velocity of link j. All kernels write into output arrays passed in and allocate nothing.

Dynamic parameters (layout of ``theta_d``, length ``p = 4n + n(n-1)``)
----------------------------------------------------------------------
With ``Pi_jj = I_j + m_j lc_j^2 + l_j^2 sum_{i>j} m_i``, ``mu_k = m_k lc_k + l_k sum_{i>k} m_i``
and ``Pi_jk = l_j mu_k`` (j < k), the mass matrix is

    M = sum_j Pi_jj E_j + sum_{j<k} Pi_jk cos(phi_j - phi_k) S_jk,
    E_j[a,b] = [a<=j][b<=j],  S_jk[a,b] = [a<=j][b<=k] + [a<=k][b<=j]     (1-based),

(SPEC section 8's ``M = S^T (Pi o cos(phi_j - phi_k)) S``). We store the suffix sums
``A_a = sum_{j>=a} Pi_jj`` in place of ``Pi_jj``: then ``sum_j Pi_jj E_j = sum_a A_a F_a`` with
``F_a[r,c] = [max(r,c) = a]``, so that for n = 2 the vector is exactly the paper's

    theta_d = (A_1, A_2, Pi_12, mu_1, mu_2, b_1, b_2, bt l_1^2, bt l_2^2, bt l_1 l_2)
            = (a1,  a2,  a3,    a4,   a5,   b1,  b2,  ...)   (SPEC section 3).

In general::

    theta_d = [A_1..A_n, Pi_jk (j<k, lexicographic (1,2),(1,3),..,(1,n),(2,3),..),
               mu_1..mu_n, b_1..b_n, bt l_j^2 (j=1..n), bt l_j l_k (j<k, same order)]

with b_j the diagonal viscous joint friction and bt the isotropic contact friction
(``J_m^T bt J_m`` has entries ``bt sum l_j l_k cos(phi_j - phi_k) ...``). Gravity acts along -y:
``g(q)_a = g sum_{k>=a} mu_k cos phi_k``; the regressor's gravity columns scale with the
gravity it is given, so a belief with g = 0 simply zeroes them.

Coriolis (Christoffel C, ``Mdot - 2C`` skew) of one term ``cos(phi_j - phi_k) S_jk``, j < k,
with ``sigma = sin(phi_k - phi_j)``, ``V`` the prefix sums of the velocity v it multiplies:
row ``a <= j``: ``sigma (W_j V_j - W_k V_k)``; row ``j < a <= k``: ``sigma W_j V_j``; else 0.
"""

from __future__ import annotations

import math

import numpy as np

from visforce.core.jit import jit, jit_inline

# ============================================================================ kinematics


@jit
def fk(l, q, r):
    """Tool position ``r = h(q; l)`` : (2,) m, out, for lengths l (n,) m and angles q (n,) rad."""
    phi = 0.0
    x = 0.0
    y = 0.0
    for j in range(q.shape[0]):
        phi += q[j]
        x += l[j] * math.cos(phi)
        y += l[j] * math.sin(phi)
    r[0] = x
    r[1] = y


@jit_inline
def _suffix_jac(ax, ay, q, J):
    """``J[0, k] = -sum_{j>=k} ax_j sin phi_j``, ``J[1, k] = sum_{j>=k} ay_j cos phi_j``: the
    shape of every planar Jacobian here (J_m with ax = ay = l; J_hat with ax, ay = theta_ki)."""
    n = q.shape[0]
    phi = 0.0
    for j in range(n):
        phi += q[j]
        J[0, j] = -ax[j] * math.sin(phi)
        J[1, j] = ay[j] * math.cos(phi)
    for j in range(n - 2, -1, -1):
        J[0, j] += J[0, j + 1]
        J[1, j] += J[1, j + 1]


@jit_inline
def _suffix_jac_dot(ax, ay, q, qd, Jd):
    """The time derivative of :func:`_suffix_jac` along qd at fixed ax, ay."""
    n = q.shape[0]
    phi = 0.0
    w = 0.0
    for j in range(n):
        phi += q[j]
        w += qd[j]
        Jd[0, j] = -ax[j] * w * math.cos(phi)
        Jd[1, j] = -ay[j] * w * math.sin(phi)
    for j in range(n - 2, -1, -1):
        Jd[0, j] += Jd[0, j + 1]
        Jd[1, j] += Jd[1, j + 1]


@jit
def jac(l, q, J):
    """Tool Jacobian ``J_m(q; l) = dh/dq`` : (2, n) m/rad, out."""
    _suffix_jac(l, l, q, J)


@jit
def jac_dot(l, q, qd, Jd):
    """``dJ_m/dt`` along qd (rad/s) at fixed l : (2, n) m/(rad s), out."""
    _suffix_jac_dot(l, l, q, qd, Jd)


@jit
def jdot_qd(l, q, qd, a):
    """``Jdot_m qd`` : (2,) m/s^2, out, the velocity-product part of the tool acceleration."""
    phi = 0.0
    w = 0.0
    x = 0.0
    y = 0.0
    for j in range(q.shape[0]):
        phi += q[j]
        w += qd[j]
        c = l[j] * w * w
        x -= c * math.cos(phi)
        y -= c * math.sin(phi)
    a[0] = x
    a[1] = y


# ============================================================================ dynamics


@jit_inline
def kinematics(l, q, qd, r, J, jd):
    """:func:`fk` (r (2,) out), :func:`jac` (J (2, n) out) and :func:`jdot_qd` (jd (2,) out)
    in one pass: the plant's hot path.

    The same sums in the same order (so the same numbers) over one evaluation of cos/sin phi_j,
    where the three kernels take one each (~1 us of a 9-solve plant step at n = 2). The tests
    hold it to the three kernels.
    """
    n = q.shape[0]
    phi = 0.0
    w = 0.0
    rx = 0.0
    ry = 0.0
    ax = 0.0
    ay = 0.0
    for j in range(n):
        phi += q[j]
        w += qd[j]
        cp = math.cos(phi)
        sp = math.sin(phi)
        c = l[j] * cp
        s = l[j] * sp
        lw2 = l[j] * w * w
        rx += c
        ry += s
        ax -= lw2 * cp
        ay -= lw2 * sp
        J[0, j] = -s
        J[1, j] = c
    for k in range(n - 2, -1, -1):  # column k = sum_{j >= k} l_j t_j
        J[0, k] += J[0, k + 1]
        J[1, k] += J[1, k + 1]
    r[0] = rx
    r[1] = ry
    jd[0] = ax
    jd[1] = ay


@jit
def n_theta_d(n):
    """Length of theta_d for n links: ``4n + n(n-1)``."""
    return 4 * n + n * (n - 1)


@jit
def regressor_d(q, qd, qr, qra, gravity, Y):
    """Slotine-Li dynamic regressor of an n-link planar arm.

    ``Y theta_d = M(q) qra + C(q, qd) qr + B qr + g(q) + J_m^T bt J_m qr`` (eqs. (14), (29)),
    C the Christoffel matrix, theta_d in the layout of the module docstring.

    Parameters
    ----------
    q : (n,) rad
    qd : (n,) rad/s, the joint velocity (in C)
    qr : (n,) rad/s, the reference velocity (multiplies C, B and the contact friction)
    qra : (n,) rad/s^2, the reference acceleration (multiplies M)
    gravity : float, m/s^2 along -y (0: horizontal plane)
    Y : (n, p) out, ``p = n_theta_d(n)``; zeroed here, then filled.
    """
    n = q.shape[0]
    P = n * (n - 1) // 2
    o_mu = n + P
    o_b = o_mu + n
    o_l2 = o_b + n
    o_ll = o_l2 + n
    for a in range(n):
        for c in range(Y.shape[1]):
            Y[a, c] = 0.0
    # A_a: (F_a qra)_r = [r == a] (qra_1 + .. + qra_a) + [r < a] qra_a
    # diagonal per-link terms: gravity (mu_k), joint friction (b_j), bt l_j^2
    phi = 0.0
    Aa = 0.0
    Va = 0.0
    for a in range(n):
        phi += q[a]
        Aa += qra[a]
        Va += qr[a]
        Y[a, a] = Aa
        gc = gravity * math.cos(phi)
        for r in range(a):
            Y[r, a] = qra[a]
        for r in range(a + 1):
            Y[r, o_mu + a] = gc
            Y[r, o_l2 + a] = Va
        Y[a, o_b + a] = qr[a]
    # pairs j < k: Pi_jk (mass + Coriolis) and bt l_j l_k
    c = 0
    Aj = 0.0
    Vj = 0.0
    Wj = 0.0
    for j in range(n):
        Aj += qra[j]
        Vj += qr[j]
        Wj += qd[j]
        Ak = Aj
        Vk = Vj
        Wk = Wj
        dphi = 0.0  # phi_k - phi_j
        for k in range(j + 1, n):
            Ak += qra[k]
            Vk += qr[k]
            Wk += qd[k]
            dphi += q[k]
            cs = math.cos(dphi)
            sg = math.sin(dphi)
            top_m = cs * (Aj + Ak) + sg * (Wj * Vj - Wk * Vk)
            mid_m = cs * Aj + sg * Wj * Vj
            top_f = cs * (Vj + Vk)
            mid_f = cs * Vj
            for r in range(j + 1):
                Y[r, n + c] = top_m
                Y[r, o_ll + c] = top_f
            for r in range(j + 1, k + 1):
                Y[r, n + c] = mid_m
                Y[r, o_ll + c] = mid_f
            c += 1


@jit_inline
def dynamics(theta, q, qd, gravity, M, out):
    """The rigid-body dynamics of the arm at the parameters theta_d (p,): the plant's truth.

    Writes ``M(q)`` : (n, n) kg m^2 (from the A and Pi entries) and
    ``out = C(q, qd) qd + g(q)`` : (n,) N m (A, Pi and mu; gravity along -y, m/s^2). No friction
    terms: the plant adds its full joint and contact friction matrices B and B_t. One cos/sin
    per link pair serves both (the same sums as :func:`regressor_d`, whose columns these are).
    """
    n = q.shape[0]
    P = n * (n - 1) // 2
    o_mu = n + P
    for r in range(n):
        for s in range(n):
            M[r, s] = theta[max(r, s)]
    # gravity: g_a = g sum_{k>=a} mu_k cos phi_k (a suffix sum, accumulated from the tip)
    if gravity != 0.0:
        phi = 0.0
        for k in range(n):
            phi += q[k]
            out[k] = gravity * theta[o_mu + k] * math.cos(phi)
        for k in range(n - 2, -1, -1):
            out[k] += out[k + 1]
    else:
        for k in range(n):
            out[k] = 0.0
    c = 0
    Wj = 0.0
    for j in range(n):
        Wj += qd[j]
        Wk = Wj
        dphi = 0.0  # phi_k - phi_j
        for k in range(j + 1, n):
            Wk += qd[k]
            dphi += q[k]
            pi = theta[n + c]
            v = pi * math.cos(dphi)
            # v S_jk: [r<=j][s<=k] + [r<=k][s<=j]
            for r in range(j + 1):
                for s in range(k + 1):
                    M[r, s] += v
            for r in range(k + 1):
                for s in range(j + 1):
                    M[r, s] += v
            sg = pi * math.sin(dphi)
            top = sg * (Wj * Wj - Wk * Wk)
            mid = sg * Wj * Wj
            for r in range(j + 1):
                out[r] += top
            for r in range(j + 1, k + 1):
                out[r] += mid
            c += 1


# ============================================================================ belief regressors


@jit
def Y_f(q, d_hat, Y):
    """``Y_f(q)`` : (n, n), out, with ``Y_f theta_f = J_m(q; theta_f)^T d_hat`` (17), theta_f = l.

    ``Y_f[k, j] = [k <= j] t_j . d_hat``.
    """
    n = q.shape[0]
    phi = 0.0
    for j in range(n):
        phi += q[j]
        p = -math.sin(phi) * d_hat[0] + math.cos(phi) * d_hat[1]
        for k in range(j + 1):
            Y[k, j] = p
        for k in range(j + 1, n):
            Y[k, j] = 0.0


@jit
def Y_md(q, Y):
    """``Y_md(q)`` : (n, 2n), out, ``Y_md theta_md = J_m^T (d - d_hat)`` (18).

    ``theta_md = (l e_x, l e_y)`` with ``e = d - d_hat``.
    """
    n = q.shape[0]
    phi = 0.0
    for j in range(n):
        phi += q[j]
        sx = -math.sin(phi)
        cy = math.cos(phi)
        for k in range(j + 1):
            Y[k, j] = sx
            Y[k, n + j] = cy
        for k in range(j + 1, n):
            Y[k, j] = 0.0
            Y[k, n + j] = 0.0


@jit
def Y_ki(q, qd, Y):
    """``Y_ki(q, qd)`` : (2, 2n), out, ``Y_ki theta_ki = J_hat(q; theta_ki) qd`` (15)."""
    n = q.shape[0]
    phi = 0.0
    w = 0.0
    for j in range(n):
        phi += q[j]
        w += qd[j]
        Y[0, j] = -math.sin(phi) * w
        Y[0, n + j] = 0.0
        Y[1, j] = 0.0
        Y[1, n + j] = math.cos(phi) * w


@jit
def image_jac(q, th, J):
    """``J_hat(q; theta_ki)`` : (2, n) px/rad, out, linear in theta_ki (2n,) px (16).

    Row 0: suffix sums of ``-th[:n] sin phi``; row 1: suffix sums of ``th[n:] cos phi``.
    """
    n = q.shape[0]
    _suffix_jac(th[:n], th[n:], q, J)


@jit
def image_jac_dot(q, qd, th, Jd):
    """``dJ_hat/dt`` along qd at fixed theta_ki : (2, n) px/(rad s), out."""
    n = q.shape[0]
    _suffix_jac_dot(th[:n], th[n:], q, qd, Jd)


# ============================================================================ Python helpers


def theta_d_names(n: int) -> list[str]:
    """Names of the theta_d entries for n links, e.g. ``A1, Pi12, mu1, b1, bt*l1^2, bt*l1*l2``."""
    pairs = [(j, k) for j in range(1, n + 1) for k in range(j + 1, n + 1)]
    return (
        [f"A{a}" for a in range(1, n + 1)]
        + [f"Pi{j}{k}" for j, k in pairs]
        + [f"mu{k}" for k in range(1, n + 1)]
        + [f"b{j}" for j in range(1, n + 1)]
        + [f"bt*l{j}^2" for j in range(1, n + 1)]
        + [f"bt*l{j}*l{k}" for j, k in pairs]
    )


def true_theta_d(arm, contact_friction: float) -> np.ndarray:
    """The true theta_d : (p,) of a :class:`~visforce.robot.PlanarArm` (layout above).

    Parameters
    ----------
    arm : PlanarArm
        Its joint friction must be diagonal.
    contact_friction : float, N s/m
        The isotropic contact friction bt.

    Returns
    -------
    (4n + n(n-1),) float64; for n = 2 it equals ``arm.dynamic_parameters(contact_friction)``.
    """
    l = np.asarray(arm.link_lengths, float)
    m = np.asarray(arm.link_masses, float)
    lc = np.asarray(arm.com_fractions, float) * l
    inertia = np.asarray(arm.inertias, float)
    B = np.asarray(arm.joint_friction_matrix, float)
    n = l.size
    if np.any(B != np.diag(np.diag(B))):
        raise NotImplementedError("theta_d assumes a diagonal joint friction matrix")
    beyond = np.concatenate([np.cumsum(m[::-1])[::-1][1:], [0.0]])  # sum_{i>j} m_i
    pi_diag = inertia + m * lc**2 + l**2 * beyond
    mu = m * lc + l * beyond
    A = np.cumsum(pi_diag[::-1])[::-1]
    pairs = [(j, k) for j in range(n) for k in range(j + 1, n)]
    pi_off = np.array([l[j] * mu[k] for j, k in pairs])
    bt = float(contact_friction)
    ll = np.array([bt * l[j] * l[k] for j, k in pairs])
    return np.concatenate([A, pi_off, mu, np.diag(B).copy(), bt * l**2, ll])
