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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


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

    def phi(self, q: ArrayLike) -> Array:
        """Unit activations : (N,)."""
        d = np.asarray(q, float)[None, :] - self.centres
        return np.exp(-np.einsum("ij,ij->i", d, d) / self.width**2)

    def phi_and_rate(self, q: ArrayLike, qd: ArrayLike) -> tuple[Array, Array]:
        """Activations (N,) and their time derivative along qd (N,) 1/s."""
        d = np.asarray(q, float)[None, :] - self.centres
        p = np.exp(-np.einsum("ij,ij->i", d, d) / self.width**2)
        return p, p * (-2.0 / self.width**2) * (d @ np.asarray(qd, float))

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
        return np.kron(np.eye(self.n), self.net.phi(q)[None, :])


class RBFImageJacobian:
    """The image Jacobian ``J(q)`` (2 x n) as an RBF network per entry (linear in the weights)."""

    def __init__(self, network: RBFNetwork, n: int) -> None:
        self.net = network
        self.n = int(n)
        self.n_params = 2 * self.n * network.size

    def _W(self, theta: Array) -> Array:
        return np.asarray(theta, float).reshape(2, self.n, self.net.size)

    def jacobian(self, q: ArrayLike, theta: Array) -> Array:
        """J_hat(q; w) : (2, n) px/rad."""
        return self._W(theta) @ self.net.phi(q)

    def jacobian_dot(self, q: ArrayLike, qd: ArrayLike, theta: Array) -> Array:
        """dJ_hat/dt along qd with fixed weights : (2, n) px/(rad s)."""
        _, rate = self.net.phi_and_rate(q, qd)
        return self._W(theta) @ rate

    def Y(self, q: ArrayLike, qd: ArrayLike) -> Array:
        """Y(q, qd) : (2, 2 n N) with ``Y w = J_hat(q; w) qd``."""
        p = self.net.phi(q)
        N, n = self.net.size, self.n
        Y = np.zeros((2, 2 * n * N))
        block = np.kron(np.asarray(qd, float), p)  # (n N,), index j N + k
        Y[0, : n * N] = block
        Y[1, n * N :] = block
        return Y

    def fit(self, samples_q: Array, jacobians: Array) -> Array:
        """Weights w (2 n N,) fitted to given Jacobians (M, 2, n) at the samples (M, n)."""
        M = jacobians.shape[0]
        W = self.net.fit(samples_q, jacobians.reshape(M, 2 * self.n))  # (N, 2n)
        return W.T.reshape(-1)
