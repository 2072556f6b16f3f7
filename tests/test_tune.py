"""`visforce tune`: search space parsing, seeded determinism, resuming, constraints, replay."""

from __future__ import annotations

import csv
import json
import math
import re
import shlex

import pyarrow.parquet as pq
import pytest

from visforce import tune
from visforce.cli import main
from visforce.scenario import ScenarioError, load_scenario
from visforce.tune import (
    Constraint,
    objective_value,
    parse_constraint,
    parse_param,
    parse_params,
    toml_literal,
)

SEARCH = ["--param", "gains.alpha=log(0.1,50)", "--param", "gains.L_md=log(1e-4,1)"]
FAST = ["--duration", "0.5", "--startup-trials", "2", "--quiet", "--no-figures"]


def _tune(out, *extra, trials=4, objective="image_settling_time_s"):
    return main([
        "tune", "planar", *SEARCH, "--objective", objective, "--trials", str(trials),
        "--out", str(out), *FAST, *extra,
    ])  # fmt: skip


def _rows(folder):
    with open(folder / "trials.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def _key(rows):
    """What identifies a trial: its number, parameters and objective (CSV text: exact)."""
    return [(r["number"], r["gains.alpha"], r["gains.L_md"], r["objective"]) for r in rows]


# ------------------------------------------------------------------ parsing
def test_param_kinds_parse():
    base = load_scenario("planar")
    p = parse_param("gains.alpha=log(0.1, 50)", base)
    assert (p.key, p.kind, p.args) == ("gains.alpha", "log", (0.1, 50.0))
    assert parse_param("gains.gamma=uniform(1,20)").args == (1.0, 20.0)
    assert parse_param("rbf.counts=int(2, 9)").kind == "int"  # any key; the value is checked later
    c = parse_param("controller.rotation=choice(paper, identity)", base)
    assert c.args == ("paper", "identity")  # bare words are strings, as for --set
    m = parse_param("gains.K=choice(3e-4, [[3e-4, 0.0], [0.0, 6e-4]])", base)
    assert m.args[1] == [[3e-4, 0.0], [0.0, 6e-4]]
    assert m.value(m.distribution().choices[1]) == [[3e-4, 0.0], [0.0, 6e-4]]


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("gains.alpah=log(0.1,50)", "did you mean 'gains.alpha'"),
        ("gains.alpha=logn(0.1,50)", "unknown distribution 'logn'.*did you mean 'log'"),
        ("gains.alpha=log(0,50)", "0 < a < b"),
        ("gains.alpha=uniform(5,1)", "a < b"),
        ("gains.alpha=uniform(1)", "two finite numbers"),
        ("gains.alpha=uniform(1, nan)", "two finite numbers"),
        ("rbf.width=int(1.5, 3)", "two integers"),
        ("gains.alpha=choice()", "at least one value"),
        ("gains.alpha=choice(1, 1)", "must differ"),
        ("gains.alpha=uniform(-1,1)", "refuses"),  # alpha must be > 0: found before any trial
        ("controller.rotation=choice(paper,sideways)", "refuses"),
        ("sim.seed=int(0,9)", "same in every trial"),
        ("gains.alpha", "must read KEY=uniform"),
    ],
)
def test_bad_params_are_refused_with_the_key(text, match):
    with pytest.raises(ScenarioError, match=match):
        parse_param(text, load_scenario("planar"))


def test_duplicate_and_missing_params_refused():
    with pytest.raises(ScenarioError, match="given twice"):
        parse_params(["gains.alpha=log(0.1,1)", "gains.alpha=uniform(1,2)"])
    with pytest.raises(tune.TuneError, match="at least one"):
        parse_params([])


def test_constraints_follow_optunas_sign_convention():
    gt = parse_constraint("lambda_min_N>0")
    assert (gt.key, gt.op, gt.bound) == ("lambda_min_N", ">", 0.0)
    assert gt.violation(3.0) == -3.0 and gt.violation(-2.0) == 2.0
    assert gt.violation(0.0) > 0  # strict: equality is infeasible
    assert Constraint("x", ">=", 0.0, "x>=0").violation(0.0) == 0.0  # feasible (<= 0)
    lt = parse_constraint("torque_max_Nm <= 20")
    assert lt.violation(25.0) == 5.0 and lt.violation(10.0) == -10.0
    assert parse_constraint("a<1").violation(1.0) > 0
    assert gt.violation(None) == math.inf and gt.violation(float("nan")) == math.inf
    for bad in ("lambda_min_N=0", "lambda_min_N>zero", "lambda_min_N>inf", ">0"):
        with pytest.raises(tune.TuneError, match="--constraint"):
            parse_constraint(bad)


