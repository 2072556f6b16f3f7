"""Convergence and contact-validity figures of one signal (pure functions of sampled arrays).

These are the building blocks of :func:`visforce.analysis.metrics.summarize`; they take plain
arrays so that they can be checked against hand-made signals. Every function is safe on a
diverged run: non-finite or huge samples never raise, overflow or warn (a non-finite error is
treated as outside any band, a non-finite force as not negative).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def finite_or_none(v: float) -> float | None:
    """``v`` as a float, or None when it is NaN or infinite (JSON has neither)."""
    v = float(v)
    return v if math.isfinite(v) else None


def safe_rms(a: Array) -> float:
    """Root mean square that cannot overflow: ``m sqrt(mean((a / m)^2))`` with ``m = max |a|``.

    NaN for an empty array or when any sample is not finite (the summary then reports None).
    """
    a = np.asarray(a, dtype=float)
    if a.size == 0 or not np.all(np.isfinite(a)):
        return float("nan")
    m = float(np.max(np.abs(a)))
    if m == 0.0:
        return 0.0
    with np.errstate(all="ignore"):
        return float(m * np.sqrt(np.mean((a / m) ** 2)))


def settling(t: Array, e: Array, band: float) -> dict[str, float | None]:
    """Settling figures of a non-negative error signal ``e(t)`` against the band ``e <= band``.

    Parameters
    ----------
    t : (N,) s, increasing sample times
    e : (N,) error magnitudes (e.g. px or N); NaN or inf counts as outside the band
    band : float > 0, same unit as ``e``

    Returns
    -------
    dict with
        ``settling_time`` (s): the first sample time after which ``e`` stays within the band up
        to the last sample, as python-control's ``step_info`` (``t[k + 1]`` for the last sample
        ``k`` outside the band); ``t[0]`` (0 for a run from 0) if ``e`` is always inside; None if
        the last sample is outside (it never settles) or there are no samples.
        ``overshoot``: the largest ``e`` after (and including) the first sample inside the band,
        i.e. how far the error leaves the band again once it has reached it (``<= band`` when it
        never leaves; None if it never enters or if that maximum is not finite).
        ``within_band_fraction``: the fraction of samples with ``e <= band`` (None if no samples).
        ``final``: ``e`` at the last sample (None if none or not finite).
    """
    t = np.asarray(t, dtype=float)
    e = np.asarray(e, dtype=float)
    n = e.size
    if n == 0:
        return {"settling_time": None, "overshoot": None, "within_band_fraction": None,
                "final": None}  # fmt: skip
    with np.errstate(invalid="ignore"):
        inside = np.isfinite(e) & (e <= band)
    outside = np.flatnonzero(~inside)
    if outside.size == 0:
        settle: float | None = float(t[0])
    elif outside[-1] == n - 1:
        settle = None
    else:
        settle = float(t[outside[-1] + 1])
    entered = np.flatnonzero(inside)
    overshoot = None
    if entered.size:
        tail = e[entered[0] :]
        overshoot = finite_or_none(np.max(tail)) if np.all(np.isfinite(tail)) else None
    return {
        "settling_time": settle,
        "overshoot": overshoot,
        "within_band_fraction": float(np.count_nonzero(inside)) / n,
        "final": finite_or_none(e[-1]),
    }


def negative_stretches(lam: Array, dt: float) -> dict[str, float | None]:
    """How much of a run the surface pulls: samples with the true ``lambda < 0``.

    Parameters
    ----------
    lam : (N,) N, the true contact force (NaN counts as not negative)
    dt : float, s, the sample period

    Returns
    -------
    dict with ``fraction`` (of all samples, None if there are none), ``longest`` (s, the longest
    unbroken run of negative samples times dt; 0 when there is none) and ``stretches`` (how many
    unbroken runs).
    """
    lam = np.asarray(lam, dtype=float)
    if lam.size == 0:
        return {"fraction": None, "longest": 0.0, "stretches": 0}
    with np.errstate(invalid="ignore"):
        neg = lam < 0.0
    if not neg.any():
        return {"fraction": 0.0, "longest": 0.0, "stretches": 0}
    padded = np.concatenate([[False], neg, [False]]).astype(np.int8)
    edges = np.diff(padded)
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1)
    lengths = ends - starts
    return {
        "fraction": float(np.count_nonzero(neg)) / lam.size,
        "longest": float(np.max(lengths)) * dt,
        "stretches": int(lengths.size),
    }


def cumulative_trip(mask: Array, need: int) -> int | None:
    """The first index at which ``mask`` has been true on ``need`` samples in total, or None."""
    c = np.cumsum(np.asarray(mask, dtype=np.int64))
    idx = np.flatnonzero(c >= need)
    return int(idx[0]) if idx.size else None


def consecutive_trip(mask: Array, need: int) -> int | None:
    """The first index at which ``mask`` has been true on ``need`` consecutive samples, or None."""
    mask = np.asarray(mask, dtype=bool)
    if need <= 1:
        idx = np.flatnonzero(mask)
        return int(idx[0]) if idx.size else None
    # run length ending at each sample: k - (index of the last False at or before k)
    k = np.arange(mask.size)
    last_false = np.maximum.accumulate(np.where(mask, -1, k))
    idx = np.flatnonzero(k - last_false >= need)
    return int(idx[0]) if idx.size else None
