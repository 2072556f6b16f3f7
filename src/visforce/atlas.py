"""``visforce atlas``: the robustness atlas, a sweep over a documented set of uncertainties.

The atlas asks where the paper's law still converges when what the controller is given is wrong
or tuned differently. It is one :func:`visforce.sweep.run_sweep` over the scenario's own values,
each varied key drawn afresh per run as a *factor* of its nominal value (the scenario's):

Initial estimates: factor uniform in [0.7, 1.3] (:data:`ESTIMATE_FACTORS`, +-30 %)
    ``estimates.link_lengths`` (the arm's l_hat; the whole vector by one factor: theta_f(0) and
    theta_ki(0)), ``estimates.focal_length`` and ``estimates.depth`` (the camera's f_hat /
    (z_hat - f_hat) in theta_ki(0)), ``estimates.pixel_scale`` (beta_hat, both axes by one
    factor, in theta_ki(0)), and the believed surface: ``estimates.gamma_s`` for a plane,
    ``estimates.a`` and ``estimates.b`` for a sine (d_hat). These are the estimates the law's
    initial parameter vectors and its fixed normal d_hat are built from.
Gains: factor log-uniform in [1/sqrt(10), sqrt(10)] (:data:`GAIN_FACTORS`, a decade around
    the nominal) ``gains.alpha``, ``gains.beta``, ``gains.gamma``, ``gains.K`` and the adaptation
    gains ``gains.L_ki``, ``gains.L_d``, ``gains.L_f``, ``gains.L_md`` (a matrix gain is scaled
    as a whole). Gains are set by the user to orders of magnitude, hence the log scale.
Noise
    Every run has its own noise seed (the sweep's ``SeedSequence``), so each map also averages
    over noise realisations.

Left out, and why (``atlas.json`` names the ones left out for the scenario at hand):
``estimates.c`` (the plane offset: a plane's normal d_hat does not depend on it, so the law
never reads it), ``estimates.tilt_deg``, ``axis_point``, ``principal_point`` (read only by
``image_model = "camera"`` and the baselines; zero nominals), ``estimates.dynamics`` (theta_d(0)
= 0 is already the least informed start), the model choices (structure, not uncertainty),
``gains.L_ki`` where ``image_model = "camera"`` (no parameters to adapt), every ``gains.L_*``
where ``controller.adapt = false``, and any key whose nominal value is zero (a factor of zero
has no spread). The truth (``robot.*``, ``camera.*``, ``surface.*``) is never varied: the atlas
maps the controller's errors about a fixed plant. Only the paper's law
(``controller.kind = "cheah2010"``) has an atlas; a baseline scenario is refused.

Outcome of a run, in order of merit (:func:`outcome`): settled (the image error stays within
``analysis.image_band_px`` from ``image_settling_time_s`` to the end; sooner is better),
completed but never settled (a smaller image error RMS is better), stopped (any status but
``completed``: diverged, surface pulls, refused...; later is better). A run *fails* when it does
not settle (either of the last two); it *stopped* when its status is not ``completed``. The
influence of a key (:func:`sensitivity`) is the share of the outcome's rank variance explained
by which fifth of its factor range the key was drawn in (the correlation ratio eta^2 of the
ranks; about 4/N for a key that does not matter), so a key that fails the law at both ends
counts as much as one that fails it at one end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from visforce.scenario import Scenario, ScenarioError
from visforce.sweepplan import Vary

#: uniform factor range of the initial estimates (+-30 %)
ESTIMATE_FACTORS = (0.7, 1.3)
#: log-uniform factor range of the gains (one decade, centred on the nominal)
GAIN_FACTORS = (1.0 / math.sqrt(10.0), math.sqrt(10.0))
#: runs of ``visforce atlas`` without ``--runs`` (see :mod:`visforce.atlascmd` for the sizing)
DEFAULT_RUNS = 1000
#: the summary key of a run's settling time (s)
SETTLING_KEY = "image_settling_time_s"
#: equal-count bins of a key's factor used by :func:`sensitivity`
SENSITIVITY_BINS = 5
#: how many of the most influential keys give the default pairs (all their pairs: 3)
TOP_KEYS = 3

#: (key, why) of each estimate the atlas may vary; a plane's or a sine's surface keys by kind
ESTIMATES: tuple[tuple[str, str], ...] = (
    ("estimates.link_lengths", "l_hat: theta_f(0) and theta_ki(0)"),
    ("estimates.focal_length", "f_hat: the image scale f/(z - f) in theta_ki(0)"),
    ("estimates.depth", "z_hat: the image scale f/(z - f) in theta_ki(0)"),
    ("estimates.pixel_scale", "beta_hat (both axes): theta_ki(0)"),
)
SURFACE_ESTIMATES: dict[str, tuple[tuple[str, str], ...]] = {
    "plane": (("estimates.gamma_s", "the believed plane's slope: d_hat"),),
    "sine": (
        ("estimates.a", "the believed sine surface's a: d_hat"),
        ("estimates.b", "the believed sine surface's b: d_hat"),
    ),
}
GAINS: tuple[tuple[str, str], ...] = (
    ("gains.alpha", "image-error gain of the reference rate (19)"),
    ("gains.beta", "force-integral gain of the reference rate (19)"),
    ("gains.gamma", "force-integral gain of the torque (31)"),
    ("gains.K", "image gain K of the torque"),
    ("gains.L_ki", "adaptation gain of theta_ki (J_hat)"),
    ("gains.L_d", "adaptation gain of theta_d (dynamics)"),
    ("gains.L_f", "adaptation gain of theta_f (kinematics)"),
    ("gains.L_md", "adaptation gain of theta_md (normal error)"),
)


def scale(nominal: Any, factor: float) -> Any:
    """``factor`` times a scalar, vector or matrix value (lists stay lists of floats)."""
    if isinstance(nominal, list | tuple):
        return (np.asarray(nominal, dtype=float) * factor).tolist()
    return float(nominal) * factor


def _first(value: Any) -> float:
    """The first nonzero entry of a scalar, vector or matrix value (NaN when none)."""
    flat = np.asarray(value, dtype=float).ravel()
    nz = flat[flat != 0]
    return float(nz[0]) if nz.size else float("nan")


@dataclass(frozen=True)
class Scaled(Vary):
    """A varied key drawn as ``factor * nominal``: ``kind`` ``"uniform"`` or ``"loguniform"``
    factor, ``args = (low, high, nominal)`` (factors, then the nominal value)."""

    def draw(self, rng: np.random.Generator) -> Any:
        """One value: the nominal times a factor drawn in [low, high]."""
        lo, hi, nominal = self.args
        if self.kind == "loguniform":
            f = float(np.exp(rng.uniform(math.log(lo), math.log(hi))))
        else:
            f = float(rng.uniform(lo, hi))
        return scale(nominal, f)

    @property
    def nominal(self) -> Any:
        """The scenario's value of the key."""
        return self.args[2]

    def factor(self, value: Any) -> float:
        """The factor of a drawn value (value / nominal, from the first nonzero entry)."""
        try:
            return _first(value) / _first(self.nominal)
        except (TypeError, ValueError):
            return float("nan")


