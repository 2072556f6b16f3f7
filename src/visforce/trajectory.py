"""Desired trajectories: the image path x_d(t) and the contact force lambda_d(t)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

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

    def samples(self, t: Array) -> Array:
        """lambda_d at many times : (N,) N (vectorised; equal to calls to within 1 ulp of sin)."""
        return self.mean + self.amplitude * np.sin(self.frequency * np.asarray(t, float))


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

    def samples(self, t: Array) -> tuple[Array, Array, Array]:
        """x_d, xd_d, xdd_d at many times t : (N,) s, each (N, 2)."""
        t = np.asarray(t, float)
        v = np.array(self.velocity, dtype=float)
        x = np.column_stack([self.start[0] + v[0] * t, self.start[1] + v[1] * t])
        return x, np.tile(v, (t.size, 1)), np.zeros((t.size, 2))


@dataclass(frozen=True)
class TaskReference:
    """The desired image path and force together.

    Parameters
    ----------
    path : an image path with ``position``, ``velocity_at``, ``acceleration_at``
    force : ForceProfile
    """

    path: LinearImagePath | SurfaceImagePath
    force: ForceProfile

    def __call__(self, t: float) -> Reference:
        """The reference at time t : s."""
        p = self.path
        return Reference(p.position(t), p.velocity_at(t), p.acceleration_at(t), self.force(t))


class SurfaceImagePath:
    """The image of a curve as the camera sees it, followed at constant image-x speed.

    ``x_d(t) = u_start + u_rate t`` and ``y_d(t) = v(x_d(t))``, where ``v(u)`` is a C2 cubic spline
    through the images of a dense sampling of the curve ``r_y = curve(r_x)`` (Sec. IV-B: "an image
    path in image space is obtained from the camera"). ``xd_d`` and ``xdd_d`` are the spline's
    exact derivatives, so they are consistent with ``x_d`` (qr_ddot needs them).

    Parameters
    ----------
    camera : Camera, the true camera (the path is what it sees)
    curve : callable r_x -> r_y, m -> m, the true surface as a graph
    rx_range : (2,) m, the sampled stretch of the curve
    u_start : float, px, x_d(0)
    u_rate : float, px/s
    samples : int, number of curve points (spacing ~ 1e-5 m gives < 1e-9 m spline error)
    """

    def __init__(
        self,
        camera,
        curve,
        rx_range: tuple[float, float],
        u_start: float,
        u_rate: float,
        samples: int = 4001,
    ) -> None:
        from scipy.interpolate import CubicSpline  # noqa: PLC0415

        rx = np.linspace(rx_range[0], rx_range[1], int(samples))
        pts = np.array([camera.project((x, curve(x))) for x in rx])
        u, v = pts[:, 0], pts[:, 1]
        if np.any(np.diff(u) <= 0):
            order = np.argsort(u)
            u, v = u[order], v[order]
            if np.any(np.diff(u) <= 0):
                raise ValueError("the curve's image is not a graph over image x")
        self._spline = CubicSpline(u, v)
        self._d1 = self._spline.derivative(1)
        self._d2 = self._spline.derivative(2)
        self.u_start = float(u_start)
        self.u_rate = float(u_rate)
        self.u_range = (float(u[0]), float(u[-1]))

    def position(self, t: float) -> Array:
        u = self.u_start + self.u_rate * t
        return np.array([u, float(self._spline(u))])

    def velocity_at(self, t: float) -> Array:
        u = self.u_start + self.u_rate * t
        return np.array([self.u_rate, float(self._d1(u)) * self.u_rate])

    def acceleration_at(self, t: float) -> Array:
        u = self.u_start + self.u_rate * t
        return np.array([0.0, float(self._d2(u)) * self.u_rate**2])

    def samples(self, t: Array) -> tuple[Array, Array, Array]:
        """x_d, xd_d, xdd_d at many times t : (N,) s, each (N, 2)."""
        t = np.asarray(t, float)
        u = self.u_start + self.u_rate * t
        x = np.column_stack([u, self._spline(u)])
        v = np.column_stack([np.full_like(u, self.u_rate), self._d1(u) * self.u_rate])
        a = np.column_stack([np.zeros_like(u), self._d2(u) * self.u_rate**2])
        return x, v, a
