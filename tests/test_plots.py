"""Tests for visforce.analysis.plots."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from matplotlib.figure import Figure

from visforce.analysis import plots

N, NJ, P, I, J, H = 500, 2, 10, 2, 4, 4
LOW_DPI = 40  # robustness checks need the full draw, not a sharp image

EXPECTED = [
    "fig4_image_errors.png",
    "fig5_force_error.png",
    "fig6_control_inputs.png",
    "image_plane.png",
    "estimates.png",
    "rotation.png",
    "lyapunov.png",
]


def make_log(n: int = N, *, md_truth_nan: bool = False, v_nan: bool = False) -> dict:
    rng = np.random.default_rng(0)
    t = np.arange(n) * 1e-3
    decay = np.exp(-5.0 * t)[:, None]
    x_d = np.column_stack([300 + 50 * np.sin(t), 200 + 50 * np.cos(t)])
    x = x_d + 20.0 * decay * np.array([1.0, -0.5])
    xd_d = np.column_stack([50 * np.cos(t), -50 * np.sin(t)])
    xdot = xd_d - 100.0 * decay * np.array([1.0, -0.5])
    lam_d = np.full(n, 5.0)
    lam = lam_d + 2.0 * decay[:, 0]

    def est(m: int) -> tuple[np.ndarray, np.ndarray]:
        true = rng.uniform(0.5, 2.0, m)
        return true * (1.0 - 0.5 * decay), true

    th_d, th_d_true = est(P)
    th_f, th_f_true = est(I)
    th_md, th_md_true = est(J)
    th_ki, th_ki_true = est(H)
    if md_truth_nan:
        th_md_true = np.full(J, np.nan)
    return {
        "t": t,
        "x": x,
        "x_d": x_d,
        "x_meas": x + rng.normal(0, 0.5, x.shape),
        "xdot": xdot,
        "xdot_d": xd_d,
        "xdot_meas": xdot + rng.normal(0, 5.0, xdot.shape),
        "lam": lam,
        "lam_d": lam_d,
        "lam_meas": lam + rng.normal(0, 0.05, n),
        "tau": np.column_stack([np.sin(10 * t), np.cos(10 * t)])[:, :NJ],
        "dF": np.cumsum(lam - lam_d) * 1e-3,
        "s": rng.normal(0, 0.1, (n, NJ)),
        "R_angle": np.radians(30.0) * (1.0 - decay[:, 0]),
        "theta_d_hat": th_d,
        "theta_f_hat": th_f,
        "theta_md_hat": th_md,
        "theta_ki_hat": th_ki,
        "theta_d_true": th_d_true,
        "theta_f_true": th_f_true,
        "theta_md_true": th_md_true,
        "theta_ki_true": th_ki_true,
        "V": np.full(n, np.nan) if v_nan else 10.0 * decay[:, 0] + 1e-3,
    }


def assert_png(path, min_bytes: int = 5000) -> None:
    assert path.is_file(), path
    data = path.read_bytes()
    assert data.startswith(b"\x89PNG"), path
    assert len(data) > min_bytes, (path, len(data))


def dashed_lines(ax) -> int:
    return sum(1 for line in ax.get_lines() if line.get_linestyle() == "--")


def test_save_figures_full_log(tmp_path):
    out = tmp_path / "figs" / "nested"
    paths = plots.save_figures(make_log(), out)
    assert [p.name for p in paths] == EXPECTED
    for name in EXPECTED:
        assert_png(out / name)
    # no temporary files left behind
    assert sorted(p.name for p in out.iterdir()) == sorted(EXPECTED)


def test_save_figures_nan_truth_and_nan_v(tmp_path):
    log = make_log(md_truth_nan=True, v_nan=True)
    paths = plots.save_figures(log, tmp_path, prefix="run1_")
    expected = ["run1_" + name for name in EXPECTED if name != "lyapunov.png"]
    assert [p.name for p in paths] == expected
    for name in expected:
        assert_png(tmp_path / name)
    assert not (tmp_path / "run1_lyapunov.png").exists()
    assert plots.fig_lyapunov(log) is None


def test_estimates_truth_lines():
    fig = plots.fig_estimates(make_log(md_truth_nan=True))
    assert isinstance(fig, Figure)
    ax_d, ax_f, ax_md, ax_ki = fig.axes[:4]
    assert dashed_lines(ax_d) == P
    assert dashed_lines(ax_f) == I
    assert dashed_lines(ax_md) == 0
    assert dashed_lines(ax_ki) == H
    # solid estimate lines are still drawn for the group without truth
    assert len(ax_md.get_lines()) == J
    # a truth line has the colour of its estimate
    solid = [ln for ln in ax_d.get_lines() if ln.get_linestyle() == "-"]
    dashed = [ln for ln in ax_d.get_lines() if ln.get_linestyle() == "--"]
    assert [ln.get_color() for ln in solid] == [ln.get_color() for ln in dashed]


def test_figure_contents():
    log = make_log()
    fig = plots.fig_image_errors(log, title="demo")
    top, bottom = fig.axes
    assert [ln.get_label() for ln in top.get_lines() if not ln.get_label().startswith("_")] == [
        "x",
        "y",
    ]
    err = top.get_lines()[0].get_ydata()
    np.testing.assert_allclose(err, log["x"][:, 0] - log["x_d"][:, 0])
    assert "px" in top.get_ylabel() and "px/s" in bottom.get_ylabel()
    assert "s" in bottom.get_xlabel()
    assert fig.get_suptitle() == "demo"

    fig = plots.fig_rotation(log)
    (ax,) = fig.axes
    assert dashed_lines(ax) == 2
    np.testing.assert_allclose(ax.get_lines()[0].get_ydata(), np.degrees(log["R_angle"]))

    fig = plots.fig_control_inputs(log)
    assert len(fig.axes[0].get_lines()) == NJ
    assert fig.axes[0].get_legend() is not None

    fig = plots.fig_lyapunov(log)  # V spans one decade: V - V(0) on a linear axis
    assert fig is not None and fig.axes[0].get_yscale() == "linear"
    for f in (
        plots.fig_image_errors,
        plots.fig_force_error,
        plots.fig_control_inputs,
        plots.fig_estimates,
        plots.fig_rotation,
    ):
        fig = f(log)
        assert tuple(fig.get_size_inches()) == pytest.approx((7.0, 5.0))
        for ax in fig.axes:
            assert ax.get_ylabel()


def test_lyapunov_non_positive_is_linear():
    log = make_log()
    log["V"] = log["V"] - 1.0
    fig = plots.fig_lyapunov(log)
    assert fig is not None and fig.axes[0].get_yscale() == "linear"


def test_robust_to_single_sample_and_nan_rows(tmp_path):
    log = make_log(1)
    for key in ("x", "lam", "theta_d_hat"):
        log[key][:] = np.nan
    assert len(plots.save_figures(log, tmp_path / "one", dpi=LOW_DPI)) == len(EXPECTED)
    log = make_log()
    for key in ("x", "xdot", "lam", "tau", "R_angle", "V", "theta_d_hat"):
        log[key][100:120] = np.nan
    log["V"][:50] = np.nan
    assert len(plots.save_figures(log, tmp_path / "nan", dpi=LOW_DPI)) == len(EXPECTED)


def test_robust_to_missing_keys(tmp_path):
    log = make_log()
    for key in ("t", "x_d", "lam_d", "tau", "theta_f_hat", "theta_ki_true", "V", "R_angle"):
        del log[key]
    paths = plots.save_figures(log, tmp_path / "missing", dpi=LOW_DPI)
    assert [p.name for p in paths] == EXPECTED[:-1]
    # an empty log still yields every figure but V (with "no data" notes)
    for make in (
        plots.fig_image_errors,
        plots.fig_force_error,
        plots.fig_control_inputs,
        plots.fig_estimates,
        plots.fig_rotation,
    ):
        assert isinstance(make({}), Figure)
    assert plots.fig_lyapunov({}) is None


def test_npz_log_from_threads(tmp_path):
    npz = tmp_path / "log.npz"
    np.savez(npz, **make_log(200))
    errors: list[BaseException] = []
    results: dict[str, list] = {}

    def work(name: str, log) -> None:
        try:
            results[name] = plots.save_figures(log, tmp_path / name, dpi=LOW_DPI)
        except BaseException as exc:  # pragma: no cover - reported below
            errors.append(exc)

    with np.load(npz) as npz_log:
        arrays = {k: npz_log[k] for k in npz_log.files}
        threads = [
            threading.Thread(target=work, args=("npz", npz_log)),
            threading.Thread(target=work, args=("dict", arrays)),
        ]
        for th in threads:
            th.start()
        for th in threads:
            th.join()
    assert not errors
    assert [p.name for p in results["npz"]] == EXPECTED
    assert [p.name for p in results["dict"]] == EXPECTED


# --------------------------------------------------------------------------------------------
# issue 12 item 4: figures that read well
# --------------------------------------------------------------------------------------------


def _drawn(fig: Figure) -> Figure:
    """Draw a figure (Agg) so that tick labels and offset texts are laid out."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig).draw()
    return fig


