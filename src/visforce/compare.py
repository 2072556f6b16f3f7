"""``visforce compare``: the paper's law beside baselines and ablations on one scenario.

Every controller runs the same scenario, noise seed and duration. The variants are scenario
overrides, so each run's resolved ``scenario.toml`` records exactly what that controller was given
- including the truth handed to the best-case and model-based baselines as their estimates:

- ``cheah2010``: the scenario as it is (the paper's adaptive law);
- ``exact``: the same law, every estimate set to the truth, adaptation off (the best case);
- ``fixed``: the same law, adaptation off, the initial estimates (what adaptation buys);
- ``no-rotation``: the same law with R = I (what eq. 36 buys);
- ``arimoto``: the joint-space projection method of eq. (11), exact models;
- ``naive-image``: the image-space sliding vector of eq. (12), the initial estimates;
- ``hybrid-known``: computed-torque hybrid vision/force control with exact models.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from visforce.analysis.metrics import TABLE_METRICS
from visforce.cli_support import interrupted
from visforce.runlog import RunLog, atomic_write_text
from visforce.scenario import Scenario

CONTROLLERS = (
    "cheah2010",
    "exact",
    "fixed",
    "no-rotation",
    "arimoto",
    "naive-image",
    "hybrid-known",
)

#: The controllers ``visforce compare`` runs on a spatial (URDF-arm) scenario
SPATIAL_CONTROLLERS = ("cheah2010", "exact", "fixed", "no-rotation", "hybrid-known")

ROW_METRICS = TABLE_METRICS


def _spatial(sc: Scenario) -> bool:
    return "urdf" in sc.values.get("robot", {})


def spatial_truth_as_estimates(sc: Scenario) -> list[tuple[str, Any]]:
    """Overrides that set every ``estimates.*`` of a spatial scenario to the truth it
    simulates (tool and markers, cameras, surface, friction, dynamics)."""
    v = sc.values
    r, cam, surf = v["robot"], v["camera"], v["surface"]
    return [
        ("estimates.tool_offset", r["tool_offset"]),
        ("estimates.marker_offsets", v["markers"]["offsets"]),
        ("estimates.camera_fx", cam["fx"]),
        ("estimates.camera_fy", cam["fy"]),
        ("estimates.camera_cx", cam["cx"]),
        ("estimates.camera_cy", cam["cy"]),
        ("estimates.camera_positions", cam["positions"]),
        ("estimates.camera_look_at", cam["look_at"]),
        ("estimates.camera_roll_deg", 0.0),
        ("estimates.surface_kind", surf["kind"]),
        ("estimates.normal", surf["normal"]),
        ("estimates.surface_point", surf["point"]),
        ("estimates.surface_centre", surf["centre"]),
        ("estimates.surface_radius", surf["radius"]),
        ("estimates.surface_axis", surf["axis"]),
        ("estimates.joint_friction", r["joint_friction"]),
        ("estimates.contact_friction", v["contact"]["friction"]),
        ("estimates.dynamics", "true"),
    ]


#: The ablations of the law, the same overrides for either kind of arm
ABLATIONS: dict[str, list[tuple[str, Any]]] = {
    "cheah2010": [],
    "fixed": [("controller.adapt", False)],
    "no-rotation": [("controller.rotation", "identity")],
}


def _spatial_overrides(name: str, sc: Scenario) -> list[tuple[str, Any]]:
    if name in ABLATIONS:
        return list(ABLATIONS[name])
    if name == "exact":
        return [*spatial_truth_as_estimates(sc), ("controller.adapt", False)]
    if name == "hybrid-known":
        return [*spatial_truth_as_estimates(sc), ("controller.kind", "hybrid-known")]
    raise ValueError(
        f"controller {name!r} is not available for spatial arms; known: "
        f"{', '.join(SPATIAL_CONTROLLERS)}"
    )


def truth_as_estimates(sc: Scenario) -> list[tuple[str, Any]]:
    """Overrides that set every ``estimates.*`` of a scenario to the truth it simulates."""
    v = sc.values
    cam, surf = v["camera"], v["surface"]
    out: list[tuple[str, Any]] = [
        ("estimates.link_lengths", v["robot"]["link_lengths"]),
        ("estimates.focal_length", cam["focal_length"]),
        ("estimates.depth", cam["depth"]),
        ("estimates.pixel_scale", cam["pixel_scale"]),
        ("estimates.tilt_deg", cam["tilt_deg"]),
        ("estimates.axis_point", cam["axis_point"]),
        ("estimates.principal_point", cam["principal_point"]),
        ("estimates.surface_kind", surf["kind"]),
        ("estimates.gamma_s", surf["gamma_s"]),
        ("estimates.c", surf["c"]),
        ("estimates.a", surf["a"]),
        ("estimates.b", surf["b"]),
        ("estimates.dynamics", "true"),
    ]
    return out


def _scalar_gain(value: Any) -> float:
    """A gain as a scalar (its first diagonal entry when it is a matrix)."""
    return float(value[0][0]) if isinstance(value, list) else float(value)


def variant_overrides(name: str, sc: Scenario) -> list[tuple[str, Any]]:
    """The scenario overrides that make controller ``name`` out of a scenario."""
    if _spatial(sc):
        return _spatial_overrides(name, sc)
    if name in ABLATIONS:
        return list(ABLATIONS[name])
    if name == "naive-image":
        return [("controller.kind", "naive-image")]
    if name in ("arimoto", "hybrid-known"):
        return [*truth_as_estimates(sc), ("controller.kind", name)]
    if name == "exact":
        tilted = sc.get("camera.tilt_deg") != 0.0
        return [
            *truth_as_estimates(sc),
            ("controller.adapt", False),
            ("estimates.image_model", "camera" if tilted else "structural"),
            ("estimates.normal_model", "structural"),
            # the adaptation gains are unused (adapt = false); scalars fit any model size
            ("gains.L_ki", _scalar_gain(sc.get("gains.L_ki"))),
            ("gains.L_md", _scalar_gain(sc.get("gains.L_md"))),
        ]
    raise ValueError(f"unknown controller {name!r}; known: {', '.join(CONTROLLERS)}")


def _failed_row(
    name: str, status: str, message: str = "", metrics: tuple[str, ...] = ROW_METRICS
) -> dict[str, Any]:
    return {"name": name, "status": status, "message": message, **{k: None for k in metrics}}


def _run_one(
    run: Callable,
    sc: Scenario,
    name: str,
    out: Path,
    claim: Callable,
    variants: Callable[[str, Scenario], list[tuple[str, Any]]] = variant_overrides,
    metrics: tuple[str, ...] = ROW_METRICS,
    progress: Callable[[str], Any] | None = None,
) -> dict[str, Any]:
    """One variant's run and outputs; its row (with the log under ``_log``)."""
    try:
        variant = sc.with_overrides(variants(name, sc))
        t0 = time.perf_counter()
        if progress is None:
            log, summary = run(variant)
        else:
            log, summary = run(variant, progress=progress(name))
        summary["wall_time_s"] = time.perf_counter() - t0
    except KeyboardInterrupt:
        raise
    except Exception as exc:  # a failed controller is a row, not the end of the comparison
        return _failed_row(name, f"error: {type(exc).__name__}: {exc}", metrics=metrics)
    d = out / name
    claim(f"{name}/log.npz", f"{name}/scenario.toml", f"{name}/summary.json")
    log.save(d / "log.npz")  # data first, the summary last
    atomic_write_text(d / "scenario.toml", variant.to_toml())
    atomic_write_text(d / "summary.json", json.dumps(summary, indent=2) + "\n")
    row: dict[str, Any] = {"name": name, "status": summary["status"], "message": summary["message"]}
    row.update({k: summary.get(k) for k in metrics})
    row["_log"] = log
    return row


