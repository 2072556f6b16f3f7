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

    fig = plots.fig_lyapunov(log)
    assert fig is not None and fig.axes[0].get_yscale() == "log"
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
    assert len(plots.save_figures(log, tmp_path / "one", dpi=LOW_DPI)) == 6
    log = make_log()
    for key in ("x", "xdot", "lam", "tau", "R_angle", "V", "theta_d_hat"):
        log[key][100:120] = np.nan
    log["V"][:50] = np.nan
    assert len(plots.save_figures(log, tmp_path / "nan", dpi=LOW_DPI)) == 6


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
