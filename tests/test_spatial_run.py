"""Short spatial runs (:mod:`visforce.spatial.run`), the spatial controller's object, the
controller's isolation from the truth and the spatial CLI.

Measured on the 2-core development machine (noise-free ``panda-table-affine``, 0.3 s; ratio =
integral |Vdot - RHS(46)| / integral |RHS| over 0.1..0.3 s,
:func:`visforce.analysis.metrics.lyapunov_check`): with SPEC 9's law pinned (:data:`SPEC9`)
1.31e-3 with the paper's rotation (bound 4e-3), 6.3 with R = I, 0.19 with qr_ddot = "none"; the
scenario as shipped (alpha = 4, K_s = 3, tangent psi, true image velocity) 1.63e-3 (bound 5e-3);
V increased in 0 of 199 steps in every case.

``hybrid-known`` with exact models: the tip's image error is the critically damped response
(kp = 400 1/s^2, kv = 40 1/s) to the path's 2.5 cm/s velocity step at t = 0, ``A v t
exp(-20 t)``, to within 0.0049 px of its 0.29 px peak (0.22 px at 0.1 s, 0.027 px after 0.25 s,
0.012 px at 0.3 s: "< 0.01 px after 0.1 s" is out of reach for any controller that starts at
rest on a path that starts at full speed); |lambda - lambda_d| 0.034 N max after 0.1 s, 0.013 N
max after 0.2 s.
"""

from __future__ import annotations

import json
import pickle

import numpy as np
import pytest

from visforce.analysis.metrics import lyapunov_check
from visforce.cli import main
from visforce.compare import spatial_truth_as_estimates
from visforce.scenario import load_scenario
from visforce.spatial.controller import SpatialController, SpatialGains, spatial_law_model
from visforce.spatial.run import run_spatial
from visforce.spatial.variants import build_controller
from visforce.spatial.world import build_world

LYAP_BOUND = 4e-3  # SPEC 9's law pinned: measured 1.31e-3 over 0.1..0.3 s
LYAP_BOUND_SHIPPED = 5e-3  # panda-table-affine as shipped: measured 1.63e-3
#: SPEC 9's Panda law, pinned against retuning of the shipped scenario
SPEC9 = (
    "gains.alpha=2.0",
    "gains.K_s=0.0",
    "controller.psi=joint-limits",
    "controller.qr_ddot=difference",
    "controller.rotation_safeguard_deg=0.0",
    "sensors.image_velocity=difference",
    "sensors.image_error_cutoff=0.0",
)


def _run(name, *overrides):
    return run_spatial(load_scenario(name, list(overrides)))


@pytest.fixture(scope="module")
def affine_run():
    return _run("panda-table-affine", "sim.duration=0.2")


@pytest.fixture(scope="module")
def pinhole_runs():
    """panda-table (pinhole truth, noise on) for 0.2 s: seed 0 twice, seed 1 once."""
    return [_run("panda-table", "sim.duration=0.2", f"sim.seed={s}") for s in (0, 0, 1)]


@pytest.fixture(scope="module")
def affine_world():
    sc = load_scenario("panda-table-affine", ["sim.duration=0.05"])
    world = build_world(sc.values)
    return sc, world, build_controller(world, sc.values)


def _inputs(setup, world, rng):
    """A measurement and reference near the start (finite, plausible)."""
    n, kp = world.n, world.kappa
    x, xdot = world.features(world.q0, world.qd0)
    return (world.q0 + rng.normal(0.0, 0.01, n), rng.normal(0.0, 0.05, n),
            x + rng.normal(0.0, 2.0, kp), xdot + rng.normal(0.0, 5.0, kp), 9.0 + rng.normal(),
            x, rng.normal(0.0, 10.0, kp), np.zeros(kp), 10.0)  # fmt: skip


# --------------------------------------------------------------------------- the object
def _stepped(world, setup, rng, steps=5):
    c = setup.controller
    c.reset()
    for _ in range(steps):
        c.step(*_inputs(setup, world, rng))
    return c


