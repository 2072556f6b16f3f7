"""The planar law in one kernel (:func:`visforce.core.law_planar.law_step`) is its stages.

``law_step`` strings the planar belief and the law's stages into one compiled kernel, the stages
inlined by LLVM (``core.jit.jit_stage``); here the same stages are called one by one from Python,
each a compiled kernel of its own, in the order of eqs. (19)-(38) (SPEC 8). Inlining must change
no bit: every torque, estimate and diagnostic equal over a run of random measurements, for the
structural and RBF image, normal-error and dynamics models, the 2- and 3-link arms and each
qr_ddot method.
"""

from __future__ import annotations

import numpy as np
import pytest

from visforce.core import law as L
from visforce.core import law_planar as LP
from visforce.core import planar
from visforce.core.law_model import new_data
from visforce.core.neural_dynamics import rbf_dynamics_regressor
from visforce.experiment import build
from visforce.scenario import load_scenario

VARIANTS = {
    "planar": ("planar", []),
    "planar3-psi": ("planar3", ["controller.k_psi=2.0"]),
    "rbf-models": (
        "planar",
        [f"estimates.{k}=rbf" for k in ("image_model", "normal_model", "dynamics")],
    ),
    "difference-dls": (
        "planar",
        ["controller.qr_ddot=difference", "controller.jacobian_inverse=dls"],
    ),
    "none-projection": ("planar3", ["controller.qr_ddot=none", "adaptation.safeguard=projection"]),
}


def _by_stages(m, d, q, qd, x, xdot, lam, x_d, xd_d, xdd_d, lam_d, tau):
    """One period as separate compiled calls (the order of ``law_step``)."""
    LP._planar_belief(m, d, q, qd)
    code = L.law_begin_k(m, d, q, qd, x, xdot, lam, x_d, xd_d, lam_d)
    if code != L.OK:
        tau[:] = np.nan
        return code
    if m.qrdd == L.QRDD_DIRECTIONAL:
        LP._planar_rates(m, d, q, qd)
    L.law_qr_ddot_k(m, d, qd, xdd_d)
    if m.dyn_kind == L.DYN_RBF:
        rbf_dynamics_regressor(m.dyn_cq, m.dyn_wq, m.dyn_cv, m.dyn_wv, q, qd, d.qr_dot, d.qa,
                               d.Yd, d.phi_dq, d.phi_dv)  # fmt: skip
    else:
        planar.regressor_d_c(d.cp, d.sp, qd, d.qr_dot, d.qa, m.gravity, d.Yd)
    L.law_end_k(m, d, lam, tau)
    return L.OK


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_one_kernel_equals_stages_called_one_by_one(variant):
    name, sets = VARIANTS[variant]
    m = build(load_scenario(name, sets)).controller.model
    n = m.n
    a, b = new_data(m), new_data(m)
    rng = np.random.default_rng(sorted(VARIANTS).index(variant))
    q = rng.uniform(-0.8, 0.8, n)
    q[1:] = rng.uniform(0.5, 1.3, n - 1)  # away from the straight arm
    for _ in range(60):
        q = q + rng.normal(0, 0.01, n)
        qd = rng.normal(0, 0.5, n)
        x, xdot = rng.normal(500, 50, 2), rng.normal(0, 20, 2)
        x_d, xd_d, xdd_d = rng.normal(500, 50, 2), rng.normal(0, 20, 2), rng.normal(0, 5, 2)
        lam, lam_d = 15.0 + rng.normal(), 15.0 + rng.normal()
        ta, tb = np.empty(n), np.empty(n)
        ca = LP.law_step(m, a, q, qd, x, xdot, lam, x_d, xd_d, xdd_d, lam_d, ta)
        cb = _by_stages(m, b, q, qd, x, xdot, lam, x_d, xd_d, xdd_d, lam_d, tb)
        assert ca == cb == L.OK
        np.testing.assert_array_equal(ta, tb)
        assert np.all(np.isfinite(ta))
    for field in ("th_ki", "th_f", "th_md", "th_d", "cs", "s", "qr_dot", "qa", "Rd", "R_angle"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
    assert not np.array_equal(a.th_d, m.th0_d)  # the estimates moved: the updates were compared


def test_law_step_lives_in_law_planar_only():
    """One home: the general module holds the stages, not a second planar period."""
    assert not hasattr(L, "law_step") and not hasattr(L, "_planar_belief")
    assert LP.law_begin is L.law_begin and LP.law_end is L.law_end
