"""Constraint surfaces Psi(r) = 0 in the robot's plane.

Sign convention (SPEC section 1): free space is ``Psi > 0``; the contact force on the robot is
``f = d lambda`` with the unit normal ``d = grad Psi / |grad Psi|``, so ``lambda > 0`` means the
surface pushes the tool towards free space. The signed distance to the surface is approximately
``Psi / |grad Psi|`` (negative: penetration).

Every surface offers the same interface: ``value``, ``gradient``, ``hessian`` and ``normal``, so the
plant, the controller's belief and the analysis treat a plane and a curve alike. A surface is a
kind code and a parameter array (:attr:`Surface.kind`, :attr:`Surface.params`); the mathematics
lives once, in the compiled kernels of :mod:`visforce.core.surface`, and these methods wrap them.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from visforce.core import surface as _k

Array = NDArray[np.float64]


def _point(r: ArrayLike) -> Array:
    return np.asarray(r, dtype=np.float64)


class Surface(ABC):
    """A scalar constraint function Psi(r) of the tool position r (m)."""

    @property
    @abstractmethod
    def kind(self) -> int:
        """The kernel kind code (:data:`visforce.core.surface.PLANE`, ``SINE``)."""

    @property
    @abstractmethod
    def params(self) -> Array:
        """(2,) float64: the kind's parameters for the kernels."""

    def _eval(self, r: ArrayLike) -> tuple[float, Array, Array]:
        g = np.empty(2)
        H = np.empty((2, 2))
        psi = _k.surface_eval(self.kind, self.params, _point(r), g, H)
        return float(psi), g, H

    def value(self, r: ArrayLike) -> float:
        """Psi(r) : the constraint value (units of the surface's parameterisation)."""
        return self._eval(r)[0]

    def gradient(self, r: ArrayLike) -> Array:
        """dPsi/dr : (2,)."""
        return self._eval(r)[1]

    def hessian(self, r: ArrayLike) -> Array:
        """d^2 Psi / dr^2 : (2, 2)."""
        return self._eval(r)[2]

    def terms(self, rx: float, ry: float) -> tuple[float, float, float, float, float, float]:
        """Psi, its gradient and Hessian as plain floats.

        Returns ``(psi, g_x, g_y, H_xx, H_xy, H_yy)``.
        """
        psi, g, H = self._eval((rx, ry))
        return psi, float(g[0]), float(g[1]), float(H[0, 0]), float(H[0, 1]), float(H[1, 1])

    def normal(self, r: ArrayLike) -> Array:
        """d(r) = grad Psi / |grad Psi| : (2,), unit normal pointing into free space."""
        d = np.empty(2)
        _k.surface_normal(self.kind, self.params, _point(r), d)
        return d

    def distance(self, r: ArrayLike) -> float:
        """First-order signed distance Psi / |grad Psi| : m (negative inside the surface)."""
        psi, g, _ = self._eval(r)
        return psi / math.hypot(g[0], g[1])


@dataclass(frozen=True)
class PlaneSurface(Surface):
    """The straight line of Sec. IV-A: ``Psi(r) = r_x + gamma_s r_y + c``.

    Parameters
    ----------
    gamma_s : float
        Slope coefficient (dimensionless).
    c : float, m
        Offset: the line crosses the x axis at ``r_x = -c``.
    """

    gamma_s: float = 0.0
    c: float = -0.52

    @property
    def kind(self) -> int:
        return _k.PLANE

    @property
    def params(self) -> Array:
        return np.array([self.gamma_s, self.c], dtype=np.float64)


@dataclass(frozen=True)
class SineSurface(Surface):
    """The curve of Sec. IV-B: ``Psi(r) = sin(a r_x + b) - r_y`` (not linear in a, b).

    Parameters
    ----------
    a : float, rad/m
    b : float, rad
    """

    a: float = 3.1337
    b: float = -1.4292

    @property
    def kind(self) -> int:
        return _k.SINE

    @property
    def params(self) -> Array:
        return np.array([self.a, self.b], dtype=np.float64)