def _texts(ax) -> list[str]:
    return [t.get_text() for t in ax.texts]


def test_force_axes_exclude_the_startup_spike_but_name_it():
    log = make_log()
    log["lam"][0] = 0.0  # the sensor's lambda_0 = 0: an error of -lam_d = -5 N
    fig = plots.fig_force_error(log)
    top, bottom = fig.axes
    err = log["lam"] - log["lam_d"]
    late = err[log["t"] >= plots.STARTUP_S]
    lo, hi = top.get_ylim()
    assert lo > -5.0  # the spike is outside the axis ...
    assert lo <= late.min() and hi >= late.max()  # ... every later sample inside it
    (note,) = [t for t in _texts(top) if t.startswith("start-up transient, clipped")]
    assert "min -5.0 N" in note  # ... and named
    # the bottom panel keeps the desired force whole and clips only the measured spike
    blo, bhi = bottom.get_ylim()
    assert blo <= log["lam_d"].min() and bhi >= log["lam_d"].max()
    assert blo > 0.0 and any("min 0.0 N" in t for t in _texts(bottom))
    # the shaded span covers exactly the start-up window
    (span,) = top.patches
    assert span.get_x() == 0.0 and span.get_width() == pytest.approx(plots.STARTUP_S)


def test_force_axes_unclipped_without_a_transient_or_before_it_ends():
    log = make_log()  # lam = lam_d + 2 exp(-5t): smooth, nothing to clip
    lam = log["lam"] - log["lam_d"]
    top = plots.fig_force_error(log).axes[0]
    lo, hi = top.get_ylim()
    assert lo <= lam.min() and hi >= lam.max()
    assert not any(t.startswith("start-up") for t in _texts(top)) and not top.patches
    short = make_log(50)  # 0.05 s: ends inside the start-up window, autoscaled whole
    short["lam"][0] = 0.0
    top = plots.fig_force_error(short).axes[0]
    assert top.get_ylim()[0] <= -5.0
    assert not any(t.startswith("start-up") for t in _texts(top))


