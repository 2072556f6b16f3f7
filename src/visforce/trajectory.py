"""Desired trajectories: the image path x_d(t) and the contact force lambda_d(t).

Two image paths: :class:`LinearImagePath` (a straight line at constant speed) and
:class:`SurfaceImagePath` (the image of the true surface, followed at constant speed along one
image axis; every sample back-projects onto the surface to rounding). The vectorised surface
and camera geometry it uses is :mod:`visforce.path_geometry` (re-exported here).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from visforce.control.base import Reference
from visforce.path_geometry import projection_terms, surface_terms
from visforce.surface import Surface

Array = NDArray[np.float64]

__all__ = [
    "ForceProfile",
    "LinearImagePath",
    "SurfaceImagePath",
    "TaskReference",
    "projection_terms",
    "surface_terms",
]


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

    def state(self, t: float) -> tuple[Array, Array, Array]:
        """x_d, xd_d, xdd_d at time t : s, each (2,)."""
        return self.position(t), self.velocity_at(t), self.acceleration_at(t)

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
        x, v, a = self.path.state(t)
        return Reference(x, v, a, self.force(t))


class SurfaceImagePath:
    """The image of the true surface, followed at constant speed along one image axis.

    The path is driven along one image coordinate, ``x_d[i](t) = start[i] + rate t``; the other
    coordinate is that of the image of the surface point r that images on that line: r solves
    ``Psi(r) = 0`` and ``P_i(r) = x_d[i](t)`` (2-D Newton, started from the back-projection of
    the straight image line through ``start``). So every x_d back-projects onto the surface to
    rounding (< 1e-12 m), for any surface and camera pose. ``xd_d`` and ``xdd_d`` are exact:
    ``rdot`` and ``rddot`` follow from differentiating both equations once and twice
    (``J_f rdot = (0, rate)``, ``J_f rddot = -(rdot^T H_Psi rdot, rdot^T H_Pi rdot)``), then
    ``xd = J_I rdot`` and ``xdd = J_I rddot + (rdot^T H_Pk rdot)_k``.

    Which axis (the rule, for every surface kind):

    - along image **x** at ``velocity[0]`` px/s when ``velocity[0] != 0`` and the surface's image
      is a graph over image x at the start (not vertical there);
    - otherwise along image **y** at ``velocity[1]`` px/s: e.g. a plane ``r_x = const``
      (``gamma_s = 0``), whose image is a vertical line, where moving in image x is impossible;
    - the other component of ``velocity`` is not used (the surface decides it).

    With ``velocity = (0, 0)`` the path stays at ``start``. Along image y the solution follows the
    branch nearest the start's r_x (planes have one; a curve that is not a graph over image y may
    have several). Where the Newton solve fails (no surface point images on the line), the
    sample is NaN (the path check refuses such a task before the run).

    Parameters
    ----------
    camera : Camera, the true camera (the path is what it sees)
    surface : Surface, the true surface
    start : (2,) px, x_d(0) (its back-projection should lie on the surface)
    velocity : (2,) px/s, ``task.image_velocity``

    Raises
    ------
    ValueError
        When the surface's image can be followed along neither image axis at the start.
    """

    #: |sin| of the angle between the surface's normal and the image line's below which the line
    #: is taken as tangent to the surface's image (that axis cannot drive the path).
    TANGENT_TOL = 1e-6

    def __init__(
        self,
        camera: Any,
        surface: Surface,
        start: tuple[float, float],
        velocity: tuple[float, float],
    ) -> None:
        self.camera = camera
        self.surface = surface
        self.start = (float(start[0]), float(start[1]))
        vel = (float(velocity[0]), float(velocity[1]))
        r0 = np.asarray(camera.back_project(self.start), float)
        sx, sy = (self._transversal(r0, i) for i in (0, 1))
        if vel[0] != 0.0 and sx > self.TANGENT_TOL:
            axis = 0
        elif sy > self.TANGENT_TOL:
            axis = 1
        elif sx > self.TANGENT_TOL:
            axis = 0
        else:
            raise ValueError("the surface's image cannot be followed along image x or y here")
        self.axis = axis
        self.rate = vel[axis]
        self._last: tuple[float, tuple[Array, Array, Array]] | None = None

    @property
    def u_start(self) -> float:
        """x_d[axis](0) : px."""
        return self.start[self.axis]

    def _transversal(self, r: Array, i: int) -> float:
        """|sin| of the angle between grad Psi and grad P_i at r (0: the image line is tangent)."""
        _, gx, gy, *_ = surface_terms(self.surface, r[:1], r[1:])
        _, J, _ = projection_terms(self.camera, r[:1], r[1:])
        a = np.array([gx[0], gy[0]])
        b = J[i, :, 0]
        den = np.linalg.norm(a) * np.linalg.norm(b)
        return float(abs(a[0] * b[1] - a[1] * b[0]) / den) if den > 0 else 0.0

    def _image_line(self, rx: Array, ry: Array) -> tuple[Array, Array, Array]:
        """``P_i`` (px) and its gradient ``(dP_i/dr_x, dP_i/dr_y)`` (px/m) at many points, for
        the driving axis i only (the Newton iteration needs no more)."""
        cam = self.camera
        tl = math.radians(cam.tilt_deg)
        ct, st = math.cos(tl), math.sin(tl)
        f = cam.focal_length
        bu, bv = cam.pixel_scale
        E = cam.depth - f
        u = rx - cam.axis_point[0]
        v = ry - cam.axis_point[1]
        D = E + st * u
        if self.axis == 0:
            return bu * f * ct * u / D + cam.principal_point[0], bu * f * ct * E / D**2, 0.0 * u
        return bv * f * v / D + cam.principal_point[1], -bv * f * v * st / D**2, bv * f / D

    def _solve(self, w: Array) -> Array:
        """Surface points r : (2, N) m imaging at ``x_d[axis] = w`` (NaN where Newton fails).

        Each sample iterates until its own Newton step is below 1e-13 m (at most 30 steps), as
        the per-step :meth:`state` does.
        """
        i, j = self.axis, 1 - self.axis
        guess = np.empty((2, w.size))
        guess[i] = w
        guess[j] = self.start[j]
        with np.errstate(all="ignore"):
            r = np.array(self.camera.back_project(guess), dtype=float)
            active = np.arange(w.size)
            for _ in range(30):
                if active.size == 0:
                    break
                rx, ry = r[0, active], r[1, active]
                psi, gx, gy, *_ = surface_terms(self.surface, rx, ry)
                p, a21, a22 = self._image_line(rx, ry)
                f2 = p - w[active]
                det = gx * a22 - gy * a21
                dx = (psi * a22 - gy * f2) / det
                dy = (gx * f2 - a21 * psi) / det
                r[0, active] = rx - dx
                r[1, active] = ry - dy
                active = active[np.maximum(np.abs(dx), np.abs(dy)) > 1e-13]  # NaN drops out
            psi, gx, gy, *_ = surface_terms(self.surface, r[0], r[1])
            p, _, _ = self._image_line(r[0], r[1])
            ok = (np.abs(psi / np.hypot(gx, gy)) < 1e-10) & (np.abs(p - w) < 1e-6)
            ok &= (self.camera.lens_distance(r) > 0) & np.all(np.isfinite(r), axis=0)
        r[:, ~ok] = np.nan
        return r

    def samples(self, t: Array) -> tuple[Array, Array, Array]:
        """x_d, xd_d, xdd_d at many times t : (N,) s, each (N, 2) (px, px/s, px/s^2)."""
        t = np.atleast_1d(np.asarray(t, float))
        i = self.axis
        w = self.start[i] + self.rate * t
        r = self._solve(w)
        with np.errstate(all="ignore"):
            _, gx, gy, hxx, hxy, hyy = surface_terms(self.surface, r[0], r[1])
            P, J, H = projection_terms(self.camera, r[0], r[1])
            a21, a22 = J[i, 0], J[i, 1]
            det = gx * a22 - gy * a21
            # J_f rdot = (0, rate)
            rdx = -gy * self.rate / det
            rdy = gx * self.rate / det

            def quad(h0: Array, h1: Array, h2: Array) -> Array:
                return h0 * rdx**2 + 2.0 * h1 * rdx * rdy + h2 * rdy**2

            b1 = -quad(hxx, hxy, hyy)
            b2 = -quad(H[i, 0], H[i, 1], H[i, 2])
            rddx = (b1 * a22 - gy * b2) / det
            rddy = (gx * b2 - a21 * b1) / det
            xd = np.array([J[k, 0] * rdx + J[k, 1] * rdy for k in (0, 1)])
            xdd = np.array(
                [J[k, 0] * rddx + J[k, 1] * rddy + quad(H[k, 0], H[k, 1], H[k, 2]) for k in (0, 1)]
            )
        x = P.T.copy()
        x[:, i] = np.where(np.isfinite(x[:, 1 - i]), w, np.nan)
        xd = xd.T
        xdd = xdd.T
        if self.rate == 0.0:  # a path at rest: no motion, not 0/0 where the line is tangent
            xd = np.where(np.isfinite(x), 0.0, np.nan)
            xdd = xd.copy()
        xd[:, i] = np.where(np.isfinite(x[:, i]), self.rate, np.nan)
        xdd[:, i] = np.where(np.isfinite(x[:, i]), 0.0, np.nan)
        return x, xd, xdd

    def state(self, t: float) -> tuple[Array, Array, Array]:
        """x_d, xd_d, xdd_d at time t : s, each (2,) (one Newton solve, kept for the same t)."""
        if self._last is not None and self._last[0] == t:
            x, v, a = self._last[1]
        else:
            x, v, a = (np.array(s) for s in self._state_scalar(float(t)))
            self._last = (t, (x, v, a))
        return x.copy(), v.copy(), a.copy()

    def _state_scalar(self, t: float) -> tuple[tuple[float, float], ...]:
        """:meth:`samples` for one time in plain floats (the readable loop's per-step call; the
        same equations, ~10x faster than numpy on one element; a test holds them together)."""
        cam, i = self.camera, self.axis
        j = 1 - i
        tl = math.radians(cam.tilt_deg)
        ct, st = math.cos(tl), math.sin(tl)
        f = cam.focal_length
        bu, bv = cam.pixel_scale
        E = cam.depth - f
        px, py = cam.axis_point
        u0, v0 = cam.principal_point
        nan3 = ((math.nan,) * 2,) * 3

        def proj(rx: float, ry: float) -> tuple[float, ...]:
            u, v = rx - px, ry - py
            D = E + st * u
            return (
                bu * f * ct * u / D + u0, bv * f * v / D + v0,  # P
                bu * f * ct * E / D**2, 0.0, -bv * f * v * st / D**2, bv * f / D,  # J
                -2.0 * bu * f * ct * E * st / D**3, 0.0, 0.0,  # H_0
                2.0 * bv * f * v * st**2 / D**3, -bv * f * st / D**2, 0.0,  # H_1
            )  # fmt: skip

        w = self.start[i] + self.rate * t
        guess = [0.0, 0.0]
        guess[i], guess[j] = w, self.start[j]
        try:
            rx, ry = (float(c) for c in cam.back_project(guess))
            for _ in range(30):
                psi, gx, gy, *_ = self.surface.terms(rx, ry)
                p = proj(rx, ry)
                f2 = p[i] - w
                a21, a22 = p[2 + 2 * i], p[3 + 2 * i]
                det = gx * a22 - gy * a21
                dx = (psi * a22 - gy * f2) / det
                dy = (gx * f2 - a21 * psi) / det
                rx, ry = rx - dx, ry - dy
                if not max(abs(dx), abs(dy)) > 1e-13:
                    break
            psi, gx, gy, hxx, hxy, hyy = self.surface.terms(rx, ry)
            p = proj(rx, ry)
        except (ArithmeticError, ValueError):
            return nan3
        ok = abs(psi / math.hypot(gx, gy)) < 1e-10 and abs(p[i] - w) < 1e-6
        if not (ok and cam.lens_distance((rx, ry)) > 0 and math.isfinite(rx + ry)):
            return nan3
        Jm = ((p[2], p[3]), (p[4], p[5]))
        Hm = ((p[6], p[7], p[8]), (p[9], p[10], p[11]))
        a21, a22 = Jm[i]
        det = gx * a22 - gy * a21
        rdx, rdy = -gy * self.rate / det, gx * self.rate / det

        def quad(h: tuple[float, float, float]) -> float:
            return h[0] * rdx**2 + 2.0 * h[1] * rdx * rdy + h[2] * rdy**2

        b1 = -(hxx * rdx**2 + 2.0 * hxy * rdx * rdy + hyy * rdy**2)
        b2 = -quad(Hm[i])
        rddx = (b1 * a22 - gy * b2) / det
        rddy = (gx * b2 - a21 * b1) / det
        x = [p[0], p[1]]
        xd = [Jm[k][0] * rdx + Jm[k][1] * rdy for k in (0, 1)]
        xdd = [Jm[k][0] * rddx + Jm[k][1] * rddy + quad(Hm[k]) for k in (0, 1)]
        if self.rate == 0.0:
            xd, xdd = [0.0, 0.0], [0.0, 0.0]
        x[i], xd[i], xdd[i] = w, self.rate, 0.0
        return (x[0], x[1]), (xd[0], xd[1]), (xdd[0], xdd[1])

    def position(self, t: float) -> Array:
        """x_d(t) : (2,) px."""
        return self.state(t)[0]

    def velocity_at(self, t: float) -> Array:
        """xd_d(t) : (2,) px/s."""
        return self.state(t)[1]

    def acceleration_at(self, t: float) -> Array:
        """xdd_d(t) : (2,) px/s^2."""
        return self.state(t)[2]
