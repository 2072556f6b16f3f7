"""n-link planar arms, compiled: kinematics, the exact dynamic regressor, the belief regressors.

Conventions (as :class:`visforce.robot.PlanarArm`): relative joint angles q (n,), absolute
angles ``phi_j = q_1 + ... + q_j``, link directions ``t_j = (-sin phi_j, cos phi_j)``, tool
``h(q; l) = sum_j l_j (cos phi_j, sin phi_j)``, ``J_m`` column k ``= sum_{j>=k} l_j t_j``.
Prefix sums of joint vectors appear everywhere: ``W_j = qd_1 + ... + qd_j`` is the absolute
angular velocity of link j. All kernels write into output arrays passed in and allocate nothing.

The dynamics of the arm (the regressor Y_d, M and ``C qd + g``, the parameter layout) are in
:mod:`visforce.core.planar_dynamics` and re-exported here; the angle cache shared by both is in
:mod:`visforce.core.angles`.
"""

from __future__ import annotations

from visforce.core.angles import _trig, angles  # noqa: F401 (angles re-exported)
from visforce.core.jit import jit, jit_inline
from visforce.core.planar_dynamics import (  # noqa: F401 (re-exported: one import for callers)
    dynamics,
    n_theta_d,
    regressor_d,
    regressor_d_c,
    theta_d_names,
    true_theta_d,
)

# ============================================================================ kinematics


@jit_inline
def _fk(l, q, cp, sp, cached, r):
    phi = 0.0
    x = 0.0
    y = 0.0
    for j in range(cp.shape[0]):
        c, s, phi = _trig(j, q, cp, sp, cached, phi)
        x += l[j] * c
        y += l[j] * s
    r[0] = x
    r[1] = y


@jit
def fk(l, q, r):
    """Tool position ``r = h(q; l)`` : (2,) m, out, for lengths l (n,) m and angles q (n,) rad."""
    _fk(l, q, q, q, False, r)


@jit
def fk_c(l, cp, sp, r):
    """:func:`fk` from the angle cache of :func:`angles`."""
    _fk(l, cp, cp, sp, True, r)


@jit_inline
def _suffix_jac(ax, ay, q, cp, sp, cached, J):
    """``J[0, k] = -sum_{j>=k} ax_j sin phi_j``, ``J[1, k] = sum_{j>=k} ay_j cos phi_j``: the
    shape of every planar Jacobian here (J_m with ax = ay = l; J_hat with ax, ay = theta_ki)."""
    n = cp.shape[0]
    phi = 0.0
    for j in range(n):
        c, s, phi = _trig(j, q, cp, sp, cached, phi)
        J[0, j] = -ax[j] * s
        J[1, j] = ay[j] * c
    for j in range(n - 2, -1, -1):
        J[0, j] += J[0, j + 1]
        J[1, j] += J[1, j + 1]


@jit_inline
def _suffix_jac_dot(ax, ay, q, cp, sp, cached, qd, Jd):
    """The time derivative of :func:`_suffix_jac` along qd at fixed ax, ay."""
    n = cp.shape[0]
    phi = 0.0
    w = 0.0
    for j in range(n):
        c, s, phi = _trig(j, q, cp, sp, cached, phi)
        w += qd[j]
        Jd[0, j] = -ax[j] * w * c
        Jd[1, j] = -ay[j] * w * s
    for j in range(n - 2, -1, -1):
        Jd[0, j] += Jd[0, j + 1]
        Jd[1, j] += Jd[1, j + 1]


@jit
def jac(l, q, J):
    """Tool Jacobian ``J_m(q; l) = dh/dq`` : (2, n) m/rad, out."""
    _suffix_jac(l, l, q, q, q, False, J)


@jit
def jac_c(l, cp, sp, J):
    """:func:`jac` from the angle cache of :func:`angles`."""
    _suffix_jac(l, l, cp, cp, sp, True, J)


@jit
def jac_dot(l, q, qd, Jd):
    """``dJ_m/dt`` along qd (rad/s) at fixed l : (2, n) m/(rad s), out."""
    _suffix_jac_dot(l, l, q, q, q, False, qd, Jd)


@jit
def jac_dot_c(l, cp, sp, qd, Jd):
    """:func:`jac_dot` from the angle cache of :func:`angles`."""
    _suffix_jac_dot(l, l, cp, cp, sp, True, qd, Jd)


@jit_inline
def _jdot_qd(l, q, cp, sp, cached, qd, a):
    phi = 0.0
    w = 0.0
    x = 0.0
    y = 0.0
    for j in range(cp.shape[0]):
        c, s, phi = _trig(j, q, cp, sp, cached, phi)
        w += qd[j]
        lw2 = l[j] * w * w
        x -= lw2 * c
        y -= lw2 * s
    a[0] = x
    a[1] = y


@jit
def jdot_qd(l, q, qd, a):
    """``Jdot_m qd`` : (2,) m/s^2, out, the velocity-product part of the tool acceleration."""
    _jdot_qd(l, q, q, q, False, qd, a)


