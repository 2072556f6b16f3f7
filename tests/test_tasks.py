"""Consistent tasks (issue 12 item 2): x_d must stay on the true surface; ``task.image_path =
"surface"`` follows any surface's image exactly."""

from __future__ import annotations

import math

import numpy as np
import pytest

from visforce.analysis.monitors import unreachable_time
from visforce.camera import Camera
from visforce.cli import main
from visforce.experiment import build, run
from visforce.scenario import ScenarioError, load_scenario
from visforce.surface import PlaneSurface, SineSurface
from visforce.task_checks import check_times, path_off_surface
from visforce.trajectory import LinearImagePath, SurfaceImagePath, surface_terms

TILTED = ["surface.gamma_s=0.3", "surface.c=-0.5797"]  # through the start point (0.52, 0.199) m


def distances(path, cam, surf, t):
    """|signed distance| of back-projected x_d(t) to the surface : (N,) m."""
    x, _, _ = path.samples(t)
    r = cam.back_project(x.T)
    psi, gx, gy, *_ = surface_terms(surf, r[0], r[1])
    return np.abs(psi / np.hypot(gx, gy))


# --------------------------------------------------------------------------- the check
@pytest.mark.parametrize("name", ["planar", "curve", "curve-robust"])
def test_builtin_tasks_stay_on_the_surface(name):
    assert path_off_surface(load_scenario(name).values) is None


def test_tilted_plane_with_a_straight_path_is_refused():
    """The plane r_x + 0.3 r_y - 0.5797 = 0 passes through the start r0 = (0.52, 0.199) m; the
    line x_d moves 20 px/s in y, i.e. r_y grows 0.02 m/s (scale f/(z-f) beta = 1000 px/m) at
    constant r_x, so after 10 ms it is 0.3 * 2e-4 / sqrt(1 + 0.09) = 5.75e-5 m off the plane
    and after 10 s 0.0575 m."""
    with pytest.raises(ScenarioError) as info:
        load_scenario("planar", TILTED)
    assert info.value.key == "task.image_path"
    msg = str(info.value)
    assert "t = 0.010 s" in msg
    assert f"{0.3 * 2e-4 / math.hypot(1, 0.3):.3g} m off" in msg
    assert f"at most {0.3 * 0.2 / math.hypot(1, 0.3):.3g} m" in msg
    assert 'task.image_path = "surface"' in msg


def test_tilted_plane_refused_through_the_cli(tmp_path, capsys):
    args = ["run", "planar", "--set", TILTED[0], "--set", TILTED[1], "--out", str(tmp_path)]
    rc = main(args)
    err = capsys.readouterr().err
    assert rc == 2 and "scenario key 'task.image_path'" in err and "t = 0.010 s" in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "log.npz").exists()


def test_small_departures_within_the_tolerance_pass():
    """A 1e-9 slope leaves the plane by 2e-11 m over 10 s: within 1e-6 m."""
    load_scenario("planar", ["surface.gamma_s=1e-9", f"surface.c={-0.52 - 1e-9 * 0.199!r}"])


def test_warn_lets_the_run_go_ahead_with_a_warning():
    sc = load_scenario("planar", [*TILTED, "task.path_check=warn", "sim.duration=0.05",
                                  "noise.enabled=false"])  # fmt: skip
    _, summary = run(sc)
    found = [w for w in summary["warnings"] if w["monitor"] == "path_off_surface"]
    assert len(found) == 1
    assert found[0]["t"] == pytest.approx(0.01) and "off it" in found[0]["message"]


def test_off_skips_the_check():
    sc = load_scenario("planar", [*TILTED, "task.path_check=off", "sim.duration=0.05"])
    _, summary = run(sc)
    assert not [w for w in summary["warnings"] if w["monitor"] == "path_off_surface"]


def test_on_surface_runs_have_no_path_warning():
    sc = load_scenario("planar", ["task.path_check=warn", "sim.duration=0.05"])
    _, summary = run(sc)
    assert not [w for w in summary["warnings"] if w["monitor"] == "path_off_surface"]


def test_check_samples_every_10_ms_and_the_end():
    t = check_times(0.035)
    np.testing.assert_allclose(t, [0.0, 0.01, 0.02, 0.03, 0.035])
    assert check_times(0.001).tolist() == [0.0, 0.001]


def test_late_departure_is_found_at_its_time():
    """The curve's surface path sampled at x_d, but the task says "line" along image x: the
    line leaves the sine's image after the start, found at the first 10 ms sample."""
    with pytest.raises(ScenarioError) as info:
        load_scenario("curve", ["task.image_path=line"])
    assert info.value.key == "task.image_path" and "t = 0.010 s" in str(info.value)