def test_lyapunov_axis_is_readable_and_offset_free():
    # the planar run's V: 1.48992e7, falling by ~0.5 in 10 s (every old tick read the same)
    t = np.arange(10_000) * 1e-3
    log = {
        "t": t,
        "V": 1.48992267e7 - 0.046 * t - 1e-4 * np.sin(t),
        "V_rhs": -0.046 - 1e-4 * np.cos(t),
    }
    fig = _drawn(plots.fig_lyapunov(log))
    (ax,) = fig.axes
    assert ax.get_yscale() == "linear"
    assert ax.yaxis.get_offset_text().get_text() == ""
    labels = [lb.get_text() for lb in ax.get_yticklabels() if lb.get_text()]
    assert len(labels) >= 3 and len(set(labels)) == len(labels)
    v_line, rhs_line = ax.get_lines()[:2]
    np.testing.assert_allclose(v_line.get_ydata(), log["V"] - log["V"][0])
    # V(0) + integral of the exact rate reproduces V: the dashed (46) curve lies on V - V(0)
    np.testing.assert_allclose(rhs_line.get_ydata(), v_line.get_ydata(), atol=1e-6)
    assert "1.48992e+07" in ax.get_title()


def test_lyapunov_log_axis_when_v_spans_decades():
    t = np.arange(500) * 1e-3
    fig = plots.fig_lyapunov({"t": t, "V": 1e3 * np.exp(-20 * t)})
    assert fig.axes[0].get_yscale() == "log"


def test_lyapunov_noise_caveat_only_with_noise_on():
    log = make_log()
    on = plots.fig_lyapunov(log, noise=True).axes[0]
    assert plots.NOISE_CAVEAT in _texts(on)
    assert plots.NOISE_CAVEAT == "noise on: V and (46) are meaningful noise-free only"
    for noise in (False, None):
        assert plots.NOISE_CAVEAT not in _texts(plots.fig_lyapunov(log, noise=noise).axes[0])
    # save_figures passes the scenario's noise flag through
    figs = plots.render_figures(log, {"noise": {"enabled": True}})
    assert plots.NOISE_CAVEAT in _texts(figs["lyapunov.png"].axes[0])
    figs = plots.render_figures(log, {"noise": {"enabled": False}})
    assert plots.NOISE_CAVEAT not in _texts(figs["lyapunov.png"].axes[0])


