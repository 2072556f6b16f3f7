"""``visforce compare SCENARIO --plants``: one scenario (planar or spatial) on the rigid plant
and on MuJoCo.

Three runs of the same scenario, noise seed, duration and controller, differing only in the plant
that simulates the truth and in how the tip's image feature is measured:

- ``rigid``: the rigid, two-sided constraint of SPEC section 1 (``plant.kind = "rigid"``),
  analytic features;
- ``mujoco-analytic``: MuJoCo's one-sided soft contact (``plant.kind = "mujoco"``, the
  scenario's ``plant.*``: solref, Coulomb mu, tip radius, timestep), analytic features;
- ``mujoco-rendered``: the same MuJoCo plant, the feature tracked in rendered camera images
  (``sensors.features = "rendered"``).

Fairness: every row has ``contact.friction = 0``. The rigid plant's viscous tangential friction
B_t has no MuJoCo counterpart (MuJoCo's tangential friction is Coulomb's, ``plant.friction``, which
the rigid plant lacks), so keeping the scenario's B_t on the rigid row would compare two
frictions rather than two contact models; with ``plant.friction = 0`` (``planar-mujoco``) the
MuJoCo and rigid rows have the same dynamics but for the contact's softness and one-sidedness.
The analytic rows use the scenario's ``sensors.image_velocity`` (``filtered``, the schema's
default, where the scenario has the rendered-only ``frames``); the rendered row the scenario's
rendered options (``frames`` where the scenario has analytic features, as ``planar-mujoco``).

The machinery is :func:`visforce.compare.run_compare`'s (each run's folder, the Ctrl-C handling,
compare.json, compare.md, the overlay figure compare.png), with this module's variants, table and
metrics, plus ``compare.csv``. The contact figures are those of
:func:`visforce.analysis.metrics.contact_metrics`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from visforce import cli_support as cs
from visforce.analysis.metrics import CONTACT_METRICS, TABLE_METRICS
from visforce.cli_support import EXIT_BAD_INPUT
from visforce.compare import fmt_cell as _f
from visforce.compare import run_compare
from visforce.outdir import open_out
from visforce.runlog import atomic_write_text
from visforce.scenario import Scenario, ScenarioError, load_scenario
from visforce.tables import csv_text

#: The three runs, in the table's order (the first is the reference of the slip difference)
PLANTS = ("rigid", "mujoco-analytic", "mujoco-rendered")

#: The summary keys each row carries (compare.json, compare.csv)
PLANT_METRICS = (
    *TABLE_METRICS[:6],  # t_end, the image and force errors, lambda_min_N
    "lambda_negative_fraction",
    *CONTACT_METRICS,
    "wall_time_s",
)

#: compare.csv's columns: the row's name, status and message, the metrics, the slip difference
CSV_COLUMNS = ("name", "status", "message", *PLANT_METRICS, "slip_minus_rigid_m")


def plant_overrides(name: str, sc: Scenario) -> list[tuple[str, Any]]:
    """The scenario overrides of plant row ``name`` (one of :data:`PLANTS`).

    Raises
    ------
    ValueError
        For an unknown name (the message lists :data:`PLANTS`).
    """
    if name not in PLANTS:
        raise ValueError(f"unknown plant row {name!r}; known: {', '.join(PLANTS)}")
    velocity = sc.get("sensors.image_velocity")
    rendered = sc.get("sensors.features") == "rendered"
    analytic_velocity = "filtered" if velocity == "frames" else velocity
    common: list[tuple[str, Any]] = [("contact.friction", 0.0)]  # no B_t on MuJoCo: none here
    if name == "rigid":
        return [*common, ("plant.kind", "rigid"), ("sensors.features", "analytic"),
                ("sensors.image_velocity", analytic_velocity)]  # fmt: skip
    if name == "mujoco-analytic":
        return [*common, ("plant.kind", "mujoco"), ("sensors.features", "analytic"),
                ("sensors.image_velocity", analytic_velocity)]  # fmt: skip
    return [*common, ("plant.kind", "mujoco"), ("sensors.features", "rendered"),
            ("sensors.image_velocity", velocity if rendered else "frames")]  # fmt: skip


def check_plants(sc: Scenario) -> None:
    """Refuse a scenario the three plant rows cannot run.

    Raises
    ------
    ScenarioError
        The key at fault in the first row whose overrides do not validate, the row named
        (planar and spatial scenarios alike: both have the rigid and the MuJoCo plant).
    """
    for name in PLANTS:
        try:
            sc.with_overrides(plant_overrides(name, sc))
        except ScenarioError as exc:
            raise ScenarioError(exc.key, f"{exc.message} (in the {name} row)") from exc


def slip_minus_rigid(rows: list[dict[str, Any]]) -> list[float | None]:
    """Each row's ``slip_distance_m`` minus the rigid row's, m (None where either is missing)."""
    ref = next((r.get("slip_distance_m") for r in rows if r["name"] == "rigid"), None)
    return [
        None if ref is None or r.get("slip_distance_m") is None else r["slip_distance_m"] - ref
        for r in rows
    ]


def markdown_table(rows: list[dict[str, Any]], sc: Scenario) -> str:
    """compare.md of a plant comparison: one row per plant, the definitions above the table."""
    noise = "on" if sc.get("noise.enabled") else "off"
    head = (
        f"Scenario `{sc.name}` on three plants, noise {noise}, seed {sc.get('sim.seed')}, "
        f"{sc.get('sim.duration'):g} s, contact.friction = 0 on every row (B_t has no MuJoCo "
        "counterpart), MuJoCo's Coulomb mu = "
        f"{sc.get('plant.friction'):g}. From the true signals: image errors over the last half, "
        "force errors over t >= 1 s, lambda min over t >= 0.1 s; penetration: the deepest the "
        "tool point went below the true surface (over the run, and over t >= 0.1 s); slip: the "
        "distance the tool's contact point slid along the surface while lambda > 0 (and its "
        "difference from the rigid row's); "
        "stick: the fraction of those samples sliding slower than 1 mm/s; contact lost: the "
        "fraction of samples at t >= 0.1 s with lambda below monitors.contact_lambda_min (at or "
        "below it on MuJoCo); wall: the run's seconds.\n\n"
        "| plant | status | image RMS [px] | image max [px] | force RMS [N] | force max [N] "
        "| lambda min [N] | penetration max [m] | penetration, t >= 0.1 s [m] | slip [m] "
        "| slip - rigid [m] | stick | contact lost | wall [s] |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for r, dslip in zip(rows, slip_minus_rigid(rows), strict=True):
        status = r["status"] if not r.get("message") else f"{r['status']} ({r['message']})"
        status = status.replace("|", "\\|")
        lines.append(
            f"| {r['name']} | {status} | {_f(r['image_error_rms_px'], 4)} "
            f"| {_f(r['image_error_max_px'], 4)} | {_f(r['force_error_rms_N'], 4)} "
            f"| {_f(r['force_error_max_N'], 4)} | {_f(r['lambda_min_N'], 4)} "
            f"| {_f(r['penetration_max_m'], 2)} | {_f(r['penetration_late_max_m'], 2)} "
            f"| {_f(r['slip_distance_m'], 4)} "
            f"| {_f(dslip, 2)} | {_f(r['stick_fraction'], 2)} "
            f"| {_f(r['contact_lost_fraction'], 2)} | {_f(r['wall_time_s'], 2)} |"
        )
    return head + "\n".join(lines) + "\n"


def run_plants(
    sc: Scenario,
    out: Path,
    figures: bool = True,
    on_start: Any = None,
    claim: Any = None,
    progress: Any = None,
    plants: tuple[str, ...] = PLANTS,
) -> list[dict[str, Any]]:
    """Run the scenario on the plants (:data:`PLANTS`); write compare.json, .md, .csv, .png.

    :func:`visforce.compare.run_compare` with :func:`plant_overrides`, :func:`markdown_table`
    and :data:`PLANT_METRICS` (each run's outputs in ``out/<plant>/``; a failed run is a row;
    Ctrl-C ends the comparison and writes what is done), then ``compare.csv``
    (:data:`CSV_COLUMNS`, the format of :mod:`visforce.tables`).

    Parameters
    ----------
    sc : Scenario, planar or spatial (:func:`check_plants` refuses one a row cannot run)
    out : Path, the output folder
    figures : bool, write compare.png (the three runs' image error, force error, lambda, torque)
    on_start, claim, progress : as :func:`visforce.compare.run_compare`
    plants : tuple of str, which rows of :data:`PLANTS` to run, in that order (default all)

    Returns
    -------
    list of dict, one row per plant: ``name``, ``status``, ``message``, :data:`PLANT_METRICS`
    and ``slip_minus_rigid_m`` (None without a rigid row).

    Raises
    ------
    ScenarioError
        As :func:`check_plants`.
    ValueError
        When ``plants`` is empty or names a row not in :data:`PLANTS`.
    """
    unknown = [p for p in plants if p not in PLANTS]
    if unknown or not plants:
        raise ValueError(f"plants must be a non-empty subset of {', '.join(PLANTS)}; got "
                         f"{list(plants)!r}")  # fmt: skip
    check_plants(sc)
    claim = claim or (lambda *paths: None)
    rows = run_compare(sc, list(plants), out, figures=figures, on_start=on_start, claim=claim,
                       variants=plant_overrides, table=markdown_table, metrics=PLANT_METRICS,
                       progress=progress)  # fmt: skip
    for r, d in zip(rows, slip_minus_rigid(rows), strict=True):
        r["slip_minus_rigid_m"] = d
    claim("compare.csv")
    atomic_write_text(out / "compare.csv", csv_text(rows, CSV_COLUMNS))
    return rows


def cmd_compare_plants(args: argparse.Namespace) -> int:
    """``visforce compare SCENARIO --plants`` (exit codes as ``compare``)."""
    if args.controllers:
        print("visforce: error: --plants runs the scenario's own controller on three plants; "
              "choose it with --set controller.kind=... instead of --controllers",
              file=sys.stderr)  # fmt: skip
        return EXIT_BAD_INPUT
    try:
        scenario = load_scenario(args.scenario, cs.scenario_overrides(args))
        check_plants(scenario)
    except ScenarioError as exc:
        print(f"visforce: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    with open_out(args, "compare", f"plants-{scenario.name}") as od:

        def progress(name: str) -> cs.Progress:
            return cs.Progress(f"{scenario.name} {name}", enabled=not args.quiet)

        rows = run_plants(scenario, od.path, figures=not args.no_figures,
                          on_start=cs.start_printer(args.quiet), claim=od.claim,
                          progress=progress)  # fmt: skip
        return cs.finish_compare(rows, od.path, od, args.quiet, "plants")
