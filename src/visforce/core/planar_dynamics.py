"""The dynamics of n-link planar arms, compiled: the exact Slotine-Li regressor Y_d and the
rigid-body dynamics M, ``C qd + g`` built from the same sums (SPEC sections 3 and 8).

Conventions as :mod:`visforce.core.planar`.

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

from visforce.core.angles import _trig
from visforce.core.jit import jit, jit_inline


@jit
def n_theta_d(n):
    """Length of theta_d for n links: ``4n + n(n-1)``."""
    return 4 * n + n * (n - 1)


@jit_inline
def _regressor_d(q, cp, sp, cached, qd, qr, qra, gravity, Y):
    """The body of :func:`regressor_d` and :func:`regressor_d_c`."""
    n = cp.shape[0]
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
        c, _s, phi = _trig(a, q, cp, sp, cached, phi)
        Aa += qra[a]
        Va += qr[a]
        Y[a, a] = Aa
        gc = gravity * c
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
            if cached:  # cos and sin of phi_k - phi_j by the angle-difference formulas
                cs = cp[k] * cp[j] + sp[k] * sp[j]
                sg = sp[k] * cp[j] - cp[k] * sp[j]
            else:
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
    _regressor_d(q, q, q, False, qd, qr, qra, gravity, Y)


@jit
def regressor_d_c(cp, sp, qd, qr, qra, gravity, Y):
    """:func:`regressor_d` from the angle cache of :func:`angles`."""
    _regressor_d(cp, cp, sp, True, qd, qr, qra, gravity, Y)


@jit_inline
def dynamics(theta, cp, sp, qd, gravity, M, out):
    """The rigid-body dynamics of the arm at the parameters theta_d (p,): the plant's truth.

    Writes ``M(q)`` : (n, n) kg m^2 (from the A and Pi entries) and
    ``out = C(q, qd) qd + g(q)`` : (n,) N m (A, Pi and mu; gravity along -y, m/s^2). No friction
    terms: the plant adds its full joint and contact friction matrices B and B_t. ``cp``, ``sp``
    (n,) are cos and sin of the absolute angles phi_j (from :func:`kinematics`); a pair's
    ``cos(phi_k - phi_j)`` and ``sin(phi_k - phi_j)`` follow from them by the angle-difference
    formulas, so no trigonometric call is made here (the same sums as :func:`regressor_d`, whose
    columns these are).
    """
    n = qd.shape[0]
    P = n * (n - 1) // 2
    o_mu = n + P
    for r in range(n):
        for s in range(n):
            M[r, s] = theta[max(r, s)]
    # gravity: g_a = g sum_{k>=a} mu_k cos phi_k (a suffix sum, accumulated from the tip)
    if gravity != 0.0:
        for k in range(n):
            out[k] = gravity * theta[o_mu + k] * cp[k]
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
        for k in range(j + 1, n):
            Wk += qd[k]
            cdk = cp[k] * cp[j] + sp[k] * sp[j]  # cos(phi_k - phi_j)
            sdk = sp[k] * cp[j] - cp[k] * sp[j]  # sin(phi_k - phi_j)
            pi = theta[n + c]
            v = pi * cdk
            # v S_jk: [r<=j][s<=k] + [r<=k][s<=j]
            for r in range(j + 1):
                for s in range(k + 1):
                    M[r, s] += v
            for r in range(k + 1):
                for s in range(j + 1):
                    M[r, s] += v
            sg = pi * sdk
            top = sg * (Wj * Wj - Wk * Wk)
            mid = sg * Wj * Wj
            for r in range(j + 1):
                out[r] += top
            for r in range(j + 1, k + 1):
                out[r] += mid
            c += 1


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
