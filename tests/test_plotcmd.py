"""`visforce plot DIR`: redraws `visforce run`'s (and `compare`'s) figures identically."""

from __future__ import annotations

import pytest
from matplotlib.image import imread

from visforce.analysis.animation import frame_indices
from visforce.analysis.plots import figure_names
from visforce.cli import main
from visforce.runlog import RunLog

FIGURE_NAMES = figure_names(2)  # the planar runs of this file


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    rc = main(["run", "planar", "--duration", "0.5", "--out", str(out), "--quiet", "--animate"])
    assert rc == 0
    return out


def _files(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def test_run_writes_every_figure_and_the_animation(run_dir):
    from PIL import Image

    figs = _files(run_dir / "figures")
    assert set(figs) == {*FIGURE_NAMES, "animation.gif"}
    t = RunLog.load(run_dir / "log.npz").t
    with Image.open(run_dir / "figures" / "animation.gif") as im:
        assert im.format == "GIF" and im.n_frames == len(frame_indices(t)) == 8


def test_plot_redraws_the_run_identically(run_dir, tmp_path, capsys):
    rc = main(["plot", str(run_dir), "--out", str(tmp_path / "again"), "--animate"])
    assert rc == 0
    before, after = _files(run_dir / "figures"), _files(tmp_path / "again")
    assert set(after) == set(before)
    for name in before:
        assert after[name] == before[name], name  # byte for byte, the GIF included
        if name.endswith(".png"):
            assert (imread(tmp_path / "again" / name) == imread(run_dir / "figures" / name)).all()
    assert "8 files" in capsys.readouterr().out


def test_plot_writes_into_dir_figures_by_default(run_dir, tmp_path):
    import shutil

    copy = tmp_path / "copy"
    copy.mkdir()
    for name in ("log.npz", "scenario.toml"):
        shutil.copy(run_dir / name, copy / name)
    assert main(["plot", str(copy), "--quiet"]) == 0
    drawn = _files(copy / "figures")
    assert set(drawn) == set(FIGURE_NAMES)  # no animation unless asked
    assert all(drawn[n] == (run_dir / "figures" / n).read_bytes() for n in drawn)


def test_plot_reads_a_scenario_of_an_older_schema(run_dir, tmp_path, capsys):
    import shutil

    old = tmp_path / "old"
    old.mkdir()
    shutil.copy(run_dir / "log.npz", old / "log.npz")
    lines = (run_dir / "scenario.toml").read_text().splitlines()
    kept = [ln for ln in lines if not ln.startswith("contact_lost")]  # a key "added later"
    assert len(kept) < len(lines)
    (old / "scenario.toml").write_text("\n".join(kept) + "\n")
    assert main(["plot", str(old), "--quiet"]) == 0
    assert "does not validate" not in capsys.readouterr().err  # a missing key takes its default
    for name in FIGURE_NAMES:
        assert (old / "figures" / name).read_bytes() == (run_dir / "figures" / name).read_bytes()


@pytest.mark.parametrize(
    ("files", "needle"),
    [((), "no log.npz"), (("log.npz",), "no scenario.toml"), (("scenario.toml",), "no log.npz")],
)
def test_plot_refuses_a_folder_without_its_files(run_dir, tmp_path, capsys, files, needle):
    import shutil

    for name in files:
        shutil.copy(run_dir / name, tmp_path / name)
    assert main(["plot", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("visforce: error:") and needle in err
    assert not (tmp_path / "figures").exists()


def test_plot_refuses_missing_and_corrupt(tmp_path, capsys):
    assert main(["plot", str(tmp_path / "nowhere")]) == 2
    assert "no such folder" in capsys.readouterr().err
    (tmp_path / "log.npz").write_bytes(b"not a zip")
    (tmp_path / "scenario.toml").write_text("name = 'x'\n")
    assert main(["plot", str(tmp_path)]) == 2
    assert "not a readable log" in capsys.readouterr().err


def test_plot_redraws_a_compare_folder(tmp_path):
    cmp_dir = tmp_path / "cmp"
    argv = ["compare", "planar", "--duration", "0.3", "--controllers", "cheah2010,fixed,arimoto"]
    assert main([*argv, "--out", str(cmp_dir), "--quiet"]) == 0
    assert main(["plot", str(cmp_dir), "--out", str(tmp_path / "re"), "--quiet"]) == 0
    assert (tmp_path / "re" / "compare.png").read_bytes() == (cmp_dir / "compare.png").read_bytes()
