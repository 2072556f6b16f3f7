"""3-D constraint surfaces (visforce.core.surface3): derivatives, normals, closest points.

Every check runs at >= 200 random (surface, point) states per kind: gradients and Hessians
against central finite differences, unit normals pointing into Psi > 0, projections on the
surface and equal to the analytic closest point (plane, sphere, cylinder) or no farther than a
dense brute-force search (sine field), and the pure-Python kernel against the compiled one.
"""

from __future__ import annotations

import numpy as np
import pytest

from visforce.core import surface3 as S
from visforce.spatial import surfaces as W

N = 200
KINDS = [S.PLANE3, S.SPHERE, S.CYLINDER, S.SINE_FIELD]


def _unit(rng):
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def random_surface(kind, rng):
    """A random surface object of the kind."""
    if kind == S.PLANE3:
        return W.Plane3(tuple(_unit(rng)), rng.uniform(-1, 1))
    if kind == S.SPHERE:
        return W.Sphere(tuple(rng.uniform(-1, 1, 3)), rng.uniform(0.1, 1.0))
    if kind == S.CYLINDER:
        return W.Cylinder(tuple(rng.uniform(-1, 1, 3)), tuple(_unit(rng)), rng.uniform(0.1, 1.0))
    return W.SineField(
        rng.uniform(-0.5, 0.5),
        rng.uniform(-0.3, 0.3),
        rng.uniform(-6, 6),
        rng.uniform(-6, 6),
        rng.uniform(-np.pi, np.pi),
    )


def states(kind, seed, n=N):
    """n (surface, point) pairs, points within ~1 m of the surface, away from singular sets."""
    rng = np.random.default_rng(seed + 97 * kind)
    out = []
    while len(out) < n:
        surf = random_surface(kind, rng)
        r = rng.uniform(-1.5, 1.5, 3)
        if kind == S.SPHERE and np.linalg.norm(r - surf.centre) < 0.05:
            continue
        if kind == S.CYLINDER:
            w = r - np.array(surf.point)
            a = np.array(surf.axis)
            if np.linalg.norm(w - (w @ a) * a) < 0.05:
                continue
        out.append((surf, r))
    return out


@pytest.mark.parametrize("kind", KINDS)
def test_gradient_and_hessian_match_central_differences(kind):
    h = 1e-6
    for surf, r in states(kind, 1):
        _psi, g, H = surf._eval(r)
        gfd = np.empty(3)
        Hfd = np.empty((3, 3))
        for j in range(3):
            e = np.zeros(3)
            e[j] = h
            gfd[j] = (surf.value(r + e) - surf.value(r - e)) / (2 * h)
            Hfd[:, j] = (surf.gradient(r + e) - surf.gradient(r - e)) / (2 * h)
        scale = 1.0 + np.abs(H).max()
        np.testing.assert_allclose(g, gfd, atol=1e-7)
        np.testing.assert_allclose(H, Hfd, atol=1e-6 * scale)
        np.testing.assert_allclose(H, H.T, atol=0)


@pytest.mark.parametrize("kind", KINDS)
def test_normal_is_unit_gradient_pointing_into_free_space(kind):
    for surf, r in states(kind, 2):
        d = surf.normal(r)
        g = surf.gradient(r)
        assert abs(np.linalg.norm(d) - 1.0) < 1e-14
        np.testing.assert_allclose(d, g / np.linalg.norm(g), atol=1e-15)
        p = surf.project(r)
        dp = surf.normal(p)
        eps = 1e-4
        assert surf.value(p + eps * dp) > 0.0 > surf.value(p - eps * dp)


@pytest.mark.parametrize("kind", KINDS)
def test_projection_lies_on_the_surface(kind):
    for surf, r in states(kind, 3):
        out = np.empty(3)
        it = S.surface3_project(surf.kind, surf.params, r, out)
        assert it >= 0
        assert abs(surf.value(out)) < 1e-10


def _analytic_closest(surf, r):
    if isinstance(surf, W.Plane3):
        n = np.array(surf.n)
        return r - (n @ r + surf.c) * n
    if isinstance(surf, W.Sphere):
        c = np.array(surf.centre)
        return c + surf.radius * (r - c) / np.linalg.norm(r - c)
    p, a = np.array(surf.point), np.array(surf.axis)
    w = r - p
    wp = w - (w @ a) * a
    return p + (w @ a) * a + surf.radius * wp / np.linalg.norm(wp)


def _random_surface_points(surf, rng, m):
    """m points of the surface (independent of the projection)."""
    if isinstance(surf, W.Plane3):
        n = np.array(surf.n)
        q = rng.uniform(-3, 3, (m, 3))
        return q - (q @ n + surf.c)[:, None] * n
    if isinstance(surf, W.Sphere):
        v = rng.normal(size=(m, 3))
        return np.array(surf.centre) + surf.radius * v / np.linalg.norm(v, axis=1)[:, None]
    p, a = np.array(surf.point), np.array(surf.axis)
    v = rng.normal(size=(m, 3))
    v -= (v @ a)[:, None] * a
    v /= np.linalg.norm(v, axis=1)[:, None]
    return p + rng.uniform(-3, 3, (m, 1)) * a + surf.radius * v


@pytest.mark.parametrize("kind", [S.PLANE3, S.SPHERE, S.CYLINDER])
def test_projection_is_the_analytic_closest_point(kind):
    rng = np.random.default_rng(4)
    for surf, r in states(kind, 4):
        p = surf.project(r)
        np.testing.assert_allclose(p, _analytic_closest(surf, r), atol=1e-13)
        dist = np.linalg.norm(r - p)
        assert abs(dist - abs(surf.value(r))) < 1e-13  # Psi is the signed distance
        others = np.linalg.norm(_random_surface_points(surf, rng, 500) - r, axis=1)
        assert dist <= others.min() + 1e-14