def uncertainty_set(scenario: Scenario) -> tuple[list[Scaled], dict[str, str], dict[str, str]]:
    """The default varied keys of the scenario's atlas.

    Returns
    -------
    varies : list of Scaled
        In the order of the module docstring (estimates, then gains).
    why : dict
        Key -> what it sets in the law.
    left_out : dict
        Key -> why a key of the default set is not varied for this scenario.

    Raises
    ------
    ScenarioError
        When the scenario's controller is not the paper's law.
    """
    kind = scenario.get("controller.kind")
    if kind != "cheah2010":
        raise ScenarioError(
            "controller.kind",
            f"the atlas maps the paper's law: needs 'cheah2010', got {kind!r}",
        )
    est_kind = scenario.get("estimates.surface_kind")
    estimates = ESTIMATES + SURFACE_ESTIMATES.get(est_kind, ())
    other = [k for s, keys in SURFACE_ESTIMATES.items() if s != est_kind for k, _ in keys]
    left_out = {k: f"estimates.surface_kind is {est_kind!r}" for k in other}
    varies: list[Scaled] = []
    why: dict[str, str] = {}
    for group, law, (lo, hi) in (
        (estimates, "uniform", ESTIMATE_FACTORS),
        (GAINS, "loguniform", GAIN_FACTORS),
    ):
        for key, what in group:
            value = scenario.get(key)
            if key == "gains.L_ki" and scenario.get("estimates.image_model") == "camera":
                left_out[key] = "estimates.image_model is 'camera': J_hat has no parameters"
            elif key.startswith("gains.L_") and not scenario.get("controller.adapt"):
                left_out[key] = "controller.adapt is false: the estimates are frozen"
            elif not np.isfinite(_first(value)):
                left_out[key] = "its nominal value is zero: a factor has no spread"
            else:
                varies.append(Scaled(key, law, (lo, hi, value)))
                why[key] = what
    return varies, why, left_out


def parse_pairs(text: str, keys: list[str]) -> list[tuple[str, str]]:
    """``KEY1:KEY2,KEY3:KEY4`` -> pairs of varied keys.

    Raises
    ------
    ScenarioError
        Naming the unknown key (and the allowed ones), a malformed pair or a key paired with
        itself.
    """
    allowed = "the atlas varies: " + ", ".join(keys)
    pairs: list[tuple[str, str]] = []
    for item in text.split(","):
        parts = [p.strip() for p in item.split(":")]
        if len(parts) != 2 or not all(parts):
            raise ScenarioError("--pairs", f"each pair must read KEY1:KEY2, got {item.strip()!r}")
        for p in parts:
            if p not in keys:
                raise ScenarioError(p, f"is not a varied key of this atlas ({allowed})")
        if parts[0] == parts[1]:
            raise ScenarioError(parts[0], "is paired with itself: give two different keys")
        pairs.append((parts[0], parts[1]))
    return pairs


