"""Helpers of :mod:`visforce.cli`: interrupts, bounds of the options, progress while writing files,
the ``--set``/``--seed``/``--duration`` overrides and the summary's number format.

Interrupts: :func:`signals` installs, for one command, a SIGINT and a SIGTERM handler that record
the interrupt (:func:`interrupted`) and raise ``KeyboardInterrupt`` in the main process; worker
processes (see :func:`worker_init`) ignore SIGINT so that only the parent handles Ctrl-C.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

from visforce.scenario_input import show, show_key

MAX_RUNS = 10**7

#: the exit codes of every command (README "Reliability")
EXIT_OK = 0
EXIT_BUG = 1
EXIT_BAD_INPUT = 2
EXIT_STOPPED = 3
EXIT_INTERRUPTED = 130


def refuse(msg: object) -> int:
    """Print ``visforce: error: MSG`` on stderr; return the refusal's exit code (2)."""
    print(f"visforce: error: {msg}", file=sys.stderr)
    return EXIT_BAD_INPUT


_STATE = {"interrupted": False, "pid": -1}


def _handler(signum: int, frame: object) -> None:
    if os.getpid() != _STATE["pid"]:  # a forked child that kept the handler: just leave
        os._exit(128 + signum)
    _STATE["interrupted"] = True
    raise KeyboardInterrupt


def interrupted() -> bool:
    """True when SIGINT or SIGTERM reached this command (since :func:`signals` was entered)."""
    return bool(_STATE["interrupted"])


def mark_interrupted() -> None:
    """Record an interrupt that arrived as a bare ``KeyboardInterrupt`` (e.g. from a test)."""
    _STATE["interrupted"] = True


@contextlib.contextmanager
def signals() -> Iterator[None]:
    """SIGINT and SIGTERM raise ``KeyboardInterrupt`` (main process); restored on exit."""
    _STATE["interrupted"] = False
    _STATE["pid"] = os.getpid()
    old = {}
    try:
        for s in (signal.SIGINT, signal.SIGTERM):
            old[s] = signal.signal(s, _handler)
    except ValueError:  # not the main thread: keep the defaults
        pass
    try:
        yield
    finally:
        _STATE["interrupted"] = False  # the library's own calls after this command start clean
        for s, h in old.items():
            signal.signal(s, h)


def worker_init() -> None:
    """Initializer of worker processes: Ctrl-C goes to the parent only; SIGTERM ends them."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def scenario_overrides(args: argparse.Namespace) -> list[str]:
    """A command's ``--set`` texts, then ``--seed`` and ``--duration`` as ``--set`` texts."""
    overrides: list[str] = list(args.set or [])
    if args.seed is not None:
        overrides.append(f"sim.seed={args.seed}")
    if args.duration is not None:
        overrides.append(f"sim.duration={args.duration}")
    return overrides


def fmt_value(v: object) -> str:
    """A summary value in the terminal: 4 significant digits, ``n/a`` for None."""
    if v is None:
        return "n/a"
    if isinstance(v, float):
        return f"{v:.4g}" if math.isfinite(v) else str(v)
    return str(v)


def check_runs(runs: int) -> str | None:
    """The refusal message for ``--runs`` outside 1..10**7, else None."""
    if not 1 <= runs <= MAX_RUNS:
        return f"--runs: must be an integer in 1..{MAX_RUNS} (10**7), got {show(runs)}"
    return None


def check_workers(workers: int) -> str | None:
    """The refusal message for ``--workers`` outside 1..(CPU count), else None."""
    n = os.cpu_count() or 1
    if not 1 <= workers <= n:
        return (f"--workers: must be an integer in 1..{n} (this machine has {n} CPU"
                f"{'s' if n > 1 else ''}), got {show(workers)}")  # fmt: skip
    return None


def parse_controllers(text: str | None, known: tuple[str, ...]) -> tuple[list[str], str | None]:
    """``--controllers A,B,...`` -> (names, None), or ([], refusal message).

    ``None`` (option absent) means all. An empty list, an empty item (``""``, ``","``,
    ``"exact,"``), an unknown name or a name given twice is refused.
    """
    if text is None:
        return list(known), None
    names = [c.strip() for c in text.split(",")]
    hint = f"known: {', '.join(known)}"
    if not any(names):
        return [], f"--controllers: no controller named; {hint}"
    if not all(names):
        return [], f"--controllers {show(text)}: an empty name (a stray comma); {hint}"
    unknown = [c for c in names if c not in known]
    if unknown:
        return [], f"--controllers: unknown {', '.join(show_key(u) for u in unknown)}; {hint}"
    dup = sorted({c for c in names if names.count(c) > 1})
    if dup:
        return [], f"--controllers: {', '.join(dup)} given twice; {hint}"
    return names, None


