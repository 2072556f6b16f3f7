"""Rendered image features for the planar harness (visforce.rendered_sensors, issue 11).

Measured (0.3 s of planar-mujoco, noise off, 100 Hz frames, 4 mm marker, 1280 x 1024 px): the
tracked marker against the analytic projection of the tip at the frame instants, mean 0.052 px,
max 0.096 px; a IV-B-like tilted camera (15 deg, principal point (500, 200) px): mean 0.032 px,
max 0.084 px. The whole file runs in ~5 s.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import cv2  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from visforce.camera import Camera, FeatureBehindCamera  # noqa: E402
from visforce.experiment import build, run, true_camera  # noqa: E402
from visforce.mujoco_plant import HarnessPlant, planar_mjcf  # noqa: E402
from visforce.rendered_sensors import (  # noqa: E402
    FeatureLost,
    RenderedSensors,
    pinhole_of,
    render_options,
)
from visforce.scenario import load_scenario  # noqa: E402

try:
    import mujoco  # noqa: E402

    from visforce.render import _make_renderer  # noqa: E402

    _make_renderer(mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>"), 8, 8).close()
except Exception as exc:  # noqa: BLE001 - any GL failure means "cannot render here"
    pytest.skip(f"mujoco.Renderer cannot be created: {exc}", allow_module_level=True)

TILTED = Camera(tilt_deg=15.0, axis_point=(0.52, 0.2), principal_point=(500.0, 200.0))


def _project_cv(K, R, t, P):
    pts = np.column_stack([P, np.zeros(len(P))])
    x, _ = cv2.projectPoints(pts, cv2.Rodrigues(R)[0], t, K, np.zeros(5))
    return x.reshape(-1, 2)


@pytest.mark.parametrize(
    "cam",
    [Camera(), TILTED, Camera(0.04, 0.7, (9000.0, 11000.0), (37.0, -12.0), (0.3, -0.1), -20.0)],
)
def test_pinhole_of_equals_the_thin_lens(cam):
    K, R, t = pinhole_of(cam)
    assert np.allclose(R @ R.T, np.eye(3)) and np.linalg.det(R) > 0
    P = np.random.default_rng(3).uniform(-0.4, 0.9, (200, 2))
    ref = np.array([cam.project(p) for p in P])
    assert np.abs(_project_cv(K, R, t, P) - ref).max() < 1e-9


def test_pinhole_of_refuses_a_camera_without_one():
    with pytest.raises(ValueError, match="depth"):
        pinhole_of(Camera(focal_length=0.05, depth=0.05))
    with pytest.raises(ValueError, match="pixel_scale"):
        pinhole_of(Camera(pixel_scale=(0.0, 1.0)))
    with pytest.raises(ValueError, match="camera"):
        pinhole_of("not a camera")


@pytest.fixture(scope="module")
def motion():
    sc = load_scenario("planar-mujoco", ["noise.enabled=false", "sim.duration=0.3"])
    log, summary = run(sc)
    assert summary["status"] == "completed"
    v = sc.values
    return v, build(sc).plant, log


def _sensors(v, base, cam, latency=1, rate=100.0, mode="frames", **kw):
    size = v["camera"]["image_size"]
    plant = HarnessPlant(base.arm, base.surface, **render_options(cam, size))
    dt = 1.0 / v["sim"]["control_rate"]
    return RenderedSensors(plant, base.arm, cam, dt, image_size=size, frame_rate=rate,
                           latency_frames=latency, image_velocity=mode, **kw)  # fmt: skip


@pytest.mark.parametrize(("tilted", "multisamples"), [(False, None), (True, None), (False, 0)])
def test_rendered_features_equal_the_projection_with_latency(motion, tilted, multisamples):
    """None: MuJoCo's 4 anti-aliasing samples a pixel; 0 (the scenarios' default): none."""
    v, base, log = motion
    cam = TILTED if tilted else true_camera(v)
    t, q, qd = log["t"], log["q"], log["qd"]
    x = (
        log["x"]
        if not tilted
        else np.array([cam.project(base.arm.forward_kinematics(a)) for a in q])
    )
    dt, rate, lat = t[1] - t[0], 100.0, 1
    per = round(1.0 / (rate * dt))  # samples per frame
    err, xs, xdots = [], [], []
    with _sensors(v, base, cam, lat, rate, multisamples=multisamples) as rs:
        for k in range(len(t)):
            m = rs.measure(t[k], q[k], qd[k], 0.0, x[k], log["xdot"][k], x[k], log["xdot_d"][k])
            s = rs.last_sample
            # the delivered frame: rendered lat frames before the newest (at first the oldest)
            kf = max(k // per - lat, 0) * per
            assert s.t_frame == pytest.approx(t[kf], abs=1e-12)
            err.append(np.linalg.norm(m.x - x[kf]))
            xs.append(m.x)
            xdots.append(m.xdot)
    err, xs, xdots = np.array(err), np.array(xs), np.array(xdots)
    assert err.mean() <= 0.2 and err.max() <= 0.5, (err.mean(), err.max())
    # held between frames: the feature changes only where a new frame is delivered
    changed = np.flatnonzero(np.any(xs[1:] != xs[:-1], axis=1)) + 1
    assert set(changed) <= set(range((lat + 1) * per, len(t), per))
    if multisamples != 0:  # without anti-aliasing a slow marker's centroid moves in steps
        assert len(changed) >= len(t) // per - lat - 5  # at rest at first: a frame may repeat
    # "frames": the delivered frame's difference with the one before, over 1 / rate
    k = (lat + 3) * per
    assert np.allclose(xdots[k], (xs[k] - xs[k - per]) * rate)
    assert np.all(xdots[: (lat + 1) * per] == 0.0)


def test_noise_model_and_modes_follow_sensors(motion):
    v, base, log = motion
    cam = true_camera(v)
    args = (0.0, log["q"][0], log["qd"][0], 15.0, log["x"][0], log["xdot"][0])
    ref = (log["x_d"][0], log["xdot_d"][0])
    with _sensors(v, base, cam, 0, mode="true", image_sigma=1.0, force_sigma=2.0,
                  rng=np.random.default_rng(7)) as rs:  # fmt: skip
        m = rs.measure(*args, *ref)
        z = np.random.default_rng(7).standard_normal(3)
        x0 = rs.last_sample.x[0]
        assert np.allclose(m.x, x0 + z[:2]) and m.lam == pytest.approx(15.0 + 2.0 * z[2])
        assert np.array_equal(m.xdot, log["xdot"][0])
        rs.reset(seed=7)  # re-seeded: the same sample again
        assert np.array_equal(rs.measure(*args, *ref).x, m.x)


def test_marker_not_found_is_feature_lost(motion):
    v, base, log = motion
    with _sensors(v, base, true_camera(v), 0) as rs:
        with pytest.raises(FeatureLost, match="not found") as exc:
            rs.measure(0.0, np.array([np.pi, 0.0]), np.zeros(2), 0.0, *[np.zeros(2)] * 4)
        assert isinstance(exc.value, FeatureBehindCamera)


def test_the_marker_leaves_the_physics_unchanged(motion):
    v, base, log = motion
    plain = HarnessPlant(base.arm, base.surface)
    marked = HarnessPlant(base.arm, base.surface, **render_options(true_camera(v), (640, 480)))
    assert plain.xml == planar_mjcf(base.arm, base.surface)
    a = plain.step(log["q"][0], log["qd"][0], log["tau"][0], 0.01)
    b = marked.step(log["q"][0], log["qd"][0], log["tau"][0], 0.01)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


def test_malformed_input_is_refused(motion):
    v, base, log = motion
    cam = true_camera(v)
    with pytest.raises(ValueError, match="image_size"):
        render_options(cam, (640, 0))
    with pytest.raises(ValueError, match="marker_rgb"):
        planar_mjcf(base.arm, base.surface, marker_rgb=(2.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="marker_radius"):
        planar_mjcf(base.arm, base.surface, marker_rgb=(1, 0, 0), marker_radius=-1.0)
    with pytest.raises(ValueError, match="cameras_xml"):
        planar_mjcf(base.arm, base.surface, cameras_xml="<body/>")
    with pytest.raises(ValueError, match="marker"):
        RenderedSensors(HarnessPlant(base.arm, base.surface), base.arm, cam, 1e-3)
    with pytest.raises(ValueError, match="image_velocity"):
        _sensors(v, base, cam, mode="bogus")
    with pytest.raises(ValueError, match="rate"):
        _sensors(v, base, cam, rate=0.0)
    with pytest.raises(ValueError, match="latency_frames"):
        _sensors(v, base, cam, latency=-1)
    plant = HarnessPlant(base.arm, base.surface, **render_options(cam, (640, 480)))
    with pytest.raises(ValueError, match="image_size"):
        RenderedSensors(plant, base.arm, cam, 1e-3, image_size=(640.5, 480))
