"""The sweep's design: --vary parsing, --grid axes, duplicates and reserved keys, the run plan."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from visforce.scenario import ScenarioError, load_scenario
from visforce.sweepplan import check_design, grid_points, parse_grid, parse_vary, plan


def test_choice_takes_bare_words_like_set():
    v = parse_vary("controller.rotation=choice(paper, identity)")
    assert v.args == ("paper", "identity")
    v = parse_vary("robot.elbow=choice('up', \"down\")")
    assert v.args == ("up", "down")
    v = parse_vary("gains.K=choice([[2, 0], [0, 2]], 3e-4, true)")
    assert v.args == ([[2, 0], [0, 2]], 3e-4, True)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("gains.alhpa=uniform(0, 1)", "did you mean 'gains.alpha'"),
        ("sim.seed=uniform(0, 5)", "--seed"),
        ("gains.alpha=choice(a b)", "cannot read"),
        ("gains.alpha=choice(1,\n2)", "control characters"),
    ],
)
def test_bad_vary_names_the_problem(text, needle):
    with pytest.raises(ScenarioError, match=needle):
        parse_vary(text)


def test_linear_log_and_list_grids():
    g = parse_grid("gains.alpha=0.5:2.5:5")
    np.testing.assert_array_equal(g.values, np.linspace(0.5, 2.5, 5))
    g = parse_grid("gains.L_md=1e-4:1:5:log")
    assert g.values[0] == pytest.approx(1e-4, rel=1e-15) and g.values[-1] == pytest.approx(1.0)
    ratios = np.diff(np.log(g.values))
    np.testing.assert_allclose(ratios, ratios[0], rtol=1e-12)  # geometric spacing
    assert parse_grid("sim.substeps=1:4:4").values == (1, 2, 3, 4)
    assert parse_grid("controller.rotation=[paper, identity]").values == ("paper", "identity")
    assert parse_grid("gains.alpha=3:9:1").values == (3.0,)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("gains.alpha=1:2", "a:b:n"),
        ("gains.alpha=1:2:0", "count"),
        ("gains.alpha=1:1:3", "a != b"),
        ("gains.alpha=0:1:3:log", "a > 0"),
        ("gains.alpha=1:2:x", "whole count"),
        ("gains.alpha=1:inf:3", "finite"),
        ("sim.substeps=1:2:3", "whole numbers"),
        ("gains.alpha=[]", "at least one"),
        ("gains.alpha=[1, 1]", "twice"),
        ("sim.seed=[1, 2]", "--seed"),
        ("nokey=1:2:3", "unknown key"),
    ],
)
def test_bad_grid_names_the_problem(text, needle):
    with pytest.raises(ScenarioError, match=needle):
        parse_grid(text)


def test_a_key_given_twice_is_refused():
    a = parse_vary("gains.alpha=uniform(0.1, 1)")
    with pytest.raises(ScenarioError, match="gains.alpha"):
        check_design([a, parse_vary("gains.alpha=normal(1, 0.1)")], [])
    with pytest.raises(ScenarioError, match="--grid"):
        check_design([a], [parse_grid("gains.alpha=1:2:2")])
    with pytest.raises(ScenarioError, match="--grid"):
        check_design([], [parse_grid("gains.beta=1:2:2"), parse_grid("gains.beta=[3]")])


def test_grid_plan_covers_every_combination_in_order():
    sc = load_scenario("planar")
    ga, gb = parse_grid("gains.alpha=0.2:1:3"), parse_grid("controller.rotation=[paper,identity]")
    p = plan(sc, 2, [parse_vary("gains.gamma=uniform(5, 20)")], [ga, gb])
    assert len(p) == 3 * 2 * 2 == 2 * grid_points([ga, gb])
    want = [c for c in itertools.product(ga.values, gb.values) for _ in range(2)]
    got = [(r["values"]["gains.alpha"], r["values"]["controller.rotation"]) for r in p]
    assert got == want  # first grid slowest, repeats innermost
    assert [r["run"] for r in p] == list(range(12))
    assert len({r["seed"] for r in p}) == 12
    assert all(5 <= r["values"]["gains.gamma"] <= 20 for r in p)
    assert plan(sc, 2, [parse_vary("gains.gamma=uniform(5, 20)")], [ga, gb]) == p


def test_no_grid_plan_is_unchanged_by_the_grid_machinery():
    """Without a grid, seeds and draws are those of SeedSequence(sim.seed).spawn(runs)."""
    sc = load_scenario("planar", ["sim.seed=7"])
    v = parse_vary("gains.alpha=uniform(0.1, 1)")
    p = plan(sc, 4, [v])
    for i, child in enumerate(np.random.SeedSequence(7).spawn(4)):
        seed = int(child.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))
        draw = float(np.random.default_rng(child.spawn(1)[0]).uniform(0.1, 1))
        assert p[i] == {"run": i, "seed": seed, "values": {"gains.alpha": draw}}


@settings(max_examples=150, deadline=None)
@given(st.text(max_size=60))
def test_random_text_gives_only_a_clean_refusal(text):
    for parse in (parse_vary, parse_grid):
        for t in (text, "gains.alpha=" + text, "gains.alpha=choice(" + text + ")"):
            try:
                parse(t)
            except ScenarioError:
                pass


def test_grid_sweep_through_the_cli_writes_every_combination(tmp_path):
    import csv

    import pyarrow.parquet as pq

    from visforce.cli import main

    out = tmp_path / "g"
    rc = main([
        "sweep", "planar", "--grid", "gains.alpha=0.5:1.5:2", "--grid",
        "controller.rotation=[paper, identity]", "--duration", "0.3", "--out", str(out),
        "--quiet", "--no-figures",
    ])  # fmt: skip
    assert rc == 0
    with open(out / "sweep.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    got = [(float(r["gains.alpha"]), r["controller.rotation"]) for r in rows]
    assert got == [(0.5, "paper"), (0.5, "identity"), (1.5, "paper"), (1.5, "identity")]
    table = pq.read_table(out / "sweep.parquet").to_pylist()
    assert [r["gains.alpha"] for r in table] == [a for a, _ in got]
    assert [repr(r["image_error_rms_px"]) for r in table] == [
        r["image_error_rms_px"] for r in rows
    ]  # the same floats, bit for bit


@pytest.mark.parametrize(
    "extra",
    [
        [
            "--runs",
            "2",
            "--vary",
            "gains.alpha=uniform(0.1,1)",
            "--vary",
            "gains.alpha=uniform(1,2)",
        ],
        ["--runs", "2", "--vary", "sim.seed=uniform(0,9)"],
        ["--grid", "gains.alpha=1:2:2", "--vary", "gains.alpha=uniform(1,2)"],
        ["--vary", "gains.alpha=uniform(0.1,1)"],  # no --runs and no --grid
        ["--grid", "gains.alpha=1:2:10000", "--grid", "gains.beta=1:2:10000"],  # 10^8 runs
    ],
)
def test_bad_sweep_designs_exit_2_before_any_run(extra, tmp_path, capsys):
    from visforce.cli import main

    assert main(["sweep", "planar", "--out", str(tmp_path / "x"), *extra]) == 2
    assert "error" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
