"""What the controller believes about kinematics: structural regressors of a planar arm.

For an n-link planar arm the tool Jacobian is linear in the link lengths,
``J_m(q; l) = sum_j l_j G_j(q)``, where column k of ``G_j`` is the link direction
``t_j = (-sin phi_j, cos phi_j)`` for ``k <= j`` and zero otherwise (``phi_j = q_1 + ... + q_j``).
Every regressor of the paper follows from that (SPEC section 3):

- ``Y_ki(q, qd) theta_ki = J(q) qd`` (15) for a camera with constant gain ``f/(z-f) diag(beta)``:
  ``theta_ki = f/(z-f) (beta_1 l_1..beta_1 l_n, beta_2 l_1..beta_2 l_n)`` (length 2n);
- ``Y_f(q) theta_f = J_m^T(q) d_hat`` (17), ``theta_f = l`` (length n);
- ``Y_md(q) theta_md = J_m^T(q) (d - d_hat)`` (18), ``theta_md = (l e_x, l e_y)`` with
  ``e = d - d_hat`` (length 2n).

For n = 2 these are exactly the matrices of the paper's Sec. IV (with unit d_hat).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from visforce.core import belief as _b
from visforce.core import planar as _k

Array = NDArray[np.float64]


def _a(x: ArrayLike) -> Array:
    return np.ascontiguousarray(x, dtype=float)


class PlanarImageKinematics:
    """Structural kinematic regressors for an n-link planar arm seen by an untilted camera.

    Thin NumPy-returning wrappers over the compiled kernels of :mod:`visforce.core.planar`
    (the one home of this mathematics), for code that wants arrays back.

    Parameters
    ----------
    n : int
        Number of links.
    """

    def __init__(self, n: int) -> None:
        self.n = int(n)

    # ------------------------------------------------------------ task-space (robot) kinematics
    def forward_kinematics(self, q: ArrayLike, lengths: ArrayLike) -> Array:
        """r = h(q; l) : (2,) m for link lengths l : (n,) m."""
        r = np.empty(2)
        _k.fk(_a(lengths), _a(q), r)
        return r

    def task_jacobian(self, q: ArrayLike, lengths: ArrayLike) -> Array:
        """J_m(q; l) : (2, n) m/rad."""
        J = np.empty((2, self.n))
        _k.jac(_a(lengths), _a(q), J)
        return J

    def task_jacobian_dot(self, q: ArrayLike, qd: ArrayLike, lengths: ArrayLike) -> Array:
        """dJ_m/dt along qd with fixed l : (2, n) m/(rad s)."""
        J = np.empty((2, self.n))
        _k.jac_dot(_a(lengths), _a(q), _a(qd), J)
        return J

    def Y_f(self, q: ArrayLike, d_hat: ArrayLike) -> Array:
        """Y_f(q) : (n, n) with ``Y_f theta_f = J_m^T(q; theta_f) d_hat`` (17)."""
        Y = np.empty((self.n, self.n))
        _k.Y_f(_a(q), _a(d_hat), Y)
        return Y

    def Y_md(self, q: ArrayLike) -> Array:
        """Y_md(q) : (n, 2n) with ``Y_md theta_md = J_m^T(q) (d - d_hat)`` (18)."""
        Y = np.empty((self.n, 2 * self.n))
        _k.Y_md(_a(q), Y)
        return Y

    # ------------------------------------------------------------ image kinematics
    def Y_ki(self, q: ArrayLike, qd: ArrayLike) -> Array:
        """Y_ki(q, qd) : (2, 2n) with ``Y_ki theta_ki = J(q) qd`` (15)."""
        Y = np.empty((2, 2 * self.n))
        _k.Y_ki(_a(q), _a(qd), Y)
        return Y

    def image_jacobian(self, q: ArrayLike, theta_ki: ArrayLike) -> Array:
        """J_hat(q; theta_ki) : (2, n) px/rad, linear in theta_ki (16)."""
        J = np.empty((2, self.n))
        _k.image_jac(_a(q), _a(theta_ki), J)
        return J

    def image_jacobian_dot(self, q: ArrayLike, qd: ArrayLike, theta_ki: ArrayLike) -> Array:
        """dJ_hat/dt along qd with fixed theta_ki : (2, n) px/(rad s)."""
        J = np.empty((2, self.n))
        _k.image_jac_dot(_a(q), _a(qd), _a(theta_ki), J)
        return J

    @staticmethod
    def theta_ki_from(scale: ArrayLike, lengths: ArrayLike) -> Array:
        """theta_ki : (2n,) px from the camera gain ``f/(z-f) beta`` (2,) px/m and lengths (n,)."""
        scale = np.asarray(scale, float)
        lengths = np.asarray(lengths, float)
        return np.concatenate([scale[0] * lengths, scale[1] * lengths])

    @staticmethod
    def theta_md_from(lengths: ArrayLike, e: ArrayLike) -> Array:
        """theta_md : (2n,) m from lengths (n,) and the normal error ``e = d - d_hat`` (2,)."""
        lengths = np.asarray(lengths, float)
        return np.concatenate([lengths * e[0], lengths * e[1]])


class StructuralImageJacobian:
    """The image Jacobian of the paper's Sec. IV, ``J_hat(q; theta_ki)`` linear in theta_ki."""

    def __init__(self, n: int) -> None:
        self.kin = PlanarImageKinematics(n)
        self.n = int(n)
        self.n_params = 2 * self.n

    def jacobian(self, q: ArrayLike, theta: Array) -> Array:
        """J_hat(q; theta_ki) : (2, n) px/rad."""
        return self.kin.image_jacobian(q, theta)

    def jacobian_dot(self, q: ArrayLike, qd: ArrayLike, theta: Array) -> Array:
        """dJ_hat/dt along qd with fixed theta_ki : (2, n)."""
        return self.kin.image_jacobian_dot(q, qd, theta)

    def Y(self, q: ArrayLike, qd: ArrayLike) -> Array:
        """Y_ki(q, qd) : (2, 2n)."""
        return self.kin.Y_ki(q, qd)


