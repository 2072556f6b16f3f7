"""3-D pinhole and affine cameras (visforce.core.camera3).

At >= 200 random camera poses and points: the pinhole projection equals OpenCV's
``cv2.projectPoints`` (zero distortion) to 1e-9 px, its image Jacobian equals central finite
differences, the affine linearisation matches the pinhole at r0 in value and Jacobian, the
look-at pose follows OpenCV's axes (z forward, x right, y down), and the pure-Python kernel
equals the compiled one.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from visforce.core import camera3 as C

N = 200


def random_camera(rng) -> C.PinholeCamera:
    """A camera 1-3 m from the origin looking near it, random intrinsics and up vector."""
    d = rng.normal(size=3)
    pos = rng.uniform(1.0, 3.0) * d / np.linalg.norm(d)
    up = rng.normal(size=3)
    return C.PinholeCamera(
        fx=rng.uniform(300, 1500),
        fy=rng.uniform(300, 1500),
        cx=rng.uniform(200, 700),
        cy=rng.uniform(150, 500),
        image_size=(1280, 960),
        position=pos,
        look_at=rng.uniform(-0.2, 0.2, 3),
        up=up,
    )


def states(seed, n=N):
    """n (camera, point) pairs with the point in front of the camera (Z_c >= 0.3 m)."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        cam = random_camera(rng)
        r = rng.uniform(-0.6, 0.6, 3)
        if cam.depth(r) >= 0.3:
            out.append((cam, r))
    return out


def test_pinhole_equals_cv2_project_points():
    rng = np.random.default_rng(1)
    for _ in range(N):
        cam = random_camera(rng)
        pts = rng.uniform(-0.6, 0.6, (5, 3))
        rvec, _ = cv2.Rodrigues(cam.R)
        ref, _ = cv2.projectPoints(pts, rvec, cam.t, cam.K, np.zeros(5))
        ours = cam.project(pts)
        # cv2 rebuilds R from rvec; that round trip costs ~1e-14 (~1e-11 px here)
        assert np.abs(cv2.Rodrigues(rvec)[0] - cam.R).max() < 1e-12
        np.testing.assert_allclose(ours, ref.reshape(-1, 2), rtol=0, atol=1e-9)
        np.testing.assert_allclose(cam.depth(pts), pts @ cam.R[2] + cam.t[2], atol=1e-15)


def test_look_at_follows_opencv_axes():
    """The look-at point images at the principal point; up points to smaller v; R is proper."""
    rng = np.random.default_rng(2)
    for _ in range(N):
        pos = rng.uniform(-2, 2, 3)
        target = pos + rng.normal(size=3)
        up = rng.normal(size=3)
        cam = C.PinholeCamera(800, 700, 320, 240, (640, 480), pos, target, up)
        np.testing.assert_allclose(cam.R @ cam.R.T, np.eye(3), atol=1e-14)
        assert np.linalg.det(cam.R) == pytest.approx(1.0, abs=1e-14)
        np.testing.assert_allclose(cam.project(target), (320, 240), atol=1e-9)
        assert cam.depth(target) == pytest.approx(np.linalg.norm(target - pos), rel=1e-14)
        above = target + 1e-3 * up / np.linalg.norm(up)
        assert cam.project(above)[1] < 240.0  # image y is down
        np.testing.assert_allclose(cam.position, pos)
        np.testing.assert_allclose(cam.R @ cam.position + cam.t, 0.0, atol=1e-14)


def test_pinhole_jacobian_matches_central_differences():
    h = 1e-6
    for cam, r in states(3):
        J = cam.jacobian(r)
        Jfd = np.empty((2, 3))
        for j in range(3):
            e = np.zeros(3)
            e[j] = h
            Jfd[:, j] = (cam.project(r + e) - cam.project(r - e)) / (2 * h)
        np.testing.assert_allclose(J, Jfd, rtol=1e-6, atol=1e-6 * np.abs(J).max())


def test_affine_linearisation_matches_pinhole_at_r0():
    rng = np.random.default_rng(4)
    for cam, r0 in states(4):
        aff = cam.affine_at(r0)
        np.testing.assert_allclose(aff.project(r0), cam.project(r0), atol=1e-9)
        np.testing.assert_allclose(aff.jacobian(), cam.jacobian(r0), rtol=1e-14, atol=1e-10)
        # first-order agreement: the error of a small step is second order
        dr = rng.normal(size=3)
        dr *= 1e-3 / np.linalg.norm(dr)
        e1 = np.linalg.norm(aff.project(r0 + dr) - cam.project(r0 + dr))
        e2 = np.linalg.norm(aff.project(r0 + 2 * dr) - cam.project(r0 + 2 * dr))
        assert e1 < 1e-4 * np.abs(cam.jacobian(r0)).max()
        assert e2 == pytest.approx(4 * e1, rel=0.05)
        # the kernel on its own, and an explicit AffineCamera, give the same image
        x = np.empty(2)
        C.affine_project(aff.params, r0 + dr, x)
        np.testing.assert_allclose(x, C.AffineCamera(aff.A, aff.b).project(r0 + dr), atol=1e-9)


