"""Constraint surfaces Psi(r) = 0 in the robot's plane.

Sign convention (SPEC section 1): free space is ``Psi > 0``; the contact force on the robot is
``f = d lambda`` with the unit normal ``d = grad Psi / |grad Psi|``, so ``lambda > 0`` means the
surface pushes the tool towards free space. The signed distance to the surface is approximately
``Psi / |grad Psi|`` (negative: penetration).

Every surface offers the same interface: ``value``, ``gradient``, ``hessian`` and ``normal``, so the
plant, the controller's belief and the analysis treat a plane and a curve alike.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


class Surface(ABC):
    """A scalar constraint function Psi(r) of the tool position r (m)."""

    @abstractmethod
    def value(self, r: ArrayLike) -> float:
        """Psi(r) : the constraint value (units of the surface's parameterisation)."""

    @abstractmethod
    def gradient(self, r: ArrayLike) -> Array:
        """dPsi/dr : (2,)."""

    @abstractmethod
    def hessian(self, r: ArrayLike) -> Array:
        """d^2 Psi / dr^2 : (2, 2)."""

    @abstractmethod
    def terms(self, rx: float, ry: float) -> tuple[float, float, float, float, float, float]:
        """Psi, its gradient and Hessian as plain floats (the simulator's fast path).

        Returns ``(psi, g_x, g_y, H_xx, H_xy, H_yy)``.
        """

    def normal(self, r: ArrayLike) -> Array:
        """d(r) = grad Psi / |grad Psi| : (2,), unit normal pointing into free space."""
        g = self.gradient(r)
        return g / math.hypot(g[0], g[1])

    def distance(self, r: ArrayLike) -> float:
        """First-order signed distance Psi / |grad Psi| : m (negative inside the surface)."""
        g = self.gradient(r)
        return self.value(r) / math.hypot(g[0], g[1])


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

    def value(self, r: ArrayLike) -> float:
        return float(r[0] + self.gamma_s * r[1] + self.c)

    def gradient(self, r: ArrayLike) -> Array:
        return np.array([1.0, self.gamma_s])

    def hessian(self, r: ArrayLike) -> Array:
        return np.zeros((2, 2))

    def normal(self, r: ArrayLike) -> Array:
        return np.array([1.0, self.gamma_s]) / math.hypot(1.0, self.gamma_s)

    def terms(self, rx: float, ry: float) -> tuple[float, float, float, float, float, float]:
        return rx + self.gamma_s * ry + self.c, 1.0, self.gamma_s, 0.0, 0.0, 0.0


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

    def value(self, r: ArrayLike) -> float:
        return float(math.sin(self.a * r[0] + self.b) - r[1])

    def gradient(self, r: ArrayLike) -> Array:
        return np.array([self.a * math.cos(self.a * r[0] + self.b), -1.0])

    def hessian(self, r: ArrayLike) -> Array:
        h = -self.a * self.a * math.sin(self.a * r[0] + self.b)
        return np.array([[h, 0.0], [0.0, 0.0]])

    def terms(self, rx: float, ry: float) -> tuple[float, float, float, float, float, float]:
        arg = self.a * rx + self.b
        sn = math.sin(arg)
        return sn - ry, self.a * math.cos(arg), -1.0, -self.a * self.a * sn, 0.0, 0.0
