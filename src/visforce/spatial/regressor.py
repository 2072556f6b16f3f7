"""Linear parameterisations of a URDF arm: the Slotine-Li dynamic regressor and theta_f.

Dynamic regressor (SPEC section 8)
----------------------------------
``Y_d(q, qd, qr_d, qr_dd) theta_d = M qr_dd + C(q, qd) qr_d + g + B qr_d + J_m^T b_t J_m qr_d``
with C the Christoffel matrix and b_t an isotropic contact viscous friction (N s/m). Pinocchio's
joint-torque regressor ``Y(q, v, a)`` (n, 10n) gives ``Y theta_I = M a + C(q, v) v + g`` with
``theta_I`` the bodies' ``toDynamicParameters()`` (per body: m, m c_x, m c_y, m c_z, I_xx, I_xy,
I_yy, I_xz, I_yz, I_zz; c and I about the joint origin, joint axes). Since
``Q(v) = C(q, v) v`` is the quadratic form of the symmetric bilinear form
``Gamma(v, w) = C(q, v) w`` (Christoffel symbols are symmetric in their two lower indices),

    Gamma(qd, qr_d) = [Q(qd + qr_d) - Q(qd - qr_d)] / 4      (polarisation; g cancels),
    Y_SL = Y(q, 0, qr_dd) + [Y(q, qd + qr_d, 0) - Y(q, qd - qr_d, 0)] / 4.

Contact friction with the tool point uncertain: ``J_m = J_0 + sum_l o_l G_l`` (affine in the
offset o in R^p, l over the uncertain axes; ``G_l = -[R e_l]_x J_w`` with R the flange rotation,
J_w the last body's angular Jacobian; J_0 the flange origin's Jacobian plus the known axes'
terms). Then

    J_m^T J_m = J_0^T J_0 + sum_l o_l (J_0^T G_l + G_l^T J_0)
                + sum_l o_l^2 G_l^T G_l + sum_{l<l'} o_l o_l' (G_l^T G_l' + G_l'^T G_l),

so ``J_m^T b_t J_m qr_d`` is linear in (b_t, b_t o_l, b_t o_l o_l' (l <= l')):
1 + p + p(p+1)/2 columns (10 for p = 3). Equivalently, with o_0 = 1 and A_0 = J_0, A_l = G_l,
the columns are ``A_i^T A_j qr_d + A_j^T A_i qr_d`` (halved for i = j) over i <= j in 0..p:
(p+1)(p+2)/2 = 1 + p + p(p+1)/2 of them, times b_t o_i o_j.
Layout of theta_d (n joints, p uncertain axes)::

    theta_d = [theta_I (10 n), b_1..b_n (n), b_t, b_t o_l (p), b_t o_l o_l' (l <= l', row-major
               (0,0),(0,1),(0,2),(1,1),(1,2),(2,2) for p = 3)]

On the Panda 70 + 7 + 10 = 87 entries, as SPEC says; on the UR5 60 + 6 + 10 = 76.

Kinematic parameters theta_f
----------------------------
``J_m^T d = J_0^T d + sum_l o_l G_l^T d = Y_f0(q) + Y_f(q) theta_f`` with theta_f = o on the
uncertain axes (m) and ``G_l^T d = -J_w^T [d]_x R e_l`` (SPEC's ``-sum_j J_w,j^T [d]_x R_j p_j`` for
the last translation). Exact for any d (3,), N or unitless.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pinocchio as pin

AXES_ALL = (0, 1, 2)


def _axes(axes):
    axes = tuple(int(a) for a in axes)
    if len(set(axes)) != len(axes) or any(a not in AXES_ALL for a in axes):
        raise ValueError(f"axes must be distinct entries of (0, 1, 2), got {axes!r}")
    return axes


def skew(a):
    """``[a]_x`` (3, 3) with ``[a]_x b = a x b``."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


@lru_cache(maxsize=8)
def _triu(k):
    iu, ju = np.triu_indices(k)
    return iu, ju, np.flatnonzero(iu == ju)


def pair_index(p):
    """Pairs (l, l') with l <= l' in the column order of the quadratic friction columns."""
    return [(a, b) for a in range(p) for b in range(a, p)]


def n_contact_columns(p):
    """Number of contact-friction columns for a p-dimensional uncertain offset."""
    return 1 + p + p * (p + 1) // 2


def n_theta_d(arm, axes=AXES_ALL):
    """Length of theta_d: 10 n + n + 1 + p + p(p+1)/2."""
    p = len(_axes(axes))
    return 11 * arm.n + n_contact_columns(p)


def offset_jacobians(arm, q, axes=AXES_ALL, offset0=None):
    """``J_0`` (3, n) and ``G`` (p, 3, n) with ``J_m = J_0 + sum_l o_l G[l]``.

    Parameters
    ----------
    arm : SpatialArm
    q : ndarray, shape (n,)
        Joint angles, rad.
    axes : tuple of int
        Uncertain components of the tool offset (flange frame).
    offset0 : ndarray, shape (3,), optional
        Known offset, m: its components not in ``axes`` enter J_0 (default: zeros).
    """
    axes = _axes(axes)
    R, J0, Jw = arm.flange_jacobians(q)
    # G_a = -[R e_a]_x Jw, column k = Jw[:, k] x R[:, a]
    r = R.T[:, :, None]  # r[a] = R e_a, (3, 3, 1)
    G_all = np.empty((3, 3, Jw.shape[1]))
    G_all[:, 0] = Jw[1] * r[:, 2] - Jw[2] * r[:, 1]
    G_all[:, 1] = Jw[2] * r[:, 0] - Jw[0] * r[:, 2]
    G_all[:, 2] = Jw[0] * r[:, 1] - Jw[1] * r[:, 0]
    if offset0 is not None:
        o0 = np.asarray(offset0, dtype=float)
        for a in range(3):
            if a not in axes:
                J0 += o0[a] * G_all[a]
    return J0, (G_all if axes == AXES_ALL else G_all[list(axes)])