def test_from_extrinsics_and_in_image():
    cam = C.PinholeCamera(600, 600, 320, 240, (640, 480), (0, 0, -2), (0, 0, 0), (0, -1, 0))
    np.testing.assert_allclose(cam.R, np.eye(3), atol=1e-15)  # camera axes = world axes here
    np.testing.assert_allclose(cam.t, (0, 0, 2))
    cam2 = C.PinholeCamera.from_extrinsics(600, 600, 320, 240, (640, 480), cam.R, cam.t)
    np.testing.assert_array_equal(cam2.params, cam.params)
    pts = np.array([[0, 0, 0], [0.0, 0, -3.0], [1.2, 0, 0], [0.5, 0.3, 0]])
    # (320, 240) in front; behind the camera; u = 680 > 639.5; (470, 330) inside
    np.testing.assert_array_equal(cam.in_image(pts), [True, False, False, True])
    assert cam.in_image((0.0, 0.0, 0.0)) is True
    aff = cam.affine_at((0, 0, 0))
    assert aff.image_size == (640, 480)
    assert aff.in_image((0.0, 0.0, -3.0)) is True  # an affine camera has no "behind"
    with pytest.raises(ValueError, match="no image_size"):
        C.AffineCamera(aff.A, aff.b).in_image((0, 0, 0))


def test_errors_are_clear():
    ok = dict(fx=500, fy=500, cx=320, cy=240, image_size=(640, 480), position=(0, 0, 1))
    cases = [
        (dict(ok, fx=0.0, look_at=(0, 0, 0)), "fx must be a finite focal length > 0"),
        (dict(ok, fy=-1.0, look_at=(0, 0, 0)), "fy must be"),
        (dict(ok, cx=np.nan, look_at=(0, 0, 0)), "cx must be"),
        (dict(ok, image_size=(640, 0), look_at=(0, 0, 0)), "image_size must be"),
        (dict(ok, image_size=(640.5, 480), look_at=(0, 0, 0)), "image_size must be"),
        (dict(ok, look_at=(0, 0, 1)), "look_at must differ from position"),
        (dict(ok, look_at=(0, 0, 0)), "up must not be parallel"),  # looking down along -z
        (dict(ok, look_at=(0, 0, 0), up=(0, 0, 0)), "up must be a nonzero"),
        (dict(ok), "exactly one of look_at"),
        (dict(ok, look_at=(1, 0, 0), rotation=np.eye(3)), "exactly one of look_at"),
        (dict(ok, rotation=np.diag([1.0, 1.0, -1.0])), "proper orthonormal"),
        (dict(ok, rotation=2 * np.eye(3)), "proper orthonormal"),
    ]
    for kw, match in cases:
        with pytest.raises(ValueError, match=match):
            C.PinholeCamera(**kw)
    cam = C.PinholeCamera(**dict(ok, look_at=(1, 0, 1)))
    with pytest.raises(ValueError, match="in front of the camera"):
        cam.affine_at((-1.0, 0.0, 1.0))
    with pytest.raises(ValueError, match="A must be a finite"):
        C.AffineCamera(np.eye(2), (0, 0))
    with pytest.raises(ValueError, match="r must be a point"):
        cam.project(np.zeros((3, 2)))


def test_py_func_matches_compiled():
    """The NUMBA_DISABLE_JIT path (plain Python) gives the compiled numbers."""
    if not hasattr(C.pinhole_jacobian, "py_func"):
        pytest.skip("NUMBA_DISABLE_JIT=1: nothing is compiled")
    for cam, r in states(5, n=50):
        J1, J2 = np.empty((2, 3)), np.empty((2, 3))
        assert C.pinhole_jacobian(cam.params, r, J1) == C.pinhole_jacobian.py_func(
            cam.params, r, J2
        )
        np.testing.assert_allclose(J1, J2, rtol=1e-15, atol=1e-12)
        x1, x2 = np.empty(2), np.empty(2)
        C.pinhole_project(cam.params, r, x1)
        C.pinhole_project.py_func(cam.params, r, x2)
        np.testing.assert_allclose(x1, x2, rtol=0, atol=1e-12)
        a1, a2 = np.empty(8), np.empty(8)
        C.affine_from_pinhole(cam.params, r, a1)
        C.affine_from_pinhole.py_func(cam.params, r, a2)
        np.testing.assert_allclose(a1, a2, rtol=1e-14, atol=1e-9)
