"""The thin-lens camera (visforce.camera) and the constraint surfaces (visforce.surface).

Projections are checked against points worked out by hand from SPEC section 2's formulas,
derivatives against finite differences, and the surfaces' sign convention (free space Psi > 0,
the normal pointing into it) against the geometry of the paper's two scenarios.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from visforce.camera import Camera, FeatureBehindCamera
from visforce.surface import PlaneSurface, SineSurface

TILT = 15.0
A, B = 3.1337, -1.4292


def hand_project(r, *, f, z, beta, tilt_deg, axis, pp) -> np.ndarray:
    """SPEC section 2 written out: X_c = cos t u, Y_c = v, Z_c = z + sin t u; thin lens."""
    t = math.radians(tilt_deg)
    u, v = r[0] - axis[0], r[1] - axis[1]
    Xc, Yc, Zc = math.cos(t) * u, v, z + math.sin(t) * u
    return np.array([beta * f * Xc / (Zc - f) + pp[0], beta * f * Yc / (Zc - f) + pp[1]])


def tilted_camera() -> tuple[Camera, tuple[float, float]]:
    """The IV-B camera: principal point chosen so that (0.52, 0.19899) images at (520, 199).

    By hand: at r0, u = 0 and v = 0.19899 - 0.2 = -0.00101, so X_c = 0, Y_c = -0.00101 and
    Z_c = 0.55; hence u0 = 520 and v0 = 199 - 10000 * 0.05 * (-0.00101) / 0.5 = 200.01.
    """
    pp = (520.0, 199.0 + 10000.0 * 0.05 * 0.00101 / 0.5)
    assert pp[1] == pytest.approx(200.01, abs=1e-12)
    cam = Camera(tilt_deg=TILT, axis_point=(0.52, 0.2), principal_point=pp)
    return cam, pp


def central_jacobian(f, r: np.ndarray, h: float) -> np.ndarray:
    cols = []
    for c in range(2):
        e = np.zeros(2)
        e[c] = h
        cols.append((np.asarray(f(r + e)) - np.asarray(f(r - e))) / (2 * h))
    return np.stack(cols, axis=-1)


# ----------------------------------------------------------------------------- camera
def test_default_camera_hand_point() -> None:
    cam = Camera()
    # f/(z-f) beta = 0.05/0.5 * 10000 = 1000 px/m; the products are exact in binary up to
    # one rounding, so 1e-9 px is "exactly" for a 520 px coordinate
    np.testing.assert_allclose(cam.project([0.52, 0.199]), [520.0, 199.0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(cam.scale(), [1000.0, 1000.0], rtol=1e-14)
    np.testing.assert_allclose(cam.project([0.0, 0.0]), [0.0, 0.0], atol=0)


def test_tilted_camera_hand_points() -> None:
    cam, pp = tilted_camera()
    np.testing.assert_allclose(cam.project([0.52, 0.19899]), [520.0, 199.0], rtol=0, atol=1e-9)
    kw = dict(f=0.05, z=0.55, beta=10000.0, tilt_deg=TILT, axis=(0.52, 0.2), pp=pp)
    for r in ([0.6, 0.25], [0.3, -0.1], [0.52, 0.4], [0.8, 0.0]):
        # the same formula evaluated in a different order: rounding of ~1e3 px numbers
        np.testing.assert_allclose(cam.project(r), hand_project(r, **kw), rtol=0, atol=1e-9)
    # physics of the tilt: a point farther from the lens (u > 0, Z_c larger) images with a
    # smaller magnification than the mirrored point nearer to it
    far = cam.project([0.52 + 0.1, 0.3]) - np.array(pp)
    near = cam.project([0.52 - 0.1, 0.3]) - np.array(pp)
    assert abs(far[1]) < abs(near[1]) and abs(far[0]) < abs(near[0])


def test_camera_frame_and_lens_distance() -> None:
    cam, _ = tilted_camera()
    t = math.radians(TILT)
    r = np.array([0.7, 0.1])
    u, v = 0.7 - 0.52, 0.1 - 0.2
    np.testing.assert_allclose(
        cam.camera_frame(r), [math.cos(t) * u, v, 0.55 + math.sin(t) * u], rtol=0, atol=1e-15
    )
    assert cam.lens_distance(r) == pytest.approx(0.55 + math.sin(t) * u - 0.05, abs=1e-15)


@pytest.mark.parametrize("tilted", [False, True], ids=["untilted", "tilted"])
def test_camera_jacobian_matches_finite_differences(tilted: bool) -> None:
    cam = tilted_camera()[0] if tilted else Camera()
    rng = np.random.default_rng(101)
    h = 1e-6
    for _ in range(100):
        r = rng.uniform([-0.8, -0.8], [0.8, 0.8])
        fd = central_jacobian(cam.project, r, h)
        # |x| ~ 1e3 px: rounding eps |x| / h ~ 2e-7 px/m, truncation ~1e-8; J ~ 1e3 px/m
        np.testing.assert_allclose(cam.jacobian(r), fd, rtol=0, atol=1e-5)


@pytest.mark.parametrize("tilted", [False, True], ids=["untilted", "tilted"])
@given(x=st.floats(-0.8, 0.8), y=st.floats(-0.8, 0.8))
@settings(max_examples=50, deadline=None)
def test_back_project_inverts_project(tilted: bool, x: float, y: float) -> None:
    cam = tilted_camera()[0] if tilted else Camera()
    r = np.array([x, y])
    # the inverse divides by (ct - a st) ~ 1: it loses at most a few ulps of 1 m
    np.testing.assert_allclose(cam.back_project(cam.project(r)), r, rtol=0, atol=1e-12)


def test_feature_behind_camera() -> None:
    cam, _ = tilted_camera()
    # Z_c - f = 0.5 + sin(15 deg) u <= 0 for u <= -1.93: r_x = 0.52 - 2.5 is behind the lens
    assert cam.lens_distance([0.52 - 2.5, 0.2]) < 0
    with pytest.raises(FeatureBehindCamera):
        cam.project([0.52 - 2.5, 0.2])
    # Z_c = f exactly (a camera at the focal distance from the plane) is already imageless
    with pytest.raises(FeatureBehindCamera):
        Camera(depth=0.05).project([0.1, 0.1])
    assert issubclass(FeatureBehindCamera, ValueError)
    cam.project([0.52 - 1.5, 0.2])  # in front: no error


# ----------------------------------------------------------------------------- surfaces
SURFACES = {
    "plane": PlaneSurface(),
    "tilted_plane": PlaneSurface(gamma_s=0.3, c=-0.5),
    "sine": SineSurface(a=A, b=B),
}


@pytest.fixture(params=sorted(SURFACES))
def surface(request):
    return SURFACES[request.param]


def test_surface_gradient_and_hessian_match_finite_differences(surface) -> None:
    rng = np.random.default_rng(102)
    for _ in range(100):
        r = rng.uniform([-0.8, -0.8], [0.8, 0.8])
        h = 1e-6
        # |Psi| ~ 1: rounding eps / h ~ 2e-10, truncation h^2 a^3 / 6 ~ 5e-12
        g_fd = central_jacobian(surface.value, r, h)
        np.testing.assert_allclose(surface.gradient(r), g_fd, rtol=0, atol=1e-8)
        # Hessian by second differences of the value itself, h2 = 1e-4:
        # rounding eps / h2^2 ~ 2e-8, truncation h2^2 a^4 / 12 ~ 1e-7 (|H| up to a^2 ~ 10)
        h2 = 1e-4
        H = np.zeros((2, 2))
        E = np.eye(2) * h2
        for i in range(2):
            for j in range(2):
                H[i, j] = (
                    surface.value(r + E[i] + E[j])
                    - surface.value(r + E[i] - E[j])
                    - surface.value(r - E[i] + E[j])
                    + surface.value(r - E[i] - E[j])
                ) / (4 * h2 * h2)
        np.testing.assert_allclose(surface.hessian(r), H, rtol=0, atol=1e-5)


def test_surface_normal_is_unit_and_terms_agree(surface) -> None:
    rng = np.random.default_rng(103)
    for _ in range(100):
        r = rng.uniform([-0.8, -0.8], [0.8, 0.8])
        d = surface.normal(r)
        g = surface.gradient(r)
        assert np.linalg.norm(d) == pytest.approx(1.0, abs=1e-15)
        np.testing.assert_allclose(d * np.linalg.norm(g), g, rtol=1e-15, atol=1e-15)
        H = surface.hessian(r)
        expected = (surface.value(r), g[0], g[1], H[0, 0], H[0, 1], H[1, 1])
        # the fast path must be the same numbers (same formulas: rounding only)
        np.testing.assert_allclose(surface.terms(r[0], r[1]), expected, rtol=1e-15, atol=1e-15)
        np.testing.assert_allclose(H, H.T, atol=0)
        assert surface.distance(r) == pytest.approx(surface.value(r) / np.linalg.norm(g))


def test_surface_hand_values() -> None:
    plane = PlaneSurface()
    assert plane.value([0.52, 0.199]) == pytest.approx(0.0, abs=1e-16)
    assert plane.value([0.6, 0.0]) == pytest.approx(0.08, abs=1e-15)
    np.testing.assert_array_equal(plane.normal([0.1, 0.2]), [1.0, 0.0])
    sine = SineSurface()
    arg = A * 0.52 + B
    assert sine.value([0.52, 0.19899]) == pytest.approx(math.sin(arg) - 0.19899, abs=1e-15)
    # r0 of IV-B lies on the curve to the 5 printed digits
    assert math.sin(arg) == pytest.approx(0.19899, abs=5e-6)


def test_plane_distance_is_exact_euclidean_distance() -> None:
    plane = PlaneSurface(gamma_s=0.3, c=-0.5)
    rng = np.random.default_rng(104)
    d = plane.normal([0.0, 0.0])
    foot = np.array([0.5, 0.0])  # a point of the line r_x + 0.3 r_y = 0.5
    for _ in range(50):
        r = rng.uniform(-1, 1, 2)
        # for a line Psi / |grad Psi| is the signed distance itself (rounding only)
        assert plane.distance(r) == pytest.approx((r - foot) @ d, abs=1e-15)


@pytest.mark.parametrize("name", sorted(SURFACES))
def test_sign_convention_free_space_positive_normal_into_it(name: str) -> None:
    surface = SURFACES[name]
    rng = np.random.default_rng(105)
    eps = 1e-4
    for _ in range(50):
        # a point on the surface: solve Psi = 0 for one coordinate
        if isinstance(surface, SineSurface):
            x = rng.uniform(0.1, 0.7)
            r = np.array([x, math.sin(A * x + B)])
        else:
            y = rng.uniform(-0.6, 0.6)
            r = np.array([-surface.c - surface.gamma_s * y, y])
        assert surface.value(r) == pytest.approx(0.0, abs=1e-15)
        d = surface.normal(r)
        # stepping along d enters free space (Psi > 0), against it penetrates (Psi < 0),
        # and to first order by exactly eps in signed distance (second order: |H| eps^2)
        assert surface.value(r + eps * d) > 0 > surface.value(r - eps * d)
        assert surface.distance(r + eps * d) == pytest.approx(eps, abs=20 * eps**2)
    # SPEC: in both paper scenarios the robot base lies on the Psi < 0 side
    assert surface.value([0.0, 0.0]) < 0