class _Ticker:
    """A background thread that prints :meth:`line` on stderr every ``every`` s once ``delay``
    s have passed (while :meth:`line` gives text); a context manager around the slow step."""

    def __init__(self, enabled: bool = True, delay: float = 2.0, every: float = 2.0) -> None:
        self.enabled, self.delay, self.every = enabled, delay, every
        self.start = time.perf_counter()
        self.shown = False
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def line(self, elapsed: float) -> str | None:
        """The text to print now (None: nothing this tick)."""
        raise NotImplementedError

    def _watch(self) -> None:
        if self._stop.wait(self.delay):
            return
        while not self._stop.is_set():
            text = self.line(time.perf_counter() - self.start)
            if text is not None:
                sys.stderr.write(text + "\n")
                sys.stderr.flush()
                self.shown = True
            if self._stop.wait(self.every):
                break

    def __enter__(self) -> _Ticker:
        self.start = time.perf_counter()
        if self.enabled:
            self._thread = threading.Thread(target=self._watch, daemon=True)
            self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)


class FileProgress(_Ticker):
    """While files are written into a folder, show ``LABEL 3/7 written ...`` on stderr after ~2 s.

    The thread counts the ``pattern`` files in ``folder`` (it needs no cooperation from the code
    that writes them). Use as a context manager around the writing.
    """

    def __init__(
        self,
        label: str,
        folder: Path,
        total: int | None,
        pattern: str = "*.png",
        enabled: bool = True,
        delay: float = 2.0,
    ) -> None:
        super().__init__(enabled, delay, 1.0 if sys.stderr.isatty() else 2.0)
        self.label, self.folder, self.total, self.pattern = label, Path(folder), total, pattern
        self._before = self._count()

    def _count(self) -> int:
        try:
            return sum(1 for _ in self.folder.glob(self.pattern))
        except OSError:
            return 0

    def line(self, elapsed: float) -> str:
        n = max(0, self._count() - self._before)
        of = f"/{self.total}" if self.total else ""
        return f"{self.label} {n}{of} written  elapsed {elapsed:5.1f} s"


class Progress:
    """A one-line progress indicator on stderr for runs that take more than ~2 s.

    The ETA is the rate since the first report times the simulated time left, so the time
    before it (the first run's compilation of the kernels, ~1 min once) does not inflate it;
    until a second report it is ``?``.
    """

    def __init__(self, label: str, enabled: bool = True) -> None:
        self.label = label
        self.enabled = enabled
        self.start = time.perf_counter()
        self.shown = False
        self.last = 0.0
        self.tty = sys.stderr.isatty()
        self.first: tuple[float, float] | None = None  # (wall s, simulated s) of the first report

    def eta(self, now: float, t: float, duration: float) -> float | None:
        """Seconds left at the rate since the first report, or None before a second one."""
        if self.first is None:
            self.first = (now, t)
        w0, t0 = self.first
        if t <= t0:
            return None
        return (now - w0) / (t - t0) * max(0.0, duration - t)

    def __call__(self, t: float, duration: float) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        eta = self.eta(now, t, duration)
        elapsed = now - self.start
        if elapsed < 2.0 and t < duration:
            return
        if not self.shown and t >= duration:
            return  # finished quickly: nothing to show
        min_gap = 0.2 if self.tty else 2.0
        if now - self.last < min_gap and t < duration:
            return
        self.last = now
        frac = min(1.0, t / duration) if duration > 0 else 1.0
        bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
        msg = f"\r{self.label} [{bar}] {100 * frac:5.1f}%  t = {t:6.2f} / {duration:.2f} s"
        msg += f"  elapsed {elapsed:5.1f} s  eta " + ("?" if eta is None else f"{eta:4.1f} s")
        sys.stderr.write(msg if self.tty else msg[1:] + "\n")
        sys.stderr.flush()
        self.shown = True
        if t >= duration and self.tty:
            sys.stderr.write("\n")