def test_controller_pickles_with_its_state(affine_world):
    _, world, setup = affine_world
    c = _stepped(world, setup, np.random.default_rng(0))
    assert isinstance(c, SpatialController)
    c2 = pickle.loads(pickle.dumps(c))
    assert callable(c2._begin) and callable(c2._end)  # the compiled entries are rebuilt
    for k in ("th_ki", "th_f", "th_md", "th_d", "cs", "prev_Rd", "prev_qr"):
        np.testing.assert_array_equal(getattr(c2.data, k), getattr(c.data, k), err_msg=k)
    _same_model(c2.model, c.model)


def test_unpickled_controller_gives_the_same_torque(affine_world):
    _, world, setup = affine_world
    rng = np.random.default_rng(0)
    c = _stepped(world, setup, rng)
    c2 = pickle.loads(pickle.dumps(c))
    for _ in range(3):  # the same state gives the same torque, bit for bit
        args = _inputs(setup, world, rng)
        np.testing.assert_array_equal(c2.step(*args), c.step(*args))
    for k in ("th_ki", "th_f", "th_md", "th_d", "cs"):
        np.testing.assert_array_equal(getattr(c2.data, k), getattr(c.data, k), err_msg=k)


def test_controller_reset_restores_the_initial_estimates(affine_world):
    _, world, setup = affine_world
    rng = np.random.default_rng(2)
    c = _stepped(world, setup, rng)
    for k in ("th_ki", "th_f", "th_md", "th_d"):
        assert not np.array_equal(getattr(c.data, k), getattr(c.model, "th0" + k[2:])), k
    assert c.dF != 0.0
    c.reset()
    assert c.dF == 0.0 and c.data.cs[1] == 0.0
    for k in ("th_ki", "th_f", "th_md", "th_d"):
        np.testing.assert_array_equal(getattr(c.data, k), getattr(c.model, "th0" + k[2:]))
    np.testing.assert_array_equal(c.data.prev_qr, 0.0)
    # reset is a fresh start: the same torques as a new controller
    fresh = SpatialController(c.belief, c.model)
    for _ in range(3):
        args = _inputs(setup, world, rng)
        np.testing.assert_array_equal(c.step(*args), fresh.step(*args))


def test_singular_jacobian_raises(affine_world):
    _, world, setup = affine_world
    b, m = setup.controller.belief, setup.controller.model
    model = spatial_law_model(b, SpatialGains(), m.dt, np.zeros(b.p_ki), m.th0_f, m.th0_md,
                              m.th0_d)  # fmt: skip
    c = SpatialController(b, model)  # th_ki = 0: Jh = 0
    with pytest.raises(np.linalg.LinAlgError, match="singular"):
        c.step(*_inputs(setup, world, np.random.default_rng(1)))


@pytest.mark.parametrize(
    ("gains", "kw", "field"),
    [
        ({"K_s": -1.0}, {}, "K_s"),
        ({"K_s": [1.0, 2.0]}, {}, "K_s"),
        ({"K": np.ones(3)}, {}, "K"),
        ({"K": -2e-4}, {}, "K"),
        ({"L_d": np.eye(3)}, {}, "L_d"),
        ({}, {"qr_ddot": "directional"}, "qr_ddot"),
        ({}, {"rotation": "sideways"}, "rotation"),
        ({}, {"region_k": [0.0, -1.0]}, "region_k"),
    ],
)
def test_bad_gains_are_refused_naming_the_field(affine_world, gains, kw, field):
    _, _, setup = affine_world
    b, m = setup.controller.belief, setup.controller.model
    with pytest.raises(ValueError, match=field):
        spatial_law_model(b, SpatialGains(**gains), m.dt, m.th0_ki, m.th0_f, m.th0_md, m.th0_d,
                          **kw)  # fmt: skip


# --------------------------------------------------------------------------- short runs
def test_pinhole_run_is_deterministic_and_physical(pinhole_runs):
    (a, sa), (b, sb), (c, _) = pinhole_runs
    assert sa["status"] == sb["status"] == "completed"
    assert a.data.keys() == b.data.keys()
    for k in a.data:
        np.testing.assert_array_equal(a.data[k], b.data[k], err_msg=k)
    assert not np.array_equal(a.data["x_meas"], c.data["x_meas"])  # the seed matters
    d = a.data
    assert len(d["t"]) == 200
    assert np.abs(d["constraint"]).max() < 1e-6
    assert sa["constraint_violation_max_m"] < 1e-6
    assert np.all(np.isfinite(d["lam"])) and np.all(np.isfinite(d["tau"]))
    # a pinhole truth has no theta_ki (and hence no V); the other truths exist
    assert np.all(np.isnan(d["theta_ki_true"]))
    for k in ("theta_f_true", "theta_md_true", "theta_d_true"):
        assert np.all(np.isfinite(d[k])), k
    assert np.all(np.isnan(d["V"])) and sa["lyapunov_ratio"] is None


