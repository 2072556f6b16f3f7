"""The batched compiled path of a sweep: many runs of one scenario, in threads, no full logs kept.

A sweep row needs a run's status, message and table metrics (:data:`TABLE_METRICS`), nothing
else. :func:`row` gets them as :func:`visforce.sweep._one` does through
:func:`visforce.experiment.run` - build, the unreachable check, the compiled loop, the monitors
(:func:`visforce.analysis.monitors.apply`), :func:`visforce.analysis.metrics.summarize` - with
four differences that change no value of the row:

- the rows that differ only in their seed (every row of a plain ``--runs N`` sweep, the runs
  of one grid point) share one validation, one build, one unreachable check, one set of
  reference samples and the plant kernels' model and work arrays (:class:`RowCache`, one per
  thread); a row gets its scenario with its seed, a shallow copy of the setup, and its noise
  (``Setup.reset(seed)``: a reset setup reruns bit for bit). ``run`` validates each row's
  scenario twice and builds it once (~1.6 ms of a 10 s planar row);
- the log holds only :data:`KEPT`, the columns the monitors and the summary read (the loop still
  writes every column, into arrays reused run after run by the same thread: no allocation or
  page faults per run), and nothing for the table's sake is computed from the others (the
  Lyapunov terms, the norms of the RBF weights: none reaches a row);
- the compiled loop runs in chunks of :data:`CHUNK_S` (the log does not depend on the chunk,
  bit for bit), between which a stop flag (Ctrl-C) is checked.

So the metrics have one home (the NumPy summary and monitors, on a run's reduced log, dropped as
soon as its row is made) rather than a second, online copy of every metric: online
accumulators would have to re-implement the monitors' causal stop (which truncates the log
before the metrics are taken), settling times and negative stretches. The monitors' elementwise
tests run as one compiled pass over the log (:func:`visforce.analysis.convergence.first_trips`)
and sigma_min is bounded before it is computed (``tests/test_batch.py`` holds both equal to the
former NumPy expressions).

:func:`run_rows` runs the rows in a pool of threads: the compiled loop releases the GIL
(``nogil``), so two threads keep both cores busy with no processes, no pickling and no
re-import; the Python parts take turns on the GIL. CPU time of a 10 s planar row, one thread,
the 2-core development machine, medians (``python benchmarks/bench_sweep.py --breakdown``),
before -> after the row cache and the compiled monitor pass: the row's scenario 1.1 -> 0.01 ms,
build 0.66 -> 0.03, :func:`~visforce.fast.loop.prepare` 1.3 -> 0.6 (0.45 of it the noise
draws, which NumPy makes without the GIL), the monitors 2.3 -> 0.85 (0.4 of it the compiled,
GIL-free sigma_min bound), the summary 0.5: 5.9 -> 2.0 ms beside the compiled loop's ~7 ms
(~10 ms before the 2-link law in scalars, :mod:`visforce.core.law2`).
One compiled call per chunk of one run, not one call over many runs: the models and work
arrays are per-run namedtuples (the core's Model/Data design) and a call costs ~4 us, so
stacking runs into one kernel would save nothing measurable. (``numba.prange`` needs Numba's
runtime, which the kernels are compiled without.)

``visforce sweep planar --runs 10000`` in 60 s on 2 cores asks ~12 ms of CPU a run: the compiled
loop (~7 ms: the plant's RK4 and KKT solves ~3.3 ms, the law ~2.5 ms) and the Python parts (~2 ms)
take ~9 ms; the whole sweep took 50 s (README).
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
from typing import Any

from visforce.analysis.metrics import TABLE_METRICS, summarize
from visforce.fast.loop import advance, finish, prepare
from visforce.fast.params import supported
from visforce.scenario import Scenario, ScenarioError
from visforce.scenario_schema import SCHEMA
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


class RowCache:
    """A thread's reusables, row after row: the log arrays (``buffers``, for
    :func:`~visforce.fast.loop.prepare`) and what the rows of one set of varied values share.

    Rows that differ only in their seed (every row of a plain ``--runs N`` sweep, the runs of one
    grid point) have the same validated scenario but for ``sim.seed``, the same setup but for
    its noise generator (:meth:`visforce.world.Setup.reset` re-seeds it, and a reset setup reruns
    bit for bit), the same unreachable check and the same reference samples: those are made
    once, for the last distinct values seen, and each row gets its scenario (the seed swapped),
    a shallow copy of the setup with it, and its own noise. Nothing of the setup depends on the
    seed but the sensors' generator (``build`` uses ``sim.seed`` for it alone), so the row is the
    one a fresh validation and build give, value for value (``tests/test_batch.py``).

    One per thread: the setup's controller and sensors carry a run's state.
    """

    __slots__ = ("buffers", "base", "key", "scenario", "error", "built_for", "setup", "fault",
                 "why", "planned", "inputs")  # fmt: skip

    def __init__(self) -> None:
        self.buffers: dict = {}
        self.base = self.key = self.scenario = self.error = None
        self.built_for = self.setup = self.fault = self.why = self.planned = None
        self.inputs: dict = {}

    def scenario_of(self, base_values: dict[str, Any], item: dict[str, Any]) -> Scenario:
        """The validated scenario of a planned row (raises :class:`ScenarioError` as
        ``Scenario(base_values).with_overrides(...)`` does)."""
        seed = item["seed"]
        pairs = [*item["values"].items(), ("sim.seed", seed)]
        if not _plain_seed(seed):  # not a plan's seed: validated in full
            return Scenario(base_values).with_overrides(pairs)
        key = repr(pairs[:-1])  # the values exactly (1 and 1.0 apart)
        if self.base is not base_values or self.key != key:
            self.base, self.key, self.scenario, self.error = base_values, key, None, None
            try:
                self.scenario = Scenario(base_values).with_overrides(pairs)
            except ScenarioError as exc:  # the same for every seed: sim.seed is valid
                self.error = exc
        if self.error is not None:
            raise self.error.with_traceback(None)  # no traceback growing row after row
        return _with_seed(self.scenario, seed)

    def setup_of(self, sc: Scenario) -> tuple[Any, Any]:
        """(setup or None, the SetupFault or None) of the validated ``sc``: the built one with
        ``sc`` as its scenario when ``sc`` differs from it only in ``sim.seed`` (its
        :func:`~visforce.fast.supported` reason in ``why``, its ``planned_duration`` in
        ``planned``)."""
        from visforce.experiment import build, planned_duration  # noqa: PLC0415
        from visforce.setup_faults import SetupFault  # noqa: PLC0415

        if not _same_but_seed(sc, self.built_for):
            self.built_for = self.setup = self.fault = self.why = self.planned = None
            self.inputs = {}
            try:
                setup = build(sc)
            except SetupFault as fault:
                self.built_for, self.fault = sc, fault
                return None, fault
            self.why = supported(setup)
            if self.why is None:
                self.planned = planned_duration(setup)
            self.built_for, self.setup = sc, setup
            return setup, None
        if self.fault is not None:
            return None, self.fault
        return (self.setup if self.setup.scenario is sc else replace(self.setup, scenario=sc)), None


#: the seeds ``sim.seed`` takes (its schema's range): one of them needs no validation
_SEED = SCHEMA["sim.seed"]


def _plain_seed(seed: Any) -> bool:
    return type(seed) is int and _SEED.low <= seed <= _SEED.high


def _with_seed(sc: Scenario, seed: int) -> Scenario:
    """``sc`` with ``sim.seed = seed`` (a valid seed: what validation would return), sharing
    every other table."""
    if sc.values["sim"]["seed"] == seed:
        return sc
    values = dict(sc.values)
    values["sim"] = {**values["sim"], "seed": seed}
    return Scenario(values)


def _same_but_seed(a: Scenario, b: Scenario | None) -> bool:
    """Whether ``a`` is ``b`` but for ``sim.seed`` (every other table the same object)."""
    if b is None:
        return False
    if a is b:
        return True
    va, vb = a.values, b.values
    if va.keys() != vb.keys() or any(va[k] is not vb[k] for k in va if k != "sim"):
        return False
    return {**va["sim"], "seed": 0} == {**vb["sim"], "seed": 0}


def summary_of(sc: Scenario, cache: RowCache | None = None, stop: Callable[[], bool] | None = None):
    """(summary, path) of the validated scenario ``sc``, as ``experiment.run(sc,
    lyapunov_terms=False)[1]`` gives it for every key of a row; ``(None, path)`` when ``stop()``
    ended the run (its row is dropped, as an interrupted run's is).

    ``cache`` : a thread's :class:`RowCache` (default: a fresh one, nothing reused).
    """
    from visforce.experiment import judge, run  # noqa: PLC0415
    from visforce.setup_faults import not_started  # noqa: PLC0415

    cache = RowCache() if cache is None else cache
    setup, fault = cache.setup_of(sc)
    if fault is not None:
        return not_started(sc, fault)[1], BATCH
    if cache.why is not None:  # a baseline in a varied sweep: the readable loop
        return run(sc, lyapunov_terms=False)[1], FALLBACK
    # from here as experiment.run: the unreachable check, the loop, the monitors, the summary
    duration, unreachable = cache.planned
    chunk = max(1, int(round(CHUNK_S / setup.dt)))
    p = prepare(setup, duration, chunk, columns=KEPT, buffers=cache.buffers, inputs=cache.inputs)
    if not advance(p, stop=stop):
        return None, BATCH
    log = finish(p, setup)
    judge(log, setup, unreachable)
    return summarize(log, setup), BATCH


def row(
    base_values: dict[str, Any],
    item: dict[str, Any],
    failed: Callable[[dict[str, Any], str, str], dict[str, Any]],
    cache: RowCache | None = None,
    stop: Callable[[], bool] | None = None,
) -> tuple[dict[str, Any] | None, str]:
    """(row, path) of one planned sweep item, the same row as :func:`visforce.sweep._one`;
    ``failed(item, status, message)`` makes the row of a refused or raising run; ``cache``: a
    thread's :class:`RowCache` (default: a fresh one)."""
    cache = RowCache() if cache is None else cache
    try:
        sc = cache.scenario_of(base_values, item)
    except ScenarioError as exc:
        return failed(item, "refused", str(exc)), BATCH
    try:
        summary, path = summary_of(sc, cache, stop)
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
        cache = getattr(local, "cache", None)
        if cache is None:
            cache = local.cache = RowCache()
        return row(job[0], job[1], failed, cache, stop.is_set)

    pool = ThreadPoolExecutor(max_workers=max(1, threads), thread_name_prefix="visforce-batch")
    try:
        for r, path in feed(pool, work, jobs, 4 * max(1, threads), timeout=0.5):
            if r is not None:
                handle(r, path)
    finally:
        stop.set()
        pool.shutdown(wait=True, cancel_futures=True)


#: a pool process's sweep (:func:`process_init`): the base values, the failed-row maker, its
#: RowCache (one row at a time in a process)
_PROCESS: dict[str, Any] = {}


def process_init(base_values: dict[str, Any], failed: Callable[..., dict[str, Any]]) -> None:
    """The initializer of a pool process running batch rows (:func:`process_row`): the base
    values come once, not with every job, so that its RowCache sees one base (Ctrl-C goes to
    the parent only, as for every worker: :func:`visforce.cli_support.worker_init`)."""
    from visforce.cli_support import worker_init  # noqa: PLC0415

    worker_init()
    _PROCESS.update(base=base_values, failed=failed, cache=RowCache())


def process_row(item: dict[str, Any]) -> tuple[dict[str, Any] | None, str]:
    """(row, path) of one planned item in a pool process (after :func:`process_init`)."""
    return row(_PROCESS["base"], item, _PROCESS["failed"], _PROCESS["cache"])
