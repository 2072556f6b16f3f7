"""The compiled kernels' cache is keyed by their sources: an edit to any kernel file (which a
compiled caller in another file may have inlined) moves the cache to a new directory."""

from __future__ import annotations

import numba
import pytest

from visforce.core import jit


def _tree(tmp_path):
    root = tmp_path / "pkg"
    (root / "core").mkdir(parents=True)
    (root / "core" / "plant.py").write_text("from visforce.core.jit import jit\nA = 1\n")
    (root / "fast").mkdir()
    (root / "fast" / "loop.py").write_text("import numba\nB = 2\n")
    (root / "cli.py").write_text("print('no kernels here')\n")
    return root


def test_the_digest_follows_the_kernel_sources_only(tmp_path):
    root = _tree(tmp_path)
    d0 = jit.kernel_sources_digest(root)
    assert len(d0) == 16 and d0 == jit.kernel_sources_digest(root)
    (root / "cli.py").write_text("print('still no kernels')\n")
    assert jit.kernel_sources_digest(root) == d0  # not a kernel file
    (root / "core" / "plant.py").write_text("from visforce.core.jit import jit\nA = 3\n")
    d1 = jit.kernel_sources_digest(root)
    assert d1 != d0  # an edit to a kernel file: a new cache
    (root / "core" / "plant.py").rename(root / "core" / "plant2.py")
    assert jit.kernel_sources_digest(root) != d1  # the path counts too


def test_cache_dir_choice(tmp_path, monkeypatch):
    root = _tree(tmp_path)
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    assert jit.cache_dir("abc", root) == root / "__pycache__" / "numba-abc"
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "user"))
    assert jit.cache_dir("abc", root) == tmp_path / "user" / "visforce-abc"
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    monkeypatch.setattr(jit, "_writable", lambda d: False)  # an installed, read-only package
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert jit.cache_dir("abc", root) == tmp_path / "xdg" / "visforce" / "numba-abc"


def test_numba_caches_in_the_digest_directory():
    assert numba.config.CACHE_DIR == str(jit.CACHE_DIR)
    assert jit.CACHE_DIR.name.endswith(jit.kernel_sources_digest())


@pytest.mark.skipif(numba.config.DISABLE_JIT, reason="no compiled kernels without the JIT")
def test_a_compiled_kernel_is_cached_there():
    import numpy as np

    from visforce.core import linalg

    out = np.empty(2)
    linalg.mv(np.eye(2), np.ones(2), out)  # compiles (or loads) a cached kernel
    assert out.tolist() == [1.0, 1.0]
    assert any(jit.CACHE_DIR.rglob("linalg.mv-*.nbi"))


def test_old_cache_directories_are_pruned_but_the_newest_kept(tmp_path, monkeypatch):
    import os

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    for k, name in enumerate(["visforce-a", "visforce-b", "visforce-c", "visforce-d", "other"]):
        (tmp_path / name).mkdir()
        os.utime(tmp_path / name, (1000 + k, 1000 + k))
    prev = numba.config.CACHE_DIR
    try:
        d = jit._use_cache_dir()
    finally:
        numba.config.CACHE_DIR = prev
    left = sorted(p.name for p in tmp_path.iterdir())
    assert d.parent == tmp_path and d.name.startswith("visforce-")
    assert left == ["other", "visforce-c", "visforce-d"]  # the 2 newest others, not "other"
