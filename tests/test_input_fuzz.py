"""Scenario input hardening (issue 14 items 3, 5, 6): every bad input is a ScenarioError naming
the key, and exit code 2 with one line through the CLI; never a traceback."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from visforce.cli import main
from visforce.experiment import run
from visforce.log_budget import ANALYSIS_COPIES, DEFAULT_MAX_LOG_BYTES
from visforce.scenario import (
    SCHEMA,
    Scenario,
    ScenarioError,
    load_scenario,
    log_bytes_estimate,
    safe_name,
    validate,
)
from visforce.scenario_input import NAME_RE

PLANAR = Path(__file__).parents[1] / "src/visforce/scenarios/planar.toml"


def cli_refuses(capsys, tmp_path, args, key, fragment=""):
    """``visforce run ARGS`` exits 2 with one line naming the key, writes nothing."""
    out = tmp_path / "out"
    rc = main(["run", *args, "--out", str(out), "--no-figures", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "Traceback" not in err and "internal error" not in err
    assert len(err.strip().splitlines()) == 1, err
    assert f"scenario key '{key}'" in err, err
    assert fragment in err, err
    assert len(err) < 600  # never the whole bad value
    assert not (out / "summary.json").exists()
    return err


def refused(source, overrides=(), key=None):
    with pytest.raises(ScenarioError) as info:
        load_scenario(source, overrides)
    if key is not None:
        assert info.value.key == key, str(info.value)
    return str(info.value)


# --------------------------------------------------------------------------- files and text
def test_binary_and_non_utf8_files_are_not_utf8_text(tmp_path, capsys):
    npz = tmp_path / "log.npz"
    np.savez(npz, a=np.arange(5.0))
    latin = tmp_path / "latin.toml"
    latin.write_bytes("name = 'caf\xe9'\n".encode("latin-1"))
    nul = tmp_path / "zeros.toml"
    nul.write_bytes(b"\x00" * 64)
    for p in (npz, latin, nul):
        assert "not UTF-8 text" in refused(p, key="scenario")
        cli_refuses(capsys, tmp_path, [str(p)], "scenario", "not UTF-8 text")
    assert "zip archive" in refused(npz)


def test_a_utf8_bom_is_accepted(tmp_path, capsys):
    p = tmp_path / "bom.toml"
    p.write_bytes(b"\xef\xbb\xbf" + PLANAR.read_bytes())
    assert load_scenario(p).values == load_scenario("planar").values
    rc = main(["run", str(p), "--duration", "0.05", "--out", str(tmp_path / "o"), "--no-figures",
               "--quiet"])  # fmt: skip
    assert rc == 0


def test_a_directory_says_it_is_a_directory(tmp_path, capsys):
    (tmp_path / "run1").mkdir()
    (tmp_path / "run1" / "scenario.toml").write_text(PLANAR.read_text())
    msg = refused(tmp_path / "run1", key="scenario")
    assert "is a directory" in msg and "scenario.toml" in msg  # and points at the file inside
    cli_refuses(capsys, tmp_path, [str(tmp_path / "run1")], "scenario", "is a directory")
    assert "is a directory" in refused(str(tmp_path) + "/", key="scenario")


def test_a_bare_name_is_always_the_builtin(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    Path("planar").mkdir()  # a folder named like the built-in
    Path("curve").write_text("this is not a scenario")  # and a file
    assert load_scenario("planar").name == "planar"
    assert load_scenario("curve").name == "curve"
    # a path means a path: a separator or a suffix
    assert "is a directory" in refused("./planar", key="scenario")
    assert "not valid TOML" in refused("./curve", key="scenario")
    # an unknown bare word lists the built-ins and hints at ./NAME when such a file exists
    Path("mine").write_text(PLANAR.read_text())
    msg = refused("mine", key="scenario")
    assert "built in: curve, curve-robust, " in msg and "planar" in msg and "./mine" in msg
    assert load_scenario("./mine").name == "planar"


def test_missing_file_and_odd_sources(tmp_path):
    assert "no such file" in refused(tmp_path / "nope.toml", key="scenario")
    refused("x/" * 5000 + "a.toml", key="scenario")  # a name too long for the system
    refused("a\x00b.toml", key="scenario")
    refused(42, key="scenario")
    refused(None, key="scenario")


def test_oversized_file_is_refused(tmp_path):
    p = tmp_path / "big.toml"
    p.write_bytes(b"# " + b"x" * (5 * 2**20) + b"\n")
    assert "at most" in refused(p, key="scenario")


# --------------------------------------------------------------------------- bounds
@pytest.mark.parametrize("duration", ["0.0005", "1e-9", "0.00049"])
def test_duration_shorter_than_one_period_is_refused(duration, tmp_path, capsys):
    cli_refuses(capsys, tmp_path, ["planar", "--duration", duration], "sim.duration",
                "shorter than one control period")  # fmt: skip


def test_one_period_is_enough():
    sc = load_scenario("planar", ["sim.duration=0.001"])
    log, s = run(sc)
    assert len(log.t) == 1


def test_log_memory_bound_states_the_memory(tmp_path, capsys, monkeypatch):
    err = cli_refuses(capsys, tmp_path, ["planar", "--duration", "1e9"], "sim.duration", "PiB")
    assert "4 GiB" in err and "VISFORCE_MAX_LOG_BYTES" in err
    cli_refuses(capsys, tmp_path, ["planar", "--duration", "1e6"], "sim.duration", "GiB")
    cli_refuses(capsys, tmp_path, ["planar", "--set", "sim.duration=1e308", "--set",
                                   "sim.control_rate=1e6"], "sim.duration")  # fmt: skip
    # the budget is the environment's: 1 MB refuses the paper's 10 s run, a larger one allows it
    monkeypatch.setenv("VISFORCE_MAX_LOG_BYTES", "1e6")
    assert "MiB" in refused("planar", key="sim.duration")
    monkeypatch.setenv("VISFORCE_MAX_LOG_BYTES", str(2**30))
    load_scenario("planar")
    monkeypatch.setenv("VISFORCE_MAX_LOG_BYTES", "lots")
    assert "VISFORCE_MAX_LOG_BYTES" in refused("planar", key="sim.duration")


def test_the_bound_sits_where_the_budget_says():
    """At 1 kHz the longest duration is budget / (bytes per sample): just under it loads, just
    over it is refused."""
    base = load_scenario("planar").values
    per_second = log_bytes_estimate(base) / 10.0  # bytes per simulated second at 1 kHz
    longest = DEFAULT_MAX_LOG_BYTES / per_second
    assert 1000 < longest < 10000  # a ~1.4 kB row: about an hour of simulated time
    load_scenario("planar", [("sim.duration", math.floor(longest) - 1.0), ("sim.substeps", 1)])
    refused("planar", [("sim.duration", math.ceil(longest) + 1.0)], key="sim.duration")


@pytest.mark.parametrize(
    "overrides",
    [
        ["noise.enabled=false", "sim.duration=0.05"],
        ["estimates.image_model=rbf", "estimates.normal_model=rbf", "sim.duration=0.02",
         "gains.L_ki=0.002", "gains.L_md=0.002"],
        ["estimates.image_model=camera", "sim.duration=0.02"],
    ],
)  # fmt: skip
def test_log_bytes_estimate_matches_a_real_log(overrides):
    """The estimate is rows x (the bytes of one row of every per-sample array of a real log) x
    the analysis copies: it counts every column with its width, the RBF weights included."""
    sc = load_scenario("planar", overrides)
    log, _ = run(sc)
    rows = len(log.t)
    per_row = sum(
        v.nbytes // rows
        for v in log.data.values()
        if isinstance(v, np.ndarray) and v.ndim >= 1 and v.shape[0] == rows and rows > 1
    )
    actual = rows * per_row * ANALYSIS_COPIES
    # equal today; 5 % leaves room for a scalar column added to the log (each ~1.6 % of a row)
    assert abs(log_bytes_estimate(sc.values) / actual - 1.0) < 0.05, (
        log_bytes_estimate(sc.values),
        actual,
    )


@pytest.mark.parametrize(
    "pair, key",
    [
        (("sim.seed", 2**64), "sim.seed"),
        (("sim.seed", 10**400), "sim.seed"),
        (("gains.alpha", 10**400), "gains.alpha"),
        (("gains.K", [[10**400, 0], [0, 1]]), "gains.K"),
        (("robot.link_lengths", [10**400, 0.4]), "robot.link_lengths"),
        (("rbf.counts", [float("inf"), 5]), "rbf.counts"),
        (("sim.duration", 1e308 * 10), "sim.duration"),
        (("gains.L_d", -(10**400)), "gains.L_d"),
    ],
)
def test_unrepresentable_numbers_are_clean_errors(pair, key):
    msg = refused("planar", [pair], key=key)
    assert len(msg) < 300


@pytest.mark.parametrize(
    "setting, key",
    [
        ("sim.seed=18446744073709551616", "sim.seed"),
        ("sim.seed=" + "9" * 5000, "sim.seed"),  # beyond Python's int-to-text limit
        ("gains.alpha=" + "9" * 400, "gains.alpha"),
        ("gains.alpha=1e400", "gains.alpha"),
        ("sim.duration=-1e400", "sim.duration"),
    ],
)
def test_unrepresentable_numbers_through_the_cli(setting, key, tmp_path, capsys):
    cli_refuses(capsys, tmp_path, ["planar", "--set", setting], key)


# --------------------------------------------------------------------------- nesting, control
def test_deep_nesting_is_refused_naming_the_key(tmp_path, capsys):
    cli_refuses(capsys, tmp_path, ["planar", "--set", "gains.K=" + "[" * 3000 + "]" * 3000],
                "gains.K", "nested")  # fmt: skip
    cli_refuses(capsys, tmp_path, ["planar", "--set", "gains.K=[[[[1.0]]]]"], "gains.K", "nested")
    refused("planar", [("gains.K", [[[[1.0]]]])], key="gains.K")
    deep: list = []
    for _ in range(5000):
        deep = [deep]
    refused("planar", [("gains.K", deep)], key="gains.K")
    p = tmp_path / "deep.toml"
    p.write_text(PLANAR.read_text().replace("alpha = 0.42", "alpha = [[[[[0.42]]]]]"))
    refused(p, key="gains.alpha")
    p.write_text(PLANAR.read_text().replace("alpha = 0.42", "alpha = " + "[" * 900 + "]" * 900))
    refused(p, key="scenario")


@pytest.mark.parametrize(
    "setting, key",
    [
        ("gains.alpha=1\nsim.duration=5", "gains.alpha"),  # the newline used to drop the rest
        ("name=a\x00b", "name"),
        ('description="one\x07two"', "description"),
        ("gains.alpha=1\r", "gains.alpha"),
        ("sim.dura\ntion=1", "sim.dura\ntion"),
        ("controller.rotation=paper\x85", "controller.rotation"),
    ],
)
def test_control_characters_in_set_are_refused(setting, key, tmp_path, capsys):
    msg = refused("planar", [setting], key=key)
    assert "control character" in msg
    assert "\n" not in msg and "\x00" not in msg
    cli_refuses(capsys, tmp_path, ["planar", "--set", setting], key.replace("\n", "\\n"),
                "control character")  # fmt: skip


def test_messages_never_echo_a_whole_bad_value(tmp_path, capsys):
    huge = "x" * 10**6
    for setting in (
        f"gains.alpha={huge}",
        f"gains.alpha='{huge}'",
        f"{huge}=1",
        f"controller.rotation={huge}",
        f"gains.K=[{','.join(['1'] * 10**5)}]",
    ):
        rc = main(["run", "planar", "--set", setting, "--out", str(tmp_path), "--quiet"])
        err = capsys.readouterr().err
        assert rc == 2 and len(err) < 400, err[:500]
        assert "..." in err
    msg = refused("planar", [("gains.alpha", list(range(10**5)))], key="gains.alpha")
    assert len(msg) < 300


# --------------------------------------------------------------------------- names
@pytest.mark.parametrize(
    "value",
    ['"../../x"', '"/abs/path"', '""', '"."', '".."', '".hidden"', '"-rf"', '"a/b"',
     '"' + "a" * 65 + '"', '"caf\u00e9"', '"two words"', "1", "true"],
)  # fmt: skip
def test_unsafe_names_are_refused(value, tmp_path, capsys):
    msg = refused("planar", [f"name={value}"], key="name")
    assert "1 to 64 characters" in msg
    cli_refuses(capsys, tmp_path, ["planar", "--set", f"name={value}"], "name")


def test_builtin_and_ordinary_names_pass():
    for name in ("planar", "curve", "curve-robust"):
        assert load_scenario(name).name == name
    for name in ("a", "run_1.v2", "A-b.c", "x" * 64, "0"):
        assert load_scenario("planar", [("name", name)]).name == name


@settings(max_examples=200, deadline=None)
@given(st.one_of(st.text(), st.integers(), st.none(), st.binary().map(repr)))
def test_safe_name_never_leaves_out(name):
    s = safe_name(name)
    assert NAME_RE.fullmatch(s) and s not in (".", "..")
    out = Path("/x/out")
    assert (out / s).resolve().parent == out
    assert safe_name(s) == s  # a valid name is kept


def test_safe_name_examples():
    assert safe_name("planar") == "planar"
    assert safe_name("../../etc/passwd") == "etc-passwd"
    assert safe_name("/abs") == "abs"
    assert safe_name("") == "scenario" and safe_name(".") == "scenario"
    assert safe_name("a\x00b") == "a-b"
    assert len(safe_name("y" * 300)) == 64


# --------------------------------------------------------------------------- library API
def test_overrides_accept_a_string_a_dict_and_numpy_values():
    base = load_scenario("planar", ["noise.enabled=false"])
    assert load_scenario("planar", "noise.enabled=false").values == base.values
    assert load_scenario("planar", {"noise.enabled": False}).values == base.values
    assert load_scenario("planar", (x for x in ["noise.enabled=false"])).values == base.values
    sc = load_scenario(
        "planar",
        {
            "gains.alpha": np.float32(1.5),
            "gains.K": np.eye(2) * 3e-4,
            "sim.seed": np.int64(3),
            "noise.enabled": np.bool_(False),
            "robot.link_lengths": np.array([0.43, 0.43]),
            "controller.rotation": np.str_("identity"),
        },
    )
    v = sc.values
    assert type(v["gains"]["alpha"]) is float and v["gains"]["alpha"] == 1.5
    assert v["gains"]["K"] == [[3e-4, 0.0], [0.0, 3e-4]]
    assert type(v["gains"]["K"][0][0]) is float
    assert type(v["sim"]["seed"]) is int and v["sim"]["seed"] == 3
    assert v["noise"]["enabled"] is False
    assert v["controller"]["rotation"] == "identity"
    sc.to_toml()  # plain values: they serialise
    again = base.with_overrides("gains.alpha=2")
    assert again.get("gains.alpha") == 2.0
    assert base.with_overrides({"gains.alpha": np.float64(2)}).values == again.values
    assert base.with_overrides([("gains.alpha", 2)]).values == again.values


@pytest.mark.parametrize(
    "overrides",
    [5, 1.5, b"gains.alpha=1", [5], [("gains.alpha",)], [("gains.alpha", 1, 2)], [(1, 2)],
     [None], [["a", "b", "c"]], object()],
)  # fmt: skip
def test_malformed_overrides_name_overrides(overrides):
    refused("planar", overrides, key="overrides")
    with pytest.raises(ScenarioError) as info:
        load_scenario("planar").with_overrides(overrides)
    assert info.value.key == "overrides"


def test_run_validates_the_scenario_it_is_given():
    sc = load_scenario("planar", ["sim.duration=0.05"])
    sc.values["gains"]["alpha"] = -1.0  # mutated after loading
    with pytest.raises(ScenarioError) as info:
        run(sc)
    assert info.value.key == "gains.alpha"
    values = load_scenario("planar", ["sim.duration=0.05", "noise.enabled=false"]).values
    log, summary = run(values)  # a plain dict is validated and run
    assert summary["status"] == "completed" and len(log.t) == 50
    values["sim"]["duration"] = 0.0001
    with pytest.raises(ScenarioError, match="sim.duration"):
        run(values)
    with pytest.raises(ScenarioError) as info:
        run(42)  # type: ignore[arg-type]
    assert info.value.key == "scenario"
    with pytest.raises(ScenarioError):
        validate([1, 2])  # type: ignore[arg-type]


# --------------------------------------------------------------------------- Hypothesis
CONTROL = "\n\r\t\x00\x07\x1b\x7f\x85\u2028"
KEYS = sorted(SCHEMA)
texts = st.text(alphabet=st.characters(blacklist_categories=("Cs",)) | st.sampled_from(CONTROL),
                max_size=40)  # fmt: skip
leaves = st.one_of(
    st.integers(min_value=-(2**70), max_value=2**70),
    st.integers(min_value=10**300, max_value=10**400),
    st.floats(allow_nan=True, allow_infinity=True),
    st.booleans(),
    texts,
    st.none(),
    st.builds(np.float64, st.floats(allow_nan=True)),
    st.builds(np.int64, st.integers(-(2**63), 2**63 - 1)),
    st.builds(np.bool_, st.booleans()),
)
values = st.recursive(
    leaves,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4),
        st.builds(np.array, st.lists(st.floats(allow_nan=True), max_size=4)),
        st.dictionaries(st.sampled_from(["a", "b"]), inner, max_size=2),
    ),
    max_leaves=10,
)


def only_scenario_errors(source, overrides):
    try:
        load_scenario(source, overrides)
    except ScenarioError as exc:
        assert "\n" not in str(exc)
        assert len(str(exc)) < 1200


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(key=st.one_of(st.sampled_from(KEYS), texts), value=values)
def test_random_values_give_only_scenario_errors(key, value):
    only_scenario_errors("planar", [(key, value)])


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(key=st.sampled_from(KEYS), raw=texts)
def test_random_override_text_gives_only_scenario_errors(key, raw):
    only_scenario_errors("planar", [f"{key}={raw}"])
    only_scenario_errors("planar", f"{key}={raw}")


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    key=st.sampled_from(KEYS),
    depth=st.integers(1, 600),
    number=st.one_of(st.integers(), st.just("9" * 5000), st.just("1e999"), st.just("nan")),
)
def test_random_nested_and_huge_literals_give_only_scenario_errors(key, depth, number):
    only_scenario_errors("planar", [f"{key}={'[' * depth}{number}{']' * depth}"])


@settings(
    max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=st.binary(max_size=300), prefix=st.sampled_from([b"", b"\xef\xbb\xbf", b"PK\x03\x04"]))
def test_random_file_bytes_give_only_scenario_errors(tmp_path, data, prefix):
    p = tmp_path / "random.toml"
    p.write_bytes(prefix + data)
    only_scenario_errors(p, ())
    p.write_bytes(PLANAR.read_bytes() + b"\n" + data)
    only_scenario_errors(p, ())


@settings(max_examples=100, deadline=None)
@given(overrides=st.one_of(values, st.lists(st.one_of(values, st.tuples(values, values)))))
def test_random_override_arguments_give_only_scenario_errors(overrides):
    only_scenario_errors("planar", overrides)
    try:
        Scenario(load_scenario("planar").values).with_overrides(overrides)
    except ScenarioError:
        pass


def test_env_budget_is_read_at_each_load(monkeypatch):
    monkeypatch.setenv("VISFORCE_MAX_LOG_BYTES", "1")
    refused("planar", key="sim.duration")
    monkeypatch.delenv("VISFORCE_MAX_LOG_BYTES")
    load_scenario("planar")
    assert os.environ.get("VISFORCE_MAX_LOG_BYTES") is None


def test_cli_bare_name_is_the_builtin_despite_a_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    Path("planar").mkdir()
    rc = main(["run", "planar", "--duration", "0.05", "--out", "o", "--no-figures", "--quiet"])
    assert rc == 0 and Path("o/summary.json").exists()
    cli_refuses(capsys, tmp_path, ["./planar"], "scenario", "is a directory")


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(key=st.sampled_from(KEYS), raw=texts)
def test_random_set_through_the_cli_is_exit_2_or_a_run(key, raw):
    """Through ``main``: a refused value is exit 2 with one line naming a key, never a traceback;
    a value that happens to be valid runs (0.05 s) and exits 0 or 3."""
    import contextlib
    import io
    import tempfile

    err = io.StringIO()
    with tempfile.TemporaryDirectory() as d, contextlib.redirect_stderr(err):
        rc = main(["run", "planar", "--set", f"{key}={raw}", "--duration", "0.05", "--out", d,
                   "--no-figures", "--quiet"])  # fmt: skip
    text = err.getvalue()
    assert "Traceback" not in text and "internal error" not in text, text
    assert rc in (0, 2, 3), (rc, text)
    if rc == 2:
        assert len(text.strip().splitlines()) == 1 and "scenario key '" in text
