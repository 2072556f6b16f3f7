"""`visforce atlas`: the uncertainty set, the plan's ranges, replay, figures and refusals."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from visforce import atlas
from visforce.cli import main
from visforce.scenario import ScenarioError, load_scenario
from visforce.sweep import TABLE_METRICS

RUNS = 14
DOCUMENTED = {k for k, _ in atlas.ESTIMATES + atlas.GAINS} | {
    k for keys in atlas.SURFACE_ESTIMATES.values() for k, _ in keys
}


@pytest.fixture(scope="module")
def atlas_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("atlas")
    rc = main(["atlas", "planar", "--runs", str(RUNS), "--duration", "0.6", "--workers", "1",
               "--seed", "3", "--out", str(out), "--quiet"])  # fmt: skip
    assert rc == 0
    return out


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_plan_varies_only_documented_keys_within_ranges(atlas_dir):
    sc = load_scenario("planar")
    varies, _, left = atlas.uncertainty_set(sc)
    keys = [v.key for v in varies]
    assert set(keys) <= DOCUMENTED and "estimates.c" not in keys
    assert {"estimates.a", "estimates.b"} <= set(left)  # planar believes a plane
    rows = _rows(atlas_dir / "sweep.csv")
    assert len(rows) == RUNS and len({r["seed"] for r in rows}) == RUNS
    fixed = {"run", "seed", "status", "message", *TABLE_METRICS}
    assert set(rows[0]) - fixed == set(keys)  # nothing else varied
    for v in varies:
        nominal = np.asarray(sc.get(v.key), dtype=float)
        lo, hi = atlas.ESTIMATE_FACTORS if v.key.startswith("estimates.") else atlas.GAIN_FACTORS
        assert v.args[:2] == (lo, hi)
        assert v.kind == ("uniform" if v.key.startswith("estimates.") else "loguniform")
        for r in rows:
            value = np.asarray(json.loads(r[v.key]), dtype=float)
            assert value.shape == nominal.shape
            ratio = value[nominal != 0] / nominal[nominal != 0]
            assert np.all(ratio >= lo * (1 - 1e-12)) and np.all(ratio <= hi * (1 + 1e-12))
            assert np.allclose(ratio, ratio.flat[0], rtol=1e-12)  # one factor per key and run


def test_loguniform_factor_is_uniform_in_log():
    v = atlas.Scaled("gains.alpha", "loguniform", (*atlas.GAIN_FACTORS, 2.0))
    rng = np.random.default_rng(1)
    f = np.array([v.factor(v.draw(rng)) for _ in range(4000)])
    lg = np.log10(f)
    assert lg.min() >= -0.5 - 1e-12 and lg.max() <= 0.5 + 1e-12
    # uniform on [-1/2, 1/2]: mean 0, variance 1/12 (4000 draws: a few standard errors)
    assert abs(lg.mean()) < 4 * math.sqrt(1 / 12 / 4000)
    assert abs(lg.var() - 1 / 12) < 0.01
    m = atlas.Scaled("gains.K", "uniform", (0.7, 1.3, [[2.0, 0.5], [0.5, 1.0]]))
    drawn = np.asarray(m.draw(rng))
    assert np.allclose(drawn / np.array([[2.0, 0.5], [0.5, 1.0]]), m.factor(drawn.tolist()))


def test_row_replays_through_visforce_run(atlas_dir, tmp_path):
    rows = _rows(atlas_dir / "sweep.csv")
    keys = [v.key for v in atlas.uncertainty_set(load_scenario("planar"))[0]]
    r = rows[5]
    sets = [a for k in keys for a in ("--set", f"{k}={r[k]}")]
    out = tmp_path / "replay"
    rc = main(["run", str(atlas_dir / "scenario.toml"), "--seed", r["seed"], *sets,
               "--out", str(out), "--no-figures", "--quiet"])  # fmt: skip
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == r["status"] and rc in (0, 3)
    assert repr(summary["image_error_rms_px"]) == r["image_error_rms_px"]


def test_figures_are_pngs_and_json_lists_the_set(atlas_dir):
    meta = json.loads((atlas_dir / "atlas.json").read_text())
    varies, _, _ = atlas.uncertainty_set(load_scenario("planar"))
    assert [u["key"] for u in meta["uncertainties"]] == [v.key for v in varies]
    assert meta["status"] == "completed" and meta["runs_done"] == RUNS
    assert set(meta["sensitivity"]) == {v.key for v in varies}
    assert len(meta["pairs"]) == 3 and "estimates.c" in atlas.__doc__
    names = {f"figures/{atlas_pair(a, b)}" for a, b in meta["pairs"]} | {"figures/overview.png"}
    assert set(meta["figures"]) == names
    for name in names:
        assert (atlas_dir / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def atlas_pair(a, b):
    from visforce.analysis.plots.atlas import pair_file  # noqa: PLC0415

    return pair_file(a, b)


@pytest.mark.parametrize(
    ("argv", "names"),
    [
        (["--pairs", "gains.alpha:robot.link_lengths"], ["robot.link_lengths", "gains.alpha"]),
        (["--pairs", "gains.alpha"], ["KEY1:KEY2"]),
        (["--pairs", "gains.K:gains.K"], ["gains.K", "itself"]),
        (["--runs", "0"], ["--runs"]),
        (["--set", "controller.kind=arimoto"], ["controller.kind", "cheah2010"]),
        (["--set", "gains.alpha=-1"], ["gains.alpha"]),
    ],
)
def test_bad_input_exits_2_naming_the_key(argv, names, tmp_path, capsys):
    rc = main(["atlas", "planar", "--out", str(tmp_path / "a"), "--quiet", *argv])
    err = capsys.readouterr().err
    assert rc == 2
    for n in names:
        assert n in err
    assert not (tmp_path / "a" / "sweep.csv").exists()  # refused before any work


def test_uncertainty_set_follows_the_scenario():
    curve = atlas.uncertainty_set(load_scenario("curve"))[0]
    keys = {v.key for v in curve}
    assert {"estimates.a", "estimates.b"} <= keys and "estimates.gamma_s" not in keys
    frozen, _, left = atlas.uncertainty_set(load_scenario("planar", ["controller.adapt=false"]))
    assert not any(v.key.startswith("gains.L_") for v in frozen) and "gains.L_d" in left
    zero, _, left = atlas.uncertainty_set(load_scenario("planar", ["estimates.gamma_s=0"]))
    assert "estimates.gamma_s" in left and "estimates.gamma_s" not in {v.key for v in zero}
    with pytest.raises(ScenarioError, match="not a varied key"):
        atlas.parse_pairs("gains.alpha:estimates.c", [v.key for v in curve])


def _synthetic(n, seed):
    """Rows whose outcome depends on gains.alpha only (settled below factor 1, stopped above)."""
    varies = [atlas.Scaled(k, "loguniform", (*atlas.GAIN_FACTORS, 1.0)) for k in
              ("gains.alpha", "gains.beta")]  # fmt: skip
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(n):
        a, b = (v.draw(rng) for v in varies)
        status = "completed" if a < 1.0 else "diverged"
        rows.append({"gains.alpha": a, "gains.beta": b, "status": status, "t_end": 1.0,
                     atlas.SETTLING_KEY: 2.0 * a if a < 1.0 else None})  # fmt: skip
    return rows, varies


def test_sensitivity_finds_the_key_that_matters():
    rows, varies = _synthetic(400, 0)
    s = atlas.sensitivity(rows, varies, 10.0)
    assert s["gains.alpha"]["influence"] > 0.8 and s["gains.beta"]["influence"] < 0.05
    assert s["gains.alpha"]["rank_correlation"] > 0.9  # larger alpha: later, then stopped
    assert s["gains.alpha"]["failure_low"] == 0.0 and s["gains.alpha"]["failure_high"] == 1.0
    assert atlas.default_pairs(s)[0] == ("gains.alpha", "gains.beta")


def test_ranks_and_rank_correlation_match_scipy():
    stats = pytest.importorskip("scipy.stats")
    rng = np.random.default_rng(2)
    x = np.round(rng.normal(size=200), 1)  # ties
    assert np.allclose(atlas._ranks(x) + 1, stats.rankdata(x))
    rows, varies = _synthetic(300, 5)
    f = atlas.factors(rows, varies)["gains.beta"]
    y = [atlas.outcome(r, 10.0) for r in rows]
    rho = atlas.sensitivity(rows, varies, 10.0)["gains.beta"]["rank_correlation"]
    assert rho == pytest.approx(stats.spearmanr(f, y).statistic, abs=1e-12)


def test_outcome_order():
    d = 10.0
    settled = {"status": "completed", atlas.SETTLING_KEY: 3.0}
    never_small = {"status": "completed", atlas.SETTLING_KEY: None, "image_error_rms_px": 1.0}
    never_big = {"status": "completed", atlas.SETTLING_KEY: None, "image_error_rms_px": 50.0}
    late = {"status": "diverged", "t_end": 9.0}
    early = {"status": "diverged", "t_end": 1.0}
    seq = [atlas.outcome(r, d) for r in (settled, never_small, never_big, late, early)]
    assert seq == sorted(seq) and len(set(seq)) == 5 and seq[0] == 3.0
    assert [atlas.failed(r) for r in (settled, never_small, late)] == [False, True, True]
