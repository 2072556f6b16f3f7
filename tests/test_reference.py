"""Golden-file test against the independent reference implementation (its file and README are
copied into tests/data/, so that a clone of the project runs it).

The reference ran the same equations and the same timing conventions (SPEC section 1, 4). Both
are double-precision implementations of the same explicit schedule, so they can only differ by
round-off amplified over 10,000 steps; we measured agreement to ~1e-10 relative in every array
(1e-8 px in x). The tolerances below leave a factor of ~1000 for other BLAS/libm builds, and are
still five orders of magnitude tighter than any modelling difference would give (a change of a
gain in the fourth digit moves x by > 1e-4 px).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

REF = Path(__file__).resolve().parent / "data" / "planar_noisefree.npz"

KEYS_RTOL = {
    "q": 1e-7,
    "qd": 1e-6,
    "x": 1e-7,
    "lam": 1e-6,
    "tau": 1e-6,
    "dF": 1e-6,
    "s": 1e-6,
    "R_angle": 1e-6,
    "theta_ki_hat": 1e-7,
    "theta_f_hat": 1e-7,
    "theta_md_hat": 1e-6,
    "theta_d_hat": 1e-6,
    "V": 1e-7,
}


@pytest.fixture(scope="module")
def ref():
    with np.load(REF) as z:
        return {k: z[k] for k in z.files}


@pytest.fixture(scope="module")
def planar_readable():
    """The same run on the readable engine (the law as written, no compiled transcription)."""
    from visforce.experiment import run
    from visforce.scenario import load_scenario

    return run(load_scenario("planar", ["noise.enabled=false"]), engine="readable")


@pytest.mark.parametrize("engine", ["fast", "readable"])
@pytest.mark.parametrize("key", sorted(KEYS_RTOL))
def test_matches_reference_sample_by_sample(planar_noisefree, planar_readable, ref, key, engine):
    log, _ = planar_noisefree if engine == "fast" else planar_readable
    idx = np.rint(ref["t"] / 1e-3).astype(int)
    ours = log[key][idx]
    theirs = ref[key]
    scale = np.max(np.abs(theirs))
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=KEYS_RTOL[key] * scale)


def test_reference_figures(planar_noisefree, ref):
    """The numbers quoted in the reference's README (tests/data/README_reference.md) and SPEC 7."""
    log, summary = planar_noisefree
    assert summary["image_error_rms_px"] == pytest.approx(19.49, abs=0.01)
    assert summary["image_error_max_px"] == pytest.approx(23.4, abs=0.05)
    assert summary["force_error_rms_N"] == pytest.approx(0.041, abs=0.002)
    np.testing.assert_allclose(log["lam"][:3], [0.0, 18.90, 16.22], atol=0.01)
    np.testing.assert_allclose(log["tau"][0], [6.349, 7.767], atol=1e-3)
    for k in ("theta_d_true", "theta_f_true", "theta_md_true", "theta_ki_true"):
        np.testing.assert_allclose(log[k], ref[k], rtol=1e-12)
