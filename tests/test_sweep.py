"""`visforce sweep`: seeds, varied keys, the table, plots, and exact replay of a row."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from visforce.cli import main
from visforce.scenario import ScenarioError, load_scenario
from visforce.sweep import parse_vary, plan


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep")
    rc = main([
        "sweep", "planar", "--runs", "6", "--duration", "1.2", "--out", str(out), "--quiet",
        "--vary", "gains.alpha=uniform(0.2, 2.0)", "--vary", "robot.elbow=choice('up')",
        "--vary", "gains.gamma=normal(15, 20)",  # some draws are negative: refused rows
    ])  # fmt: skip
    assert rc == 0
    return out


def test_table_and_plots_written(sweep_dir):
    rows = _rows(sweep_dir / "sweep.csv")
    assert [int(r["run"]) for r in rows] == list(range(6))
    assert {"seed", "gains.alpha", "gains.gamma", "status", "image_error_rms_px"} <= set(rows[0])
    assert len({r["seed"] for r in rows}) == 6  # independent noise seeds
    for r in rows:
        if float(r["gains.gamma"]) <= 0:
            assert r["status"] == "refused" and "gains.gamma" in r["message"]
        else:
            assert r["status"] == "completed"
        assert 0.2 <= float(r["gains.alpha"]) <= 2.0
    meta = json.loads((sweep_dir / "sweep.json").read_text())
    assert sum(meta["status_counts"].values()) == 6
    for name in ("distributions.png", "outcomes.png", "vs_gains_alpha.png"):
        assert (sweep_dir / "figures" / name).read_bytes()[:4] == b"\x89PNG"


def test_a_row_replays_exactly_with_visforce_run(sweep_dir, tmp_path):
    rows = [r for r in _rows(sweep_dir / "sweep.csv") if r["status"] == "completed"]
    r = rows[-1]
    rc = main([
        "run", str(sweep_dir / "scenario.toml"), "--seed", r["seed"],
        "--set", f"gains.alpha={r['gains.alpha']}", "--set", f"gains.gamma={r['gains.gamma']}",
        "--set", f"robot.elbow={r['robot.elbow']}", "--out", str(tmp_path), "--quiet",
        "--no-figures",
    ])  # fmt: skip
    assert rc == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    for key in ("image_error_rms_px", "force_error_rms_N", "lambda_min_N", "torque_max_Nm"):
        assert repr(summary[key]) == r[key], key  # bit for bit


def test_plan_is_deterministic_and_noise_only_without_vary():
    sc = load_scenario("planar")
    a, b = plan(sc, 5, []), plan(sc, 5, [])
    assert a == b
    assert all(p["values"] == {} for p in a)
    assert len({p["seed"] for p in a}) == 5
    c = plan(load_scenario("planar", ["sim.seed=1"]), 5, [])
    assert {p["seed"] for p in a}.isdisjoint({p["seed"] for p in c})
    v = plan(sc, 400, [parse_vary("gains.alpha=normal(1.0, 0.1)")])
    x = np.array([p["values"]["gains.alpha"] for p in v])
    assert abs(x.mean() - 1.0) < 0.03 and abs(x.std() - 0.1) < 0.02  # 400 draws: ~3 sigma


@pytest.mark.parametrize(
    "text",
    ["gains.alpha=uniform(2, 1)", "gains.alpha=normal(1, -1)", "gains.alpha=triangle(0,1)",
     "gains.alhpa=uniform(0,1)", "gains.alpha=uniform(0)", "gains.alpha=choice()"],
)  # fmt: skip
def test_bad_vary_refused(text, capsys):
    with pytest.raises(ScenarioError):
        parse_vary(text)
    assert main(["sweep", "planar", "--runs", "2", "--vary", text]) == 2
    assert "error" in capsys.readouterr().err


def test_workers_do_not_change_the_table(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    common = ["sweep", "planar", "--runs", "3", "--duration", "0.3", "--quiet", "--no-figures",
              "--vary", "gains.alpha=uniform(0.2, 2.0)"]  # fmt: skip
    assert main([*common, "--out", str(a), "--workers", "1"]) == 0
    assert main([*common, "--out", str(b), "--workers", "2"]) == 0
    assert (a / "sweep.csv").read_text() == (b / "sweep.csv").read_text()
