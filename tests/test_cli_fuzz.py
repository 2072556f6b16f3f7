"""Fuzz the command line (issue 14 item 6): random subcommands, flags and values.

Whatever the arguments, ``visforce`` ends with a documented exit code (0, 2, 3 or 130), never a
traceback or an internal error, and never leaves a folder holding two commands' outputs: every
file in an output folder is listed in its manifest (or is the foreign file the test planted,
which visforce must keep).
"""

from __future__ import annotations

import contextlib
import io
import json
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from visforce.cli import main
from visforce.outdir import LOCK, MANIFEST

FOREIGN = "notes.txt"
FOLDERS = ["a", "b", "a/sub", "with-foreign", "a-file", "a-file/below"]

_value = st.sampled_from
DURATION = _value(["0.02", "0.05", "0", "-1", "nan", "inf", "1e400", "x", "", "1e-400"])
SEED = _value(["0", "7", "-1", str(2**64), "1e3", "x"])
RUNS = _value(["1", "2", "0", "-3", str(10**30), "x"])
WORKERS = _value(["1", "2", "0", "100", "x"])
CONTROLLERS = _value(["", ",", "exact,", "exact,exact", "cheah2010", "fixed,exact", "pid"])
SETS = _value([
    "noise.enabled=false", "gains.alpha=4.2", "gains.K=[[1,2],[0,1]]", "nope=1", "sim.dt=x",
    "name=../../x", "name=", "controller.rotation=identity", "=", "gains.alpha",
])  # fmt: skip
VARY = _value(["gains.alpha=uniform(4,5)", "gains.alpha=uniform(5,4)", "nope=normal(0,1)",
               "gains.gamma=choice(1,2)", "x"])  # fmt: skip


@st.composite
def argv(draw) -> tuple[list[str], str | None]:
    command = draw(_value(["run", "compare", "sweep", "sweep", "run", "bogus"]))
    args = [command, draw(_value(["planar", "planar", "planar", "no-such-scenario", ""]))]
    folder = draw(st.none() | _value(FOLDERS))
    if folder is not None:
        args += ["--out", f"{{root}}/{folder}"]
    options = {
        "--duration": DURATION, "--seed": SEED, "--set": SETS, "--runs": RUNS,
        "--workers": WORKERS, "--controllers": CONTROLLERS, "--vary": VARY,
    }  # fmt: skip
    valid = {"run": ["--duration", "--seed", "--set"]}
    valid["compare"] = [*valid["run"], "--controllers"]
    valid["sweep"] = [*valid["run"], "--runs", "--workers", "--vary"]
    names = valid.get(command, sorted(options))
    if draw(st.integers(0, 9)) == 0:  # now and then an option the command does not take
        names = sorted(options)
    for name in draw(st.lists(_value(names), max_size=4)):
        args += [name, draw(options[name])]
    flags = ["--force", "--no-figures", "--quiet"] * 3 + ["--bogus"]
    args += draw(st.lists(_value(flags), max_size=2))
    if command == "sweep" and "--runs" not in args and draw(st.booleans()):
        args += ["--runs", "2"]
    if "--duration" not in args:
        args += ["--duration", "0.02"]  # keep every run short
    if "--no-figures" not in args:
        args.append("--no-figures")  # figures are tested elsewhere; they cost ~1 s
    return args, folder


def _mixed(folder: Path) -> list[str]:
    """Files in ``folder`` that its manifest does not list (the planted foreign file aside)."""
    files = {p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file()}
    files -= {MANIFEST, LOCK, FOREIGN}
    # a nested output folder (a/sub) is its own folder, checked on its own
    files = {f for f in files if not f.startswith(("sub/", "below/"))}
    if not files:
        return []
    try:
        listed = set(json.loads((folder / MANIFEST).read_text())["files"])
    except (OSError, ValueError, KeyError):
        return sorted(files)
    return sorted(files - listed)


@settings(max_examples=100, deadline=None, suppress_health_check=list(HealthCheck))
@given(st.lists(argv(), min_size=1, max_size=3))
def test_cli_fuzz(cases):
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        (root / "with-foreign").mkdir()
        (root / "with-foreign" / FOREIGN).write_text("keep me")
        (root / "a-file").write_text("a file, not a folder")
        for args, _folder in cases:
            args = [a.replace("{root}", tmp) for a in args]
            err = io.StringIO()
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
                with contextlib.chdir(tmp):  # default folders go to tmp/out/...
                    rc = main(args)
            text = err.getvalue()
            assert rc in (0, 2, 3, 130), (args, rc, text)
            assert "Traceback" not in text and "internal error" not in text, (args, text)
            if rc == 2:
                assert text.strip(), args  # a refusal always says why
        assert (root / "with-foreign" / FOREIGN).read_text() == "keep me"
        assert (root / "a-file").is_file()
        for folder in [root / f for f in FOLDERS] + list((root / "out").glob("*")):
            if folder.is_dir():
                assert not _mixed(folder), (cases, folder, _mixed(folder))


def test_fuzz_strategy_can_fail():
    """The property is not vacuous: a folder with an unlisted file is reported as mixed."""
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        (d / MANIFEST).write_text(json.dumps({"command": "run", "files": ["log.npz"]}))
        (d / "log.npz").write_text("")
        assert _mixed(d) == []
        (d / "sweep.csv").write_text("")
        assert _mixed(d) == ["sweep.csv"]
