"""Rendered camera images and tracked marker features (visforce.render, issue 11)."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import cv2  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from visforce import render as vr  # noqa: E402


def _gl_available() -> str | None:
    try:
        m = mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")
        r = vr._make_renderer(m, 8, 8)  # mujoco.Renderer (EGL fallback)
        r.close()
    except Exception as exc:  # noqa: BLE001 - any GL failure means "cannot render here"
        gl = os.environ.get("MUJOCO_GL")
        return f"mujoco.Renderer cannot be created (no OpenGL; MUJOCO_GL={gl}): {exc}"
    return None


_NO_GL = _gl_available()
if _NO_GL is not None:
    pytest.skip(_NO_GL, allow_module_level=True)

W, H = 640, 480
RADIUS = 0.005
COLORS = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0]], dtype=float)


def _rotation(rng: np.random.Generator) -> np.ndarray:
    rvec = rng.normal(size=3)
    rvec *= rng.uniform(0.2, 1.5) / np.linalg.norm(rvec)
    return cv2.Rodrigues(rvec)[0]


def _scene(cameras: list[str], n_markers: int, extra: str = "") -> mujoco.MjModel:
    mats = "".join(
        f'<material name="m{k}" rgba="{c[0]} {c[1]} {c[2]} 1" emission="1"/>'
        for k, c in enumerate(COLORS[:n_markers])
    )
    bodies = "".join(
        f'<body name="b{k}" mocap="true" pos="0 0 {10 + k}">'
        f'<geom type="sphere" size="{RADIUS}" material="m{k}" contype="0" conaffinity="0"/></body>'
        for k in range(n_markers)
    )
    xml = f"""<mujoco><visual><global offwidth="{W}" offheight="{H}"/>
      <headlight ambient="0 0 0" diffuse="0 0 0" specular="0 0 0"/></visual>
      <asset>{mats}</asset><worldbody>{"".join(cameras)}{bodies}{extra}</worldbody></mujoco>"""
    return mujoco.MjModel.from_xml_string(xml)


def _place(rng, K, R, t, n, margin=40, min_sep=40.0):
    """n world points in front of the camera, imaging inside the image and apart."""
    uv: list[np.ndarray] = []
    while len(uv) < n:
        p = rng.uniform((margin, margin), (W - 1 - margin, H - 1 - margin))
        if all(np.linalg.norm(p - q) > min_sep for q in uv):
            uv.append(p)
    Z = rng.uniform(0.35, 0.8, size=n)
    uv = np.array(uv)
    rc = np.column_stack(
        [(uv[:, 0] - K[0, 2]) / K[0, 0] * Z, (uv[:, 1] - K[1, 2]) / K[1, 1] * Z, Z]
    )
    return (rc - t) @ R  # R^T (rc - t), row-wise


def _project(K, R, t, pts):
    x, _ = cv2.projectPoints(pts, cv2.Rodrigues(R)[0], t, K, np.zeros(5))
    return x.reshape(-1, 2)


def _errors(K, R, t, n_scenes, seed):
    rng = np.random.default_rng(seed)
    model = _scene([vr.camera_to_mjcf(K, R, t, W, H, "cam")], 4)
    data = mujoco.MjData(model)
    tracker = vr.MarkerTracker(COLORS)
    errs, bias = [], []
    with vr.RenderedCamera(model, "cam", W, H) as cam:
        for _ in range(n_scenes):
            pts = _place(rng, K, R, t, 4)
            data.mocap_pos[:] = pts
            mujoco.mj_forward(model, data)
            tracker.reset()
            x, found = tracker.track(cam.render(data))
            assert found.all()
            ref = _project(K, R, t, pts)
            errs.append(np.linalg.norm(x - ref, axis=1))
            bias.append(np.linalg.norm(vr.sphere_image_centre(K, R, t, pts, RADIUS) - ref, axis=1))
    return np.concatenate(errs), np.concatenate(bias)


def test_centroids_match_opencv_projection():
    """fovy camera (fx = fy, centred principal point): 24 scenes x 4 markers.

    Measured on this machine: mean 0.038 px, max 0.097 px (the perspective bias of the
    centroid, sphere_image_centre minus the projection, is <= 0.06 px here)."""
    rng = np.random.default_rng(1)
    K = np.array([[600.0, 0, (W - 1) / 2], [0, 600.0, (H - 1) / 2], [0, 0, 1]])
    R = _rotation(rng)
    t = rng.uniform(-0.3, 0.3, size=3)
    assert "fovy" in vr.camera_to_mjcf(K, R, t, W, H, "cam")
    err, bias = _errors(K, R, t, 24, seed=2)
    print(f"fovy camera: mean {err.mean():.3f} px, max {err.max():.3f} px, bias {bias.max():.3f}")
    assert err.size >= 80
    assert err.mean() <= 0.2 and err.max() <= 0.5
    assert bias.max() < 0.1


def test_centroids_match_with_intrinsics():
    """fx != fy and an off-centre principal point, through MuJoCo's intrinsic attributes."""
    rng = np.random.default_rng(3)
    K = np.array([[650.0, 0, 300.25], [0, 580.0, 251.75], [0, 0, 1]])
    R = _rotation(rng)
    t = rng.uniform(-0.3, 0.3, size=3)
    xml = vr.camera_to_mjcf(K, R, t, W, H, "cam")
    assert "focalpixel" in xml and "fovy" not in xml
    err, _ = _errors(K, R, t, 20, seed=4)
    print(f"intrinsic camera: mean {err.mean():.3f} px, max {err.max():.3f} px")
    assert err.mean() <= 0.2 and err.max() <= 0.5
    with pytest.raises(ValueError, match="K"):
        vr.camera_to_mjcf(K, R, t, W, H, "cam", fovy_only=True)


