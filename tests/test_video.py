"""Run videos of the camera view (visforce.video, visforce.video_frames; issue 11)."""

from __future__ import annotations

import copy
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import cv2  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from visforce import video as vv  # noqa: E402
from visforce import video_frames as vf  # noqa: E402
from visforce.render import MarkerTracker, _make_renderer, sphere_image_centre  # noqa: E402
from visforce.rendered_sensors import MARKER_RGB, pinhole_of  # noqa: E402
from visforce.world import true_arm, true_camera  # noqa: E402


def _gl_available() -> str | None:
    try:
        r = _make_renderer(mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>"), 8, 8)
        r.close()
    except Exception as exc:  # noqa: BLE001 - any GL failure means "cannot render here"
        return f"mujoco.Renderer cannot be created (no OpenGL): {exc}"
    return None


_NO_GL = _gl_available()
if _NO_GL is not None:
    pytest.skip(_NO_GL, allow_module_level=True)


_RUNS: dict = {}


def _run(name: str, duration: float):
    """A short run of a built-in scenario (cached): (scenario values, log)."""
    from visforce.experiment import run
    from visforce.scenario import load_scenario

    if (name, duration) not in _RUNS:
        sc = load_scenario(name, [f"sim.duration={duration}"])
        log, _ = run(sc)
        assert len(log.t) > 100
        _RUNS[name, duration] = sc.values, log
    return _RUNS[name, duration]


@pytest.fixture(scope="module")
def planar_run():
    """A 0.4 s planar run on the rigid plant: (scenario values, log)."""
    values, log = _run("planar", 0.4)
    assert log.completed
    return values, log


def _read_all(path) -> list[np.ndarray]:
    cap = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        frames.append(img)
    cap.release()
    return frames


def test_frame_indices_are_the_nearest_samples():
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(1e-4, 3e-2, size=400))
    for fps, speed in ((25.0, 1.0), (30.0, 2.5), (7.0, 0.3)):
        idx = vv.frame_indices(t, fps, speed)
        tf = t[0] + np.arange(idx.size) * speed / fps
        assert tf[-1] <= t[-1] < tf[-1] + speed / fps  # every frame time up to the end
        brute = np.argmin(np.abs(t[None, :] - tf[:, None]), axis=1)
        np.testing.assert_array_equal(
            np.abs(t[idx] - tf), np.abs(t[brute] - tf)
        )  # the nearest (ties either way)