def test_image_plane_border_markers_and_aspect():
    log = make_log()
    fig = plots.fig_image_plane(log, image_size=(1280.0, 1024.0))
    whole, zoom = fig.axes[:2]
    (border,) = whole.patches
    assert (border.get_x(), border.get_y()) == (0.0, 0.0)
    assert (border.get_width(), border.get_height()) == (1280.0, 1024.0)
    lo, hi = whole.get_xlim()
    assert lo < 0.0 and hi > 1280.0
    for ax in (whole, zoom):
        assert ax.get_aspect() == 1.0
        assert ax.yaxis_inverted()  # v grows downwards, as in an image
    lines = {ln.get_label(): ln for ln in zoom.get_lines()}
    np.testing.assert_allclose(lines["x (true image)"].get_xydata(), log["x"])
    np.testing.assert_allclose(lines["$x_d$ (desired)"].get_xydata(), log["x_d"])
    np.testing.assert_allclose(lines["start"].get_xydata()[0], log["x"][0])
    end = [k for k in lines if k.startswith("end")][0]
    np.testing.assert_allclose(lines[end].get_xydata()[0], log["x"][-1])
    # the zoom box holds both paths
    (x0, x1), (y1, y0) = zoom.get_xlim(), zoom.get_ylim()
    pts = np.vstack([log["x"], log["x_d"]])
    assert x0 < pts[:, 0].min() and x1 > pts[:, 0].max()
    assert y0 < pts[:, 1].min() and y1 > pts[:, 1].max()
    assert fig.legends  # outside the axes
    assert not plots.fig_image_plane(log).axes[0].patches  # no size: no border
    assert "image_plane.png" in plots.render_figures(log)


def _compare_logs(n_runs: int = 7) -> dict:
    logs = {}
    names = ["exact", "fixed", "cheah2010", "no-rotation", "arimoto", "naive-image", "hybrid"]
    for k, name in enumerate(names[:n_runs]):
        log = make_log(1000)
        rng = np.random.default_rng(k)
        log["x"] = log["x_d"] + (10.0 ** (-k)) * (1 + rng.random((1000, 2)))
        log["lam"] = log["lam_d"] + rng.normal(0, 0.1 * (k + 1), 1000)
        log["lam"][0] = 0.0
        log["tau"] = log["tau"] + 3.0
        log["tau"][:10] = 1000.0  # start-up torque spike
        logs[name] = log
    return logs


def test_compare_panels_clipped_and_paper_law_on_top():
    logs = _compare_logs()
    fig = plots.fig_compare(logs, title="demo")
    img, force, lam, torque = fig.axes
    assert img.get_yscale() == "log" and force.get_yscale() == "log"
    assert torque.get_ylim()[1] < 100.0  # the start-up spike of 1000 N m is outside
    late = np.hypot(*logs["exact"]["tau"][100:].T)
    assert torque.get_ylim()[1] >= late.max() - 0.5  # the later torque stays inside
    assert lam.get_ylim()[0] > 0.0  # lambda_0 = 0 clipped
    assert fig.legends and all(ax.get_legend() is None for ax in fig.axes)
    for ax in fig.axes:
        runs = [ln for ln in ax.get_lines() if ln.get_label() in logs]
        assert len(runs) == len(logs)
        paper = next(ln for ln in runs if ln.get_label() == "cheah2010")
        others = [ln for ln in runs if ln is not paper]
        assert runs[-1] is paper  # drawn last
        assert paper.get_linewidth() > 2 * max(ln.get_linewidth() for ln in others)
        assert paper.get_zorder() > max(ln.get_zorder() for ln in others)
    texts = [t.get_text() for t in fig.legends[0].get_texts()]
    assert texts[0] == "cheah2010" and set(logs) <= set(texts)


def test_compare_without_the_paper_law_and_with_bad_logs():
    logs = _compare_logs(2)
    logs["broken"] = {"t": np.arange(3.0)}
    for key in ("x", "lam", "tau"):  # a run that diverged: a non-finite tail
        logs["fixed"][key][900:] = np.nan
    fig = plots.fig_compare(logs)
    runs = [ln.get_label() for ln in fig.axes[0].get_lines()]
    assert runs == ["exact", "fixed"]
    assert isinstance(plots.fig_compare({}), Figure)


def test_moving_average_is_exact_on_a_line_and_keeps_length():
    from visforce.analysis.plots.compare import smooth

    y = np.arange(100.0)
    s = smooth(y, 9)
    assert s.shape == y.shape
    np.testing.assert_allclose(s[4:-4], y[4:-4])  # a centred mean of a line is the line
    np.testing.assert_allclose(smooth(np.ones(7), 50), 1.0)


