"""Compiled entry points and their argument types: ``core.jit.entry`` and ``FastController.step``.

An entry point unboxes its arguments for the exact types it was compiled for (an array of
another dtype or layout would be read wrongly, not refused), so the key it is kept under must
tell every such type apart; the same types must find the same entry point (the batch path asks
once per run). ``FastController.step`` passes float64 C-contiguous arrays as they are and
converts anything else (one fingerprint of the seven arrays decides).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from visforce.core.jit import entry
from visforce.experiment import build
from visforce.fast import FastController
from visforce.scenario import load_scenario


@nb.njit
def _weighted_sum(w, x, out):
    acc = 0.0
    for i in range(x.shape[0]):
        acc += w * x[i] * (i + 1)
    out[0] = acc
    return x.shape[0]


def _expected(w, x):
    return float(np.sum(w * np.asarray(x, dtype=float) * np.arange(1, len(x) + 1)))


def test_same_types_share_an_entry_point_other_types_do_not():
    rng = np.random.default_rng(3)
    out = np.zeros(1)
    base = rng.normal(size=6)
    strided = rng.normal(size=12)[::2]
    readonly = rng.normal(size=5)
    readonly.flags.writeable = False
    ints = rng.integers(-5, 5, size=7)
    cases = [(1.5, base), (2.0, strided), (0.5, readonly), (3.0, ints), (2, base)]
    first = entry(_weighted_sum, (1.5, base, out))
    assert entry(_weighted_sum, (-1.0, rng.normal(size=3), np.zeros(1))) is first
    calls = {}
    for w, x in cases:
        call = entry(_weighted_sum, (w, x, out))
        calls[(type(w), x.dtype, x.flags.c_contiguous, x.flags.writeable)] = call
        assert call(w, x, out) == len(x)
        np.testing.assert_allclose(out[0], _expected(w, x), rtol=1e-13)  # read as its own type
    assert len({id(c) for c in calls.values()}) == len(calls) == 5


def _readonly(v):
    v = np.array(v, dtype=float)
    v.flags.writeable = False
    return v


def test_fast_controller_step_converts_what_is_not_float64_contiguous():
    """The same samples as float64 arrays, and as lists, int arrays, strided and read-only views
    (mixed, one kind a sample): the same torques and estimates, bit for bit."""
    c = build(load_scenario("planar")).controller
    a, b = FastController(c), FastController(c)
    rng = np.random.default_rng(5)
    kinds = [
        lambda v: list(v),
        lambda v: np.repeat(v, 2)[::2],
        lambda v: np.round(v).astype(np.int64),
        lambda v: np.require(v, requirements="F"),
        _readonly,
    ]
    for k in range(40):
        q = np.array([0.3, 1.1]) + rng.normal(0, 0.05, 2)
        vec = [q, rng.normal(0, 0.3, 2), rng.normal(500, 30, 2), rng.normal(0, 10, 2),
               rng.normal(500, 30, 2), rng.normal(0, 10, 2), rng.normal(0, 3, 2)]  # fmt: skip
        other = [kinds[k % 5](v) if i == k % 7 else v for i, v in enumerate(vec)]
        exact = [np.asarray(v, dtype=float) for v in other]
        ta = a.step(*exact[:4], 15.0, *exact[4:], 14.0)
        tb = b.step(*other[:4], 15, *other[4:], 14)
        np.testing.assert_array_equal(ta, tb)
    np.testing.assert_array_equal(a.theta_d, b.theta_d)
    np.testing.assert_array_equal(a.theta_ki, b.theta_ki)
