"""The 3-D constraint surfaces as validated objects: thin wrappers over the compiled kernels of
:mod:`visforce.core.surface3` (which documents the kinds, their parameters and sign conventions).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from visforce.core.surface3 import (
    CYLINDER,
    PLANE3,
    SINE_FIELD,
    SPHERE,
    surface3_eval,
    surface3_normal,
    surface3_project,
)

Array = NDArray[np.float64]


def _vec3(name: str, v: ArrayLike) -> Array:
    a = np.asarray(v, dtype=np.float64)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be 3 finite numbers (m), got {v!r}")
    return a


def _finite(name: str, v: float) -> float:
    x = float(v)
    if not math.isfinite(x):
        raise ValueError(f"{name} must be a finite number, got {v!r}")
    return x


def _radius(v: float) -> float:
    R = _finite("radius", v)
    if not R > 0.0:
        raise ValueError(f"radius must be > 0 m, got {v!r}")
    return R


def _set(obj, **kw) -> None:
    """Set the fields of a frozen dataclass (its validated, converted values)."""
    for k, v in kw.items():
        object.__setattr__(obj, k, v)


def _unit(name: str, v: ArrayLike) -> tuple[Array, float, str]:
    """(v / |v|, |v|, a note when it was not unit)."""
    a = _vec3(name, v)
    nrm = float(np.linalg.norm(a))
    if not nrm > 1e-12:
        raise ValueError(f"{name} must be a nonzero vector (|{name}| > 1e-12), got {v!r}")
    note = ""
    if abs(nrm - 1.0) > 1e-12:
        note = f"{name} {a.tolist()} normalised (|{name}| was {nrm:.6g})"
    return a / nrm, nrm, note


class _Surface3:
    """The kernel-backed interface shared by the 3-D surfaces (free space: Psi > 0)."""

    kind: ClassVar[int]

    @property
    def params(self) -> Array:
        """(NPARAMS[kind],) float64: the kind's parameters for the kernels (do not write)."""
        return self._par  # type: ignore[attr-defined]

    def _eval(self, r: ArrayLike) -> tuple[float, Array, Array]:
        g = np.empty(3)
        H = np.empty((3, 3))
        psi = surface3_eval(self.kind, self.params, np.asarray(r, dtype=np.float64), g, H)
        return float(psi), g, H

    def value(self, r: ArrayLike) -> float:
        """Psi(r), m (signed distance for plane, sphere, cylinder; height for the field)."""
        return self._eval(r)[0]

    def gradient(self, r: ArrayLike) -> Array:
        """grad Psi(r) : (3,)."""
        return self._eval(r)[1]

    def hessian(self, r: ArrayLike) -> Array:
        """Hessian of Psi at r : (3, 3), 1/m."""
        return self._eval(r)[2]

    def normal(self, r: ArrayLike) -> Array:
        """Unit normal into free space at r : (3,)."""
        d = np.empty(3)
        surface3_normal(self.kind, self.params, np.asarray(r, dtype=np.float64), d)
        return d

    def project(self, r: ArrayLike) -> Array:
        """The closest surface point to r : (3,) m (see :func:`surface3_project`).

        Raises
        ------
        ValueError
            Where it is undefined (the sphere's centre, the cylinder's axis).
        """
        out = np.empty(3)
        if surface3_project(self.kind, self.params, np.asarray(r, dtype=np.float64), out) < 0:
            raise ValueError(f"{type(self).__name__}: no unique closest point to r = {r!r}")
        return out


@dataclass(frozen=True)
class Plane3(_Surface3):
    """The plane ``Psi = n.r + c`` (free space on the side n points to).

    Parameters
    ----------
    n : (3,)
        Normal; a non-unit n is normalised (c with it, so the plane is the same set and Psi is
        the signed distance, m) and :attr:`note` says so.
    c : float, m
    """

    kind: ClassVar[int] = PLANE3
    n: tuple[float, float, float]
    c: float
    note: str = field(default="", init=False, compare=False)

    def __post_init__(self) -> None:
        u, nrm, note = _unit("n", self.n)
        c = _finite("c", self.c) / nrm
        _set(self, n=tuple(u.tolist()), c=c, note=note, _par=np.array([*u, c]))


@dataclass(frozen=True)
class Sphere(_Surface3):
    """The sphere ``Psi = |r - centre| - radius`` (the outside is free space).

    Parameters
    ----------
    centre : (3,) m
    radius : float, m, > 0
    """

    kind: ClassVar[int] = SPHERE
    centre: tuple[float, float, float]
    radius: float

    def __post_init__(self) -> None:
        c = _vec3("centre", self.centre)
        R = _radius(self.radius)
        _set(self, centre=tuple(c.tolist()), radius=R, _par=np.array([*c, R]))


@dataclass(frozen=True)
class Cylinder(_Surface3):
    """The infinite circular cylinder ``Psi = dist(r, axis line) - radius`` (outside is free).

    Parameters
    ----------
    point : (3,) m
        A point of the axis.
    axis : (3,)
        Axis direction; a non-unit axis is normalised and :attr:`note` says so.
    radius : float, m, > 0
    """

    kind: ClassVar[int] = CYLINDER
    point: tuple[float, float, float]
    axis: tuple[float, float, float]
    radius: float
    note: str = field(default="", init=False, compare=False)

    def __post_init__(self) -> None:
        p = _vec3("point", self.point)
        a, _nrm, note = _unit("axis", self.axis)
        R = _radius(self.radius)
        _set(self, point=tuple(p.tolist()), axis=tuple(a.tolist()), radius=R, note=note)
        _set(self, _par=np.array([*p, *a, R]))


@dataclass(frozen=True)
class SineField(_Surface3):
    """The height field ``Psi = z - (z0 + A sin(kx x + ky y + phi))`` (above it is free space).

    Parameters
    ----------
    z0 : float, m
    amplitude : float, m (any sign; 0 is the plane z = z0)
    kx, ky : float, rad/m
    phase : float, rad
    """

    kind: ClassVar[int] = SINE_FIELD
    z0: float
    amplitude: float
    kx: float
    ky: float
    phase: float = 0.0

    def __post_init__(self) -> None:
        names = ("z0", "amplitude", "kx", "ky", "phase")
        vals = {nm: _finite(nm, getattr(self, nm)) for nm in names}
        _set(self, **vals, _par=np.array(list(vals.values())))
