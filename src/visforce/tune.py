"""``visforce tune``: search scenario keys with Optuna's TPE sampler, under constraints.

Each trial is a normal run, ``visforce.experiment.run(base.with_overrides(params),
lyapunov_terms=False)``, of the *base* scenario (the scenario with the command's ``--set`` and
``--duration`` applied). The noise seed is the base's ``sim.seed`` in every trial, so trials
differ only by their parameters (``sim.seed`` cannot be a parameter); the sampler's seed is a
separate number (``--seed``, default the base's ``sim.seed``).

Search space (``--param KEY=DIST``, each key of :data:`visforce.scenario.SCHEMA` at most once)
    ``uniform(a, b)``, ``log(a, b)`` (log-uniform), ``int(a, b)``, ``choice(v1, v2, ...)``: see
    :mod:`visforce.tunespace`, which parses the options.

Objective (``--objective KEY``, ``--direction minimize|maximize``)
    Any numeric key of ``summary.json``. The value given to Optuna:

    - the run did not complete (any other status, a refused scenario, an error): ``+inf`` when
      minimising, ``-inf`` when maximising, and the trial is infeasible (below);
    - the summary value is ``None`` and KEY ends in ``settling_time_s`` (the error never stayed
      in its band): the scheduled run duration ``sim.duration`` [s], i.e. "settled no earlier
      than the end"; the trial stays feasible and ``objective_capped`` is true in its row;
    - any other ``None`` or non-finite value: ``+inf`` / ``-inf``, infeasible.

Constraints (``--constraint 'KEY>V'``, also ``>=``, ``<``, ``<=``)
    Set on every trial with Optuna's ``Trial.set_constraint`` (the interface that replaced
    ``TPESampler(constraints_func=...)`` in Optuna 5, which deprecates the latter; TPE reads the
    same values), a value <= 0 being feasible (:meth:`visforce.tunespace.Constraint.violation`).
    One more constraint, ``valid``, is 0 when the run completed with a usable objective and 1
    otherwise. A trial is *feasible* when every constraint value is <= 0.

Determinism and resuming
    Before trial n a fresh ``TPESampler`` (Optuna's defaults, ``n_startup_trials`` random
    trials first: ``--startup-trials``, default 10) is made with the seed
    ``SeedSequence([seed, n]).generate_state(1)[0]``; TPE draws from the trials already in the
    study and that seed only, so a study run as 2 + 2 trials (resumed from its storage) has the
    same trials as one run of 4. The storage (``--study FILE``) is Optuna's SQLite storage,
    ``sqlite:///FILE`` (SQLAlchemy comes with Optuna), study name ``tune-<scenario name>``; the
    study records its search space, objective, direction, constraints, seed, start-up trials and
    the SHA-256 of the base scenario's TOML and refuses to continue with any of them changed.
    ``--trials N`` is the total number of finished trials; trials interrupted (Ctrl-C) or left
    running by a killed process are marked failed and do not count.
"""

from __future__ import annotations

import hashlib
import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from visforce.scenario import Scenario, ScenarioError
from visforce.tunespace import (  # noqa: F401 (re-exported: the tune API in one place)
    KINDS,
    Constraint,
    Param,
    TuneError,
    parse_constraint,
    parse_param,
    parse_params,
    suggest_key,
    toml_literal,
)

if TYPE_CHECKING:
    import optuna

DIRECTIONS = ("minimize", "maximize")
#: summary keys written in every trial's row (where the summary has them), after the objective
REPORT_KEYS = (
    "image_settling_time_s",
    "image_error_rms_px",
    "image_error_final_px",
    "force_settling_time_s",
    "force_error_rms_N",
    "lambda_min_N",
    "lambda_negative_fraction",
    "torque_max_Nm",
    "t_end",
)
VALID = "valid"  # the implicit constraint: the run completed with a usable objective