def test_leaving_the_workspace_is_left_to_the_unreachable_monitor():
    """Driven along image x at 20000 px/s, the curve's path leaves the arm's reach (and then the
    tilted camera's view) within 0.1 s: the path check covers the run up to there, and the
    unreachable monitor's pre-run check names the time (the run then stops there)."""
    sc = load_scenario("curve", ["task.image_velocity=[20000.0, 0.0]", "sim.duration=0.2"])
    assert path_off_surface(sc.values) is None
    found = unreachable_time(build(sc))
    assert found is not None and 0.0 < found[0] < 0.1


def test_a_surface_path_that_cannot_be_continued_is_refused(monkeypatch):
    """A path whose Newton solve fails inside the workspace (x_d = NaN from t = 0.03 s) is a
    finding on task.image_path, with the time."""
    import visforce.world as experiment

    real = experiment.image_path

    class Broken:
        def __init__(self, path):
            self.path, self.axis, self.start, self.rate = path, 1, path.start, 20.0

        def samples(self, t):
            x, v, a = self.path.samples(t)
            x[np.asarray(t) >= 0.03] = np.nan
            return x, v, a

    values = load_scenario("planar").values
    monkeypatch.setattr(experiment, "image_path", lambda v, cam: Broken(real(v, cam)))
    found = path_off_surface(values)
    assert found is not None and found[0] == pytest.approx(0.03) and math.isnan(found[1])
    assert "cannot be continued at t = 0.030 s" in found[2]


def test_no_surface_point_gives_nan_samples():
    """Along image y on the untilted camera, r_y = y / 1000 px/m; the sine never exceeds 1 m,
    so rows beyond 1000 px have no surface point: NaN, not a wrong point."""
    cam, sine = Camera(), SineSurface()
    path = SurfaceImagePath(cam, sine, start_on(sine, cam, 0.5), (0.0, 100.0))
    assert path.axis == 1
    x, xd, xdd = path.samples(np.array([0.0, 20.0]))  # y = ~700 px, then ~2700 px
    assert np.all(np.isfinite(x[0])) and np.all(np.isnan(x[1]))
    assert np.all(np.isnan(xd[1])) and np.all(np.isnan(xdd[1]))
    assert np.all(np.isnan(path.state(20.0)[0]))


# --------------------------------------------------------------------------- the surface path
CAMERAS = [Camera(), Camera(tilt_deg=20.0, axis_point=(0.3, 0.1), principal_point=(640, 512)),
           Camera(tilt_deg=-15.0, depth=0.8)]  # fmt: skip


def start_on(surface, cam, rx):
    """An image start point whose back-projection is on the surface at r_x = rx."""
    if isinstance(surface, PlaneSurface):
        ry = -(rx + surface.c) / surface.gamma_s
    else:
        ry = math.sin(surface.a * rx + surface.b)
    return tuple(cam.project((rx, ry)))


