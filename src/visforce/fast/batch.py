"""The batched compiled path of a sweep: many runs of one scenario, in threads, no full logs kept.

A sweep row needs a run's status, message and table metrics (:data:`TABLE_METRICS`), nothing
else. :func:`row` gets them as :func:`visforce.sweep._one` does through
:func:`visforce.experiment.run` - build, the unreachable check, the compiled loop, the monitors
(:func:`visforce.analysis.monitors.apply`), :func:`visforce.analysis.metrics.summarize` - with
three differences that change no value of the row:

- the scenario is validated once (``run`` validates the row's scenario a second time:
  ~1.9 ms of the ~24 ms of a 10 s planar run, measured);
- the log holds only :data:`KEPT`, the columns the monitors and the summary read (the loop still
  writes every column, into arrays reused run after run by the same thread: no allocation or
  page faults per run), and nothing for the table's sake is computed from the others (the
  Lyapunov terms, the norms of the RBF weights, the path warnings: none reaches a row);
- the compiled loop runs in chunks of :data:`CHUNK_S` (the log does not depend on the chunk,
  bit for bit), between which a stop flag (Ctrl-C) is checked.

So the metrics have one home (the NumPy summary and monitors, on a run's reduced log, dropped as
soon as its row is made) rather than a second, online copy of every metric: online
accumulators would have to re-implement the monitors' causal stop (which truncates the log
before the metrics are taken), settling times and negative stretches, and would gain little:
the summary and monitors cost ~2.5 ms of a run's ~23 ms, the compiled loop ~17 ms.

:func:`run_rows` runs the rows in a pool of threads: the compiled loop releases the GIL
(``nogil``), so two threads keep both cores busy with no processes, no pickling and no
re-import; the Python parts take turns on the GIL: ~5.5 ms a 10 s planar run (the row's
scenario 1.1 ms, build 0.6, :func:`~visforce.fast.loop.prepare` 1.2 of which 0.4 the noise
draws, the unreachable check 0.2, the monitors 2.0, the summary 0.5; CPU time, one thread, the
2-core development machine). One compiled call per chunk of one run, not one call over many
runs: the models and work arrays are per-run namedtuples (the core's Model/Data design) and a
call costs ~4 us, so stacking runs into one kernel would save nothing measurable.
(``numba.prange`` needs Numba's runtime, which the kernels are compiled without.)

``visforce sweep planar --runs 10000`` in 60 s on 2 cores asks ~12 ms of CPU a run, the Python
parts (serialised by the GIL) under ~6 ms: the compiled loop alone is ~17 ms, of which the plant
(RK4, 2 substeps, 8 KKT solves a period) ~9 ms. Meeting it would take a closed-form 2-link plant
kernel (checked against the general one at random states), the metrics and monitors online in
the compiled loop, and the setup built once for the rows that differ only in their seed.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from typing import Any

from visforce.analysis.metrics import TABLE_METRICS, summarize
from visforce.fast.loop import advance, finish, prepare
from visforce.fast.params import supported
from visforce.scenario import Scenario, ScenarioError
from visforce.workpool import feed

#: the log columns :func:`visforce.analysis.monitors.trips` and
#: :func:`visforce.analysis.metrics.summarize` read, besides t, x_d and lam_d (the reference);
#: ``tests/test_batch.py`` holds a reduced log's summary and monitors equal to a full log's
KEPT = ("q", "qd", "x", "lam", "tau", "R_angle", "psi_dist", "theta_ki_hat", "theta_f_hat")

#: simulated seconds per compiled call in the batch (fewer returns to the GIL than the single
#: run's 0.25 s; the stop flag is checked between calls)
CHUNK_S = 2.0

#: the path a row took: the compiled batch, or :func:`visforce.experiment.run` (the setup is
#: not one the compiled loop covers: a baseline)
BATCH, FALLBACK = "batch", "run"


def applies(scenario: Scenario) -> str | None:
    """None when the batch path runs ``scenario``'s rows compiled, else why not (the reason of
    :func:`visforce.fast.supported` for its setup). A scenario that cannot be set up (a
    :class:`~visforce.setup_faults.SetupFault`) is batched: its rows are not-started rows."""
    from visforce.experiment import build  # noqa: PLC0415
    from visforce.setup_faults import SetupFault  # noqa: PLC0415

    try:
        setup = build(scenario)
    except SetupFault:
        return None
    return supported(setup)


def summary_of(sc: Scenario, buffers: dict | None = None, stop: Callable[[], bool] | None = None):
    """(summary, path) of the validated scenario ``sc``, as ``experiment.run(sc,
    lyapunov_terms=False)[1]`` gives it for every key of a row; ``(None, path)`` when ``stop()``
    ended the run (its row is dropped, as an interrupted run's is).

    ``buffers`` : a thread's reusable log arrays (:func:`visforce.fast.loop.prepare`).
    """
    from visforce.experiment import build, judge, planned_duration, run  # noqa: PLC0415
    from visforce.setup_faults import SetupFault, not_started  # noqa: PLC0415

    try:
        setup = build(sc)
    except SetupFault as fault:
        return not_started(sc, fault)[1], BATCH
    if supported(setup) is not None:  # a baseline in a varied sweep: the readable loop
        return run(sc, lyapunov_terms=False)[1], FALLBACK
    # from here as experiment.run: the unreachable check, the loop, the monitors, the summary
    duration, unreachable = planned_duration(setup)
    chunk = max(1, int(round(CHUNK_S / setup.dt)))
    p = prepare(setup, duration, chunk, columns=KEPT, buffers=buffers)
    if not advance(p, stop=stop):
        return None, BATCH
    log = finish(p, setup)
    judge(log, setup, unreachable)
    return summarize(log, setup), BATCH


def row(
    base_values: dict[str, Any],
    item: dict[str, Any],
    failed: Callable[[dict[str, Any], str, str], dict[str, Any]],
    buffers: dict | None = None,
    stop: Callable[[], bool] | None = None,
) -> tuple[dict[str, Any] | None, str]:
    """(row, path) of one planned sweep item, the same row as :func:`visforce.sweep._one`;
    ``failed(item, status, message)`` makes the row of a refused or raising run."""
    try:
        sc = Scenario(base_values).with_overrides(
            [*item["values"].items(), ("sim.seed", item["seed"])]
        )
    except ScenarioError as exc:
        return failed(item, "refused", str(exc)), BATCH
    try:
        summary, path = summary_of(sc, buffers, stop)
    except Exception as exc:  # noqa: BLE001 (a failed run is a row)
        return failed(item, f"error: {type(exc).__name__}", str(exc)), BATCH
    if summary is None:
        return None, path
    out: dict[str, Any] = {"run": item["run"], "seed": item["seed"], **item["values"]}
    out.update({"status": summary["status"], "message": summary["message"]})
    out.update({k: summary.get(k) for k in TABLE_METRICS})
    return out, path


def run_rows(
    jobs: Iterable[tuple[dict[str, Any], dict[str, Any]]],
    threads: int,
    handle: Callable[[dict[str, Any], str], None],
    failed: Callable[[dict[str, Any], str, str], dict[str, Any]],
) -> None:
    """Run the jobs ``(base_values, item)`` in ``threads`` threads (at most 4 per thread in
    flight); ``handle(row, path)`` each row here, in the calling thread, as it arrives.

    On any exit but the normal one (a ``KeyboardInterrupt`` - Ctrl-C - in ``handle`` or while
    waiting, included) the pending rows are cancelled and the running ones stop at their next
    chunk (milliseconds); nothing is left running. The rows handled so far are the caller's.
    """
    stop = threading.Event()
    local = threading.local()

    def work(job: tuple[dict[str, Any], dict[str, Any]]) -> tuple[dict[str, Any] | None, str]:
        if stop.is_set():
            return None, BATCH
        buffers = getattr(local, "buffers", None)
        if buffers is None:
            buffers = local.buffers = {}
        return row(job[0], job[1], failed, buffers, stop.is_set)

    pool = ThreadPoolExecutor(max_workers=max(1, threads), thread_name_prefix="visforce-batch")
    try:
        for r, path in feed(pool, work, jobs, 4 * max(1, threads), timeout=0.5):
            if r is not None:
                handle(r, path)
    finally:
        stop.set()
        pool.shutdown(wait=True, cancel_futures=True)
