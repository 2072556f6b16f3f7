"""The dynamic regressor Y_d of a 2-link planar arm (Slotine-Li form, eqs. (14) and (29)).

``Y_d(q, qd, v, a) theta_d = M(q) a + C(q, qd) v + B v + g(q) + J_m^T B_t J_m v`` with C the
Christoffel matrix, a diagonal joint friction B and isotropic contact friction ``B_t = bt I``::

    theta_d = (a1, a2, a3, a4, a5, b1, b2, bt l1^2, bt l2^2, bt l1 l2)
    a1 = I1 + m1 lc1^2 + I2 + m2 (l1^2 + lc2^2),  a2 = I2 + m2 lc2^2,  a3 = m2 l1 lc2,
    a4 = m1 lc1 + m2 l1,  a5 = m2 lc2  (gravity columns scale with g, along -y).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

N_THETA_D = 10


def two_link_Y_d(
    q: ArrayLike, qd: ArrayLike, v: ArrayLike, a: ArrayLike, gravity: float = 0.0
) -> Array:
    """Y_d : (2, 10) for the 2-link arm.

    Parameters
    ----------
    q : (2,) rad
    qd : (2,) rad/s
    v : (2,) rad/s
        The reference velocity multiplying C, B and the contact friction (qr_dot in (29)).
    a : (2,) rad/s^2
        The reference acceleration multiplying M (qr_ddot in (29)).
    gravity : float, m/s^2
        The gravity the controller assumes (0: horizontal plane).
    """
    c1 = math.cos(q[0])
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    c12 = math.cos(q[0] + q[1])
    v1, v2 = v[0], v[1]
    a1, a2 = a[0], a[1]
    w1, w2 = qd[0], qd[1]
    Y = np.zeros((2, N_THETA_D))
    Y[0, 0] = a1
    Y[0, 1] = a2
    Y[0, 2] = c2 * (2.0 * a1 + a2) - s2 * (w2 * v1 + (w1 + w2) * v2)
    Y[0, 3] = gravity * c1
    Y[0, 4] = gravity * c12
    Y[0, 5] = v1
    Y[0, 7] = v1
    Y[0, 8] = v1 + v2
    Y[0, 9] = c2 * (2.0 * v1 + v2)
    Y[1, 1] = a1 + a2
    Y[1, 2] = c2 * a1 + s2 * w1 * v1
    Y[1, 4] = gravity * c12
    Y[1, 6] = v2
    Y[1, 8] = v1 + v2
    Y[1, 9] = c2 * v1
    return Y