def torque_regressor(arm, q, v, a):
    """Pinocchio's ``Y(q, v, a)`` (n, 10 n): ``Y theta_I = M a + C(q, v) v + g``."""
    return pin.computeJointTorqueRegressor(arm.model, arm.data, q, v, a).copy()


def Y_SL_inertial(arm, q, qd, qr_d, qr_dd):
    """Inertial block (n, 10 n): ``M qr_dd + C(q, qd) qr_d + g`` by polarisation."""
    z = arm._zero
    Y = torque_regressor(arm, q, z, qr_dd)
    Yp = torque_regressor(arm, q, qd + qr_d, z)
    Ym = pin.computeJointTorqueRegressor(arm.model, arm.data, q, qd - qr_d, z)
    Y += 0.25 * (Yp - Ym)
    return Y


def contact_columns(J0, G, qr_d):
    """Contact-friction columns (n, 1 + p + p(p+1)/2) of ``J_m^T b_t J_m qr_d``.

    With ``A_0 = J0``, ``A_l = G_l`` and ``o_0 = 1``, ``J_m = sum_i o_i A_i`` and
    ``J_m^T J_m qr_d = sum_{i<=j} o_i o_j Q_ij`` with ``Q_ij = A_i^T A_j qr_d + A_j^T A_i qr_d``
    (i < j) and ``Q_ii = A_i^T A_i qr_d``: the columns are Q over the upper triangle of the
    (p+1) x (p+1) index grid, row-major -- the order (1, o_l, o_l o_l') of theta_d.
    """
    p = G.shape[0]
    A = np.concatenate([J0[None], G])  # (p + 1, 3, n)
    W = A @ qr_d  # (p + 1, 3): A_i qr_d
    P = np.tensordot(A, W, axes=(1, 1))  # (p + 1, n, p + 1): P[i, :, j] = A_i^T A_j qr_d
    iu, ju, diag = _triu(p + 1)
    out = P[iu, :, ju] + P[ju, :, iu]  # (columns, n)
    out[diag] *= 0.5
    return out.T


def Y_SL(arm, q, qd, qr_d, qr_dd, axes=AXES_ALL, offset0=None):
    """Full Slotine-Li regressor Y_d (n, 11 n + 1 + p + p(p+1)/2).

    ``Y_d theta_d = M qr_dd + C(q, qd) qr_d + g + B qr_d + J_m^T b_t J_m qr_d`` for every
    theta_d in the layout of the module docstring (``true_theta_d``). Inputs (n,): q rad,
    qd and qr_d rad/s, qr_dd rad/s^2; output N m per parameter unit.
    """
    Yi = Y_SL_inertial(arm, q, qd, qr_d, qr_dd)
    J0, G = offset_jacobians(arm, q, axes, offset0)
    return np.hstack([Yi, np.diag(qr_d), contact_columns(J0, G, qr_d)])


def inertial_parameters(model):
    """``theta_I`` (10 n,) of a Pinocchio model (bodies 1..n, ``toDynamicParameters`` each)."""
    return np.concatenate(
        [model.inertias[j].toDynamicParameters() for j in range(1, model.njoints)]
    )


def theta_d_from(theta_I, damping, bt, offset, axes=AXES_ALL):
    """Assemble theta_d from its parts: theta_I (10 n,), damping (n,) N m s/rad, b_t N s/m,
    offset (3,) m (its ``axes`` components are the uncertain ones)."""
    axes = _axes(axes)
    o = np.asarray(offset, dtype=float)[list(axes)]
    quad = [o[a] * o[b] for a, b in pair_index(len(axes))]
    contact = float(bt) * np.concatenate([[1.0], o, quad])
    return np.concatenate([theta_I, np.asarray(damping, dtype=float), contact])


def true_theta_d(arm, bt, axes=AXES_ALL):
    """The truth's theta_d: inertias with the grasped tool, the arm's damping, b_t (N s/m) and
    the true tool offset."""
    return theta_d_from(inertial_parameters(arm.model), arm.damping, bt, arm.tool_offset, axes)


def nominal_theta_d(arm, offset_hat, bt_hat=0.0, damping_hat=None, axes=AXES_ALL):
    """A belief's initial theta_d: nominal inertias (no tool), damping_hat (default 0),
    bt_hat and the believed offset (3,) m."""
    damp = np.zeros(arm.n) if damping_hat is None else damping_hat
    return theta_d_from(inertial_parameters(arm.nominal), damp, bt_hat, offset_hat, axes)


def Y_f(arm, q, d, axes=AXES_ALL, offset0=None):
    """``(Y_f0, Y_f)`` with ``J_m^T d = Y_f0 + Y_f theta_f``.

    Parameters
    ----------
    d : ndarray, shape (3,)
        World-frame vector (e.g. the estimated surface normal d_hat).

    Returns
    -------
    Y_f0 : ndarray, shape (n,)
        Known part ``J_0^T d``.
    Y_f : ndarray, shape (n, p)
        Columns ``G_l^T d``; theta_f is the offset on ``axes`` (m).
    """
    J0, G = offset_jacobians(arm, q, axes, offset0)
    d = np.asarray(d, dtype=float)
    return J0.T @ d, (d @ G).T


def theta_f(offset, axes=AXES_ALL):
    """theta_f (p,) m: the offset's uncertain components."""
    return np.asarray(offset, dtype=float)[list(_axes(axes))]
