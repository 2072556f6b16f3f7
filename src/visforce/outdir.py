"""One run, one folder: the ``--out`` folder of every command, checked and locked before any work.

Every command (``run``, ``compare``, ``sweep``, and any later one) opens its output folder with
:class:`OutDir` before it simulates anything. The folder

- must be a directory or creatable: missing parents are created (like ``mkdir -p``), but a path
  that is a file, whose parent is a file, or that cannot be written (tested with a real probe file)
  is refused with exit code 2 and a message naming ``--out``;
- is locked for the command's whole life: an exclusive, non-blocking ``fcntl.flock`` on
  ``.visforce.lock`` in the folder; a second command writing into the same folder is refused at
  once ("in use by pid N");
- keeps a manifest ``.visforce.json``: the command that wrote it, its arguments, when it started and
  finished, its status (``running``, ``completed``, ``stopped``, ``interrupted``, ``failed``) and
  every file it wrote (relative paths). A file is entered in the manifest *before* it is written,
  so even a command killed by SIGKILL leaves a manifest that covers its files.

What a command does with a folder that already holds something (the policy):

- an empty or new folder is used;
- a folder holding the outputs of the **same** command kind (its manifest says ``run`` for a
  ``run``) is reused: the files the manifest lists are removed first, then the new ones written,
  so a ``--no-figures`` rerun keeps no old figures, a ``compare`` with fewer controllers keeps no
  other controller's folder and a sweep without ``--vary`` keeps no old ``vs_*.png``. A folder
  written by a visforce older than the manifest counts as that command's when every file in it is
  one of that command's output names (``summary.json``, ``log.npz``, ``scenario.toml``,
  ``figures/*.png`` for ``run``; ...);
- a folder holding the outputs of **another** command (a sweep into a run's folder), or a file
  visforce did not write under a name this command writes (a ``summary.json`` of your own), is
  refused with exit code 2 and a message saying what is there; with ``force=True`` (``--force``)
  the previous visforce outputs are removed and such files overwritten;
- any other file visforce did not write (your notes, a redirected ``stdout``) is kept, never
  deleted, and named in a warning on stderr.

Only files that the manifest lists (or, for an old folder, that carry a visforce output name) are
ever deleted; directories are removed only when deleting left them empty.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import fcntl
import fnmatch
import json
import os
import re
import sys
from pathlib import Path
from typing import Any

from visforce.runlog import atomic_write_text

MANIFEST = ".visforce.json"
LOCK = ".visforce.lock"
_PROBE = ".visforce.probe"
_OWN = (MANIFEST, LOCK)

#: The file names each command writes, for folders written before the manifest existed.
LEGACY_OUTPUTS: dict[str, tuple[str, ...]] = {
    "run": ("summary.json", "log.npz", "scenario.toml", "figures/*.png"),
    "compare": (
        "compare.json",
        "compare.md",
        "compare.png",
        "*/summary.json",
        "*/log.npz",
        "*/scenario.toml",
    ),
    "sweep": ("sweep.csv", "sweep.parquet", "sweep.json", "scenario.toml", "figures/*.png"),
}
_LEGACY_MARK = {"run": "summary.json", "compare": "compare.json", "sweep": "sweep.json"}

_SAFE = re.compile(r"[^A-Za-z0-9._-]+")


class OutDirError(Exception):
    """The ``--out`` folder is refused (exit code 2); the message says why."""


def _safe_name(name: str) -> str:
    """A folder name from a scenario name: 1..64 chars of ``[A-Za-z0-9._-]``, never hidden.

    Fallback for ``visforce.scenario.safe_name`` (same contract): runs of other characters become
    ``_``, leading dots are dropped, the result is cut to 64 characters; an empty result, ``.``
    or ``..`` becomes ``scenario``.
    """
    s = _SAFE.sub("_", str(name)).lstrip(".")[:64].strip()
    return s if s and s not in (".", "..") else "scenario"


def safe_name(name: str) -> str:
    """The scenario module's ``safe_name`` where it exists, else :func:`_safe_name`."""
    try:
        from visforce.scenario import safe_name as theirs  # noqa: PLC0415
    except ImportError:
        return _safe_name(name)
    try:
        s = theirs(name)
    except Exception:  # noqa: BLE001 (a name it refuses still gets a folder that stays in out/)
        return _safe_name(name)
    return s if s == _safe_name(s) else _safe_name(s)


def default_out(command: str, scenario_name: str) -> Path:
    """``out/<safe name>`` for ``run``, ``out/<command>-<safe name>`` for the others."""
    s = safe_name(scenario_name)
    return Path("out") / (s if command == "run" else f"{command}-{s}")


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def _files_under(root: Path) -> list[str]:
    """Every file (not directory) below ``root``, relative, '/'-separated, sorted."""
    out = []
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames.sort()
        rel = Path(dirpath).relative_to(root)
        for f in filenames:
            p = (rel / f).as_posix()
            if p not in _OWN and not p.startswith(_PROBE):
                out.append(p)
    return sorted(out)


