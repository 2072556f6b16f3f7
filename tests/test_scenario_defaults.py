"""Scenario defaults, ``extends`` inheritance, ``visforce show`` and ``visforce init``."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest
import tomli_w

from visforce.cli import main
from visforce.scenario import (
    SCHEMA,
    ScenarioError,
    load_scenario,
    resolve_scenario,
    validate,
)
from visforce.scenario_schema import flatten

DATA = Path(__file__).parent / "data"
BUILTINS = ("planar", "curve", "curve-robust")  # with a resolved record from before issue 9
ALL_BUILTINS = (*BUILTINS, "planar3")
PLANAR_FILE = Path(__file__).parents[1] / "src/visforce/scenarios/planar.toml"


def resolved(name: str) -> dict:
    """The values each built-in resolved to before defaults and extends existed."""
    return json.loads((DATA / f"resolved_{name}.json").read_text())


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def without(flat: dict, *keys: str) -> dict:
    return {k: v for k, v in flat.items() if k not in keys}


# --------------------------------------------------------------------------- defaults
def test_every_key_has_a_documented_default_and_the_defaults_are_planar():
    for key, f in SCHEMA.items():
        assert f.doc, key
        assert f.default is not None, key
    s = validate({})  # nothing given: every key takes its default
    assert s.name == "scenario" and s.get("description") == ""
    planar = flatten(resolved("planar"))
    assert without(s.flat(), "name", "description") == without(planar, "name", "description")


def test_planar_file_writes_out_exactly_the_defaults():
    given = flatten(tomllib.loads(PLANAR_FILE.read_text()))
    assert set(given) == set(SCHEMA)  # planar.toml documents every key ...
    defaults = validate({}).flat()
    for key in without(given, "name", "description"):
        assert load_scenario("planar").get(key) == defaults[key], key  # ... at its default


def test_missing_keys_take_their_defaults(tmp_path):
    p = write(tmp_path / "few.toml", 'name = "few"\n[gains]\nalpha = 1.5\n[sim]\nseed = 7\n')
    s, origins, chain = resolve_scenario(p)
    assert s.get("gains.alpha") == 1.5 and s.get("sim.seed") == 7
    assert s.get("robot.com_fractions") == [0.5, 0.5]  # sized to the arm's links
    assert s.get("gains.beta") == SCHEMA["gains.beta"].default
    assert origins["gains.alpha"] == f"file {p}" and origins["gains.beta"] == "default"
    assert chain == [str(p)]


def test_length_dependent_defaults_follow_the_number_of_links():
    three = {"robot": {"link_lengths": [0.3, 0.3, 0.3]}}
    assert SCHEMA["robot.com_fractions"].default_for(three) == [0.5, 0.5, 0.5]
    assert SCHEMA["estimates.link_lengths"].default_for(three) is None  # give one per link
    two = {"robot": {"link_lengths": [0.43, 0.43]}}
    assert SCHEMA["estimates.link_lengths"].default_for(two) == [0.4, 0.5]
    fresh = SCHEMA["camera.pixel_scale"].default_for(two)
    fresh.append(1.0)  # a copy: the schema's default is not changed
    assert SCHEMA["camera.pixel_scale"].default_for(two) == [10000.0, 10000.0]


def test_unknown_keys_are_still_refused_with_a_suggestion(tmp_path):
    p = write(tmp_path / "typo.toml", "[gains]\nalpah = 1.0\n")
    with pytest.raises(ScenarioError, match="did you mean 'gains.alpha'") as info:
        load_scenario(p)
    assert info.value.key == "gains.alpah"
    with pytest.raises(ScenarioError, match="did you mean 'gains.alpha'"):
        validate({"gains": {"alpah": 1.0}})


def test_an_older_scenario_toml_without_newer_keys_loads_with_the_defaults(tmp_path):
    tree = tomllib.loads(load_scenario("planar").to_toml())
    del tree["task"]["path_check"]
    del tree["monitors"]["surface_pulls"], tree["monitors"]["surface_pulls_time"]
    del tree["noise"]["force_bias"], tree["controller"]["rotation_safeguard_deg"]
    p = write(tmp_path / "out" / "planar" / "scenario.toml", tomli_w.dumps(tree))
    assert load_scenario(p).values == resolved("planar")


# --------------------------------------------------------------------------- built-ins
@pytest.mark.parametrize("name", BUILTINS)
def test_builtins_resolve_exactly_as_before(name):
    before = resolved(name)
    s = load_scenario(name)
    assert s.values == before
    assert s.to_toml() == tomli_w.dumps(before)  # same keys, order and float text
    for key, value in flatten(before).items():
        assert type(s.get(key)) is type(value), key


def test_builtin_chains():
    assert resolve_scenario("curve-robust")[2] == ["curve-robust", "curve", "planar"]
    _, origins, _ = resolve_scenario("curve-robust")
    assert origins["sensors.image_error_cutoff"] == "file curve-robust"
    assert origins["surface.kind"] == "extends curve"
    assert origins["sim.duration"] == "extends planar"
    assert origins["name"] == "file curve-robust"


@pytest.mark.parametrize("name", ALL_BUILTINS)
def test_to_toml_is_flat_resolved_and_replays(name, tmp_path):
    s = load_scenario(name, ["gains.alpha=2.5"])
    text = s.to_toml()
    assert "extends" not in tomllib.loads(text)
    p = write(tmp_path / "scenario.toml", text)
    again = load_scenario(p)
    assert again.values == s.values and again.to_toml() == text
    _, origins, _ = resolve_scenario(p)
    assert set(origins.values()) == {f"file {p}"}  # every key written out


# --------------------------------------------------------------------------- extends
def test_extends_chain_overrides_and_relative_paths(tmp_path, monkeypatch):
    write(tmp_path / "base" / "mid.toml", 'extends = "curve"\nname = "mid"\n[gains]\nalpha = 5.0\n'
          'beta = 0.5\n')  # fmt: skip
    child = write(
        tmp_path / "runs" / "child.toml",
        'extends = "../base/mid.toml"\nname = "child"\n[gains]\nbeta = 0.75\n',
    )
    elsewhere = tmp_path / "elsewhere"  # relative to the file, not the working directory
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    s, origins, chain = resolve_scenario(child)
    assert s.get("gains.beta") == 0.75  # the child's
    assert s.get("gains.alpha") == 5.0  # the parent's
    assert s.get("gains.gamma") == 8.0 and s.get("surface.kind") == "sine"  # curve's
    assert s.get("sim.duration") == 10.0  # planar's
    assert s.name == "child" and s.get("description") == ""  # name, description: not inherited
    mid = str(tmp_path / "runs" / "../base/mid.toml")
    assert chain == [str(child), mid, "curve", "planar"]
    assert origins["gains.beta"] == f"file {child}"
    assert origins["gains.alpha"] == f"extends {mid}"
    assert origins["gains.gamma"] == "extends curve"
    assert origins["description"] == "default"
    expected = flatten(resolved("curve"))
    expected.update({"gains.alpha": 5.0, "gains.beta": 0.75, "name": "child", "description": ""})
    assert s.flat() == expected


def test_a_parent_without_a_name_and_overrides_on_top(tmp_path):
    write(tmp_path / "p.toml", "[sim]\nseed = 3\n")
    c = write(tmp_path / "c.toml", 'extends = "p.toml"\n[sim]\nduration = 2.0\n')
    s, origins, _ = resolve_scenario(c, ["sim.seed=9"])
    assert (s.get("sim.seed"), s.get("sim.duration"), s.name) == (9, 2.0, "scenario")
    assert origins["sim.seed"] == "--set" and origins["sim.duration"] == f"file {c}"


@pytest.mark.parametrize(
    ("files", "needle"),
    [
        ({"a.toml": 'extends = "a.toml"\n'}, "a cycle: {a} -> {a}"),
        (
            {"a.toml": 'extends = "b.toml"\n', "b.toml": 'extends = "./a.toml"\n'},
            "a cycle: {a} -> {b} -> {a}",
        ),
        ({"a.toml": 'extends = "no-such-builtin"\n'}, "unknown scenario 'no-such-builtin'"),
        ({"a.toml": 'extends = "missing.toml"\n'}, "no such file"),
        ({"a.toml": "extends = 3\n"}, "must be a built-in scenario name or a path"),
        ({"a.toml": "[extends]\nx = 1\n"}, "must be a built-in scenario name or a path"),
        ({"a.toml": 'extends = ""\n'}, "must be a built-in scenario name or a path"),
        ({"a.toml": 'extends = "b.toml"\n', "b.toml": "[sim\n"}, "not valid TOML"),
        ({"a.toml": 'extends = "b.toml"\n', "b.toml": b"\xff\xfe"}, "not UTF-8 text"),
        ({"a.toml": 'extends = "sub"\n'}, "unknown scenario 'sub'"),
    ],
)
def test_bad_extends_are_refused_naming_extends_and_the_chain(tmp_path, files, needle):
    for name, content in files.items():
        p = tmp_path / name
        p.write_bytes(content if isinstance(content, bytes) else content.encode())
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    with pytest.raises(ScenarioError) as info:
        load_scenario(a)
    assert info.value.key == "extends"
    assert needle.format(a=a, b=b) in info.value.message
    assert f"chain: {a}" in info.value.message or "a cycle: " in info.value.message
    assert rc_of(["show", str(a)]) == 2


def test_a_long_chain_is_refused(tmp_path):
    for i in range(30):
        write(tmp_path / f"s{i}.toml", f'extends = "s{i + 1}.toml"\n')
    write(tmp_path / "s30.toml", "")
    with pytest.raises(ScenarioError, match="more than 16 files") as info:
        load_scenario(tmp_path / "s0.toml")
    assert info.value.key == "extends"


def test_an_unknown_key_in_a_parent_names_the_key_and_the_parent(tmp_path):
    write(tmp_path / "p.toml", "[gains]\nalfa = 1.0\n")
    c = write(tmp_path / "c.toml", 'extends = "p.toml"\n')
    with pytest.raises(ScenarioError, match="did you mean 'gains.alpha'") as info:
        load_scenario(c)
    assert info.value.key == "gains.alfa"
    assert "p.toml" in info.value.message and "->" in info.value.message


def test_a_bad_value_in_a_parent_is_refused_on_its_key(tmp_path):
    write(tmp_path / "p.toml", "[gains]\nalpha = -1.0\n")
    c = write(tmp_path / "c.toml", 'extends = "p.toml"\n')
    with pytest.raises(ScenarioError) as info:
        load_scenario(c)
    assert info.value.key == "gains.alpha"


# --------------------------------------------------------------------------- show
def rc_of(argv: list[str]) -> int:
    return main(argv)


def test_show_names_value_unit_origin_and_meaning(capsys):
    assert main(["show", "curve-robust", "--set", "gains.alpha=3", "--seed", "4"]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert "curve-robust -> curve -> planar" in lines[0]
    rows = show_rows(lines)
    cutoff = rows["sensors.image_error_cutoff"]
    assert "10.0" in cutoff and "Hz" in cutoff and "file curve-robust" in cutoff
    assert '"sine"' in rows["surface.kind"] and "extends curve" in rows["surface.kind"]
    alpha = rows["gains.alpha"]
    assert "3.0" in alpha and "--set" in alpha and "1/s" in alpha
    assert "4" in rows["sim.seed"].split() and "--set" in rows["sim.seed"]
    assert "extends planar" in rows["sim.duration"] and "simulated time" in rows["sim.duration"]
    assert "extends planar" in rows["baseline.alpha"]
    assert set(rows) == set(SCHEMA)  # every key once, with its meaning
    assert all(SCHEMA[key].doc in line for key, line in rows.items())


def show_rows(lines: list[str]) -> dict[str, str]:
    """``{dotted.key: line}`` of ``visforce show``'s output."""
    rows: dict[str, str] = {}
    section = ""
    for line in lines[2:]:
        if line.startswith("["):
            section = line.strip("[]") + "."
            continue
        key = section + line.split()[0]
        assert key not in rows
        rows[key] = line
    return rows


