"""Desired trajectories: the image path x_d(t) and the contact force lambda_d(t)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from visforce.control.base import Reference

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ForceProfile:
    """``lambda_d(t) = mean + amplitude sin(frequency t)`` : N.

    Parameters
    ----------
    mean : float, N
    amplitude : float, N
    frequency : float, rad/s (2 gives the paper's ``sin(2 t)``)
    """

    mean: float = 15.0
    amplitude: float = 5.0
    frequency: float = 2.0

    def __call__(self, t: float) -> float:
        return self.mean + self.amplitude * math.sin(self.frequency * t)


@dataclass(frozen=True)
class LinearImagePath:
    """A straight image path at constant speed: ``x_d(t) = start + velocity t`` (px).

    Parameters
    ----------
    start : (2,) px
    velocity : (2,) px/s
    """

    start: tuple[float, float]
    velocity: tuple[float, float]

    def position(self, t: float) -> Array:
        """x_d(t) : (2,) px."""
        return np.array(
            [self.start[0] + self.velocity[0] * t, self.start[1] + self.velocity[1] * t]
        )

    def velocity_at(self, t: float) -> Array:
        """xd_d(t) : (2,) px/s."""
        return np.array(self.velocity, dtype=float)

    def acceleration_at(self, t: float) -> Array:
        """xdd_d(t) : (2,) px/s^2."""
        return np.zeros(2)


@dataclass(frozen=True)
class TaskReference:
    """The desired image path and force together.

    Parameters
    ----------
    path : an image path with ``position``, ``velocity_at``, ``acceleration_at``
    force : ForceProfile
    """

    path: LinearImagePath
    force: ForceProfile

    def __call__(self, t: float) -> Reference:
        """The reference at time t : s."""
        p = self.path
        return Reference(p.position(t), p.velocity_at(t), p.acceleration_at(t), self.force(t))

    def positions(self, t: ArrayLike) -> Array:
        """x_d at many times : (N, 2) px."""
        return np.array([self.path.position(float(ti)) for ti in np.asarray(t)])