@pytest.mark.parametrize("cam", CAMERAS)
@pytest.mark.parametrize(
    "surface, velocity",
    [
        (PlaneSurface(gamma_s=0.3, c=-0.5797), (5.0, 0.0)),
        (PlaneSurface(gamma_s=-2.0, c=0.1), (0.0, 20.0)),
        (SineSurface(), (5.0, 3.0)),
        (SineSurface(a=6.0, b=0.3), (-8.0, 0.0)),
    ],
)
def test_every_sample_back_projects_onto_the_surface(cam, surface, velocity):
    start = start_on(surface, cam, 0.5)
    path = SurfaceImagePath(cam, surface, start, velocity)
    t = np.linspace(0.0, 10.0, 2001)
    assert np.max(distances(path, cam, surface, t)) < 1e-9
    x, xd, xdd = path.samples(t)
    np.testing.assert_allclose(x[0], start, atol=1e-9)
    axis = 0 if velocity[0] != 0 else 1
    np.testing.assert_allclose(x[:, axis], start[axis] + velocity[axis] * t, atol=1e-9)
    # velocity and acceleration are the derivatives of the position (central differences)
    h = 1e-4
    tm = np.array([0.7, 3.3, 8.1])
    xp, vp, _ = path.samples(tm + h)
    xm, vm, _ = path.samples(tm - h)
    _, v0, a0 = path.samples(tm)
    np.testing.assert_allclose(v0, (xp - xm) / (2 * h), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(a0, (vp - vm) / (2 * h), rtol=1e-5, atol=1e-5)
    # the per-step call of the readable loop agrees with the vectorised samples
    for k, ti in enumerate(tm):
        xs, vs, as_ = path.state(ti)
        np.testing.assert_allclose(xs, x0 := path.samples(tm)[0][k], rtol=1e-13, atol=1e-9)
        np.testing.assert_allclose(vs, v0[k], rtol=1e-11, atol=1e-9)
        np.testing.assert_allclose(as_, a0[k], rtol=1e-9, atol=1e-9)
        assert np.all(np.isfinite(x0))


def test_on_a_vertical_plane_the_path_moves_along_image_y():
    """r_x = 0.52 (gamma_s = 0) images as a vertical line: moving in image x is impossible, so
    the path moves along image y at image_velocity[1] (the x rate is not used), and on the
    untilted camera it is the built-in straight line exactly."""
    cam, plane = Camera(), PlaneSurface(gamma_s=0.0, c=-0.52)
    for velocity in ((0.0, 20.0), (5.0, 20.0)):
        path = SurfaceImagePath(cam, plane, (520.0, 199.0), velocity)
        assert path.axis == 1
        t = np.linspace(0, 10, 101)
        x, xd, xdd = path.samples(t)
        line = LinearImagePath((520.0, 199.0), (0.0, 20.0)).samples(t)
        np.testing.assert_allclose(x, line[0], atol=1e-9)
        np.testing.assert_allclose(xd, line[1], atol=1e-9)
        np.testing.assert_allclose(xdd, line[2], atol=1e-9)


def test_moving_along_x_when_the_x_rate_is_set():
    cam, plane = Camera(), PlaneSurface(gamma_s=0.3, c=-0.5797)
    path = SurfaceImagePath(cam, plane, (520.0, 199.0), (5.0, 20.0))
    assert path.axis == 0
    x, xd, _ = path.samples(np.array([0.0, 2.0]))
    # on the untilted camera image = 1000 px/m r: r_x + 0.3 r_y = 0.5797 -> y = (579.7 - x)/0.3
    np.testing.assert_allclose(x[1], [530.0, (579.7 - 530.0) / 0.3], rtol=1e-12)
    np.testing.assert_allclose(xd[1], [5.0, -5.0 / 0.3], rtol=1e-12)


def test_a_path_at_rest_stays_at_the_start():
    path = SurfaceImagePath(Camera(), SineSurface(), start_on(SineSurface(), Camera(), 0.5), (0, 0))
    x, xd, xdd = path.samples(np.array([0.0, 5.0]))
    np.testing.assert_allclose(x[1], x[0], atol=1e-12)
    assert np.all(xd == 0) and np.all(xdd == 0)


def test_the_curve_scenario_path_is_on_the_curve_to_rounding():
    su = build(load_scenario("curve", ["noise.enabled=false"]))
    t = np.arange(10001) * su.dt
    assert np.max(distances(su.reference.path, su.camera, su.plant.surface, t)) < 1e-12


def test_tilted_plane_with_surface_path_runs():
    """The tilted-plane task made consistent: the path follows the plane's image along image y at
    20 px/s (image_velocity[0] = 0). It passes the check and runs; its status is whatever the
    run gives (completed, or a named status such as surface_pulls), never a refusal."""
    sc = load_scenario("planar", [*TILTED, "task.image_path=surface", "sim.duration=0.05"])
    assert path_off_surface(sc.values) is None
    su = build(sc)
    t = np.arange(50) * su.dt
    assert np.max(distances(su.reference.path, su.camera, su.plant.surface, t)) < 1e-9
    log, summary = run(sc)
    assert summary["status"] in ("completed", "surface_pulls", "contact_lost")
    assert len(log.t) >= 1


def test_cli_runs_the_tilted_plane_with_surface_path(tmp_path, capsys):
    rc = main(["run", "planar", "--set", TILTED[0], "--set", TILTED[1], "--set",
               "task.image_path=surface", "--duration", "0.05", "--out", str(tmp_path),
               "--no-figures", "--quiet"])  # fmt: skip
    assert rc in (0, 3)
    assert (tmp_path / "summary.json").exists()


def test_cli_warn_writes_the_finding_into_summary_json(tmp_path, capsys):
    import json

    rc = main(["run", "planar", "--set", TILTED[0], "--set", TILTED[1], "--set",
               "task.path_check=warn", "--duration", "0.05", "--out", str(tmp_path),
               "--no-figures", "--quiet"])  # fmt: skip
    assert rc in (0, 3)
    summary = json.loads((tmp_path / "summary.json").read_text())
    found = [w for w in summary["warnings"] if w["monitor"] == "path_off_surface"]
    assert len(found) == 1 and found[0]["t"] == pytest.approx(0.01)