def test_objective_value_rules():
    done = {"status": "completed", "duration": 10.0, "image_settling_time_s": 2.5, "x": None}
    assert objective_value(done, "image_settling_time_s", "minimize") == (2.5, True, False)
    never = {**done, "image_settling_time_s": None}  # never settled: capped at the duration
    assert objective_value(never, "image_settling_time_s", "minimize") == (10.0, True, True)
    assert objective_value(done, "x", "minimize") == (math.inf, False, False)
    assert objective_value(done, "x", "maximize") == (-math.inf, False, False)
    stopped = {**done, "status": "diverged"}  # a stopped run is never usable
    assert objective_value(stopped, "image_settling_time_s", "minimize")[:2] == (math.inf, False)


def test_toml_literals_parse_back_exactly():
    from visforce.scenario import parse_override

    for v in (0.1 + 0.2, 1e-300, 3, True, "identity", "two words", [[1.5, 0.0], [0.0, 2.0]]):
        assert parse_override("k=" + toml_literal(v))[1] == v


# ------------------------------------------------------------------ the command
def test_seeded_determinism_and_seed_matters(tmp_path):
    assert _tune(tmp_path / "a", "--seed", "7") == 0
    assert _tune(tmp_path / "b", "--seed", "7") == 0
    assert _tune(tmp_path / "c", "--seed", "8") == 0
    a, b, c = (_rows(tmp_path / n) for n in "abc")
    assert _key(a) == _key(b)  # same seed, same trials, bit for bit
    assert [r["gains.alpha"] for r in a] != [r["gains.alpha"] for r in c]
    assert len({r["seed"] for r in a}) == 1  # the noise seed is the same in every trial
    for r in a:
        assert 0.1 <= float(r["gains.alpha"]) <= 50 and 1e-4 <= float(r["gains.L_md"]) <= 1


def test_resume_continues_the_same_study(tmp_path):
    db = tmp_path / "study.db"
    assert _tune(tmp_path / "half", "--study", str(db), trials=2) in (0, 3)
    assert len(_rows(tmp_path / "half")) == 2
    assert _tune(tmp_path / "half", "--study", str(db), trials=4) in (0, 3)
    assert _tune(tmp_path / "whole", "--study", str(tmp_path / "other.db"), trials=4) in (0, 3)
    resumed, whole = _rows(tmp_path / "half"), _rows(tmp_path / "whole")
    assert len(resumed) == 4
    assert _key(resumed) == _key(whole)  # 2 + 2 trials == 4 in one go (TPE past its start-up)
    assert _tune(tmp_path / "half", "--study", str(db), trials=3) in (0, 3)  # already done
    assert len(_rows(tmp_path / "half")) == 4


def test_a_changed_study_is_refused(tmp_path, capsys):
    db = tmp_path / "s.db"
    assert _tune(tmp_path / "o", "--study", str(db), trials=1) in (0, 3)
    capsys.readouterr()
    rc = _tune(tmp_path / "o", "--study", str(db), trials=2, objective="image_error_rms_px")
    assert rc == 2
    err = capsys.readouterr().err
    assert "--study" in err and "objective" in err and "image_error_rms_px" in err
    rc = _tune(tmp_path / "o", "--study", str(tmp_path / "o" / "s.db"), trials=1)
    assert rc == 2 and "outside --out" in capsys.readouterr().err


def test_constraints_mark_infeasible_trials(tmp_path):
    bound = 12.0
    rc = _tune(tmp_path / "o", "--constraint", f"lambda_min_N>{bound}", trials=6)
    rows = _rows(tmp_path / "o")
    assert rc == (0 if any(r["feasible"] == "true" for r in rows) else 3)
    seen = set()
    for r in rows:
        lam = float(r["lambda_min_N"]) if r["lambda_min_N"] else -math.inf
        ok = r["status"] == "completed" and lam > bound
        assert (r["feasible"] == "true") == ok, r
        assert float(r[f"constraint(lambda_min_N>{bound})"]) == pytest.approx(bound - lam)
        seen.add(ok)
    assert seen == {True, False}  # the search space holds both kinds: the test can fail
    best = json.loads((tmp_path / "o" / "best.json").read_text())["best"]
    feas = [float(r["objective"]) for r in rows if r["feasible"] == "true"]
    assert best["objective"] == min(feas)
    assert best["summary"]["lambda_min_N"] > bound


