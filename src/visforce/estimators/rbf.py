"""Gaussian radial basis function networks for the parts that are not linear in parameters.

Sec. III-B of the paper (eqs. 57 and 59) replaces what cannot be written as regressor times
parameters - the constraint term ``J_m^T (d - d_hat)`` of a curved surface and the image Jacobian
of a camera whose depth varies - by RBF networks ``W^T phi(q)``. Written as a regressor, a network
is linear in its weights, so it plugs into the same update laws as the structural parts:

- :class:`RBFNormalError`: ``J_m^T (d - d_hat) ~ Y(q) w``, ``Y = kron(I_n, phi(q)^T)`` (n x nN),
  updated as (34): ``w' = L_md Y^T s lambda``;
- :class:`RBFImageJacobian`: ``J(q)_ij ~ sum_k w_ijk phi_k(q)``, so ``J(q) qd = Y(q, qd) w`` with
  ``Y[i, (i n + j) N + k] = phi_k(q) qd_j`` (2 x 2nN), updated as (35).

``phi_k(q) = exp(-|q - c_k|^2 / width^2)`` with centres on an even grid over the joint box.
The mathematics is compiled once, in :mod:`visforce.core.belief` (the law calls it there); these
classes wrap it with NumPy-returning methods for fitting and analysis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from visforce.core import belief as _b

Array = NDArray[np.float64]


def _a(x: ArrayLike) -> Array:
    return np.ascontiguousarray(x, dtype=float)


class RBFFitError(np.linalg.LinAlgError):
    """A least-squares fit of network weights that has no usable solution: the design matrix
    ``Phi`` (samples x units) is not finite (e.g. ``width**2`` underflows to 0) or the solver
    fails. A merely rank-deficient design is not an error: ``lstsq`` gives the minimum-norm
    weights (the default 8 x 5 grid of width 1.8 rad is numerically rank 39 of 40)."""


@dataclass(frozen=True)
class RBFNetwork:
    """Gaussian units on a grid of centres in joint space.

    Parameters
    ----------
    centres : (N, n) rad
    width : float, rad
        ``phi_k(q) = exp(-|q - c_k|^2 / width^2)``.
    """

    centres: Array
    width: float

    @classmethod
    def grid(cls, lows: ArrayLike, highs: ArrayLike, counts: ArrayLike, width: float) -> RBFNetwork:
        """Centres evenly spread over the box ``[lows, highs]`` with ``counts`` per axis."""
        axes = [np.linspace(lo, hi, int(c)) for lo, hi, c in zip(lows, highs, counts, strict=True)]
        mesh = np.meshgrid(*axes, indexing="ij")
        return cls(np.column_stack([m.ravel() for m in mesh]), float(width))

    @property
    def size(self) -> int:
        """Number of units N."""
        return int(self.centres.shape[0])

    def __post_init__(self) -> None:
        object.__setattr__(self, "centres", np.ascontiguousarray(self.centres, dtype=float))

    def phi(self, q: ArrayLike) -> Array:
        """Unit activations : (N,) (the compiled :func:`visforce.core.belief.rbf_phi`)."""
        p = np.empty(self.size)
        _b.rbf_phi(self.centres, float(self.width), _a(q), p)
        return p

    def phi_and_rate(self, q: ArrayLike, qd: ArrayLike) -> tuple[Array, Array]:
        """Activations (N,) and their time derivative along qd (N,) 1/s."""
        p, r = np.empty(self.size), np.empty(self.size)
        _b.rbf_phi_rate(self.centres, float(self.width), _a(q), _a(qd), p, r)
        return p, r

    def fit(self, samples_q: Array, values: Array, rcond: float = 1e-10) -> Array:
        """Least-squares weights (N, k) with ``phi(q)^T W ~ values`` at the sample points.

        Raises
        ------
        RBFFitError
            When the activations at the samples are not finite or the solver fails.
        """
        with np.errstate(all="ignore"):
            Phi = np.array([self.phi(q) for q in samples_q])
        if not np.all(np.isfinite(Phi)):
            raise RBFFitError(
                f"the RBF activations are not finite at the fit samples (width = {self.width:g}"
                " rad: width**2 underflows or overflows)"
            )
        try:
            W, *_ = np.linalg.lstsq(Phi, values, rcond=rcond)
        except np.linalg.LinAlgError as exc:
            raise RBFFitError(f"the RBF least-squares fit failed: {exc}") from exc
        if not np.all(np.isfinite(W)):
            raise RBFFitError("the RBF least-squares fit gives non-finite weights")
        return W


class RBFNormalError:
    """``J_m^T(q) (d - d_hat) ~ Y(q) w`` with an RBF network (n outputs)."""

    def __init__(self, network: RBFNetwork, n: int) -> None:
        self.net = network
        self.n = int(n)
        self.n_params = self.n * network.size

    def Y(self, q: ArrayLike) -> Array:
        """Y(q) : (n, n N)."""
        Y = np.empty((self.n, self.n_params))
        net = self.net
        _b.rbf_normal_regressor(net.centres, float(net.width), _a(q), Y, np.empty(net.size))
        return Y


class RBFImageJacobian:
    """The image Jacobian ``J(q)`` (2 x n) as an RBF network per entry (linear in the weights)."""

    def __init__(self, network: RBFNetwork, n: int) -> None:
        self.net = network
        self.n = int(n)
        self.n_params = 2 * self.n * network.size

    def jacobian(self, q: ArrayLike, theta: Array) -> Array:
        """J_hat(q; w) : (2, n) px/rad."""
        J = np.empty((2, self.n))
        net = self.net
        _b.rbf_image_jac(net.centres, float(net.width), _a(theta), _a(q), J, np.empty(net.size))
        return J

    def jacobian_dot(self, q: ArrayLike, qd: ArrayLike, theta: Array) -> Array:
        """dJ_hat/dt along qd with fixed weights : (2, n) px/(rad s)."""
        J = np.empty((2, self.n))
        net, N = self.net, self.net.size
        _b.rbf_image_jac_dot(net.centres, float(net.width), _a(theta), _a(q), _a(qd), J,
                             np.empty(N), np.empty(N))  # fmt: skip
        return J

    def Y(self, q: ArrayLike, qd: ArrayLike) -> Array:
        """Y(q, qd) : (2, 2 n N) with ``Y w = J_hat(q; w) qd``."""
        Y = np.empty((2, self.n_params))
        net = self.net
        _b.rbf_image_regressor(net.centres, float(net.width), _a(q), _a(qd), Y,
                               np.empty(net.size))  # fmt: skip
        return Y

    def fit(self, samples_q: Array, jacobians: Array) -> Array:
        """Weights w (2 n N,) fitted to given Jacobians (M, 2, n) at the samples (M, n)."""
        M = jacobians.shape[0]
        W = self.net.fit(samples_q, jacobians.reshape(M, 2 * self.n))  # (N, 2n)
        return W.T.reshape(-1)
