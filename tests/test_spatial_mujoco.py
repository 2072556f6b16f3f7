"""The MuJoCo plant of URDF arms (issue 11, spatial): the MJCF against Pinocchio, the contact
geometry and force, the closed loop against the rigid plant, and the rendered features.

Measured on the 2-core development machine: MuJoCo's M, bias and damping equal Pinocchio's to
~2e-15 relative (Panda with its tool, UR5); with frictionless stiff contact and analytic features
0.5 s of panda-table-mujoco follows the rigid panda-table (B_t = 0, noise off) within 2.2e-6 rad
in q, 2.5e-4 px in the tip's image and 2.6e-3 N in lambda after 0.1 s (ur5-sphere on MuJoCo:
1.3e-6 rad, 2.3e-4 px, 1.4e-5 N; the first sample's lambda differs: MuJoCo's contact is only
active once the tip penetrates); the rendered features are
within 0.04 px (mean) and 0.10 px (max) of the analytic projections.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from visforce.render import MarkerTracker, sphere_image_centre  # noqa: E402
from visforce.scenario import ScenarioError, load_scenario  # noqa: E402
from visforce.spatial.mujoco_mjcf import spatial_mjcf  # noqa: E402
from visforce.spatial.mujoco_plant import SpatialMujocoPlant  # noqa: E402
from visforce.spatial.rendered import FeatureLost, WindowTracker  # noqa: E402
from visforce.spatial.run import run_spatial  # noqa: E402
from visforce.spatial.surfaces import Plane3, SineField, Sphere  # noqa: E402
from visforce.spatial.urdf import load_arm  # noqa: E402
from visforce.spatial.video_scene import spatial_video_scene  # noqa: E402
from visforce.spatial.world import build_world  # noqa: E402

TOOL = [0.01, -0.005, 0.15]
ANALYTIC = ["sensors.features=analytic", "sensors.image_velocity=filtered"]


@pytest.fixture(scope="module")
def panda():
    return load_arm(
        "panda", tool_offset=TOOL, tool_mass=0.4, damping=[0.1 * k for k in range(1, 8)]
    )


@pytest.fixture(scope="module")
def world():
    return build_world(load_scenario("panda-table-mujoco").values)


def _model(arm, surface, **kw):
    m = mujoco.MjModel.from_xml_string(spatial_mjcf(arm, surface, **kw))
    return m, mujoco.MjData(m)


@pytest.mark.parametrize("name", ["panda", "ur5"])
def test_mjcf_dynamics_are_pinocchios(name, panda):
    """M (CRBA), C qd + g (RNEA) and the damping -B qd at 20 random states."""
    arm = panda if name == "panda" else load_arm("ur5", tool_offset=TOOL, tool_mass=0.3,
                                                  damping=0.1)  # fmt: skip
    m, d = _model(arm, Plane3((0, 0, 1), -0.2))
    rng = np.random.default_rng(7)
    M = np.zeros((arm.n, arm.n))
    for _ in range(20):
        q, v = rng.uniform(-2.5, 2.5, arm.n), rng.uniform(-3, 3, arm.n)
        d.qpos[:], d.qvel[:] = q, v
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, M)
        Mp, hp = arm.mass_matrix(q), arm.bias(q, v)
        assert np.abs(M - Mp).max() <= 1e-9 * np.abs(Mp).max()
        assert np.abs(d.qfrc_bias - hp).max() <= 1e-9 * np.abs(hp).max()
        np.testing.assert_allclose(d.qfrc_passive, -arm.damping * v, rtol=1e-12, atol=1e-15)
    assert np.allclose(m.opt.gravity, arm.gravity_vector)


def test_sites_are_pinocchios_tool_and_markers(panda):
    markers = np.array([TOOL, [0.0, 0.0, 0.05], [0.02, 0.01, 0.1]])
    m, d = _model(panda, Plane3((0, 0, 1), -0.2), markers=markers)
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = panda.random_configuration(rng)
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        R, p = panda.flange_pose(q)
        np.testing.assert_allclose(d.site("tip").xpos, panda.tool_position(q), atol=1e-12)
        for k, o in enumerate(markers):
            np.testing.assert_allclose(d.site(f"marker{k}").xpos, p + R @ o, atol=1e-12)


@pytest.mark.parametrize("kind", ["plane", "sphere"])
def test_contact_distance_is_the_tool_points_signed_distance(panda, kind):
    """The surface geometry is offset by the tip radius: MuJoCo's contact distance equals
    -Psi / |grad Psi| of the tool point (surfaces placed through random tool points at random
    small penetrations), and there is no contact once the tool point is clear of it."""
    rng = np.random.default_rng(5)
    for _ in range(6):
        q = panda.random_configuration(rng)
        r = panda.tool_position(q)
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        for depth in (rng.uniform(1e-5, 5e-3), -1e-3):
            if kind == "plane":
                surface = Plane3(tuple(u), -float(u @ r) - depth)
            else:
                surface = Sphere(tuple(r - 0.3 * u), 0.3 + depth)
            plant = SpatialMujocoPlant(panda, surface, tip_radius=0.007)
            plant.reset(q, np.zeros(panda.n))
            sd = plant.constraint_violation(q)
            assert abs(sd + depth) < 1e-12
            fn, ft = plant.contact_forces()
            if depth > 0:
                assert plant.in_contact() and abs(plant.penetration() - depth) < 1e-9
            else:
                assert not plant.in_contact() and fn == 0.0 and not ft.any()


def test_pressing_settles_to_the_rigid_lambda(world):
    """tau = g(q0) - J^T n F holds the tool on the table with lambda = F on the rigid plant;
    MuJoCo settles there with a penetration of nm and no tangential force."""
    from visforce.spatial.plant import SpatialPlant

    arm, q0 = world.arm, world.q0
    n = np.array(world.surface.n)
    F = 12.0
    tau = arm.gravity(q0) - arm.tool_jacobian(q0).T @ (F * n)
    rigid = SpatialPlant(arm, world.surface, 0.0, 50.0).contact_force(q0, np.zeros(arm.n), tau)
    assert abs(rigid - F) < 1e-8
    plant = world.plant
    q, qd = q0.copy(), np.zeros(arm.n)
    for _ in range(200):
        q, qd = plant.step(q, qd, tau, 1e-3)
    fn, ft = plant.contact_forces()
    assert abs(fn - F) < 1e-3 * F and np.linalg.norm(ft) < 1e-6
    assert 0.0 < plant.penetration() < 1e-6
    assert abs(plant.constraint_violation(q) + plant.penetration()) < 1e-9
    assert abs(plant.contact_force(q, qd, tau) - fn) < 1e-6 * F
    assert np.abs(q - q0).max() < 1e-4


@pytest.mark.parametrize("name", ["panda-table", "ur5-sphere"])
def test_closed_loop_follows_the_rigid_plant(name):
    """Stiff frictionless contact, analytic features, no noise, B_t = 0: 0.5 s on MuJoCo
    against the rigid plant (panda-table-mujoco / ur5-sphere with plant.kind = mujoco; module
    docstring for the measured differences)."""
    common = ["sim.duration=0.5", "noise.enabled=false", "contact.friction=0.0"]
    a = run_spatial(load_scenario(name, common))[0].data
    if name == "panda-table":
        b = run_spatial(load_scenario("panda-table-mujoco", common + ANALYTIC))[0].data
    else:
        b = run_spatial(load_scenario(name, [*common, "plant.kind=mujoco"]))[0].data
    assert a["t"].size == b["t"].size == 500
    assert np.abs(a["q"] - b["q"]).max() < 2e-5  # rad (measured 2.2e-6, 1.3e-6)
    assert np.abs(a["x"] - b["x"]).max() < 5e-3  # px (measured 2.5e-4, 2.3e-4)
    assert np.abs(a["lam"][100:] - b["lam"][100:]).max() < 0.03  # N (measured 2.6e-3, 1.4e-5)
    assert 0.0 < -b["constraint"].min() < 1e-6  # the soft contact's penetration, m
    assert np.abs(a["tau"] - b["tau"]).max() < 0.5  # N m


def test_rendered_runs_are_deterministic():
    s = load_scenario("panda-table-mujoco", ["sim.duration=0.04"])
    a, b = run_spatial(s)[0].data, run_spatial(s)[0].data
    for key in ("q", "x_meas", "xdot_meas", "lam_meas", "tau"):
        assert np.array_equal(a[key], b[key]), key


def test_analytic_features_are_the_projections_of_mujocos_sites(world):
    rng = np.random.default_rng(2)
    s = world.sensors
    for _ in range(10):
        q, qd = world.q0 + rng.normal(0, 0.1, world.n), rng.normal(0, 1, world.n)
        x, xd = s.site_features(q, qd)
        xw, xdw = world.features(q, qd)
        np.testing.assert_allclose(x, xw, atol=1e-9)
        np.testing.assert_allclose(xd, xdw, atol=1e-7 * np.abs(xdw).max())


def test_window_tracker_is_the_whole_image_tracker(world):
    s = world.sensors
    s.reset(0)
    rc = s.feature_cameras[0].camera
    full, win = MarkerTracker(s._colors), WindowTracker(MarkerTracker(s._colors))
    rng = np.random.default_rng(4)
    cam = world.cameras[0]
    for _ in range(6):
        q = world.q0 + rng.normal(0, 0.02, world.n)
        d = s._set(q, np.zeros(world.n))
        mujoco.mj_camlight(s.model, d)
        img = rc.render(d)
        (xf, ff), (xw, fw) = full.track(img), win.track(img)
        assert ff.all() and fw.all()
        np.testing.assert_allclose(xw, xf, atol=1e-9)
        exact = sphere_image_centre(cam.K, cam.R, cam.t, world.marker_positions(q), 0.004)
        assert np.abs(xf - exact).max() < 0.3
    s.close()


def test_rendered_features_follow_the_analytic_ones_and_are_held():
    """0.15 s of the closed loop with rendered features, noise off: the delivered features
    (100 Hz, one frame late, held) against the analytic projection at their frame's time."""
    v = load_scenario("panda-table-mujoco", ["noise.enabled=false"]).values
    w = build_world(v)
    s = w.sensors
    s.reset(0)
    q, qd = w.q0.copy(), np.zeros(w.n)
    push = np.zeros(w.n)
    push[0] = 1.0  # N m about joint 1: the tool slides over the table
    frames, errs = {}, []
    for k in range(150):
        tau = w.arm.gravity(q) + push
        t = k * w.dt
        frames[round(t, 6)] = w.features(q, qd)[0]
        x, _ = s.rendered_features(t, q, qd)
        tf = s.last_samples[0].t_frame
        assert tf == pytest.approx(0.0 if k < 20 else 0.01 * (k // 10 - 1), abs=1e-12)  # latency
        errs.append(np.abs(x - frames[round(tf, 6)]))
        q, qd = w.plant.step(q, qd, tau, w.dt)
    s.close()
    errs = np.array(errs)
    assert errs.mean() < 0.1 and errs.max() < 0.3  # px (measured 0.04, 0.10)
    assert np.ptp(np.array(list(frames.values())), axis=0).max() > 0.3  # the arm moved


def test_a_marker_out_of_the_image_is_feature_lost():
    """A narrow camera (fx = fy = 3000 px) sees both markers at q0; joint 1 turned until the
    tip leaves the image: the rendered sensors raise FeatureLost (no noise drawn)."""
    w = build_world(load_scenario("panda-table-mujoco", ["camera.fx=3000.0",
                                                         "camera.fy=3000.0"]).values)  # fmt: skip
    s, z = w.sensors, np.zeros(w.n)
    x_d = w.features(w.q0, z)[0]
    s.reset(0)
    s.measure(0.0, w.q0, z, 10.0, x_d, 0 * x_d)
    q = w.q0.copy()
    while np.all(w.cameras[0].in_image(w.marker_positions(q))):
        q[0] += 0.02
    s.reset(0)
    with pytest.raises(FeatureLost, match="not found"):
        s.measure(0.0, q, z, 10.0, x_d, 0 * x_d)
    s.close()


def test_the_run_loop_stops_with_feature_lost(monkeypatch):
    from visforce.spatial import rendered

    real = rendered.SpatialRenderedSensors.rendered_features

    def lose(self, t, q, qd):
        if t >= 0.02:
            raise FeatureLost("marker 0 is not found (test)")
        return real(self, t, q, qd)

    monkeypatch.setattr(rendered.SpatialRenderedSensors, "rendered_features", lose)
    log, summary = run_spatial(load_scenario("panda-table-mujoco", ["sim.duration=0.1"]))
    assert log.status == summary["status"] == "feature_lost"
    assert log.data["t"].size == 20 and "t = 0.0200 s" in log.message


def test_video_scene_compiles_and_shares_the_arm(world):
    xml, names, qpos_of_q = spatial_video_scene(load_scenario("panda-table-mujoco"))
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    assert names == ["camera0", "overview"]  # camera i first: the log's camera i
    assert all(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, c) >= 0 for c in names)
    d.qpos[:] = qpos_of_q(world.q0)
    mujoco.mj_kinematics(m, d)
    np.testing.assert_allclose(d.site("tip").xpos, world.arm.tool_position(world.q0), atol=1e-12)
    with pytest.raises(ValueError, match="q must have 7"):
        qpos_of_q(np.zeros(3))


def test_refused_arguments(panda):
    with pytest.raises(ValueError, match="plane and sphere"):
        spatial_mjcf(panda, SineField(0.2, 0.01, 0.0, 10.0))
    with pytest.raises(ValueError, match="below the sphere's radius"):
        spatial_mjcf(panda, Sphere((0, 0, 0), 0.004))
    with pytest.raises(ValueError, match="marker_colors"):
        spatial_mjcf(panda, Plane3((0, 0, 1), 0.0), marker_colors=[[1, 0, 0], [0, 1, 0]])

    class Coupled:  # a joint friction that MuJoCo's hinge damping cannot express
        def __getattr__(self, name):
            return getattr(panda, name)

        B = np.ones((7, 7))

    with pytest.raises(ValueError, match="must be diagonal"):
        spatial_mjcf(Coupled(), Plane3((0, 0, 1), 0.0))


@pytest.mark.parametrize(
    "override, key",
    [
        ("plant.kind='soft'", "plant.kind"),
        ("plant.solref=[0.0005, 1.0]", "plant.solref"),
        ("plant.solref=[0.002]", "plant.solref"),
        ("plant.tip_radius=0.5", "plant.tip_radius"),
        ("plant.friction=-0.1", "plant.friction"),
        ("plant.timestep=0.0", "plant.timestep"),
        ("contact.friction=1.0", "contact.friction"),
        ("sensors.features='photo'", "sensors.features"),
        ("sensors.frame_rate=0.0", "sensors.frame_rate"),
        ("sensors.latency_frames=-1", "sensors.latency_frames"),
        ("sensors.features='analytic'", "sensors.image_velocity"),
        ("surface.kind='cylinder'", "surface.kind"),
        ("camera.model='affine'", "camera.model"),
    ],
)
def test_malformed_keys_are_refused(override, key):
    with pytest.raises(ScenarioError) as exc:
        load_scenario("panda-table-mujoco", [override])
    assert exc.value.key == key


def test_rendered_features_need_the_mujoco_plant():
    with pytest.raises(ScenarioError) as exc:
        load_scenario("panda-table", ["sensors.features='rendered'"])
    assert exc.value.key == "sensors.features"


def test_cli_runs_the_mujoco_scenario(tmp_path):
    import json

    from visforce.cli import main

    out = tmp_path / "run"
    args = ["run", "panda-table-mujoco", "--set", "sim.duration=0.05", "--out", str(out),
            "--no-figures", "--quiet"]  # fmt: skip
    assert main(args) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["samples"] == 50
    assert 0.0 < summary["constraint_violation_max_m"] < 1e-6
    assert main(["run", "panda-table", "--set", "sensors.features=rendered", "--out",
                 str(tmp_path / "bad"), "--quiet"]) == 2  # fmt: skip


def test_the_spatial_video_draws_the_features_on_the_tip(tmp_path):
    """A frame of the spatial video: the rendered tip marker (red) lies within 1 px of the
    logged true tip feature, where the overlay's circle is drawn (the camera is the scenario's
    camera 0, not the overview)."""
    import cv2

    from visforce import video
    from visforce.spatial.run import run_spatial

    sc = load_scenario("panda-table", ["sim.duration=0.05", "noise.enabled=false"])
    log, _ = run_spatial(sc)
    scene = spatial_video_scene(sc)
    xml, names, qpos_of_q = scene
    m = mujoco.MjModel.from_xml_string(xml)
    W, H = (int(x) for x in sc.get("camera.image_size"))
    d = mujoco.MjData(m)
    k = len(log.t) - 1
    d.qpos[:] = qpos_of_q(log.data["q"][k])
    mujoco.mj_forward(m, d)
    with mujoco.Renderer(m, height=H, width=W) as r:
        r.update_scene(d, camera=names[0])
        img = r.render()
    red = (img[..., 0] > 200) & (img[..., 1] < 80) & (img[..., 2] < 80)
    ys, xs = np.nonzero(red)
    assert xs.size > 5
    np.testing.assert_allclose([xs.mean(), ys.mean()], log.data["x"][k, :2], atol=1.0)
    res = video.write_scene_video(scene, log, tmp_path / "v.mp4")
    cap = cv2.VideoCapture(str(tmp_path / "v.mp4"))
    ok, frame = cap.read()
    assert ok and frame.shape[:2] == (H, W) and res.n_frames >= 1