def numeric_summary_keys(base: Scenario) -> list[str]:
    """The numeric keys of ``summary.json`` (from a run of the base scenario of a few samples)."""
    from visforce.experiment import run  # noqa: PLC0415

    dt = 1.0 / float(base.get("sim.control_rate"))
    probe = base.with_overrides([("sim.duration", min(float(base.get("sim.duration")), 5 * dt))])
    _, summary = run(probe, lyapunov_terms=False)
    return [
        k for k, v in summary.items() if v is None or (isinstance(v, int | float) and
                                                       not isinstance(v, bool))
    ]  # fmt: skip


def check_keys(objective: str, constraints: list[Constraint], known: list[str]) -> None:
    """Refuse an objective or constraint key that is not a numeric summary key."""
    for option, key in [("--objective", objective)] + [
        ("--constraint", c.key) for c in constraints
    ]:
        if key not in known:
            raise TuneError(
                option, f"{key!r} is not a numeric key of summary.json" + suggest_key(key, known)
                + f"; numeric keys: {', '.join(known)}",
            )  # fmt: skip


def objective_value(summary: dict[str, Any], key: str, direction: str) -> tuple[float, bool, bool]:
    """The value told to Optuna: ``(value, usable, capped)`` (see the module docstring)."""
    worst = math.inf if direction == "minimize" else -math.inf
    if summary.get("status") != "completed":
        return worst, False, False
    v = summary.get(key)
    if v is None and key.endswith("settling_time_s"):
        return float(summary["duration"]), True, True
    if v is None or isinstance(v, bool) or not math.isfinite(float(v)):
        return worst, False, False
    return float(v), True, False


def sampler_seed(seed: int, number: int) -> int:
    """The TPE seed of trial ``number`` of a study seeded ``seed``."""
    return int(np.random.SeedSequence([seed, number]).generate_state(1)[0])


@dataclass(frozen=True)
class Study:
    """What a tuning study is: recorded in the storage and checked on resume."""

    base: Scenario
    params: list[Param]
    objective: str
    direction: str
    constraints: list[Constraint]
    seed: int
    startup_trials: int = 10

    @property
    def name(self) -> str:
        """Optuna study name."""
        return f"tune-{self.base.name}"

    def identity(self) -> dict[str, Any]:
        """The study's user attribute ``visforce``: must match for a study to continue."""
        return {
            "params": [p.text for p in self.params],
            "objective": self.objective,
            "direction": self.direction,
            "constraints": [c.text for c in self.constraints],
            "seed": self.seed,
            "startup_trials": self.startup_trials,
            "scenario_sha256": hashlib.sha256(self.base.to_toml().encode()).hexdigest(),
        }


def open_study(spec: Study, storage: str | None) -> optuna.Study:
    """Create or load the Optuna study (``storage`` None: in memory); refuse a changed study."""
    import optuna  # noqa: PLC0415

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    try:
        study = optuna.create_study(
            storage=storage, study_name=spec.name, direction=spec.direction, load_if_exists=True
        )
    except Exception as exc:  # noqa: BLE001 (not a database, a newer schema, unreadable, ...)
        msg = str(exc).splitlines()[0][:200] if str(exc) else type(exc).__name__
        raise TuneError("--study", f"cannot open {storage!r} as an Optuna study: {msg}") from None
    have = study.user_attrs.get("visforce")
    want = spec.identity()
    if have is None:
        if study.trials:
            raise TuneError("--study", f"study {spec.name!r} was not made by visforce tune")
        study.set_user_attr("visforce", want)
    elif have != want:
        diff = [k for k in want if have.get(k) != want[k]]
        raise TuneError(
            "--study", f"study {spec.name!r} has a different " + ", ".join(diff)
            + " (" + "; ".join(f"{k}: {have.get(k)!r} there, {want[k]!r} now" for k in diff)
            + "): use another --study file",
        )  # fmt: skip
    for t in study.trials:  # left running by a killed process: failed, not counted
        if t.state == optuna.trial.TrialState.RUNNING:
            study.tell(t.number, state=optuna.trial.TrialState.FAIL)
    return study