@pytest.mark.parametrize("latency", [0, 1, 3])
def test_frame_rate_latency_and_velocity(latency):
    K = np.array([[600.0, 0, (W - 1) / 2], [0, 600.0, (H - 1) / 2], [0, 0, 1]])
    R, t = np.eye(3), np.zeros(3)
    model = _scene([vr.camera_to_mjcf(K, R, t, W, H, "cam")], 1)
    data = mujoco.MjData(model)
    Z, V = 0.5, np.array([1.25, -0.5])  # m, m/s parallel to the image plane
    p0 = np.array([-0.15, 0.08])
    true_xdot = K[0, 0] * V / Z  # (1500, -600) px/s

    def pos(tt):
        return np.array([*(p0 + V * tt), Z])

    rate, dt = 100.0, 0.001
    with vr.RenderedCamera(model, "cam", W, H) as cam:
        fc = vr.FeatureCamera(cam, vr.MarkerTracker(COLORS[:1]), rate=rate, latency_frames=latency)
        worst_v, worst_x, n_new = 0.0, 0.0, 0
        for step in range(201):
            tt = step * dt
            data.mocap_pos[0] = pos(tt)
            mujoco.mj_forward(model, data)
            s = fc.sample(tt, data)
            newest = int(np.floor(tt * rate + 1e-9))
            k = max(newest - latency, 0)
            assert s.t_frame == pytest.approx(k / rate, abs=1e-12)
            assert s.found[0]
            ref = _project(K, R, t, pos(k / rate)[None])[0]
            worst_x = max(worst_x, float(np.linalg.norm(s.x[0] - ref)))
            n_new += s.new_frame
            if k >= 1:
                worst_v = max(worst_v, float(np.max(np.abs(s.xdot[0] / true_xdot - 1))))
            else:
                assert np.all(s.xdot[0] == 0.0)
        print(f"latency {latency}: feature err {worst_x:.3f} px, velocity err {worst_v:.2%}")
        assert worst_x <= 0.5
        assert worst_v <= 0.01
        assert n_new == 21 - latency