def _matches(path: str, patterns: list[str]) -> bool:
    return any(path == p or (any(c in p for c in "*?[") and fnmatch.fnmatchcase(path, p))
               for p in patterns)  # fmt: skip


def _describe(files: list[str], n: int = 4) -> str:
    shown = ", ".join(files[:n])
    return shown + (f" and {len(files) - n} more" if len(files) > n else "")


class OutDir:
    """The locked output folder of one command; a context manager.

    Parameters
    ----------
    path : path-like
        The folder (``--out``).
    command : str
        The command kind (``"run"``, ``"compare"``, ``"sweep"``, ...) recorded in the manifest.
    force : bool
        Replace another command's outputs, and ignore foreign files (they stay; a warning
        names them).
    argv : list of str, optional
        The command line, recorded in the manifest.

    Raises
    ------
    OutDirError
        From :meth:`open` (or ``with``): the folder is refused; the message names ``--out``.

    Examples
    --------
    >>> with OutDir("out/x", "run") as od:           # doctest: +SKIP
    ...     od.claim("log.npz"); log.save(od.path / "log.npz")
    ...     od.status = "completed"
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        command: str,
        force: bool = False,
        argv: list[str] | None = None,
    ) -> None:
        self.path = Path(path)
        self.command = command
        self.force = force
        self.argv = list(argv) if argv is not None else None
        self.files: list[str] = []
        self.status = "running"
        self.warnings: list[str] = []
        self.extra: dict[str, Any] = {}
        self._foreign: list[str] = []
        self._lock_fd: int | None = None
        self._started = _now()

    # ------------------------------------------------------------------ checks
    def _refuse(self, why: str) -> OutDirError:
        return OutDirError(f"--out {str(self.path)!r}: {why}")

    def _make(self) -> None:
        p = self.path
        if p.exists() and not p.is_dir():
            raise self._refuse("is a file, not a folder")
        parent = p
        while not parent.exists() and parent != parent.parent:
            parent = parent.parent
        if parent.exists() and not parent.is_dir():
            raise self._refuse(f"its parent {str(parent)!r} is a file, not a folder")
        try:
            p.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise self._refuse(f"cannot be created ({exc.strerror or exc})") from None
        probe = p / f"{_PROBE}.{os.getpid()}"
        try:
            fd = os.open(probe, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600)
            os.write(fd, b"x")
            os.close(fd)
            probe.unlink()
        except OSError as exc:
            raise self._refuse(f"is not writable ({exc.strerror or exc})") from None

    def _lock(self) -> None:
        lock = self.path / LOCK
        try:
            fd = os.open(lock, os.O_CREAT | os.O_RDWR, 0o644)
        except OSError as exc:
            raise self._refuse(f"cannot create its lock file ({exc.strerror or exc})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            try:
                pid = os.read(fd, 32).decode("ascii", "replace").strip() or "?"
            finally:
                os.close(fd)
            raise self._refuse(
                f"in use by pid {pid} (another visforce command is writing into it)"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        self._lock_fd = fd

    def _previous(self) -> tuple[str | None, list[str], list[str]]:
        """(previous command kind, its files present here, foreign files present here)."""
        present = _files_under(self.path)
        kind, listed = None, []
        try:
            m = json.loads((self.path / MANIFEST).read_text(encoding="utf-8"))
            if isinstance(m, dict) and isinstance(m.get("files"), list):
                kind = str(m.get("command"))
                listed = [str(f) for f in m["files"]]
        except (OSError, ValueError):
            pass
        if kind is None and present:  # written before the manifest existed?
            for k, pats in LEGACY_OUTPUTS.items():
                if _LEGACY_MARK[k] in present and all(_matches(f, list(pats)) for f in present):
                    kind, listed = k, list(pats)
                    break
        ours = [f for f in present if _matches(f, listed)]
        foreign = [f for f in present if f not in ours]
        return kind, ours, foreign

    def _remove(self, files: list[str]) -> None:
        dirs = set()
        for f in files:
            p = self.path / f
            with contextlib.suppress(FileNotFoundError):
                p.unlink()
            for parent in Path(f).parents:
                if str(parent) != ".":
                    dirs.add(parent)
        for d in sorted(dirs, key=lambda x: -len(x.parts)):  # deepest first
            with contextlib.suppress(OSError):
                (self.path / d).rmdir()  # only when empty

    # ------------------------------------------------------------------ life
    def open(self) -> OutDir:
        """Check, create and lock the folder; clear the previous outputs the policy allows."""
        self._make()
        self._lock()
        try:
            kind, ours, foreign = self._previous()
            # a foreign file is in the way only where this command would write over it
            collide = [
                f for f in foreign if _matches(f, list(LEGACY_OUTPUTS.get(self.command, ())))
            ]
            other = bool(ours) and kind != self.command
            if (other or collide) and not self.force:
                what = []
                if other:
                    what.append(f"the outputs of 'visforce {kind}' ({_describe(ours)})")
                if collide:
                    what.append(f"{len(collide)} file(s) visforce did not write that this "
                                f"command would overwrite ({_describe(collide)})")  # fmt: skip
                hint = "--force replaces them (other files visforce did not write are kept)"
                raise self._refuse(f"holds {' and '.join(what)}; {hint}")
            self._remove(ours)
            self._foreign = foreign
            if foreign:
                self.warnings.append(
                    f"--out {str(self.path)!r}: kept {len(foreign)} file(s) visforce did not "
                    f"write: {_describe(foreign)}"
                )
            self._write_manifest()
        except BaseException:
            self._unlock()
            raise
        return self

    def claim(self, *rel: str) -> None:
        """Enter files (relative paths; globs allowed) in the manifest before writing them."""
        new = [r for r in rel if r not in self.files]
        if new:
            self.files.extend(new)
            self._write_manifest()

    def _write_manifest(self, finished: bool = False) -> None:
        m: dict[str, Any] = {
            "command": self.command,
            "argv": self.argv,
            "pid": os.getpid(),
            "started": self._started,
            "finished": _now() if finished else None,
            "status": self.status,
            "files": self.files,
            **self.extra,
        }
        atomic_write_text(self.path / MANIFEST, json.dumps(m, indent=2) + "\n")

    def close(self, status: str | None = None) -> None:
        """Write the final manifest (globs replaced by the files written) and release the lock."""
        if self._lock_fd is None:
            return
        try:
            if status is not None:
                self.status = status
            present = [f for f in _files_under(self.path) if f not in self._foreign]
            self.files = [f for f in present if _matches(f, self.files)]
            self._write_manifest(finished=True)
        finally:
            self._unlock()

    def _unlock(self) -> None:
        if self._lock_fd is not None:
            with contextlib.suppress(OSError):
                fcntl.flock(self._lock_fd, fcntl.LOCK_UN)
                os.close(self._lock_fd)
            self._lock_fd = None

    def __enter__(self) -> OutDir:
        return self if self._lock_fd is not None else self.open()

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None, tb: Any) -> None:
        if et is not None and issubclass(et, KeyboardInterrupt):
            self.status = "interrupted"
        elif et is not None:
            self.status = "failed"
        elif self.status == "running":
            self.status = "completed"
        self.close()

    def warn(self, stream: Any = None) -> None:
        """Print the folder's warnings (foreign files kept) to ``stream`` (stderr)."""
        for w in self.warnings:
            print(f"visforce: warning: {w}", file=stream or sys.stderr)