def run_compare(
    sc: Scenario,
    names: list[str],
    out: Path,
    figures: bool = True,
    on_start: Callable[[str, int, int], None] | None = None,
    claim: Callable[..., None] | None = None,
    variants: Callable[[str, Scenario], list[tuple[str, Any]]] = variant_overrides,
    table: Callable[[list[dict[str, Any]], Scenario], str] | None = None,
    metrics: tuple[str, ...] = ROW_METRICS,
    progress: Callable[[str], Any] | None = None,
) -> list[dict[str, Any]]:
    """Run each controller on the scenario; write compare.json, compare.md, figures.

    Each run's own ``summary.json``, ``scenario.toml`` and ``log.npz`` go to ``out/<name>/``. A
    controller that fails (its run stops early, or raises) gets its status in its row; the
    others still run. An interrupt (``KeyboardInterrupt``, or a run that comes back
    ``interrupted``) stops the whole comparison: the finished controllers are written, the
    interrupted one keeps its partial outputs and status ``interrupted``, the rest get status
    ``not run``; compare.json and compare.md are written all the same (after the data).

    Parameters
    ----------
    claim : callable(*relative paths), optional
        Called before each file is written (``OutDir.claim``: the folder's manifest).
    variants : callable(name, scenario) -> overrides, optional
        What makes each name's run of the scenario (default :func:`variant_overrides`, the
        controllers; :mod:`visforce.plantcompare` passes the plants').
    table : callable(rows, scenario) -> str, optional
        compare.md's text (default :func:`markdown_table`).
    metrics : tuple of str
        The summary keys each row carries (default :data:`ROW_METRICS`; ``wall_time_s``, the
        run's seconds, is in every run's ``summary.json``).
    progress : callable(name) -> callable(t, duration), optional
        The simulation's progress callback for each run (none by default).

    Returns
    -------
    list of dict, one row per controller: ``name``, ``status``, ``message`` and the summary
    metrics of that run (``metrics``, None where the summary lacks one).
    """
    if _spatial(sc):
        from visforce.spatial.run import run_spatial as run  # noqa: PLC0415
    else:
        from visforce.experiment import run  # noqa: PLC0415

    claim = claim or (lambda *paths: None)
    rows: list[dict[str, Any]] = []
    logs: dict[str, RunLog] = {}
    stop = False
    try:
        for i, name in enumerate(names):
            if on_start is not None:
                on_start(name, i, len(names))
            row = _run_one(run, sc, name, out, claim, variants, metrics, progress)
            rows.append(row)
            if row["status"] == "interrupted" or interrupted():  # a Ctrl-C ends the comparison
                stop = True
                break
            if "_log" in row:
                logs[name] = row["_log"]
    except KeyboardInterrupt:
        stop = True
        if len(rows) < len(names):
            rows.append(
                _failed_row(names[len(rows)], "interrupted", "interrupted (Ctrl-C)", metrics)
            )
    for row in rows:
        row.pop("_log", None)
    rows += [
        _failed_row(n, "not run", "the comparison was interrupted", metrics)
        for n in names[len(rows) :]
    ]
    claim("compare.json", "compare.md")
    atomic_write_text(out / "compare.json", json.dumps(rows, indent=2) + "\n")
    atomic_write_text(out / "compare.md", (table or markdown_table)(rows, sc))
    if figures and logs and not stop:  # spatial logs too: the tip is x[:, :2]
        from visforce.analysis.plots import save_compare_figure  # noqa: PLC0415

        claim("compare.png")
        save_compare_figure({k: v.data for k, v in logs.items()}, out / "compare.png")
    return rows