def test_not_found_outside_and_occluded():
    K = np.array([[600.0, 0, (W - 1) / 2], [0, 600.0, (H - 1) / 2], [0, 0, 1]])
    R, t = np.eye(3), np.zeros(3)
    wall = (
        '<geom type="box" size="0.02 0.02 0.001" pos="0.03 0 0.3" rgba="0.3 0.3 0.3 1"'
        ' contype="0" conaffinity="0"/>'
    )
    model = _scene([vr.camera_to_mjcf(K, R, t, W, H, "cam")], 4, wall)
    data = mujoco.MjData(model)
    data.mocap_pos[:] = [
        [-0.1, 0.0, 0.5],  # visible
        [0.05, 0.0, 0.5],  # behind the box
        [0.6, 0.0, 0.5],  # outside the image (u = 1039 px)
        [0.0, 0.0, -0.5],  # behind the camera
    ]
    mujoco.mj_forward(model, data)
    with vr.RenderedCamera(model, "cam", W, H) as cam:
        x, found = vr.MarkerTracker(COLORS).track(cam.render(data))
    assert found.tolist() == [True, False, False, False]
    assert np.all(np.isnan(x[1:]))
    assert np.allclose(x[0], _project(K, R, t, data.mocap_pos[:1])[0], atol=0.5)
    # partly off the image (touching the border): truncated centroid -> not found
    data.mocap_pos[0] = [(-(W - 1) / 2 - 1) / 600 * 0.5, 0.0, 0.5]
    mujoco.mj_forward(model, data)
    with vr.RenderedCamera(model, "cam", W, H) as cam:
        _, found = vr.MarkerTracker(COLORS).track(cam.render(data))
    assert not found[0]


def test_malformed_input():
    K = np.array([[600.0, 0, (W - 1) / 2], [0, 600.0, (H - 1) / 2], [0, 0, 1]])
    R, t = np.eye(3), np.zeros(3)
    with pytest.raises(ValueError, match="width"):
        vr.camera_to_mjcf(K, R, t, 0, H)
    with pytest.raises(ValueError, match="height"):
        vr.camera_to_mjcf(K, R, t, W, -5)
    bad = K.copy()
    bad[0, 0] = 0.0
    with pytest.raises(ValueError, match="fx"):
        vr.camera_to_mjcf(bad, R, t, W, H)
    bad = K.copy()
    bad[1, 1] = -1.0
    with pytest.raises(ValueError, match="fy"):
        vr.camera_to_mjcf(bad, R, t, W, H)
    with pytest.raises(ValueError, match="R"):
        vr.camera_to_mjcf(K, 2 * R, t, W, H)
    with pytest.raises(ValueError, match="colors"):
        vr.MarkerTracker([1, 0, 0])
    with pytest.raises(ValueError, match="colors"):
        vr.MarkerTracker([[255, 0, 0]])
    with pytest.raises(ValueError, match="colors"):
        vr.MarkerTracker(np.ones((2, 4)))
    model = _scene([vr.camera_to_mjcf(K, R, t, W, H, "cam")], 1)
    with pytest.raises(ValueError, match="width"):
        vr.RenderedCamera(model, "cam", 0, H)
    with pytest.raises(ValueError, match="camera"):
        vr.RenderedCamera(model, "nope", W, H)
    with pytest.raises(ValueError, match="image"):
        vr.MarkerTracker(COLORS).track(np.zeros((H, W)))
    intr = np.array([[650.0, 0, 300.0], [0, 580.0, 250.0], [0, 0, 1]])
    model = _scene([vr.camera_to_mjcf(intr, R, t, W, H, "cam")], 1)
    with pytest.raises(ValueError, match="resolution"):
        vr.RenderedCamera(model, "cam", W // 2, H // 2)
    with vr.RenderedCamera(model, "cam", W, H) as cam:
        with pytest.raises(ValueError, match="rate"):
            vr.FeatureCamera(cam, vr.MarkerTracker(COLORS[:1]), rate=0.0)
        with pytest.raises(ValueError, match="latency_frames"):
            vr.FeatureCamera(cam, vr.MarkerTracker(COLORS[:1]), latency_frames=-1)


def test_multisamples_is_checked_and_set_on_the_model():
    m = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><camera name="c" pos="0 0 1"/></worldbody></mujoco>'
    )
    for bad in (-1, 17, 2.5, True):
        with pytest.raises(ValueError, match="multisamples"):
            vr.RenderedCamera(m, "c", 64, 48, multisamples=bad)
    with vr.RenderedCamera(m, "c", 64, 48, multisamples=0):
        assert m.vis.quality.offsamples == 0