class Phase(_Ticker):
    """Which step a long command is in, on stderr every ~2 s once it has taken ~2 s.

    The simulation has its own bar (:class:`Progress`); this covers the steps around it
    (analysis, writing the log), so that a long run is never silent. The main thread sets the
    text with :meth:`set`; nothing is printed while ``quiet()`` is true.
    """

    def __init__(self, label: str, enabled: bool = True, delay: float = 2.0) -> None:
        super().__init__(enabled, delay)
        self.label = label
        self.text = "starting"
        self.quiet = lambda: False

    def set(self, text: str) -> None:
        """The step now running (shown on the next tick)."""
        self.text = text

    def line(self, elapsed: float) -> str | None:
        if self.quiet():
            return None
        return f"{self.label}: {self.text}  elapsed {elapsed:5.1f} s"


# --------------------------------------------------------------------------- run --video
def check_video_args(args: argparse.Namespace, values: dict, spatial: bool) -> str | None:
    """The refusal message for a bad ``--video-fps`` / ``--video-speed``, or (planar) a camera
    that cannot be rendered as a MuJoCo camera; None when fine or without ``--video``."""
    if not getattr(args, "video", False):
        return None
    for opt, val in (("--video-fps", args.video_fps), ("--video-speed", args.video_speed)):
        if not (math.isfinite(val) and val > 0):
            return f"{opt}: must be a number > 0, got {show(val)}"
    if args.video_fps > 1000:
        return f"--video-fps: must be in (0, 1000] frames/s, got {show(args.video_fps)}"
    if not spatial:
        from visforce.video import planar_video_scene  # noqa: PLC0415 (mujoco: on request)

        try:
            planar_video_scene(values)
        except ValueError as exc:
            return f"--video: {exc}"
    return None


def write_video(args: argparse.Namespace, od: object, values: dict, log: object,
                spatial: bool, phase: Phase) -> str:  # fmt: skip
    """``video.mp4`` (or the ``video.gif`` fallback) in the run's folder; the line to print
    ("" when a spatial run has no scene function yet: a note on stderr, the exit status kept)."""
    from visforce import video  # noqa: PLC0415 (mujoco: on request)

    path = od.path / "video.mp4"  # type: ignore[attr-defined]
    if spatial:
        try:
            from visforce.spatial.video_scene import spatial_video_scene  # noqa: PLC0415
        except ImportError:
            print(
                "visforce: note: --video of a spatial run needs the spatial MJCF (visforce."
                "spatial.video_scene.spatial_video_scene): no video written",
                file=sys.stderr,
            )
            return ""

    def progress(k: int, n: int) -> None:
        phase.set(f"writing {path.name} ({k}/{n} frames)")

    od.claim("video.*")  # type: ignore[attr-defined]
    opts = dict(fps=args.video_fps, speed=args.video_speed, progress=progress)
    with phase:
        if spatial:
            res = video.write_scene_video(spatial_video_scene(values), log, path, **opts)
        else:
            res = video.write_run_video(values, log, path, **opts)
    note = f"; {res.fallback}" if res.fallback else ""
    return f"video {res.path} ({res.n_frames} frames at {args.video_fps:g} fps{note})"


def start_printer(quiet: bool):
    """``on_start(name, i, n)`` of a comparison: ``[i/n] name (elapsed ...)`` on stderr."""
    t0 = time.perf_counter()

    def on_start(name: str, i: int, n: int) -> None:
        if not quiet:
            el = time.perf_counter() - t0
            print(f"[{i + 1}/{n}] {name} (elapsed {el:.1f} s)", file=sys.stderr, flush=True)

    return on_start


def finish_compare(rows: list[dict], out: Path, od, quiet: bool, what: str) -> int:
    """Print compare.md and set the folder's status; the exit code of a comparison of ``what``
    (``"controllers"``, ``"plants"``): 130 when interrupted, 0 when any row completed, else 3."""
    if not quiet:
        print((out / "compare.md").read_text(), end="")
        print(f"outputs in {out}")
    if interrupted() or any(r["status"] == "interrupted" for r in rows):
        od.status = "interrupted"
        print(f"visforce: interrupted; the finished {what} are written", file=sys.stderr)
        return EXIT_INTERRUPTED
    ok = any(r["status"] == "completed" for r in rows)
    od.status = "completed" if ok else "stopped"
    return EXIT_OK if ok else EXIT_STOPPED