def test_affine_run_truth_and_physics(affine_run):
    log, s = affine_run
    d = log.data
    assert s["status"] == "completed" and len(d["t"]) == 200
    assert np.abs(d["constraint"]).max() < 1e-6
    assert np.all(np.isfinite(d["lam"]))
    for k in ("theta_f_true", "theta_ki_true", "theta_md_true", "theta_d_true"):
        assert d[k].size and np.all(np.isfinite(d[k])), k
    assert d["theta_ki_true"].shape == d["theta_ki_hat"].shape[1:]
    assert np.all(np.isfinite(d["V"])) and np.all(np.isfinite(d["V_rhs"]))
    # the affine truth is the belief's structure: theta_ki(0) is near the true one but not it
    err = np.abs(d["theta_ki_hat"][0] - d["theta_ki_true"]).max()
    assert 0.0 < err < 0.5 * np.abs(d["theta_ki_true"]).max()


def _ratio_late(*overrides):
    """lyapunov_check over 0.1..0.3 s of a 0.3 s panda-table-affine run (past the start)."""
    log, _ = _run("panda-table-affine", "sim.duration=0.3", *overrides)
    d = log.data
    w = d["t"] >= 0.1 - 1e-9
    return lyapunov_check(d["t"][w], d["V"][w], d["V_rhs"][w])


def test_lyapunov_ratio_spec9_law():
    """(46) as a check with SPEC 9's Panda law pinned (alpha = 2, no K_s, joint-limit psi, plain
    backward-difference qr_ddot, difference image velocity); R = I and qr_ddot = none break it
    (measured 1.31e-3; 6.3; 0.19)."""
    paper = _ratio_late(*SPEC9)
    assert paper["steps"] == 199
    assert paper["ratio"] < LYAP_BOUND
    assert paper["increases"] == 0
    assert _ratio_late(*SPEC9, "controller.rotation=identity")["ratio"] > 100 * LYAP_BOUND
    assert _ratio_late(*SPEC9, "controller.qr_ddot=none")["ratio"] > 10 * LYAP_BOUND


def test_lyapunov_ratio_shipped_affine():
    """The shipped panda-table-affine (its own gains, K_s, tangent psi, regularised R, true image
    velocity): V_dot = RHS(46) + s_bar^T R d_hat holds for any R (the regularised R leaves a
    small residual of (36)); against RHS(46) alone the ratio is larger, and R = I breaks (46)."""
    log, _ = _run("panda-table-affine", "sim.duration=0.3")
    d = log.data
    w = d["t"] >= 0.1 - 1e-9
    with36 = lyapunov_check(d["t"][w], d["V"][w], d["V_rhs36"][w])
    assert with36["ratio"] < LYAP_BOUND_SHIPPED
    assert with36["increases"] == 0
    assert np.all(np.abs(d["sbar_Rd"]) <= 0.5 * 0.01 + 1e-12)  # (36)'s residual <= eps / 2
    ident = _run("panda-table-affine", "sim.duration=0.3", "controller.rotation=identity")[0].data
    w_i = ident["t"] >= 0.1 - 1e-9
    assert lyapunov_check(ident["t"][w_i], ident["V"][w_i], ident["V_rhs"][w_i])["ratio"] > (
        10 * with36["ratio"]
    )
    # the identity with the residual tests the law: without qr_ddot in the torque it breaks
    bad = _run("panda-table-affine", "sim.duration=0.3", "controller.qr_ddot=none")[0].data
    w_b = bad["t"] >= 0.1 - 1e-9
    assert lyapunov_check(bad["t"][w_b], bad["V"][w_b], bad["V_rhs36"][w_b])["ratio"] > (
        10 * with36["ratio"]
    )