def outcome(row: dict[str, Any], duration: float) -> float:
    """A run's place on one ordered scale of merit (smaller is better), for ranking only.

    Settled runs: their settling time, in [0, duration]. Completed runs that never settled:
    ``duration + 1 + e / (1 + e)`` with ``e`` the image error RMS (px) of the last half, in
    (duration + 1, duration + 2). Stopped runs (or without a figure): ``duration + 2 + (1 -
    t_end / duration)``, so a run that stopped sooner ranks worse.
    """
    if row.get("status") == "completed":
        t = row.get(SETTLING_KEY)
        if isinstance(t, int | float):
            return float(t)
        e = row.get("image_error_rms_px")
        if isinstance(e, int | float) and math.isfinite(e):
            return duration + 1.0 + e / (1.0 + e)
    t_end = row.get("t_end")
    frac = t_end / duration if isinstance(t_end, int | float) and duration > 0 else 0.0
    return duration + 2.0 + (1.0 - min(max(frac, 0.0), 1.0))


def failed(row: dict[str, Any]) -> bool:
    """The run did not settle (it stopped, or completed outside the band at the end)."""
    return row.get("status") != "completed" or not isinstance(row.get(SETTLING_KEY), int | float)


def factors(rows: list[dict[str, Any]], varies: list[Scaled]) -> dict[str, np.ndarray]:
    """Key -> each row's factor of its nominal value, shape (len(rows),)."""
    return {v.key: np.array([v.factor(r.get(v.key)) for r in rows]) for v in varies}


def _ranks(x: np.ndarray) -> np.ndarray:
    """Average ranks (ties share their mean rank), 0-based."""
    order = np.argsort(x, kind="stable")
    r = np.empty(len(x))
    r[order] = np.arange(len(x), dtype=float)
    for val in np.unique(x):
        tie = x == val
        if tie.sum() > 1:
            r[tie] = r[tie].mean()
    return r


def _quantile_bins(f: np.ndarray, bins: int) -> np.ndarray:
    """Bin index (0..bins-1) of each factor, equal-count bins by rank."""
    return np.minimum((_ranks(f) * bins / max(len(f), 1)).astype(int), bins - 1)


def sensitivity(
    rows: list[dict[str, Any]], varies: list[Scaled], duration: float
) -> dict[str, dict[str, float | None]]:
    """Per varied key: its influence on the outcome (see the module docstring).

    Returns
    -------
    dict
        Key -> ``influence`` (eta^2 of the outcome ranks over :data:`SENSITIVITY_BINS`
        equal-count factor bins, 0..1), ``rank_correlation`` (Spearman's rho of factor and
        outcome: > 0 when a larger factor settles later or fails more), ``failure_low`` and
        ``failure_high`` (failure fraction in the lowest and highest bin) and
        ``failure_spread`` (max - min failure fraction over the bins); None with < 2 bins' rows.
    """
    n = len(rows)
    out: dict[str, dict[str, float | None]] = {}
    y = np.array([outcome(r, duration) for r in rows])
    fail = np.array([failed(r) for r in rows], dtype=float)
    ry = _ranks(y) if n else y
    for key, f in factors(rows, varies).items():
        ok = np.isfinite(f)
        if ok.sum() < 2 * SENSITIVITY_BINS:
            out[key] = dict.fromkeys(
                ("influence", "rank_correlation", "failure_low", "failure_high", "failure_spread")
            )
            continue
        fk, yk, fl = f[ok], ry[ok], fail[ok]
        b = _quantile_bins(fk, SENSITIVITY_BINS)
        total = float(np.sum((yk - yk.mean()) ** 2))
        between = sum(
            float((b == i).sum()) * (yk[b == i].mean() - yk.mean()) ** 2
            for i in range(SENSITIVITY_BINS)
        )
        rf = _ranks(fk) - _ranks(fk).mean()
        ryk = _ranks(yk) - _ranks(yk).mean()
        denom = float(np.sqrt(np.sum(rf**2) * np.sum(ryk**2)))
        per_bin = [float(fl[b == i].mean()) for i in range(SENSITIVITY_BINS)]
        out[key] = {
            "influence": between / total if total > 0 else 0.0,
            "rank_correlation": float(np.sum(rf * ryk)) / denom if denom > 0 else 0.0,
            "failure_low": per_bin[0],
            "failure_high": per_bin[-1],
            "failure_spread": max(per_bin) - min(per_bin),
        }
    return out


def default_pairs(sens: dict[str, dict[str, float | None]]) -> list[tuple[str, str]]:
    """The pairs among the :data:`TOP_KEYS` most influential keys (most influential first)."""
    ranked = sorted(sens, key=lambda k: -(sens[k]["influence"] or 0.0))[:TOP_KEYS]
    return [(a, b) for i, a in enumerate(ranked) for b in ranked[i + 1 :]]


def describe(varies: list[Scaled], why: dict[str, str]) -> list[dict[str, Any]]:
    """The uncertainty set as JSON-ready entries (key, law, factor range, nominal, role)."""
    return [
        {
            "key": v.key,
            "law": v.kind,
            "factor_low": v.args[0],
            "factor_high": v.args[1],
            "nominal": v.nominal,
            "sets": why.get(v.key, ""),
        }
        for v in varies
    ]