def finished(study: optuna.Study) -> int:
    """Trials that count towards ``--trials`` (state COMPLETE)."""
    import optuna  # noqa: PLC0415

    return sum(t.state == optuna.trial.TrialState.COMPLETE for t in study.trials)


def run_trial(spec: Study, values: dict[str, Any]) -> dict[str, Any]:
    """One run of the base scenario with ``values``; a summary-like dict (status, metrics)."""
    from visforce.experiment import run  # noqa: PLC0415

    try:
        sc = spec.base.with_overrides(list(values.items()))
    except ScenarioError as exc:
        return {"status": "refused", "message": str(exc)}
    try:
        _, summary = run(sc, lyapunov_terms=False)
    except KeyboardInterrupt:
        raise
    except Exception as exc:  # noqa: BLE001 (a failed run is a penalised trial)
        return {"status": f"error: {type(exc).__name__}", "message": str(exc)}
    return summary


def optimize(
    spec: Study,
    study: optuna.Study,
    trials: int,
    on_trial: Callable[[optuna.trial.FrozenTrial], None] | None = None,
) -> bool:
    """Run trials until ``trials`` have finished; True when interrupted (Ctrl-C).

    The trial in progress when Ctrl-C arrives is marked failed; finished ones are kept.
    """
    import optuna  # noqa: PLC0415

    dists = {p.key: p.distribution() for p in spec.params}
    while finished(study) < trials:
        number = len(study.trials)
        study.sampler = optuna.samplers.TPESampler(
            seed=sampler_seed(spec.seed, number), n_startup_trials=spec.startup_trials
        )
        trial = study.ask(dists)
        try:
            values = {p.key: p.value(trial.params[p.key]) for p in spec.params}
            t0 = time.perf_counter()
            summary = run_trial(spec, values)
            if summary.get("status") == "interrupted":
                raise KeyboardInterrupt
        except KeyboardInterrupt:
            study.tell(trial, state=optuna.trial.TrialState.FAIL)
            return True
        value, usable, capped = objective_value(summary, spec.objective, spec.direction)
        metrics = {
            k: v for k, v in summary.items()
            if v is None or (isinstance(v, int | float) and not isinstance(v, bool))
        }  # fmt: skip
        trial.set_user_attr("metrics", _json_safe(metrics))
        trial.set_user_attr("status", summary.get("status"))
        trial.set_user_attr("message", summary.get("message") or "")
        trial.set_user_attr("noise_seed", int(spec.base.get("sim.seed")))
        trial.set_user_attr("sampler_seed", sampler_seed(spec.seed, number))
        trial.set_user_attr("objective_capped", capped)
        trial.set_user_attr("wall_s", time.perf_counter() - t0)
        trial.set_constraint(VALID, 0.0 if usable else 1.0)
        for c in spec.constraints:
            trial.set_constraint(c.text, c.violation(summary.get(c.key)))
        frozen = study.tell(trial, value)
        if on_trial is not None:
            on_trial(frozen)
    return False


def _json_safe(d: dict[str, Any]) -> dict[str, Any]:
    """Non-finite floats as None (JSON has no NaN)."""
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}


def feasible(trial: optuna.trial.FrozenTrial) -> bool:
    """A finished trial whose every constraint value is <= 0."""
    import optuna  # noqa: PLC0415

    cons = trial.constraints
    return trial.state == optuna.trial.TrialState.COMPLETE and bool(cons) and all(
        v <= 0.0 for v in cons.values()
    )  # fmt: skip


def best_trial(study: optuna.Study) -> optuna.trial.FrozenTrial | None:
    """The best feasible trial (the lowest number among equal values), or None."""
    good = [t for t in study.trials if feasible(t)]
    if not good:
        return None
    sign = 1.0 if study.direction.name == "MINIMIZE" else -1.0
    return min(good, key=lambda t: (sign * t.value, t.number))