def fmt_cell(v: Any, digits: int = 3) -> str:
    """A table cell: ``v`` to ``digits`` significant digits, ``-`` for None, else ``str(v)``."""
    if v is None:
        return "-"
    try:
        return f"{v:.{digits}g}"
    except (TypeError, ValueError):
        return str(v)


def markdown_table(rows: list[dict[str, Any]], sc: Scenario) -> str:
    """compare.md: one row per controller."""
    noise = "on" if sc.get("noise.enabled") else "off"
    head = (
        f"Scenario `{sc.name}`, noise {noise}, seed {sc.get('sim.seed')}, "
        f"{sc.get('sim.duration'):g} s. Image errors over the last half, force errors over "
        "t >= 1 s, all from the true signals.\n\n"
        "| controller | status | image RMS [px] | image max [px] | image settling time [s] "
        "| force RMS [N] | force max [N] | lambda min [N] | peak torque [N m] |\n"
        "|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for r in rows:
        status = r["status"] if not r.get("message") else f"{r['status']} ({r['message']})"
        status = status.replace("|", "\\|")  # a message may hold |tau|: keep the table whole
        lines.append(
            f"| {r['name']} | {status} | {fmt_cell(r['image_error_rms_px'])} "
            f"| {fmt_cell(r['image_error_max_px'])} | {fmt_cell(r.get('image_settling_time_s'))} "
            f"| {fmt_cell(r['force_error_rms_N'])} | {fmt_cell(r['force_error_max_N'])} "
            f"| {fmt_cell(r.get('lambda_min_N'))} | {fmt_cell(r['torque_max_Nm'])} |"
        )
    return head + "\n".join(lines) + "\n"
