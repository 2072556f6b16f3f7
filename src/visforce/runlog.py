"""RunLog: the named arrays of one run (one row per control sample) and its metadata."""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` so that no reader ever sees a partial file.

    On Linux the bytes go to an anonymous file (``O_TMPFILE``) in the target folder, which is
    linked under a temporary name only once complete and then renamed over ``path``: a process
    killed mid-write (even by SIGKILL) leaves nothing behind, neither a half-written file nor a
    stray temporary. Elsewhere a named temporary file is written, synced and renamed.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.parent / f".{path.name}.{os.getpid()}.tmp"
    flag = getattr(os, "O_TMPFILE", 0)
    fd = -1
    if flag:
        try:
            fd = os.open(path.parent, flag | os.O_WRONLY, 0o644)
        except OSError:  # the file system does not support it
            fd = -1
    if fd >= 0:
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
                if tmp.exists():
                    tmp.unlink()
                # a dst_dir_fd makes CPython call linkat(..., AT_SYMLINK_FOLLOW), which is what
                # gives the anonymous file a name (plain link() refuses the /proc magic link)
                dfd = os.open(path.parent, os.O_RDONLY)
                try:
                    os.link(f"/proc/self/fd/{fh.fileno()}", tmp.name, dst_dir_fd=dfd)
                finally:
                    os.close(dfd)
            os.replace(tmp, path)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        return
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(name, path)
    except BaseException:
        if os.path.exists(name):
            os.unlink(name)
        raise


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write text (UTF-8) atomically."""
    atomic_write_bytes(path, text.encode("utf-8"))


@dataclass
class RunLog:
    """The record of one simulated run.

    Attributes
    ----------
    data : dict of str -> ndarray
        Per-sample arrays (first axis: samples) and per-run constant arrays (e.g. theta_d_true).
    status : str
        ``"completed"`` or the reason the run stopped.
    message : str
        A human-readable explanation when the run stopped early.
    meta : dict
        Anything else worth keeping (settings, versions).
    """

    data: dict[str, Array]
    status: str = "completed"
    message: str = ""
    meta: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, key: str) -> Array:
        return self.data[key]

    def __contains__(self, key: str) -> bool:
        return key in self.data

    def keys(self) -> list[str]:
        """The names of the stored arrays."""
        return list(self.data)

    @property
    def t(self) -> Array:
        """Sample times : (N,) s."""
        return self.data["t"]

    @property
    def completed(self) -> bool:
        """True when the run reached its full duration."""
        return self.status == "completed"

    def save(self, path: str | os.PathLike[str], compress: bool = False) -> None:
        """Write the arrays and the metadata to an ``.npz`` file atomically.

        Uncompressed by default: compressing a 10 s log (~5 MB) costs ~0.25 s, a quarter of a
        whole ``visforce run``; ``compress=True`` trades that time for ~3x less disk.
        """
        import io

        buf = io.BytesIO()
        meta = {"status": self.status, "message": self.message, **self.meta}
        save = np.savez_compressed if compress else np.savez
        save(buf, __meta__=np.array(json.dumps(meta)), **self.data)
        atomic_write_bytes(path, buf.getvalue())

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> RunLog:
        """Read a log written by :meth:`save`."""
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files if k != "__meta__"}
            meta = json.loads(str(z["__meta__"])) if "__meta__" in z.files else {}
        status = meta.pop("status", "completed")
        message = meta.pop("message", "")
        return cls(data, status, message, meta)
