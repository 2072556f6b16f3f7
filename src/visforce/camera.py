"""A fixed camera watching the robot's plane: thin-lens projection with a pose.

A point r (m) of the robot plane is expressed relative to the point ``p`` where the optical axis
meets the plane, ``u = r_x - p_x``, ``v = r_y - p_y``. The camera's optical axis is at distance
``depth`` from that point and tilted by ``tilt`` about the plane's y axis (in the x-z plane), so
(SPEC section 2)::

    X_c = cos(tilt) u,   Y_c = v,   Z_c = depth + sin(tilt) u

and the thin-lens model images it at (px)::

    x_img = beta_u f X_c / (Z_c - f) + u0,   y_img = beta_v f Y_c / (Z_c - f) + v0.

With ``tilt = 0`` and ``p`` at the robot base this is the paper's Sec. IV-A camera,
``x = f / (z - f) diag(beta_u, beta_v) r``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from visforce.core import camera as _k

Array = NDArray[np.float64]


class FeatureBehindCamera(ValueError):
    """The point is at or behind the lens plane (``Z_c <= f``): it has no image."""


@dataclass(frozen=True)
class Camera:
    """Thin-lens camera with a pose.

    Parameters
    ----------
    focal_length : float, m
    depth : float, m
        Distance along the optical axis from the lens to the plane point ``axis_point``.
    pixel_scale : (2,) px/m
        Scale factors (beta_u, beta_v) of the sensor.
    principal_point : (2,) px
        Image coordinates (u0, v0) of the optical axis.
    axis_point : (2,) m
        Where the optical axis meets the robot plane, in the robot's base frame.
    tilt_deg : float, deg
        Rotation of the optical axis about the plane's y axis.
    """

    focal_length: float = 0.05
    depth: float = 0.55
    pixel_scale: tuple[float, float] = (10000.0, 10000.0)
    principal_point: tuple[float, float] = (0.0, 0.0)
    axis_point: tuple[float, float] = (0.0, 0.0)
    tilt_deg: float = 0.0

    @property
    def _ct_st(self) -> tuple[float, float]:
        t = math.radians(self.tilt_deg)
        return math.cos(t), math.sin(t)

    @property
    def params(self) -> Array:
        """(10,) float64: ``[f, depth, beta_u, beta_v, u0, v0, p_x, p_y, cos tilt, sin tilt]``.

        The camera as the kernels of :mod:`visforce.core.camera` take it (computed once, cached;
        do not write into it).
        """
        cached = self.__dict__.get("_params")
        if cached is None:
            ct, st = self._ct_st
            cached = np.array(
                [
                    self.focal_length,
                    self.depth,
                    self.pixel_scale[0],
                    self.pixel_scale[1],
                    self.principal_point[0],
                    self.principal_point[1],
                    self.axis_point[0],
                    self.axis_point[1],
                    ct,
                    st,
                ],
                dtype=np.float64,
            )
            cached.flags.writeable = False
            object.__setattr__(self, "_params", cached)
        return cached

    def camera_frame(self, r: ArrayLike) -> Array:
        """(X_c, Y_c, Z_c) : (3,) m, the point r expressed in the camera frame."""
        ct, st = self._ct_st
        u = r[0] - self.axis_point[0]
        v = r[1] - self.axis_point[1]
        return np.array([ct * u, v, self.depth + st * u])

    def lens_distance(self, r: ArrayLike) -> float | Array:
        """Z_c - f : m, positive while the point is in front of the lens.

        ``r`` is one point (2,) (returns a float) or many, (2, ...) (returns an array of the
        trailing shape).
        """
        r = np.asarray(r, dtype=np.float64)
        if r.ndim == 1:
            return float(_k.project(self.params, r, np.empty(2)))
        R = r.reshape(2, -1)
        out = np.empty(R.shape[1])
        _k.lens_distances(self.params, R, out)
        return out.reshape(r.shape[1:])

    def project(self, r: ArrayLike) -> Array:
        """Image position x : (2,) px of the plane point r : (2,) m.

        Raises
        ------
        FeatureBehindCamera
            When ``Z_c - f <= 0``.
        """
        x = np.empty(2)
        den = _k.project(self.params, np.asarray(r, dtype=np.float64), x)
        if den <= 0.0:
            raise FeatureBehindCamera(f"point ({r[0]:.4g}, {r[1]:.4g}) m is behind the camera")
        return x

    def jacobian(self, r: ArrayLike) -> Array:
        """Image Jacobian J_I(r) = dx/dr : (2, 2) px/m."""
        JI = np.empty((2, 2))
        _k.image_jacobian(self.params, np.asarray(r, dtype=np.float64), JI)
        return JI

    def back_project(self, x: ArrayLike) -> Array:
        """The plane point r : (2,) m that images at x : (2,) px (inverse of ``project``)."""
        ct, st = self._ct_st
        f = self.focal_length
        bu, bv = self.pixel_scale
        a = (x[0] - self.principal_point[0]) / (bu * f)  # = ct u / den
        # ct u = a (depth - f + st u)  ->  u (ct - a st) = a (depth - f)
        u = a * (self.depth - f) / (ct - a * st)
        den = self.depth + st * u - f
        v = (x[1] - self.principal_point[1]) * den / (bv * f)
        return np.array([u + self.axis_point[0], v + self.axis_point[1]])

    def scale(self) -> Array:
        """f / (z - f) (beta_u, beta_v) : (2,) px/m, the untilted camera's constant gain."""
        k = self.focal_length / (self.depth - self.focal_length)
        return np.array([k * self.pixel_scale[0], k * self.pixel_scale[1]])
