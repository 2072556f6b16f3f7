"""``visforce sweep --scheduler``: run a sweep's planned runs on a Dask cluster.

``--scheduler tcp://HOST:PORT`` uses an existing cluster (``dask scheduler`` / ``dask worker``);
``--scheduler local`` starts a :class:`distributed.LocalCluster` of ``--workers`` processes with
one thread each, closed at the end. ``distributed`` is imported only here, only when used.

The runs are sent in chunks (about :data:`CHUNKS_PER_THREAD` chunks per worker thread, each a list
of planned items that one task runs with :func:`visforce.sweep._one`, returning their rows), and
the rows are handed to the sweep's ``handle`` callback as each chunk completes
(``as_completed``), so the table, progress, failure count and Ctrl-C behave as on the process
pool. A worker that dies loses only its chunk: the scheduler gives it to another worker, and a
chunk whose task raised is retried :data:`RETRIES` times; a chunk that still fails becomes rows
with status ``error: <exception>`` (``error: KilledWorker`` when its workers kept dying), never a
crash. On any exit but the normal one (Ctrl-C included) the pending chunks are cancelled.
"""

from __future__ import annotations

import contextlib
import functools
import logging
import math
import re
import signal
import uuid
from collections.abc import Callable, Iterator
from typing import Any

#: ``--scheduler local`` or an address ``tcp://HOST:PORT``
_ADDRESS = re.compile(r"^tcp://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.\-]+):([0-9]{1,5})$")
#: seconds to wait for the scheduler before refusing ``--scheduler``
CONNECT_TIMEOUT_S = 10.0
#: chunks per worker thread: enough to balance the load and stream, few enough to be cheap
CHUNKS_PER_THREAD = 8
#: Dask settings of a ``--scheduler local`` cluster (its workers get them from their nanny): no
#: statistical profiler sampling the runs every 10 ms, and a 128 MiB heap-trim threshold instead
#: of Dask's eager 64 KiB one, which slows the per-run allocations; together ~10 % of a sweep
LOCAL_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": 128 * 2**20,
}
#: retries of a chunk whose task raised (a chunk whose worker died is rescheduled by Dask)
RETRIES = 2


class SchedulerError(Exception):
    """``--scheduler`` cannot be used (malformed, unreachable, no workers): exit 2."""


def check_scheduler(text: str) -> str | None:
    """The refusal message for a malformed ``--scheduler``, else None."""
    if text == "local":
        return None
    m = _ADDRESS.match(text)
    if not m or not 1 <= int(m.group(2)) <= 65535:
        shown = text if len(text) <= 60 else text[:57] + "..."
        return (
            f"--scheduler: must be 'local' or tcp://HOST:PORT (e.g. tcp://10.0.0.5:8786), "
            f"got {shown!r}"
        )
    return None


@contextlib.contextmanager
def _sigint_ignored() -> Iterator[None]:
    """SIGINT ignored while processes are started (they keep it ignored), then restored."""
    try:
        old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


@contextlib.contextmanager
def connect(scheduler: str, workers: int = 1, timeout: float | None = None) -> Iterator[Any]:
    """A ``distributed.Client`` on ``scheduler`` (``"local"``: a new LocalCluster of ``workers``
    processes, one thread each); closed (cluster too) on exit.

    Raises
    ------
    SchedulerError
        Naming ``--scheduler``: malformed, unreachable within ``timeout`` seconds, or a cluster
        without workers.
    """
    why = check_scheduler(scheduler)
    if why:
        raise SchedulerError(why)
    timeout = CONNECT_TIMEOUT_S if timeout is None else timeout
    import dask  # noqa: PLC0415 (heavy: only when a sweep uses Dask)
    import distributed  # noqa: PLC0415

    cluster = None
    stack = contextlib.ExitStack()
    try:
        if scheduler == "local":
            stack.enter_context(dask.config.set(LOCAL_CONFIG))
            try:
                with _sigint_ignored():  # the workers inherit it: Ctrl-C is for visforce only
                    cluster = distributed.LocalCluster(
                        n_workers=workers,
                        threads_per_worker=1,
                        processes=True,
                        dashboard_address=None,
                        # no dashboard, and its HTTP server on a free port (not 8787)
                        scheduler_kwargs={"dashboard": False, "dashboard_address": ":0"},
                        silence_logs=logging.ERROR,
                    )
            except (OSError, RuntimeError, TimeoutError) as exc:
                raise SchedulerError(
                    f"--scheduler local: cannot start a Dask LocalCluster: {exc}"
                ) from None
            client = distributed.Client(cluster, timeout=timeout)
        else:
            try:
                client = distributed.Client(scheduler, timeout=timeout)
            except (OSError, TimeoutError, ValueError) as exc:
                raise SchedulerError(
                    f"--scheduler: cannot reach the Dask scheduler at {scheduler} within "
                    f"{timeout:g} s ({type(exc).__name__})"
                ) from None
        try:
            if scheduler != "local" and not client.nthreads():
                client.wait_for_workers(1, timeout=timeout)
        except (OSError, TimeoutError) as exc:
            client.close()
            raise SchedulerError(
                f"--scheduler: the Dask cluster at {scheduler} has no workers "
                f"({type(exc).__name__} after {timeout:g} s)"
            ) from None
        try:
            yield client
        finally:
            with contextlib.suppress(Exception):
                client.close()
    finally:
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close()
        stack.close()


