"""Pinhole and affine cameras in 3-D (SPEC section 8, "Image Jacobian in 3-D").

Pinhole (the plant's cameras; OpenCV convention: camera z along the optical axis, x right,
y down, no distortion). A camera is a parameter array ``cam`` of 16 float64::

    cam = [fx, fy, cx, cy, R_00, R_01, R_02, R_10, R_11, R_12, R_20, R_21, R_22, t_0, t_1, t_2]

(px, px, px, px, -, ..., m, m, m), R the world->camera rotation (row-major) and t the
translation: a world point r (m) has camera coordinates ``r_c = R r + t`` (``t = -R c`` for the
camera centre c) and images at::

    u = fx X_c / Z_c + cx,   v = fy Y_c / Z_c + cy   (px),

the same as ``cv2.projectPoints(r, cv2.Rodrigues(R)[0], t, K, 0)``.

Affine (the controller's structural belief): ``aff`` is 8 float64, ``[A_00, A_01, A_02, A_10,
A_11, A_12, b_0, b_1]`` (A px/m row-major, b px), and ``x = A r + b``.
:func:`affine_from_pinhole` linearises a pinhole at a point.

:class:`PinholeCamera` and :class:`AffineCamera` at the end are thin validated wrappers.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from visforce.core.jit import jit, jit_inline

#: the length of a pinhole's parameter array
PINHOLE_NPARAMS = 16
#: the length of an affine camera's parameter array
AFFINE_NPARAMS = 8


@jit_inline
def _cam_coords(cam, r):
    """(X_c, Y_c, Z_c) of the world point r, m."""
    X = cam[4] * r[0] + cam[5] * r[1] + cam[6] * r[2] + cam[13]
    Y = cam[7] * r[0] + cam[8] * r[1] + cam[9] * r[2] + cam[14]
    Z = cam[10] * r[0] + cam[11] * r[1] + cam[12] * r[2] + cam[15]
    return X, Y, Z


@jit
def pinhole_project(cam, r, x):
    """Image position of the world point r.

    Parameters
    ----------
    cam : (16,) float64
        Pinhole parameters (see the module docstring).
    r : (3,) m
    x : (2,) px out
        Image position (inf/NaN when Z_c = 0; mirrored when Z_c < 0).

    Returns
    -------
    float
        Z_c, m: the depth along the optical axis (``<= 0``: at or behind the camera).
    """
    X, Y, Z = _cam_coords(cam, r)
    x[0] = cam[0] * X / Z + cam[2]
    x[1] = cam[1] * Y / Z + cam[3]
    return Z


@jit
def pinhole_jacobian(cam, r, J):
    """Image Jacobian ``J = dx/dr`` of the pinhole at r.

    ``J_0 = fx (Z_c R_0 - X_c R_2) / Z_c^2``, ``J_1 = fy (Z_c R_1 - Y_c R_2) / Z_c^2`` with R_i
    the rows of R.

    Parameters
    ----------
    cam : (16,) float64
    r : (3,) m
    J : (2, 3) px/m out

    Returns
    -------
    float
        Z_c, m.
    """
    X, Y, Z = _cam_coords(cam, r)
    a = cam[0] / (Z * Z)
    b = cam[1] / (Z * Z)
    for j in range(3):
        J[0, j] = a * (Z * cam[4 + j] - X * cam[10 + j])
        J[1, j] = b * (Z * cam[7 + j] - Y * cam[10 + j])
    return Z


@jit
def affine_project(aff, r, x):
    """Image position ``x = A r + b`` of the world point r.

    Parameters
    ----------
    aff : (8,) float64
        ``[A (2x3, row-major) px/m, b (2) px]``.
    r : (3,) m
    x : (2,) px out
    """
    for i in range(2):
        x[i] = aff[3 * i] * r[0] + aff[3 * i + 1] * r[1] + aff[3 * i + 2] * r[2] + aff[6 + i]


@jit
def affine_from_pinhole(cam, r0, aff):
    """The affine camera tangent to the pinhole at r0: ``A = J(r0)``, ``b = x(r0) - A r0``.

    Parameters
    ----------
    cam : (16,) float64
    r0 : (3,) m
        The linearisation point.
    aff : (8,) float64 out

    Returns
    -------
    float
        Z_c of r0, m (``<= 0``: r0 is behind the camera and the linearisation meaningless).
    """
    X, Y, Z = _cam_coords(cam, r0)
    a = cam[0] / (Z * Z)
    b = cam[1] / (Z * Z)
    for j in range(3):
        aff[j] = a * (Z * cam[4 + j] - X * cam[10 + j])
        aff[3 + j] = b * (Z * cam[7 + j] - Y * cam[10 + j])
    u = cam[0] * X / Z + cam[2]
    v = cam[1] * Y / Z + cam[3]
    aff[6] = u - (aff[0] * r0[0] + aff[1] * r0[1] + aff[2] * r0[2])
    aff[7] = v - (aff[3] * r0[0] + aff[4] * r0[1] + aff[5] * r0[2])
    return Z


# ---------------------------------------------------------------- Python wrappers

Array = NDArray[np.float64]


def _vec(name: str, v: ArrayLike, n: int) -> Array:
    a = np.asarray(v, dtype=np.float64)
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be {n} finite numbers, got {v!r}")
    return a


def _image_size(image_size) -> tuple[int, int] | None:
    if image_size is None:
        return None
    try:
        w, h = (int(s) for s in image_size)
        ok = all(float(s) == int(s) for s in image_size) and w > 0 and h > 0
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ValueError(
            f"image_size must be (width, height), two integers > 0 px, got {image_size!r}"
        )
    return w, h


def _points(r: ArrayLike) -> tuple[Array, bool]:
    """(points as (N, 3), whether the input was a single point)."""
    a = np.asarray(r, dtype=np.float64)
    if a.shape == (3,):
        return a[None, :], True
    if a.ndim == 2 and a.shape[1] == 3:
        return a, False
    raise ValueError(f"r must be a point (3,) or points (N, 3), m; got shape {a.shape}")


class _Camera3:
    """Shared image-bounds logic."""

    image_size: tuple[int, int] | None

    def _in_bounds(self, x: Array) -> NDArray[np.bool_]:
        if self.image_size is None:
            raise ValueError(f"{type(self).__name__} has no image_size: in_image is undefined")
        w, h = self.image_size
        u, v = x[..., 0], x[..., 1]
        # OpenCV pixel coordinates: pixel i covers [i - 1/2, i + 1/2]
        return (u >= -0.5) & (u <= w - 0.5) & (v >= -0.5) & (v <= h - 0.5)


class PinholeCamera(_Camera3):
    """A pinhole camera with a pose (OpenCV convention, no distortion).

    Parameters
    ----------
    fx, fy : float, px, > 0
        Focal lengths in pixels.
    cx, cy : float, px
        Principal point.
    image_size : (width, height), px, or None
        Needed only by :meth:`in_image`.
    position : (3,) m
        The camera centre in the world frame.
    look_at : (3,) m, optional
        A world point on the optical axis (in front of the camera).
    up : (3,), default (0, 0, 1)
        The world direction that appears upwards in the image (image y is down); it must not
        be parallel to the view direction.
    rotation : (3, 3), optional
        Instead of look_at/up: the world->camera rotation R (proper orthonormal, 1e-9).

    Raises
    ------
    ValueError
        fx or fy <= 0, a bad image_size, look_at equal to position, up parallel to the view
        direction, a rotation that is not a rotation, neither or both of look_at and rotation.
    """

    def __init__(
        self,
        fx: float,
        fy: float,
        cx: float,
        cy: float,
        image_size,
        position: ArrayLike,
        look_at: ArrayLike | None = None,
        up: ArrayLike = (0.0, 0.0, 1.0),
        rotation: ArrayLike | None = None,
    ) -> None:
        for nm, val in (("fx", fx), ("fy", fy)):
            if not (math.isfinite(float(val)) and float(val) > 0.0):
                raise ValueError(f"{nm} must be a finite focal length > 0 px, got {val!r}")
        for nm, val in (("cx", cx), ("cy", cy)):
            if not math.isfinite(float(val)):
                raise ValueError(
                    f"{nm} must be a finite principal-point coordinate (px), got {val!r}"
                )
        self.fx, self.fy, self.cx, self.cy = float(fx), float(fy), float(cx), float(cy)
        self.image_size = _image_size(image_size)
        c = _vec("position", position, 3)
        if (look_at is None) == (rotation is None):
            raise ValueError("give exactly one of look_at (with up) and rotation")
        if rotation is not None:
            R = np.asarray(rotation, dtype=np.float64)
            if R.shape != (3, 3) or not np.all(np.isfinite(R)):
                raise ValueError(f"rotation must be a finite (3, 3) matrix, got shape {R.shape}")
            if np.abs(R @ R.T - np.eye(3)).max() > 1e-9 or np.linalg.det(R) < 0.0:
                raise ValueError("rotation must be proper orthonormal (R R^T = I to 1e-9, det +1)")
        else:
            zc = _vec("look_at", look_at, 3) - c
            dist = float(np.linalg.norm(zc))
            if not dist > 1e-12:
                raise ValueError(
                    "look_at must differ from position (|look_at - position| > 1e-12 m)"
                )
            zc /= dist
            u = _vec("up", up, 3)
            un = float(np.linalg.norm(u))
            if not un > 0.0:
                raise ValueError("up must be a nonzero vector")
            xc = np.cross(zc, u / un)
            sn = float(np.linalg.norm(xc))
            if not sn > 1e-9:
                raise ValueError(
                    "up must not be parallel to the view direction look_at - position "
                    f"(sin of the angle {sn:.3g} <= 1e-9)"
                )
            xc /= sn
            R = np.vstack([xc, np.cross(zc, xc), zc])
        self.R = R.copy()
        self.position = c
        self.t = -R @ c
        self.params = np.concatenate([[self.fx, self.fy, self.cx, self.cy], R.ravel(), self.t])

    @classmethod
    def from_extrinsics(cls, fx, fy, cx, cy, image_size, R: ArrayLike, t: ArrayLike):
        """The camera of OpenCV's extrinsics ``r_c = R r + t`` (R (3, 3), t (3,) m)."""
        R = np.asarray(R, dtype=np.float64)
        t = _vec("t", t, 3)
        cam = cls(fx, fy, cx, cy, image_size, position=-R.T @ t, rotation=R)
        cam.t = t.copy()  # exactly the given t (not -R (-R^T t), which rounds)
        cam.params[13:] = t
        return cam

    @property
    def K(self) -> Array:
        """(3, 3) the intrinsic matrix, px."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def _project(self, r: ArrayLike) -> tuple[Array, Array, bool]:
        P, single = _points(r)
        X = np.empty((P.shape[0], 2))
        Z = np.empty(P.shape[0])
        for k in range(P.shape[0]):
            Z[k] = pinhole_project(self.params, P[k], X[k])
        return X, Z, single

    def project(self, r: ArrayLike) -> Array:
        """Image positions, px: (2,) for a point (3,), (N, 2) for points (N, 3) (mirrored
        behind the camera: check :meth:`depth` or :meth:`in_image`)."""
        X, _Z, single = self._project(r)
        return X[0] if single else X

    def depth(self, r: ArrayLike):
        """Z_c, m: a float for a point, (N,) for points (``<= 0``: behind the camera)."""
        _X, Z, single = self._project(r)
        return float(Z[0]) if single else Z

    def jacobian(self, r: ArrayLike) -> Array:
        """Image Jacobian dx/dr at the point r (3,): (2, 3), px/m."""
        J = np.empty((2, 3))
        pinhole_jacobian(self.params, _vec("r", r, 3), J)
        return J

    def in_image(self, r: ArrayLike):
        """Whether r is in front of the camera (Z_c > 0) and images inside the image."""
        X, Z, single = self._project(r)
        ok = (Z > 0.0) & self._in_bounds(X)
        return bool(ok[0]) if single else ok

    def affine_at(self, r0: ArrayLike) -> AffineCamera:
        """The affine camera tangent to this one at r0 (see :func:`affine_from_pinhole`)."""
        return AffineCamera.from_pinhole(self, r0)


class AffineCamera(_Camera3):
    """The affine camera ``x = A r + b``.

    Parameters
    ----------
    A : (2, 3) px/m
    b : (2,) px
    image_size : (width, height) px, optional
        Needed only by :meth:`in_image`.
    """

    def __init__(self, A: ArrayLike, b: ArrayLike, image_size=None) -> None:
        A = np.asarray(A, dtype=np.float64)
        if A.shape != (2, 3) or not np.all(np.isfinite(A)):
            raise ValueError(f"A must be a finite (2, 3) matrix (px/m), got shape {A.shape}")
        self.A = A.copy()
        self.b = _vec("b", b, 2)
        self.image_size = _image_size(image_size)
        self.params = np.concatenate([self.A.ravel(), self.b])

    @classmethod
    def from_pinhole(cls, cam: PinholeCamera, r0: ArrayLike) -> AffineCamera:
        """The linearisation of ``cam`` at r0 (3,) m; r0 must be in front of the camera."""
        aff = np.empty(AFFINE_NPARAMS)
        Z = affine_from_pinhole(cam.params, _vec("r0", r0, 3), aff)
        if not Z > 0.0:
            raise ValueError(f"r0 must be in front of the camera (Z_c > 0), got Z_c = {Z:.6g} m")
        return cls(aff[:6].reshape(2, 3), aff[6:], cam.image_size)

    def project(self, r: ArrayLike) -> Array:
        """Image positions, px: (2,) for a point (3,), (N, 2) for points (N, 3)."""
        P, single = _points(r)
        X = P @ self.A.T + self.b
        return X[0] if single else X

    def jacobian(self, r: ArrayLike | None = None) -> Array:
        """dx/dr = A : (2, 3), px/m (the same everywhere)."""
        return self.A.copy()

    def in_image(self, r: ArrayLike):
        """Whether r images inside the image (an affine camera sees both half-spaces)."""
        P, single = _points(r)
        ok = self._in_bounds(P @ self.A.T + self.b)
        return bool(ok[0]) if single else ok