def test_show_default_origin_and_toml(tmp_path, capsys):
    p = write(tmp_path / "s.toml", "[sim]\nseed = 2\n")
    assert main(["show", str(p)]) == 0
    rows = show_rows(capsys.readouterr().out.splitlines())
    assert f"file {p}" in rows["sim.seed"] and "default" in rows["sim.control_rate"].split()
    assert main(["show", "curve", "--toml", "--duration", "2"]) == 0
    assert capsys.readouterr().out == load_scenario("curve", ["sim.duration=2"]).to_toml()


@pytest.mark.parametrize(
    "argv",
    [
        ["show", "planar", "--set", "gains.alpah=1"],
        ["show", "no-such-scenario"],
        ["show", "planar", "--set", "gains.alpha=-1"],
        ["show", "planar", "--seed", "x"],
    ],
)
def test_show_refuses_bad_input_with_exit_2(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("visforce: ") or "usage" in err


# --------------------------------------------------------------------------- init
@pytest.mark.parametrize("parent", BUILTINS)
def test_init_template_loads_and_resolves_to_its_parent(parent, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["init", "mine", "--extends", parent]) == 0
    assert "mine.toml" in capsys.readouterr().out
    text = (tmp_path / "mine.toml").read_text()
    s = load_scenario(tmp_path / "mine.toml")
    assert s.name == "mine"
    assert without(s.flat(), "name", "description") == without(
        flatten(resolved(parent)), "name", "description"
    )
    tree = tomllib.loads(text)
    assert tree["extends"] == parent and set(tree) - {"extends", "name", "description"} == {
        k.split(".")[0] for k in SCHEMA if "." in k
    }  # every section, each key commented out
    for key, f in SCHEMA.items():
        if "." in key:
            leaf = key.rpartition(".")[2]
            assert any(ln.startswith(f"# {leaf} = ") and f.doc in ln for ln in text.splitlines())


def test_init_lines_uncomment_into_a_change(tmp_path):
    out = tmp_path / "t.toml"
    assert main(["init", "t", "--extends", "curve", "--out", str(out)]) == 0
    text = out.read_text()
    (line,) = [ln for ln in text.splitlines() if ln.startswith("# alpha = 25.0")]
    assert "[1/s]" in line and "(default 0.42)" in line  # unit, meaning, planar's default
    out.write_text(text.replace(line, "alpha = 7.0  # mine"))
    s = load_scenario(out)
    assert s.get("gains.alpha") == 7.0 and s.get("gains.beta") == 0.25  # curve's beta


def test_init_extends_a_path_relative_to_the_new_file(tmp_path, monkeypatch):
    write(tmp_path / "base" / "b.toml", 'extends = "curve"\n[gains]\nalpha = 4.0\n')
    monkeypatch.chdir(tmp_path)
    target = tmp_path / "runs" / "c.toml"
    target.parent.mkdir()
    assert main(["init", "c", "--extends", "base/b.toml", "--out", "runs/c.toml"]) == 0
    assert tomllib.loads(target.read_text())["extends"] == "../base/b.toml"
    monkeypatch.chdir(tmp_path / "runs")
    s, _, chain = resolve_scenario(target)
    assert s.get("gains.alpha") == 4.0 and chain[-2:] == ["curve", "planar"]


def test_init_refuses_to_overwrite_without_force(tmp_path, capsys):
    out = tmp_path / "x.toml"
    out.write_text("# mine\n")
    assert main(["init", "x", "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err and out.read_text() == "# mine\n"
    assert main(["init", "x", "--out", str(out), "--force"]) == 0
    assert load_scenario(out).name == "x"


@pytest.mark.parametrize(
    "argv",
    [
        ["init", "../bad name"],
        ["init", "ok", "--extends", "no-such-scenario"],
        ["init", "ok", "--out", "ok.txt"],
        ["init", "ok", "--out", "no/such/folder/ok.toml"],
    ],
)
def test_init_refuses_bad_input_with_exit_2(argv, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    assert capsys.readouterr().err.startswith("visforce: error: ")
    assert not any(tmp_path.iterdir())