def test_pngs_are_deterministic():
    from visforce.analysis.plots._common import png_bytes

    log = make_log(300)
    a = png_bytes(plots.fig_force_error(log), LOW_DPI)
    b = png_bytes(plots.fig_force_error({k: v.copy() for k, v in log.items()}), LOW_DPI)
    assert a == b and a.startswith(b"\x89PNG")
    assert b"matplotlib" not in a  # no Software metadata naming the version


# --------------------------------------------------------------------------------------------
# the animation
# --------------------------------------------------------------------------------------------


def test_frame_indices():
    from visforce.analysis.animation import frame_indices

    t = np.arange(10_000) * 1e-3  # 10 s at 1 kHz
    idx = frame_indices(t, fps=15, max_frames=150)
    assert idx.size == 150 and idx[0] == 0 and idx[-1] == t.size - 1
    assert np.all(np.diff(idx) > 0)
    idx = frame_indices(t[:500], fps=15, max_frames=150)  # 0.5 s: 15 fps of real time
    assert idx.size == 8 and np.allclose(np.diff(t[idx]), t[499] / 7, atol=1e-3)
    t_nan = t[:500].copy()
    t_nan[400:] = np.nan  # a run whose state went non-finite
    assert frame_indices(t_nan).max() < 400
    assert frame_indices(np.array([0.0])).tolist() == [0]
    with pytest.raises(ValueError):
        frame_indices(t, fps=0)


def test_joint_positions_match_the_arm_model():
    from visforce.analysis.animation import joint_positions
    from visforce.robot import PlanarArm

    rng = np.random.default_rng(1)
    lengths = np.array([0.3, 0.25, 0.2, 0.15])
    arm = PlanarArm(link_lengths=lengths, link_masses=np.ones(4), com_fractions=np.full(4, 0.5))
    q = rng.uniform(-np.pi, np.pi, (20, 4))
    pts = joint_positions(q, lengths)
    assert pts.shape == (20, 5, 2)
    np.testing.assert_allclose(pts[:, 0], 0.0)
    for k in range(20):
        np.testing.assert_allclose(pts[k, -1], arm.forward_kinematics(q[k]), atol=1e-12)
    np.testing.assert_allclose(
        np.linalg.norm(np.diff(pts, axis=1), axis=2), np.tile(lengths, (20, 1))
    )
    with pytest.raises(ValueError, match="link lengths"):
        joint_positions(q, lengths[:3])


@pytest.mark.parametrize("n_links", [2, 3])
def test_animation_gif_frames(tmp_path, n_links):
    from PIL import Image

    from visforce.analysis.animation import frame_indices, save_animation
    from visforce.scenario import load_scenario

    values = load_scenario("planar").values
    lengths = [0.43, 0.43] if n_links == 2 else [0.3, 0.3, 0.26]
    values = {**values, "robot": {**values["robot"], "link_lengths": lengths}}
    t = np.arange(400) * 1e-3
    q = np.column_stack([np.linspace(-0.5, -0.1, t.size)] + [np.full(t.size, 0.8)] * (n_links - 1))
    log = {"t": t, "q": q, "lam": np.full(t.size, 15.0), "x_d": make_log(400)["x_d"]}
    path = save_animation(log, values, tmp_path / "figs" / "animation.gif", fps=20)
    assert path == tmp_path / "figs" / "animation.gif"
    with Image.open(path) as im:
        assert im.format == "GIF"
        assert im.n_frames == len(frame_indices(t, fps=20)) == 8
        assert im.info.get("duration") == 50  # ms: 20 fps
        assert im.size[0] > 300 and im.size[1] > 300
    assert sorted(p.name for p in path.parent.iterdir()) == ["animation.gif"]  # no temporaries
    with pytest.raises(ValueError, match="link lengths"):
        save_animation({"t": t, "q": q[:, :1]}, values, tmp_path / "bad.gif")


def test_envelope_keeps_every_extreme_of_a_long_line_and_leaves_short_ones_alone():
    from visforce.analysis.plots._common import envelope

    rng = np.random.default_rng(5)
    t = np.arange(600_000) * 1e-3
    y = np.sin(t) + 0.01 * rng.normal(size=t.size)
    y[123_457] = 40.0  # a one-sample spike
    y[400_001] = np.nan
    tt, yy = envelope(t, y)
    assert tt.size <= 20_002 and np.all(np.diff(tt) > 0)
    assert np.nanmax(yy) == 40.0 and np.nanmin(yy) == np.nanmin(y)
    idx = np.searchsorted(t, tt)
    np.testing.assert_array_equal(yy, y[idx])  # real samples, not resampled values
    short = t[:10_000]
    a, b = envelope(short, y[:10_000])
    assert a is short and b.size == 10_000
