"""Figures for a simulation log of the adaptive vision/force controller.

The figures follow Cheah, Hou, Zhao & Slotine (2010): Fig. 4 (image position and velocity
errors), Fig. 5 (contact force error) and Fig. 6 (joint torques), plus the image-plane path,
the parameter estimates, the rotation-matrix angle and the Lyapunov function; and the figures
of ``visforce compare`` and ``visforce sweep``.

A *log* is any mapping (``dict`` or :class:`numpy.lib.npyio.NpzFile`) of named numpy arrays
with one row per control sample. Every key is optional: a missing or unreadable key skips the
curve that needs it instead of raising. NaN samples are drawn as gaps.

All figures are built on :class:`matplotlib.figure.Figure` directly (Agg rendering on save),
never through :mod:`matplotlib.pyplot`, so no global state is touched and the functions are
safe to call from worker threads. PNGs carry no "Software" metadata, so the same log and
scenario give the same bytes (``visforce plot`` redraws ``visforce run``'s figures exactly).

Modules: ``timeseries`` (Figs. 4-6, rotation, Lyapunov), ``estimates``, ``image_plane``, ``joints``,
``compare``, ``sweep``; ``_common`` holds the shared helpers.
"""

from __future__ import annotations

import os
import pathlib
from collections.abc import Callable, Mapping
from typing import Any

from matplotlib.figure import Figure

from visforce.analysis.plots._common import (
    FIGSIZE,
    PNG_METADATA,
    STARTUP_S,
    lookup,
    save_atomic,
    scenario_values,
)
from visforce.analysis.plots.compare import fig_compare, save_compare_figure
from visforce.analysis.plots.estimates import fig_estimates
from visforce.analysis.plots.image_plane import fig_image_plane
from visforce.analysis.plots.joints import fig_joints, joints_figure
from visforce.analysis.plots.sweep import save_sweep_figures
from visforce.analysis.plots.timeseries import (
    HAZARD_BOUND_DEG,
    NOISE_CAVEAT,
    fig_control_inputs,
    fig_force_error,
    fig_image_errors,
    fig_lyapunov,
    fig_rotation,
)

__all__ = [
    "FIGSIZE",
    "FIGURE_NAMES",
    "figure_names",
    "HAZARD_BOUND_DEG",
    "NOISE_CAVEAT",
    "PNG_METADATA",
    "STARTUP_S",
    "fig_compare",
    "fig_control_inputs",
    "fig_estimates",
    "fig_force_error",
    "fig_image_errors",
    "fig_image_plane",
    "fig_joints",
    "fig_lyapunov",
    "fig_rotation",
    "render_figures",
    "save_compare_figure",
    "save_figures",
    "save_sweep_figures",
]

#: The files :func:`save_figures` writes, in order (``lyapunov.png`` only where V is finite,
#: ``joints.png`` only for arms of more than two joints).
FIGURE_NAMES: tuple[str, ...] = (
    "fig4_image_errors.png",
    "fig5_force_error.png",
    "fig6_control_inputs.png",
    "image_plane.png",
    "estimates.png",
    "rotation.png",
    "lyapunov.png",
    "joints.png",
)


def figure_names(n_joints: int) -> tuple[str, ...]:
    """The files :func:`save_figures` writes for an arm of ``n_joints`` (``lyapunov.png`` when V
    is finite): ``joints.png`` only where n > 2."""
    return tuple(f for f in FIGURE_NAMES if n_joints > 2 or f != "joints.png")


def render_figures(log: Mapping[str, Any], scenario: Any = None) -> dict[str, Figure]:
    """Every figure of one run, by file name.

    Parameters
    ----------
    log : Mapping[str, numpy.ndarray]
        Simulation log (see the module docstring and the individual ``fig_*`` functions).
    scenario : visforce.scenario.Scenario or nested mapping, optional
        The run's resolved scenario. ``camera.image_size`` draws the image border of
        ``image_plane.png`` and ``noise.enabled`` the noise caveat of ``lyapunov.png``;
        without it, neither is drawn.

    Returns
    -------
    dict of file name -> matplotlib.figure.Figure, in the order of :data:`FIGURE_NAMES`
    (``lyapunov.png`` left out when V is missing or all NaN).
    """
    values = scenario_values(scenario)
    noise = lookup(values, "noise.enabled")
    makers: dict[str, Callable[[], Figure | None]] = {
        "fig4_image_errors.png": lambda: fig_image_errors(log),
        "fig5_force_error.png": lambda: fig_force_error(log),
        "fig6_control_inputs.png": lambda: fig_control_inputs(log),
        "image_plane.png": lambda: fig_image_plane(
            log, image_size=lookup(values, "camera.image_size")
        ),
        "estimates.png": lambda: fig_estimates(log),
        "rotation.png": lambda: fig_rotation(log),
        "lyapunov.png": lambda: fig_lyapunov(log, noise=None if noise is None else bool(noise)),
        "joints.png": lambda: joints_figure(log, scenario),
    }
    figures: dict[str, Figure] = {}
    for name in FIGURE_NAMES:
        fig = makers[name]()
        if fig is not None:
            figures[name] = fig
    return figures


def save_figures(
    log: Mapping[str, Any],
    out_dir: str | os.PathLike[str],
    prefix: str = "",
    dpi: int = 120,
    *,
    scenario: Any = None,
) -> list[pathlib.Path]:
    """Render every figure of a log and write them as PNG files.

    Parameters
    ----------
    log : Mapping[str, numpy.ndarray]
        Simulation log (see the module docstring and the individual ``fig_*`` functions).
    out_dir : str or os.PathLike
        Output directory; created (with parents) if needed.
    prefix : str, optional
        String prepended to each file name.
    dpi : int, optional
        Resolution (dots per inch) of the PNGs.
    scenario : visforce.scenario.Scenario or nested mapping, optional
        The run's resolved scenario (see :func:`render_figures`).

    Returns
    -------
    list of pathlib.Path
        Paths written, in the order of :data:`FIGURE_NAMES`: ``fig4_image_errors.png``,
        ``fig5_force_error.png``, ``fig6_control_inputs.png``, ``image_plane.png``,
        ``estimates.png``, ``rotation.png`` and, when ``V`` is available, ``lyapunov.png``.
        Each file is written atomically, with deterministic PNG metadata.
    """
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[pathlib.Path] = []
    for name, fig in render_figures(log, scenario).items():
        path = out / f"{prefix}{name}"
        save_atomic(fig, path, dpi)
        written.append(path)
    return written