@contextlib.contextmanager
def adopting(folder: str | os.PathLike[str]) -> Any:
    """Write extra files into a folder another command owns (``visforce plot`` redrawing a run's
    figures): hold its lock meanwhile, then enter the files in its manifest, so that the owner's
    next rerun removes them as its own and no later command takes them for foreign files.

    Yields a function ``add(paths)`` to call with the files written (paths outside the folder
    are ignored). A folder without a manifest is used as it is; a folder in use is refused.

    Raises
    ------
    OutDirError
        When another command holds the folder's lock.
    """
    path = Path(folder)
    manifest = path / MANIFEST
    if not manifest.is_file():
        yield lambda paths: None
        return
    fd = os.open(path / LOCK, os.O_CREAT | os.O_RDWR, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise OutDirError(
                f"{str(path)!r}: in use by another visforce command; try again when it ends"
            ) from None
        added: list[str] = []

        def add(paths: Any) -> None:
            for p in paths:
                with contextlib.suppress(ValueError):
                    added.append(Path(p).resolve().relative_to(path.resolve()).as_posix())

        yield add
        if added:
            try:
                m = json.loads(manifest.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                return
            files = [str(f) for f in m.get("files", [])]
            m["files"] = files + [f for f in added if not _matches(f, files)]
            atomic_write_text(manifest, json.dumps(m, indent=2) + "\n")
    finally:
        with contextlib.suppress(OSError):
            fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)


def open_out(args, command: str, name: str) -> OutDir:
    """The checked, locked ``--out`` folder of a command line's ``args`` (``out``, ``force``):
    ``--out`` or the command's default folder for the scenario ``name``. Raises
    :class:`OutDirError` (exit 2); foreign files kept are named in a warning even with
    ``--quiet``."""
    import sys  # noqa: PLC0415

    out = Path(args.out) if args.out else default_out(command, name)
    od = OutDir(out, command, force=args.force, argv=sys.argv[1:]).open()
    od.warn()
    return od
