"""Bounded work submission to an executor: the process pool of a sweep and the batched threads
(:mod:`visforce.fast.batch`) share it."""

from __future__ import annotations


def feed(pool, fn, jobs, in_flight: int, timeout: float | None = None):
    """Run ``fn(job)`` for every job on the executor ``pool`` with at most ``in_flight`` pending
    (memory stays bounded however many jobs), yielding the results as they complete. ``timeout``
    (s) bounds each wait, so that the caller's thread notices a signal between waits."""
    from concurrent.futures import FIRST_COMPLETED, wait  # noqa: PLC0415

    it = iter(jobs)
    pending = set()
    for job in it:
        pending.add(pool.submit(fn, job))
        if len(pending) >= in_flight:
            break
    while pending:
        done, pending = wait(pending, timeout=timeout, return_when=FIRST_COMPLETED)
        for f in done:
            yield f.result()
            nxt = next(it, None)
            if nxt is not None:
                pending.add(pool.submit(fn, nxt))