# ============================================================================ the plant's pass


@jit_inline
def kinematics(l, q, qd, r, J, jd, cp, sp):
    """:func:`fk` (r (2,) out), :func:`jac` (J (2, n) out) and :func:`jdot_qd` (jd (2,) out),
    and ``cp``, ``sp`` (n,) out, the cosines and sines of the absolute angles phi_j (for
    :func:`dynamics`): the plant's hot path. One cos/sin per joint (:func:`angles`), then the
    three kernels' bodies from that cache; the tests hold it to the three kernels bit for bit.
    """
    angles(q, cp, sp)
    _fk(l, cp, cp, sp, True, r)
    _suffix_jac(l, l, cp, cp, sp, True, J)
    _jdot_qd(l, cp, cp, sp, True, qd, jd)


# ============================================================================ belief regressors


@jit_inline
def _Y_f(q, cp, sp, cached, d_hat, Y):
    n = cp.shape[0]
    phi = 0.0
    for j in range(n):
        c, s, phi = _trig(j, q, cp, sp, cached, phi)
        p = -s * d_hat[0] + c * d_hat[1]
        for k in range(j + 1):
            Y[k, j] = p
        for k in range(j + 1, n):
            Y[k, j] = 0.0


@jit
def Y_f(q, d_hat, Y):
    """``Y_f(q)`` : (n, n), out, with ``Y_f theta_f = J_m(q; theta_f)^T d_hat`` (17), theta_f = l.

    ``Y_f[k, j] = [k <= j] t_j . d_hat``.
    """
    _Y_f(q, q, q, False, d_hat, Y)


@jit
def Y_f_c(cp, sp, d_hat, Y):
    """:func:`Y_f` from the angle cache of :func:`angles`."""
    _Y_f(cp, cp, sp, True, d_hat, Y)


@jit_inline
def _Y_md(q, cp, sp, cached, Y):
    n = cp.shape[0]
    phi = 0.0
    for j in range(n):
        c, s, phi = _trig(j, q, cp, sp, cached, phi)
        for k in range(j + 1):
            Y[k, j] = -s
            Y[k, n + j] = c
        for k in range(j + 1, n):
            Y[k, j] = 0.0
            Y[k, n + j] = 0.0


@jit
def Y_md(q, Y):
    """``Y_md(q)`` : (n, 2n), out, ``Y_md theta_md = J_m^T (d - d_hat)`` (18).

    ``theta_md = (l e_x, l e_y)`` with ``e = d - d_hat``.
    """
    _Y_md(q, q, q, False, Y)


@jit
def Y_md_c(cp, sp, Y):
    """:func:`Y_md` from the angle cache of :func:`angles`."""
    _Y_md(cp, cp, sp, True, Y)


@jit_inline
def _Y_ki(q, cp, sp, cached, qd, Y):
    n = cp.shape[0]
    phi = 0.0
    w = 0.0
    for j in range(n):
        c, s, phi = _trig(j, q, cp, sp, cached, phi)
        w += qd[j]
        Y[0, j] = -s * w
        Y[0, n + j] = 0.0
        Y[1, j] = 0.0
        Y[1, n + j] = c * w


@jit
def Y_ki(q, qd, Y):
    """``Y_ki(q, qd)`` : (2, 2n), out, ``Y_ki theta_ki = J_hat(q; theta_ki) qd`` (15)."""
    _Y_ki(q, q, q, False, qd, Y)


@jit
def Y_ki_c(cp, sp, qd, Y):
    """:func:`Y_ki` from the angle cache of :func:`angles`."""
    _Y_ki(cp, cp, sp, True, qd, Y)


@jit
def image_jac(q, th, J):
    """``J_hat(q; theta_ki)`` : (2, n) px/rad, out, linear in theta_ki (2n,) px (16).

    Row 0: suffix sums of ``-th[:n] sin phi``; row 1: suffix sums of ``th[n:] cos phi``.
    """
    n = q.shape[0]
    _suffix_jac(th[:n], th[n:], q, q, q, False, J)


@jit
def image_jac_c(cp, sp, th, J):
    """:func:`image_jac` from the angle cache of :func:`angles`."""
    n = cp.shape[0]
    _suffix_jac(th[:n], th[n:], cp, cp, sp, True, J)


@jit
def image_jac_dot(q, qd, th, Jd):
    """``dJ_hat/dt`` along qd at fixed theta_ki : (2, n) px/(rad s), out."""
    n = q.shape[0]
    _suffix_jac_dot(th[:n], th[n:], q, q, q, False, qd, Jd)


@jit
def image_jac_dot_c(cp, sp, qd, th, Jd):
    """:func:`image_jac_dot` from the angle cache of :func:`angles`."""
    n = cp.shape[0]
    _suffix_jac_dot(th[:n], th[n:], cp, cp, sp, True, qd, Jd)