def test_hybrid_known_tracks_exactly():
    base = ["sim.duration=0.3", "baseline.kp=400.0", "baseline.kv=40.0",
            "baseline.force_integral=10.0"]  # fmt: skip
    sc = load_scenario("panda-table-affine", base)
    ov = [*spatial_truth_as_estimates(sc), ("controller.kind", "hybrid-known")]
    sc = load_scenario("panda-table-affine", [*base, *ov])
    log, s = run_spatial(sc)
    assert s["status"] == "completed" and s["controller"] == "hybrid-known"
    d = log.data
    t = d["t"]
    A = build_world(sc.values).cameras[0].A
    e = d["x"][:, :2] - d["x_d"][:, :2]
    # the critically damped (wn = 20 1/s) answer to the path's velocity step at t = 0
    v = sc.get("task.speed") * np.asarray(sc.get("task.direction"), dtype=float)
    assert np.linalg.norm(v) == pytest.approx(0.025)  # the measured numbers are for 2.5 cm/s
    e_model = -(A @ v)[None, :] * (t * np.exp(-20.0 * t))[:, None]
    assert np.abs(e - e_model).max() < 0.015  # px; measured 0.0049 (peak 0.29)
    tip = np.linalg.norm(e, axis=1)
    assert tip[t >= 0.25].max() < 0.04  # px; measured 0.027
    f = np.abs(d["lam"] - d["lam_d"])
    assert f[t >= 0.1].max() < 0.05  # N; measured 0.034
    assert f[t >= 0.2].max() < 0.02  # N; measured 0.013
    assert np.abs(d["constraint"]).max() < 1e-6


# --------------------------------------------------------------------------- truth isolation
def _controller_of(overrides):
    sc = load_scenario("panda-table-affine", ["sim.duration=0.05", *overrides])
    world = build_world(sc.values)
    return world, build_controller(world, sc.values)


def _same_model(ma, mb, skip=()):
    for name in ma._fields:
        if name in skip:
            continue
        a, b = getattr(ma, name), getattr(mb, name)
        if isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, b, err_msg=name)
        else:
            assert a == b, name


def _belief_out(b, q, qd, th_f, th_ki):
    o = b.allocate()
    b.fill(q, qd, th_f, th_ki, o["Jh"], o["Jmh"], o["d_hat"], o["Yf"], o["Ymd"], o["Yki"])
    b.fill_Yd(q, qd, 0.3 * qd, -0.2 * qd, o["Yd"])
    return o


def test_controller_never_reads_the_truth():
    wa, sa = _controller_of([])
    wb, sb = _controller_of(["robot.tool_mass=1.3", "camera.fx=880.0"])
    wc, sc_ = _controller_of(["robot.tool_offset=[0.02, 0.01, 0.16]"])
    # the worlds really differ in their truth
    assert not np.array_equal(sa.truth["theta_d_true"], sb.truth["theta_d_true"])
    assert not np.array_equal(sa.truth["theta_ki_true"], sb.truth["theta_ki_true"])
    assert not np.array_equal(sa.truth["theta_f_true"], sc_.truth["theta_f_true"])
    np.testing.assert_array_equal(wa.q0, wb.q0)  # the tool's mass and the camera leave q0
    ma = sa.controller.model
    _same_model(ma, sb.controller.model)
    # a longer tool moves the measured start q0, which the controller may use: theta_ki(0) is
    # the believed camera linearised at the believed tip at that q0, nothing else differs
    assert not np.array_equal(wa.q0, wc.q0)
    _same_model(ma, sc_.controller.model, skip=("th0_ki",))
    bel = sa.controller.belief
    cams = [cam.affine_at(bel.arm.tool_position(wc.q0)) for cam in wa.cameras_hat]
    np.testing.assert_array_equal(sc_.controller.model.th0_ki, bel.initial_theta_ki(cams))
    rng = np.random.default_rng(3)
    for _ in range(3):
        q = wa.q0 + rng.normal(0.0, 0.1, wa.n)
        qd = rng.normal(0.0, 0.3, wa.n)
        th_f = ma.th0_f + rng.normal(0.0, 0.01, ma.th0_f.size)
        th_ki = ma.th0_ki * (1.0 + rng.normal(0.0, 0.05, ma.th0_ki.size))
        oa = _belief_out(bel, q, qd, th_f, th_ki)
        for s in (sb, sc_):
            ob = _belief_out(s.controller.belief, q, qd, th_f, th_ki)
            for k in oa:
                np.testing.assert_array_equal(oa[k], ob[k], err_msg=k)
            np.testing.assert_array_equal(sa.tau_init(q), s.tau_init(q))