def run_chunk(one: Callable[[Any], dict[str, Any]], chunk: list) -> list[dict[str, Any]]:
    """The rows of one chunk of planned jobs, each run by ``one`` (on a Dask worker)."""
    return [one(job) for job in chunk]


def chunked(jobs: list, threads: int, per_thread: int = CHUNKS_PER_THREAD) -> list[list]:
    """``jobs`` in consecutive chunks, about ``per_thread`` chunks per worker thread."""
    size = max(1, math.ceil(len(jobs) / max(1, threads * per_thread)))
    return [jobs[i : i + size] for i in range(0, len(jobs), size)]


def run_dask(
    jobs: list,
    client: Any,
    handle: Callable[[dict[str, Any]], None],
    runner: Callable[[list], list[dict[str, Any]]],
    failed: Callable[[dict[str, Any], str, str], dict[str, Any]],
    retries: int = RETRIES,
) -> None:
    """Run the jobs on ``client``'s cluster in chunks, each by ``runner(chunk) -> rows``;
    ``handle`` each row as its chunk arrives. The runs of a chunk that failed after its retries
    are ``handle``d as rows ``failed(item, "error: <exception>", message)``.

    On any exit but the normal one (a ``KeyboardInterrupt`` from ``handle`` or the wait
    included) the chunks not done are cancelled on the cluster.
    """
    from distributed import as_completed  # noqa: PLC0415

    threads = sum(client.nthreads().values()) or 1
    chunks = chunked(jobs, threads)
    tag = uuid.uuid4().hex[:12]
    futures = [
        client.submit(runner, c, retries=retries, pure=False, key=f"visforce-chunk-{tag}-{i}")
        for i, c in enumerate(chunks)
    ]
    which = {f.key: c for f, c in zip(futures, chunks, strict=True)}
    ok = False
    try:
        for fut in as_completed(futures):
            if fut.status == "finished":
                rows = fut.result()
            else:
                try:
                    exc = fut.exception()
                except Exception as why:  # noqa: BLE001 (cancelled on the cluster by another client)
                    exc = why
                why = f"on the Dask cluster: {str(exc)[:300]}"
                rows = [failed(it, f"error: {type(exc).__name__}", why) for _, it in which[fut.key]]
            for row in rows:
                handle(row)
            fut.release()
        ok = True
    finally:
        if not ok:
            with contextlib.suppress(Exception):
                client.cancel(futures, force=True)


def run_on(
    jobs: list,
    scheduler: Any,
    workers: int,
    handle: Callable[[dict[str, Any]], None],
    one: Callable[[Any], dict[str, Any]],
    failed: Callable[[dict[str, Any], str, str], dict[str, Any]],
) -> None:
    """:func:`run_dask`, each job run by ``one``, on ``scheduler``: a ``distributed.Client``, or
    an address / ``"local"`` (connected here, with ``workers`` local processes, closed at the
    end)."""
    runner = functools.partial(run_chunk, one)
    if not isinstance(scheduler, str):
        run_dask(jobs, scheduler, handle, runner, failed)
        return
    with connect(scheduler, workers) as client:
        run_dask(jobs, client, handle, runner, failed)


@contextlib.contextmanager
def dask_client(scheduler: str | None, workers: int = 1) -> Iterator[Any]:
    """:func:`connect` when ``scheduler`` is given, else ``None`` (the local executors)."""
    if scheduler is None:
        yield None
        return
    with connect(scheduler, workers) as client:
        yield client