class StructuralNormalError:
    """``J_m^T (d - d_hat) = Y_md(q) theta_md`` (exact for a plane: constant normals)."""

    def __init__(self, n: int) -> None:
        self.kin = PlanarImageKinematics(n)
        self.n = int(n)
        self.n_params = 2 * self.n

    def Y(self, q: ArrayLike) -> Array:
        """Y_md(q) : (n, 2n)."""
        return self.kin.Y_md(q)


class CameraImageJacobian:
    """A known camera model: ``J_hat(q) = J_I(h(q; l)) J_m(q; l)`` with no adapted parameters.

    For the best-case baselines (``exact``) when the camera is tilted and the structural regressor
    cannot be exact. It has no parameters (``n_params = 0``): ``Y`` is empty and adaptation of the
    image kinematics is switched off by construction.

    Parameters
    ----------
    camera : Camera-like with ``jacobian(r)`` (2, 2) px/m, the believed camera
    lengths : (n,) m, the believed link lengths
    """

    def __init__(self, camera, lengths: ArrayLike) -> None:
        self.camera = camera
        self.lengths = np.ascontiguousarray(lengths, dtype=float)
        self.kin = PlanarImageKinematics(self.lengths.size)
        self.n = self.lengths.size
        self.n_params = 0

    def jacobian(self, q: ArrayLike, theta: Array) -> Array:
        """J_hat(q) : (2, n) px/rad (theta is ignored: there is none)."""
        J, r, JI, Jm = np.empty((2, self.n)), np.empty(2), np.empty((2, 2)), np.empty((2, self.n))
        _b.camera_model_jac(self.camera.params, self.lengths, _a(q), J, r, JI, Jm)
        return J

    def jacobian_dot(self, q: ArrayLike, qd: ArrayLike, theta: Array) -> Array:
        """dJ_hat/dt along qd : (2, n), by a central difference (h = 1e-6 rad: error ~1e-10)."""
        n = self.n
        Jd, J1, J2 = np.empty((2, n)), np.empty((2, n)), np.empty((2, n))
        _b.camera_model_jac_dot(self.camera.params, self.lengths, _a(q), _a(qd), Jd,
                                np.empty(n), J1, J2, np.empty(2), np.empty((2, 2)),
                                np.empty((2, n)))  # fmt: skip
        return Jd

    def Y(self, q: ArrayLike, qd: ArrayLike) -> Array:
        """An empty regressor : (2, 0)."""
        return np.zeros((2, 0))
