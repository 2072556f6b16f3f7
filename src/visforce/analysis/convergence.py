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

from visforce.core.jit import jit, jit_inline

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
    n_in = int(np.count_nonzero(inside))
    # the first sample inside and the last outside by argmax (no index arrays)
    if n_in == n:
        settle: float | None = float(t[0])
    elif not inside[-1]:
        settle = None
    else:
        last_out = n - 1 - int(np.argmin(inside[::-1]))
        settle = float(t[last_out + 1])
    overshoot = None
    if n_in:
        tail = e[int(np.argmax(inside)) :]
        overshoot = finite_or_none(np.max(tail)) if np.all(np.isfinite(tail)) else None
    return {
        "settling_time": settle,
        "overshoot": overshoot,
        "within_band_fraction": float(n_in) / n,
        "final": finite_or_none(e[-1]),
    }


def stretch_lengths(mask: Array) -> NDArray[np.int64]:
    """The lengths (samples) of the unbroken runs of True in the 1-D ``mask``, in order."""
    padded = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]]).astype(np.int8)
    edges = np.diff(padded)
    return np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)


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
    lengths = stretch_lengths(neg)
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


# ------------------------------------------------------------------ the monitors' one pass
#: indices of :func:`first_trips`'s answer
DIVERGED, LOST, PULLS, OUTSIDE, ROTATED, BOUNCES = range(6)


@jit_inline
def _beyond(a, k, lim):
    """``np.max(np.abs(a[k])) > lim`` (NaN in the row: the max is NaN, so False)."""
    m = abs(a[k, 0])
    nan = m != m
    for j in range(1, a.shape[1]):
        v = abs(a[k, j])
        if v != v:
            nan = True
        elif v > m:
            m = v
    return (not nan) and m > lim


@jit
def _first_trips(N, on, qd, tau, qd_lim, tau_lim, lam, lam_lim, inclusive, need_lost, need_pull,
                 x, W, H, a, big_lim, need_bounce, out):  # fmt: skip
    """One pass of :func:`first_trips` over the N samples, the tests with ``on[i]`` only (out
    (6,) int64; returns max |da|, 0 with ``on[4]`` False)."""
    for i in range(6):
        out[i] = -1
    run = 0
    count = 0
    lost = 0
    jump = 0.0
    for k in range(N):
        if on[0] and out[0] < 0 and (_beyond(qd, k, qd_lim) or _beyond(tau, k, tau_lim)):
            out[0] = k
        if on[1] or on[2] or on[5]:
            v = lam[k]
            off = (v <= lam_lim) if inclusive else (v < lam_lim)
            run = run + 1 if off else 0
            if on[1] and out[1] < 0 and run >= need_lost:
                out[1] = k
            if v < 0.0:
                count += 1
            if on[2] and out[2] < 0 and count >= need_pull:
                out[2] = k
            if off:
                lost += 1
            if on[5] and out[5] < 0 and lost >= need_bounce:
                out[5] = k
        if on[3] and out[3] < 0 and (x[k, 0] < 0.0 or x[k, 0] > W or x[k, 1] < 0.0 or x[k, 1] > H):
            out[3] = k
        if on[4]:
            if out[4] < 0 and abs(a[k]) > big_lim:
                out[4] = k
            if k > 0:
                d = abs(a[k] - a[k - 1])
                if not d <= jump:  # larger, or NaN: NaN sticks (no comparison is true of it)
                    jump = d if jump == jump else jump
    return jump


def first_trips(N: int, qd: Array | None, tau: Array | None, qd_lim: float, tau_lim: float,
                lam: Array | None, lam_lim: float, inclusive: bool, need_lost: int | None,
                need_pull: int | None, x: Array | None, size: tuple[float, float],
                a: Array | None, big_lim: float,
                need_bounce: int | None = None) -> tuple[list[int | None], float]:  # fmt: skip
    """The first sample of each elementwise test of :mod:`visforce.analysis.monitors`, in one
    compiled pass over N samples (no temporaries), exactly as the NumPy expressions decide them.
    A test whose input is None (or ``need_*`` None) is off: its answer is None.

    Parameters
    ----------
    qd, tau : (N, n) rad/s, N m; qd_lim, tau_lim : the ``diverged`` bounds on ``max_j |.|``
    lam : (N,) N; lam_lim : N, ``lam <= lam_lim`` (``inclusive``) or ``lam < lam_lim`` is lost
    need_lost : samples lost in a row (``contact_lost``, as :func:`consecutive_trip`);
    need_pull : samples with ``lam < 0`` in total (``surface_pulls``, :func:`cumulative_trip`)
    need_bounce : samples lost (the test of ``need_lost``) in total (``contact_bounces``)
    x : (N, 2) px; size : (W, H) px, the image (``feature_lost``: outside ``[0, W] x [0, H]``)
    a : (N,) rad, the angle of R; big_lim : rad (``|a| > big_lim``)

    Returns
    -------
    first : list of 6 int or None
        The first tripping sample of, by index, :data:`DIVERGED`, :data:`LOST`, :data:`PULLS`,
        :data:`OUTSIDE`, :data:`ROTATED` (``|a| > big_lim``), :data:`BOUNCES`; None when it
        never trips. NaN trips nothing (no comparison with it is true), as in NumPy.
    jump : float, rad
        ``max |a[k] - a[k - 1]|`` (``np.diff``'s differences); NaN when one is NaN, 0 for N < 2.
    """

    def arr(v, ndim):
        return np.zeros((1,) * ndim) if v is None else np.ascontiguousarray(v, dtype=float)

    has_lam = lam is not None
    on = np.array([qd is not None and tau is not None, has_lam and need_lost is not None,
                   has_lam and need_pull is not None, x is not None, a is not None,
                   has_lam and need_bounce is not None])  # fmt: skip
    out = np.empty(6, dtype=np.int64)
    jump = _first_trips(int(N), on, arr(qd, 2), arr(tau, 2), float(qd_lim), float(tau_lim),
                        arr(lam, 1), float(lam_lim), bool(inclusive), max(1, int(need_lost or 0)),
                        int(need_pull or 0), arr(x, 2), float(size[0]), float(size[1]),
                        arr(a, 1), float(big_lim), int(need_bounce or 0), out)  # fmt: skip
    return [int(k) if k >= 0 else None for k in out], float(jump)
