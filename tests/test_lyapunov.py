"""The theory as a test oracle: V of eq. (40) never increases and its rate matches eq. (46).

SPEC section 5: noise-free, rigid contact, exact regressors, unit d_hat, (36) satisfied and an
unlagged image velocity in (35). The reference measured integral |Vdot - RHS| / integral |RHS| =
6.8e-4 over 10 s with the backward-difference image velocity, and about 0.24 with R = I; the
bound 2e-3 (issue 2) separates the two by two orders of magnitude.
"""

from __future__ import annotations

import numpy as np
import pytest

from visforce.analysis.metrics import lyapunov_check

RATIO_BOUND = 2e-3


def test_V_never_increases_and_matches_eq46(planar_lyapunov_paper):
    log, summary = planar_lyapunov_paper
    assert summary["status"] == "completed"
    V, rhs = log["V"], log["V_rhs"]
    assert np.all(np.isfinite(V))
    chk = lyapunov_check(log.t, V, rhs)
    assert chk["steps"] == len(log.t) - 1 == 9999
    # V increases in no step beyond round-off (1e-12 of V, V ~ 1.5e7)
    assert chk["increases"] == 0
    assert chk["ratio"] < RATIO_BOUND
    # eq. (46) is non-positive everywhere, and V is positive
    assert np.all(rhs <= 0.0)
    assert np.all(V > 0.0)


def test_identity_rotation_breaks_eq46(planar_lyapunov_identity):
    """With R = I the cross terms of (43) do not cancel: the check must fail."""
    log, _ = planar_lyapunov_identity
    chk = lyapunov_check(log.t, log["V"], log["V_rhs"])
    assert chk["ratio"] > 10 * RATIO_BOUND


def test_V_components_at_t0(planar_lyapunov_paper):
    """At t = 0 (rest, dx = 0, dF = 0) V is the parameter-error energy plus 1/2 s^T M s."""
    from visforce.experiment import build
    from visforce.scenario import load_scenario

    log, _ = planar_lyapunov_paper
    L = 500.0  # all L_* = I/500 in the paper's IV-A
    total = 0.0
    for name in ("d", "f", "ki", "md"):
        d = log[f"theta_{name}_true"] - log[f"theta_{name}_hat"][0]
        total += 0.5 * L * float(d @ d)
    assert np.hypot(*(log["x"][0] - log["x_d"][0])) < 1e-9
    assert log["dF"][0] == 0.0
    arm = build(load_scenario("planar")).plant.arm
    s0 = log["s"][0]
    kinetic = 0.5 * s0 @ arm.mass_matrix(log["q"][0]) @ s0
    assert kinetic > 0.0  # qr_dot(0) != 0 although the arm is at rest
    # alpha dx^T K dx contributes ~1e-21 (dx ~ 1e-13 px): V(0) is the sum to round-off of V
    assert log["V"][0] == pytest.approx(total + kinetic, rel=1e-13, abs=1e-6)