def test_no_feasible_trial_exits_3(tmp_path):
    assert _tune(tmp_path / "o", "--constraint", "lambda_min_N>1000", trials=2) == 3
    meta = json.loads((tmp_path / "o" / "best.json").read_text())
    assert meta["best"] is None and meta["replay"] is None and meta["trials_feasible"] == 0


def test_best_replays_exactly_with_visforce_run(tmp_path):
    assert _tune(tmp_path / "o", trials=3, objective="image_error_rms_px") == 0
    meta = json.loads((tmp_path / "o" / "best.json").read_text())
    for which in ("replay", "replay_resolved"):
        argv = shlex.split(meta[which])
        assert argv[:2] == ["visforce", "run"]
        out = tmp_path / which
        assert main([*argv[1:], "--out", str(out), "--quiet", "--no-figures"]) == 0
        summary = json.loads((out / "summary.json").read_text())
        assert summary["image_error_rms_px"] == meta["best"]["objective"]  # bit for bit
        assert summary["lambda_min_N"] == meta["best"]["summary"]["lambda_min_N"]


def test_outputs_table_parquet_and_figures(tmp_path):
    rc = main([
        "tune", "planar", "--param", "gains.alpha=log(0.1,50)", "--param",
        "controller.rotation=choice(paper,identity)", "--objective", "image_error_rms_px",
        "--constraint", "lambda_min_N>0", "--trials", "3", "--duration", "0.3", "--quiet",
        "--startup-trials", "2", "--out", str(tmp_path / "o"),
    ])  # fmt: skip
    assert rc == 0
    rows = _rows(tmp_path / "o")
    table = pq.read_table(tmp_path / "o" / "trials.parquet").to_pydict()
    assert table["number"] == [0, 1, 2]
    assert [repr(v) for v in table["gains.alpha"]] == [r["gains.alpha"] for r in rows]
    assert set(table["controller.rotation"]) <= {"paper", "identity"}
    assert table["feasible"] == [r["feasible"] == "true" for r in rows]
    figs = tmp_path / "o" / "figures"
    for name in ("history.png", "objective_vs_gains_alpha.png",
                 "objective_vs_controller_rotation.png"):  # fmt: skip
        assert (figs / name).read_bytes()[:4] == b"\x89PNG"
    assert load_scenario(tmp_path / "o" / "scenario.toml").get("sim.duration") == 0.3


def test_bad_command_lines_exit_2_before_any_trial(tmp_path, capsys):
    cases = [
        (["--param", "gains.alpah=log(0.1,1)"], "did you mean 'gains.alpha'"),
        (["--param", "gains.alpha=gauss(0,1)"], "unknown distribution"),
        (["--param", "gains.alpha=log(0.1,1)", "--param", "gains.alpha=log(1,2)"], "twice"),
        (["--param", "gains.alpha=log(0.1,1)", "--objective", "image_settling"],
         "did you mean 'image_settling_time_s'"),
        (["--param", "gains.alpha=log(0.1,1)", "--objective", "status"], "not a numeric key"),
        (["--param", "gains.alpha=log(0.1,1)", "--constraint", "lambda_minN>0"],
         "did you mean 'lambda_min_N'"),
        (["--param", "gains.alpha=log(0.1,1)", "--trials", "0"], "--trials"),
        (["--param", "gains.alpha=log(0.1,1)", "--set", "gains.K=-1"], "gains.K"),
    ]  # fmt: skip
    for extra, match in cases:
        argv = ["tune", "planar", "--objective", "image_error_rms_px", "--trials", "2",
                "--out", str(tmp_path / "o"), "--quiet", *extra]  # fmt: skip
        assert main(argv) == 2, extra
        err = capsys.readouterr().err
        assert match in err and err.startswith("visforce: error:"), (extra, err)
        assert not (tmp_path / "o" / "trials.csv").exists()


def test_ctrl_c_keeps_finished_trials_and_exits_130(tmp_path, monkeypatch):
    real = tune.run_trial
    calls = {"n": 0}

    def interrupted_third(spec, values):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return real(spec, values)

    monkeypatch.setattr(tune, "run_trial", interrupted_third)
    db = tmp_path / "s.db"
    assert _tune(tmp_path / "o", "--study", str(db), trials=4) == 130
    rows = _rows(tmp_path / "o")
    assert [r["state"] for r in rows] == ["COMPLETE", "COMPLETE", "FAIL"]
    monkeypatch.setattr(tune, "run_trial", real)
    assert _tune(tmp_path / "o", "--study", str(db), trials=4) in (0, 3)  # resumes: 4 finished
    rows = _rows(tmp_path / "o")
    assert sum(r["state"] == "COMPLETE" for r in rows) == 4 and len(rows) == 5