# --------------------------------------------------------------------------- CLI
def test_cli_run_spatial_writes_everything(tmp_path):
    out = tmp_path / "run"
    rc = main(["run", "panda-table", "--set", "sim.duration=0.05", "--out", str(out), "--quiet"])
    assert rc == 0
    for f in ("summary.json", "log.npz", "scenario.toml"):
        assert (out / f).is_file(), f
    for f in ("image_paths.png", "force.png", "arm3d.png", "image_errors.png", "joints.png",
              "torques.png", "estimates.png", "rotation.png"):  # fmt: skip
        p = out / "figures" / f
        assert p.is_file() and p.stat().st_size > 1000, f
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["samples"] == 50
    with np.load(out / "log.npz") as z:
        assert z["q"].shape == (50, 7)
    assert load_scenario(out / "scenario.toml").get("sim.duration") == 0.05


def test_cli_compare_spatial(tmp_path, capsys):
    out = tmp_path / "cmp"
    names = ["cheah2010", "exact", "hybrid-known"]
    rc = main(["compare", "panda-table-affine", "--set", "sim.duration=0.05", "--controllers",
               ",".join(names), "--out", str(out), "--quiet"])  # fmt: skip
    assert rc == 0
    md = (out / "compare.md").read_text()
    rows = [ln for ln in md.splitlines() if ln.startswith("| ") and "completed" in ln]
    assert len(rows) == 3
    for name in names:
        assert sum(ln.startswith(f"| {name} |") for ln in rows) == 1, name
        assert (out / name / "summary.json").is_file()
    capsys.readouterr()
    rc = main(["compare", "panda-table", "--controllers", "arimoto", "--out",
               str(tmp_path / "c2"), "--quiet"])  # fmt: skip
    assert rc == 2
    err = capsys.readouterr().err
    assert "arimoto" in err
    for name in ("cheah2010", "exact", "fixed", "no-rotation", "hybrid-known"):
        assert name in err
    assert not (tmp_path / "c2").exists()


@pytest.mark.parametrize(
    "argv",
    [
        ["sweep", "panda-table", "--runs", "1"],
        ["tune", "panda-table", "--objective", "image_error_rms_px", "--trials", "1",
         "--param", "gains.alpha=log(1,3)"],
        ["atlas", "panda-table", "--runs", "2"],
    ],
    ids=["sweep", "tune", "atlas"],
)  # fmt: skip
def test_cli_planar_only_commands_refuse_spatial(tmp_path, capsys, argv):
    out = tmp_path / "o"
    assert main([*argv, "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "robot.urdf" in err and "planar arms only" in err and argv[0] in err
    assert not out.exists()


def test_plot_redraws_a_spatial_run_with_the_spatial_figures(tmp_path):
    """``visforce plot`` on a spatial run folder draws the spatial figures (not the planar ones),
    refuses --animate, and redraws a spatial compare folder's compare.png (the tip's image
    error, the force and the torques of every controller) identically."""
    from visforce.cli import main

    d = tmp_path / "run"
    assert main(["run", "panda-table", "--set", "sim.duration=0.03", "--out", str(d), "--quiet",
                 "--no-figures"]) == 0  # fmt: skip
    assert not (d / "figures").exists()
    assert main(["plot", str(d), "--quiet"]) == 0
    names = {p.name for p in (d / "figures").iterdir()}
    assert {"image_paths.png", "arm3d.png", "force.png"} <= names
    assert "fig4_image_errors.png" not in names
    assert main(["plot", str(d), "--animate", "--quiet"]) == 2
    c = tmp_path / "cmp"
    assert main(["compare", "panda-table", "--set", "sim.duration=0.03", "--controllers",
                 "cheah2010,no-rotation", "--out", str(c), "--quiet"]) == 0  # fmt: skip
    png = (c / "compare.png").read_bytes()
    assert png[:4] == b"\x89PNG"
    (c / "compare.png").unlink()
    assert main(["plot", str(c), "--quiet"]) == 0
    assert (c / "compare.png").read_bytes() == png