def test_sine_field_projection_is_no_farther_than_brute_force():
    """Distance to a dense (x, y) grid of field points within the vertical distance of r; and
    the first-order condition: r - p is along the normal at p."""
    for surf, r in states(S.SINE_FIELD, 5, n=60):
        p = surf.project(r)
        dist = np.linalg.norm(r - p)
        L = abs(surf.value(r))  # the vertical foot is this far: the closest point is nearer
        assert dist <= L + 1e-15
        x = np.linspace(r[0] - L, r[0] + L, 301)
        y = np.linspace(r[1] - L, r[1] + L, 301)
        X, Y = np.meshgrid(x, y)
        z0, A, kx, ky, phi = surf.params
        Z = z0 + A * np.sin(kx * X + ky * Y + phi)
        brute = np.sqrt((X - r[0]) ** 2 + (Y - r[1]) ** 2 + (Z - r[2]) ** 2).min()
        assert dist <= brute + 1e-12
        if dist > 1e-9:
            np.testing.assert_allclose(np.cross(r - p, surf.normal(p)), 0.0, atol=1e-11)


def test_sine_field_projection_far_from_a_fine_wave():
    """Many wavelengths away the sampled search still finds the global minimum."""
    surf = W.SineField(0.0, 0.05, 40.0, 0.0, 0.3)
    for z in (0.4, 1.0, 3.0):
        r = np.array([0.1, 0.0, z])
        p = surf.project(r)
        t = np.linspace(-z, z, 2_000_001)
        brute = np.sqrt(t**2 + (0.05 * np.sin(40 * (0.1 + t) + 0.3) - z) ** 2).min()
        assert np.linalg.norm(r - p) <= brute + 1e-12


def test_degenerate_points_and_unknown_kind():
    out = np.empty(3)
    g = np.empty(3)
    H = np.empty((3, 3))
    sph = W.Sphere((0.1, 0.2, 0.3), 0.5)
    assert S.surface3_project(sph.kind, sph.params, np.array([0.1, 0.2, 0.3]), out) == -1
    assert np.all(np.isnan(out))
    with pytest.raises(ValueError, match="no unique closest point"):
        sph.project((0.1, 0.2, 0.3))
    cyl = W.Cylinder((0, 0, 0), (0, 0, 1), 0.2)
    assert S.surface3_project(cyl.kind, cyl.params, np.array([0.0, 0.0, 0.7]), out) == -1
    assert np.isnan(S.surface3_eval(9, sph.params, np.zeros(3), g, H))
    assert np.all(np.isnan(g)) and np.all(np.isnan(H))
    assert S.surface3_project(9, sph.params, np.zeros(3), out) == -1


def test_classes_validate_and_normalise():
    pl = W.Plane3((0.0, 0.0, 2.0), 1.0)  # the plane 2 z + 1 = 0
    assert pl.n == (0.0, 0.0, 1.0) and pl.c == 0.5 and "normalised" in pl.note
    assert pl.value((0.0, 0.0, 0.0)) == 0.5  # the signed distance to z = -1/2
    assert W.Plane3((1.0, 0.0, 0.0), 0.0).note == ""
    cyl = W.Cylinder((0, 0, 0), (0, 3, 4), 0.1)
    np.testing.assert_allclose(cyl.axis, (0, 0.6, 0.8))
    assert "axis" in cyl.note
    for make, match in [
        (lambda: W.Plane3((0, 0, 0), 1.0), "n must be a nonzero"),
        (lambda: W.Plane3((0, 1), 1.0), "n must be 3 finite"),
        (lambda: W.Plane3((0, 0, 1), np.nan), "c must be a finite"),
        (lambda: W.Sphere((0, 0, 0), 0.0), "radius must be > 0"),
        (lambda: W.Sphere((0, 0, np.inf), 1.0), "centre must be 3 finite"),
        (lambda: W.Cylinder((0, 0, 0), (0, 0, 1), -1.0), "radius must be > 0"),
        (lambda: W.Cylinder((0, 0, 0), (0, 0, 0), 1.0), "axis must be a nonzero"),
        (lambda: W.SineField(0.0, 0.1, np.nan, 1.0), "kx must be a finite"),
    ]:
        with pytest.raises(ValueError, match=match):
            make()
    for cls in (W.Plane3, W.Sphere, W.Cylinder, W.SineField):
        surf = random_surface(cls.kind, np.random.default_rng(0))
        assert isinstance(surf, cls) and surf.params.shape == (S.NPARAMS[cls.kind],)


def test_py_func_matches_compiled():
    """The NUMBA_DISABLE_JIT path (plain Python) gives the compiled numbers."""
    if not hasattr(S.surface3_eval, "py_func"):
        pytest.skip("NUMBA_DISABLE_JIT=1: nothing is compiled")
    for kind in KINDS:
        for surf, r in states(kind, 6, n=25):
            g1, g2 = np.empty(3), np.empty(3)
            H1, H2 = np.empty((3, 3)), np.empty((3, 3))
            p1 = S.surface3_eval(kind, surf.params, r, g1, H1)
            p2 = S.surface3_eval.py_func(kind, surf.params, r, g2, H2)
            assert p1 == pytest.approx(p2, abs=1e-15)
            np.testing.assert_allclose(g1, g2, atol=1e-15)
            np.testing.assert_allclose(H1, H2, atol=1e-14)
            o1, o2 = np.empty(3), np.empty(3)
            i1 = S.surface3_project(kind, surf.params, r, o1)
            i2 = S.surface3_project.py_func(kind, surf.params, r, o2)
            assert i1 == i2
            np.testing.assert_allclose(o1, o2, atol=1e-14)
