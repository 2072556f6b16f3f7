"""One run, one folder: --out is checked and locked before any work, and outputs never mix.

Each case is one of issue 14 ("Outputs mix runs", "Tracebacks ... --out"): before the
``visforce.outdir`` policy every one of them either mixed two runs' files or failed late.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

import visforce.experiment as experiment
from visforce.cli import main
from visforce.outdir import LOCK, MANIFEST, OutDir, OutDirError, _safe_name, default_out

RUN = ["run", "planar", "--duration", "0.05", "--quiet"]


def _files(d: Path) -> set[str]:
    return {p.relative_to(d).as_posix() for p in d.rglob("*") if p.is_file()} - {MANIFEST, LOCK}


def _manifest(d: Path) -> dict:
    return json.loads((d / MANIFEST).read_text())


def test_new_folder_with_missing_parents_is_created_and_its_files_listed(tmp_path):
    out = tmp_path / "a" / "b" / "c"
    assert main([*RUN, "--out", str(out), "--no-figures"]) == 0
    m = _manifest(out)
    assert m["command"] == "run" and m["status"] == "completed" and m["finished"]
    assert set(m["files"]) == _files(out) == {"log.npz", "scenario.toml", "summary.json"}


def test_rerun_without_figures_keeps_no_old_figures(tmp_path):
    assert main([*RUN, "--out", str(tmp_path)]) == 0
    assert list((tmp_path / "figures").glob("*.png"))
    assert main([*RUN, "--out", str(tmp_path), "--no-figures"]) == 0  # same kind: no --force
    assert not (tmp_path / "figures").exists()
    assert set(_manifest(tmp_path)["files"]) == _files(tmp_path)


def test_compare_with_fewer_controllers_keeps_no_other_folders(tmp_path):
    cmp = ["compare", "planar", "--duration", "0.05", "--quiet", "--no-figures"]
    assert main([*cmp, "--controllers", "cheah2010,fixed", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "cheah2010" / "log.npz").is_file()
    assert main([*cmp, "--controllers", "fixed", "--out", str(tmp_path)]) == 0
    assert not (tmp_path / "cheah2010").exists()
    rows = json.loads((tmp_path / "compare.json").read_text())
    assert [r["name"] for r in rows] == ["fixed"]


def test_sweep_without_vary_keeps_no_old_vs_plots(tmp_path):
    sw = ["sweep", "planar", "--runs", "2", "--duration", "0.05", "--quiet", "--out", str(tmp_path)]
    assert main([*sw, "--vary", "gains.alpha=uniform(4, 5)"]) == 0
    assert (tmp_path / "figures" / "vs_gains_alpha.png").is_file()
    assert main(sw) == 0
    assert not (tmp_path / "figures" / "vs_gains_alpha.png").exists()
    assert (tmp_path / "figures" / "distributions.png").is_file()


def test_sweep_into_a_runs_folder_is_refused_and_leaves_it_whole(tmp_path, capsys):
    assert main([*RUN, "--out", str(tmp_path), "--no-figures"]) == 0
    before = {f: (tmp_path / f).read_bytes() for f in _files(tmp_path)}
    capsys.readouterr()
    sw = ["sweep", "planar", "--runs", "2", "--duration", "0.05", "--out", str(tmp_path)]
    assert main([*sw, "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert "--out" in err and "visforce run" in err and "--force" in err
    assert {f: (tmp_path / f).read_bytes() for f in _files(tmp_path)} == before
    # --force replaces the run's outputs: the folder then holds the sweep only
    assert main([*sw, "--no-figures", "--force", "--quiet"]) == 0
    assert _files(tmp_path) == {"scenario.toml", "sweep.csv", "sweep.parquet", "sweep.json"}
    assert _manifest(tmp_path)["command"] == "sweep"


def test_foreign_files_are_kept_and_refused_only_where_they_would_be_overwritten(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("mine")
    assert main([*RUN, "--out", str(tmp_path), "--no-figures"]) == 0
    assert "notes.txt" in capsys.readouterr().err  # the warning names what stays
    assert (tmp_path / "notes.txt").read_text() == "mine"
    assert "notes.txt" not in _manifest(tmp_path)["files"]
    # a file of the user's under a name the run writes is in the way: refused, --force replaces it
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    (other / "summary.json").write_text("{}")
    assert main([*RUN, "--out", str(other), "--no-figures"]) == 2
    assert "summary.json" in capsys.readouterr().err
    assert (other / "summary.json").read_text() == "{}"
    assert main([*RUN, "--out", str(other), "--no-figures", "--force"]) == 0
    assert (other / "notes.txt").read_text() == "mine"
    assert json.loads((other / "summary.json").read_text())["status"] == "completed"
    # a second run still never deletes it, and lists only its own files
    assert main([*RUN, "--out", str(tmp_path), "--no-figures"]) == 0
    assert (tmp_path / "notes.txt").read_text() == "mine"


def test_a_folder_in_use_is_refused_at_once(tmp_path, capsys):
    with OutDir(tmp_path, "run"):
        assert main([*RUN, "--out", str(tmp_path), "--no-figures"]) == 2
        assert re.search(r"in use by pid \d+", capsys.readouterr().err)
    assert main([*RUN, "--out", str(tmp_path), "--no-figures"]) == 0  # released


@pytest.mark.parametrize("command", [RUN, ["sweep", "planar", "--runs", "3", "--quiet"],
                                     ["compare", "planar", "--quiet"]])  # fmt: skip
@pytest.mark.parametrize("shape", ["file", "parent-file", "uncreatable"])
def test_a_bad_out_is_refused_before_any_run(command, shape, tmp_path, capsys, monkeypatch):
    def no_run(*a, **k):
        raise AssertionError("a run started before --out was checked")

    monkeypatch.setattr(experiment, "run", no_run)
    (tmp_path / "f").write_text("x")
    out = {"file": tmp_path / "f", "parent-file": tmp_path / "f" / "sub",
           "uncreatable": Path("/proc/visforce-no-such/out")}[shape]  # fmt: skip
    assert main([*command, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("visforce: error: --out") and len(err.strip().splitlines()) == 1


def test_unwritable_folder_is_refused(tmp_path, capsys):
    import os

    if os.geteuid() == 0:
        pytest.skip("root writes everywhere")
    tmp_path.chmod(0o500)
    try:
        assert main([*RUN, "--out", str(tmp_path)]) == 2
        assert "not writable" in capsys.readouterr().err
    finally:
        tmp_path.chmod(0o700)


def test_a_folder_from_before_the_manifest_is_reused_by_its_command(tmp_path):
    """``make demo`` into an out/planar written by an older visforce works without --force."""
    for f in ("summary.json", "log.npz", "scenario.toml", "figures/fig4_image_errors.png"):
        (tmp_path / f).parent.mkdir(exist_ok=True)
        (tmp_path / f).write_text("{}")
    assert main([*RUN, "--out", str(tmp_path), "--no-figures"]) == 0
    assert _files(tmp_path) == {"log.npz", "scenario.toml", "summary.json"}
    # but the same files are another command's for a sweep
    with pytest.raises(OutDirError, match="visforce run"):
        OutDir(tmp_path, "sweep").open()


NASTY = ["/abs/path", "../../x", "", ".", "..", "a" * 300, "a\0b", "é/ü", ".hidden", " ", "a b"]


@pytest.mark.parametrize("name", NASTY)
def test_default_folders_never_leave_out(name):
    for command in ("run", "compare", "sweep"):
        p = default_out(command, name)
        assert p.parent == Path("out") and len(p.parts) == 2
        assert re.fullmatch(r"[A-Za-z0-9._-]{1,72}", p.name) and not p.name.startswith(".")
    s = _safe_name(name)
    assert re.fullmatch(r"[A-Za-z0-9._-]{1,64}", s) and s not in (".", "..")
    assert not s.startswith(".")


def test_sigkill_leaves_a_manifest_that_covers_every_file(tmp_path):
    """Files are entered in the manifest before they are written: a killed run's folder is
    still recognised as a run's (and reused by the next run without --force)."""
    import fnmatch
    import signal
    import subprocess
    import sys
    import time

    for i, delay in enumerate((0.6, 1.2, 1.8)):
        out = tmp_path / str(i)
        p = subprocess.Popen(
            [sys.executable, "-m", "visforce.cli", "run", "planar", "--duration", "2", "--out",
             str(out), "--quiet"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )  # fmt: skip
        time.sleep(delay)
        p.send_signal(signal.SIGKILL)
        p.wait()
        present = _files(out) if out.exists() else set()
        if present:
            listed = _manifest(out)["files"]
            assert all(any(fnmatch.fnmatchcase(f, g) for g in listed) for f in present), listed
        if out.exists():
            assert main([*RUN, "--out", str(out), "--no-figures"]) == 0
            assert _files(out) == {"log.npz", "scenario.toml", "summary.json"}


def test_two_runs_started_together_never_mix_one_folder(tmp_path):
    """The second writer is refused at once (exit 2) or runs after the first: never a mix."""
    import subprocess
    import sys

    from visforce.scenario import load_scenario

    procs = [
        subprocess.Popen(
            [
                sys.executable,
                "-m",
                "visforce.cli",
                *RUN,
                "--seed",
                str(seed),
                "--out",
                str(tmp_path),
                "--no-figures",
            ],
            stderr=subprocess.PIPE,
            text=True,
        )  # fmt: skip
        for seed in (1, 2)
    ]
    results = [(p.wait(timeout=120), p.stderr.read()) for p in procs]
    assert sorted(rc for rc, _ in results) in ([0, 0], [0, 2])
    assert all("in use by pid" in err for rc, err in results if rc == 2)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert load_scenario(tmp_path / "scenario.toml").get("sim.seed") == summary["noise_seed"]
    assert _manifest(tmp_path)["status"] == "completed"


def test_plot_adds_its_files_to_the_runs_manifest(tmp_path, capsys):
    """A GIF drawn later by `visforce plot` is the run's own: a rerun replaces it, never warns."""
    assert main([*RUN, "--out", str(tmp_path), "--no-figures"]) == 0
    assert main(["plot", str(tmp_path), "--animate", "--quiet"]) == 0
    files = _manifest(tmp_path)["files"]
    assert "figures/animation.gif" in files and "figures/fig4_image_errors.png" in files
    capsys.readouterr()
    assert main([*RUN, "--out", str(tmp_path), "--no-figures"]) == 0
    assert "did not write" not in capsys.readouterr().err
    assert not (tmp_path / "figures").exists()  # the rerun removed the redrawn figures
    with OutDir(tmp_path, "run"):  # a folder in use is refused
        assert main(["plot", str(tmp_path), "--quiet"]) == 2