def test_video_reads_back_with_its_frames_and_size(planar_run, tmp_path):
    values, log = planar_run
    res = vv.write_run_video(values, log, tmp_path / "v.mp4", fps=25.0)
    assert res.path == tmp_path / "v.mp4" and res.fallback == ""
    n_expected = vv.frame_indices(log.t, 25.0).size
    assert res.n_frames == n_expected == int(np.floor(log.t[-1] * 25.0 + 1e-9)) + 1
    frames = _read_all(res.path)
    W, H = (int(v) for v in values["camera"]["image_size"])
    assert len(frames) == n_expected
    assert frames[0].shape == (H * 640 // W, 640, 3)  # the image's aspect at 640 px wide
    again = vv.write_run_video(values, log, tmp_path / "again.mp4", fps=25.0)
    assert again.path.read_bytes() == res.path.read_bytes()  # deterministic, byte for byte
    # twice as fast: half the frames (plus the first)
    res2 = vv.write_run_video(values, log, tmp_path / "v2.mp4", fps=25.0, speed=2.0)
    assert res2.n_frames == vv.frame_indices(log.t, 25.0, 2.0).size == (n_expected + 1) // 2


def test_drawn_cross_lands_at_the_feature():
    rng = np.random.default_rng(7)
    centres = rng.uniform(30.0, 200.0, size=(6, 2))
    for c in centres:
        img = np.zeros((240, 240, 3), np.uint8)
        ov = vf.VideoOverlay(c[None, None, :], np.full((1, 1, 2), np.nan))
        vf.draw_overlay(img, ov, 0)
        g = img[:, :, 1].astype(float)
        assert g.sum() > 0 and img[:, :, 0].max() == 0  # only the measured (green) cross
        i, j = np.indices(g.shape)
        centroid = np.array([(g * j).sum(), (g * i).sum()]) / g.sum()  # (u, v) = (j, i)
        assert np.max(np.abs(centroid - c)) < 0.25


def test_region_disc_has_its_radius():
    img = np.zeros((200, 200, 3), np.uint8)
    c, rho = np.array([97.3, 104.6]), 41.7
    ov = vf.VideoOverlay(np.full((1, 1, 2), np.nan), c[None, None, :], region_rho=[rho])
    vf.draw_overlay(img, ov, 0)
    w = img[:, :, 0].astype(float)  # the red channel of the region's colour (anti-aliased)
    assert img[:, :, 2].max() == 0  # nothing else drawn
    i, j = np.indices(w.shape)
    r = np.hypot(j - c[0], i - c[1])
    far = r > 10  # the circle, not the desired point's small square
    assert w[far].sum() > 100 * 255
    assert abs(np.sum(w[far] * r[far]) / np.sum(w[far]) - rho) < 0.2  # its mean radius


def test_scale_points_keeps_the_pixel_edges():
    s = (640 / 1280, 512 / 1024)
    edges = np.array([[-0.5, -0.5], [1279.5, 1023.5]])  # the image's outer pixel edges
    np.testing.assert_allclose(vf.scale_points(edges, s), [[-0.5, -0.5], [639.5, 511.5]])


@pytest.mark.parametrize(("name", "max_width"), [("planar", 640), ("planar", 1280), ("curve", 640)])
def test_replayed_marker_is_at_the_projection_of_the_logged_tip(name, max_width):
    """The rendered tip marker's centroid in a replayed rigid-plant frame is the (scaled) true
    projection of the logged tip: the exact sphere-image centre, and the log's x to ~0.3 px
    (curve: a sine surface, a camera tilted 15 deg, an off-centre principal point)."""
    values, log = _run(name, 0.4 if name == "planar" else 0.25)
    model, (W, H), s = vv.planar_video_scene(values, max_width=max_width)
    K, R, t = pinhole_of(true_camera(values))
    arm = true_arm(values)
    data = mujoco.MjData(model)
    tracker = MarkerTracker([MARKER_RGB], tol=0.35)
    from visforce.render import RenderedCamera

    with RenderedCamera(model, vv.VIDEO_CAMERA, W, H) as cam:
        for k in (0, len(log.t) // 2, len(log.t) - 1):
            data.qpos[:] = log["q"][k]
            mujoco.mj_kinematics(model, data)
            mujoco.mj_camlight(model, data)
            x, found = tracker.track(cam.render(data))
            assert found[0]
            tip = np.append(arm.forward_kinematics(log["q"][k]), 0.0)
            exact = vf.scale_points(sphere_image_centre(K, R, t, tip, vv.VIDEO_MARKER_RADIUS), s)
            assert np.max(np.abs(x[0] - exact[0])) < 0.3
            assert np.max(np.abs(x[0] - vf.scale_points(log["x"][k], s))) < 0.5


def test_malformed_input_is_refused(planar_run, tmp_path):
    values, log = planar_run
    for fps in (0.0, -25.0, float("nan"), True):
        with pytest.raises(ValueError, match="fps"):
            vv.write_run_video(values, log, tmp_path / "x.mp4", fps=fps)
    with pytest.raises(ValueError, match="speed"):
        vv.frame_indices(log.t, 25.0, 0.0)
    bad = copy.deepcopy(values)
    bad["camera"]["depth"] = 0.9 * bad["camera"]["focal_length"]  # no pinhole
    with pytest.raises(ValueError, match="camera.depth"):
        vv.write_run_video(bad, log, tmp_path / "x.mp4")
    with pytest.raises(ValueError, match="max_width"):
        vv.planar_video_scene(values, max_width=1)
    with pytest.raises(ValueError, match="desired"):
        vf.VideoOverlay(np.zeros((3, 1, 2)), np.zeros((2, 1, 2)))
    model, size, _ = vv.planar_video_scene(values)
    ov = vf.VideoOverlay(np.zeros((2, 1, 2)), np.zeros((2, 1, 2)))
    with pytest.raises(ValueError, match="qpos"):
        vv.render_video(model, vv.VIDEO_CAMERA, size, np.zeros((2, model.nq + 1)), ov, "x.mp4")
    assert not (tmp_path / "x.mp4").exists()


def test_interrupted_video_is_closed_and_playable(planar_run, tmp_path):
    values, log = planar_run

    def stop(k: int, n: int) -> None:
        if k == 4:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        vv.write_run_video(values, log, tmp_path / "part.mp4", progress=stop)
    assert len(_read_all(tmp_path / "part.mp4")) == 4


def test_gif_fallback_when_mp4_cannot_be_opened(tmp_path):
    from PIL import Image

    rng = np.random.default_rng(3)
    frames = rng.integers(0, 255, size=(3, 48, 64, 3), dtype=np.uint8)
    with vf.FrameWriter(tmp_path / "v.notavideo", 10.0, (64, 48)) as w:  # no codec for it
        for f in frames:
            w.write(f)
    assert w.path == tmp_path / "v.gif" and "GIF" in w.fallback
    with Image.open(w.path) as im:
        assert im.n_frames == 3 and im.size == (64, 48)
    with pytest.raises(ValueError, match="frame"):
        vf.FrameWriter(tmp_path / "w.gif", 10.0, (64, 48)).write(frames[0][:, :10])


def test_cli_run_writes_the_video(tmp_path, capsys):
    from visforce.cli import main

    out = tmp_path / "run"
    argv = ["run", "planar", "--duration", "0.3", "--out", str(out), "--no-figures", "--video"]
    assert main(argv) == 0
    frames = _read_all(out / "video.mp4")
    assert len(frames) == int(np.floor(0.299 * 25)) + 1
    assert f"video {out / 'video.mp4'}" in capsys.readouterr().out
    assert (
        main(["run", "planar", "--out", str(tmp_path / "bad"), "--video", "--video-fps", "0"]) == 2
    )
    assert "--video-fps" in capsys.readouterr().err
    assert not (tmp_path / "bad" / "log.npz").exists()


def test_scene_function_video_with_a_region(planar_run, tmp_path):
    """The spatial plug-in: a scene ``(xml, camera_names, qpos_of_q)`` and a log of 2 P C columns
    with a region marker; rendered at the camera's own resolution."""
    from visforce.mujoco_mjcf import planar_mjcf
    from visforce.rendered_sensors import render_options
    from visforce.runlog import RunLog
    from visforce.world import true_surface

    values, log = planar_run
    opts = render_options(true_camera(values), (320, 256))
    xml = planar_mjcf(true_arm(values), true_surface(values), **opts)
    scene = (xml, ["feature_camera"], lambda q: np.asarray(q))
    region = {"markers": [0], "rho_px": 12.0}
    rlog = RunLog(dict(log.data), meta={"figures": {"region": region}})
    res = vv.write_scene_video(scene, rlog, tmp_path / "s.mp4", fps=20.0)
    frames = _read_all(res.path)
    assert res.n_frames == len(frames) == vv.frame_indices(log.t, 20.0).size
    assert frames[0].shape == (256, 320, 3)
    with pytest.raises(ValueError, match="camera_index"):
        vv.write_scene_video(scene, rlog, tmp_path / "s.mp4", camera_index=1)
