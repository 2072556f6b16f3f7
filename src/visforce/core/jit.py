"""The compilation decorators of the compiled core.

Every kernel of :mod:`visforce.core` is compiled by :data:`jit` (Numba ``njit``, cached on disk,
no GIL, NumPy error semantics: a division by zero gives inf/NaN, never an exception, so that a
diverging run ends with a status rather than a traceback) *without* Numba's reference-counted
runtime (``_nrt=False``). The kernels allocate nothing - every output and work array is passed in
(the Model/Data split) - so they need no runtime, and without it the many array fields of a
model or data namedtuple cost no reference counting: measured on the 2-core development
machine, one period of the law went from ~6 us to ~0.6 us. The price: a kernel cannot allocate
or copy with ``a[:] = b`` (use :func:`visforce.core.linalg.copyto`); Numba refuses such code
at compile time ("NRT required but not enabled").

A kernel too large to inline with Numba's ``inline="always"`` (which types and lowers the callee
again at every call site: the law's stages inlined so made the first compilation of the
compiled loop ~160 s instead of ~55 s) is a *stage* (:data:`jit_stage`): compiled once, then
inlined by LLVM into each compiled caller. A plain call would pass every namedtuple argument
flattened, one machine argument per array member (7 for a vector, 9 for a matrix: ~870 for the
law's model and data) at every call; for the law's five stages that was ~1.7 us a period, a
10 s planar run 37 ms instead of 20 ms (measured on the 2-core development machine).

``NUMBA_DISABLE_JIT=1`` in the environment runs the very same functions as plain Python: the
readable path for debugging (set it before ``visforce`` is imported).

The on-disk cache is keyed by the kernels' sources (:func:`cache_dir`). Numba judges a cached
function fresh by its *own* file only, but a compiled caller holds the machine code of every
kernel it inlined from other files: after an edit to ``core/plant.py`` the cached compiled loop
of ``fast/loop.py`` would still run the old plant (or crash, for a changed signature). So the
cache lives in a directory named by a digest of every source file that defines or compiles
kernels (:func:`kernel_sources_digest`): any edit to one of them, or a new release, compiles
afresh into a new directory (of the older ones the two most recent stay, for a process still
running on them); other edits keep the cache.
"""

from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path

import numba as nb
from numba._dispatcher import compute_fingerprint

#: the package whose kernel sources key the cache
PACKAGE_ROOT = Path(__file__).resolve().parent.parent


def kernel_sources_digest(root: Path = PACKAGE_ROOT) -> str:
    """A digest (16 hex digits) of every ``.py`` file under ``root`` that defines or compiles
    Numba kernels (its text names ``numba`` or imports ``visforce.core.jit``), with its path."""
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        text = path.read_bytes()
        if b"numba" in text or b"core.jit import" in text:
            h.update(path.relative_to(root).as_posix().encode() + b"\0" + text + b"\0")
    return h.hexdigest()[:16]


def _writable(d: Path) -> bool:
    """Whether ``d`` exists (made if need be) and this process may write in it."""
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    return os.access(d, os.W_OK | os.X_OK)


def cache_dir(digest: str, root: Path = PACKAGE_ROOT) -> Path:
    """Where the compiled kernels of sources ``digest`` are cached.

    ``$NUMBA_CACHE_DIR/visforce-<digest>`` when that variable is set; else
    ``<package>/__pycache__/numba-<digest>`` when writable (a source checkout), else
    ``$XDG_CACHE_HOME/visforce/numba-<digest>`` (default ``~/.cache``; an installed package).
    """
    user = os.environ.get("NUMBA_CACHE_DIR")
    if user:
        return Path(user) / f"visforce-{digest}"
    here = root / "__pycache__" / f"numba-{digest}"
    if _writable(here.parent):
        return here
    xdg = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(xdg) / "visforce" / f"numba-{digest}"


#: directories of other digests kept beside the current one (another process, e.g. a sweep
#: started before an edit, may still use them); older ones are removed
KEEP_OLD_CACHES = 2


def _use_cache_dir() -> Path:
    """Point Numba's cache at :func:`cache_dir` of the current sources (before any kernel is
    decorated: this module is the first the kernel modules import) and remove the directories
    of other digests beside it but the :data:`KEEP_OLD_CACHES` most recently modified."""
    digest = kernel_sources_digest()
    d = cache_dir(digest)
    nb.config.CACHE_DIR = str(d)
    prefix = d.name.rsplit("-", 1)[0] + "-"
    try:
        others = [o for o in d.parent.iterdir()
                  if o.name.startswith(prefix) and o.name != d.name and o.is_dir()]  # fmt: skip
        others.sort(key=lambda o: o.stat().st_mtime, reverse=True)
        for old in others[KEEP_OLD_CACHES:]:
            shutil.rmtree(old, ignore_errors=True)
    except OSError:
        pass
    return d


#: the cache directory of this process's kernels
CACHE_DIR = _use_cache_dir()

#: the decorator of every compiled kernel
jit = nb.njit(cache=True, nogil=True, error_model="numpy", _nrt=False)

#: the same, inlined into its callers at compile time (small helpers on the hot path)
jit_inline = nb.njit(cache=True, nogil=True, error_model="numpy", inline="always", _nrt=False)

#: a stage of a kernel (e.g. :func:`visforce.core.law.law_begin`): compiled once as a function of
#: its own, then inlined by LLVM into each compiled caller (``forceinline``); callable from
#: Python as any kernel (the pure-Python path of ``py_func`` calls the stages so)
jit_stage = nb.njit(
    cache=True,
    nogil=True,
    error_model="numpy",
    forceinline=True,
    no_cfunc_wrapper=True,
    _nrt=False,
)


#: compiled entry points by (kernel, the argument types' fingerprints): see :func:`entry`
_ENTRIES: dict = {}


def fingerprint(value) -> bytes | None:
    """Numba's type fingerprint of ``value`` (bytes; equal fingerprints, equal Numba types: the
    key its dispatcher looks types up by, computed in C), or None for a value it has none for."""
    try:
        return compute_fingerprint(value)
    except (TypeError, ValueError, NotImplementedError):
        return None


def entry(kernel, args: tuple):
    """The compiled entry point of ``kernel`` for exactly the types of ``args``.

    Calling it skips the dispatcher's type resolution, which for the model and data namedtuples
    costs microseconds a call (~2.5 us for the plant's, ~6 us for the law's, ~30 us for the
    compiled loop's arguments, measured on the 2-core development machine); the caller
    guarantees the argument types never change (the public one-call objects
    :class:`~visforce.fast.FastController` and :class:`~visforce.fast.FastPlant` hold their
    arrays). Under ``NUMBA_DISABLE_JIT=1`` the kernel is a plain function and is returned as it
    is.

    The entry points are kept by the types' fingerprints (Numba's own C key of a value's type,
    the one its dispatcher looks types up by): finding the types with ``numba.typeof`` costs
    ~1.3 ms for the compiled loop's ~180 arrays and ~0.9 ms for the law's, once per run of a
    sweep; the fingerprints ~25 us.
    """
    compile_ = getattr(kernel, "compile", None)
    if compile_ is None:
        return kernel
    key = (kernel, tuple((type(a), fingerprint(a)) for a in args))
    found = _ENTRIES.get(key)
    if found is None:
        found = compile_(tuple(nb.typeof(a) for a in args))
        if all(f is not None for _, f in key[1]):
            _ENTRIES[key] = found
    return found