def test_sigint_in_a_real_process_writes_the_trials_and_exits_130(tmp_path):
    import os
    import signal
    import subprocess
    import sys

    out, db = tmp_path / "o", tmp_path / "s.db"
    argv = ["tune", "planar", *SEARCH, "--objective", "image_settling_time_s", "--trials",
            "100000", "--duration", "0.5", "--study", str(db), "--out", str(out),
            "--no-figures", "--startup-trials", "2"]  # fmt: skip
    p = subprocess.Popen(
        [sys.executable, "-m", "visforce.cli", *argv], stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, text=True, env=dict(os.environ, PYTHONUNBUFFERED="1"),
    )  # fmt: skip
    for line in p.stdout:  # wait until 3 trials have finished (the progress lines say)
        m = re.search(r"trial (\d+)/100000", line)
        if m and int(m.group(1)) >= 3:
            break
    p.send_signal(signal.SIGINT)
    p.communicate(timeout=60)
    assert p.returncode == 130
    rows = _rows(out)
    done = [r for r in rows if r["state"] == "COMPLETE"]
    assert len(done) >= 3 and all(r["state"] in ("COMPLETE", "FAIL") for r in rows)
    assert json.loads((out / ".visforce.json").read_text())["status"] == "interrupted"
    n = len(done)
    assert _tune(out, "--study", str(db), trials=n + 1) in (0, 3)  # the study resumes
    assert sum(r["state"] == "COMPLETE" for r in _rows(out)) == n + 1


def test_maximize_picks_the_largest_feasible_objective(tmp_path):
    rc = _tune(tmp_path / "o", "--direction", "maximize", trials=4,
               objective="image_within_band_fraction")  # fmt: skip
    assert rc == 0
    rows = [r for r in _rows(tmp_path / "o") if r["feasible"] == "true"]
    best = json.loads((tmp_path / "o" / "best.json").read_text())["best"]
    assert best["objective"] == max(float(r["objective"]) for r in rows)
    assert 0.0 <= best["objective"] <= 1.0


def test_study_file_in_use_or_unreadable_is_refused(tmp_path, capsys):
    from visforce.tunecmd import _lock_study

    db = tmp_path / "s.db"
    fd = _lock_study(db)  # another tune holds it
    try:
        assert _tune(tmp_path / "o", "--study", str(db), trials=1) == 2
        assert "in use by another visforce tune" in capsys.readouterr().err
    finally:
        import os

        os.close(fd)
    assert _tune(tmp_path / "o", "--study", str(db), trials=1) in (0, 3)  # released: usable
    junk = tmp_path / "junk.db"
    junk.write_text("not a database\n" * 100)
    assert _tune(tmp_path / "o", "--study", str(junk), trials=1) == 2
    assert "cannot open" in capsys.readouterr().err


def test_never_settled_is_capped_at_the_duration(tmp_path):
    assert _tune(tmp_path / "o", "--seed", "0", trials=4) == 0
    rows = [r for r in _rows(tmp_path / "o") if r["status"] == "completed"]
    capped = [r for r in rows if r["objective_capped"] == "true"]
    settled = [r for r in rows if r["objective_capped"] == "false"]
    assert capped and settled  # this seed gives both (the test would fail without either)
    for r in capped:  # the summary says None (never settled); the objective is the duration
        assert r["image_settling_time_s"] == "" and float(r["objective"]) == 0.5
    for r in settled:
        assert float(r["objective"]) == float(r["image_settling_time_s"]) < 0.5


def test_figures_with_no_feasible_trial_and_maximize(tmp_path):
    from visforce.tuneplots import save_tune_figures

    p = parse_param("gains.alpha=log(0.1,50)")
    rows = [
        {"number": 0, "state": "COMPLETE", "gains.alpha": 1.0, "objective": math.inf,
         "feasible": False},
        {"number": 1, "state": "COMPLETE", "gains.alpha": 2.0, "objective": 3.0,
         "feasible": False},
        {"number": 2, "state": "FAIL", "gains.alpha": 3.0, "objective": None, "feasible": False},
    ]  # fmt: skip
    paths = save_tune_figures(rows, [p], "image_error_rms_px", tmp_path, None)
    assert [x.name for x in paths] == ["objective_vs_gains_alpha.png", "history.png"]
    rows[1]["feasible"] = True
    paths = save_tune_figures(rows, [p], "x", tmp_path / "m", 1, direction="maximize")
    assert all(x.read_bytes()[:4] == b"\x89PNG" for x in paths)
