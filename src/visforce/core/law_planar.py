"""The planar belief and :func:`law_step`: one whole period of the law for a planar arm.

The law's stages (:func:`~visforce.core.law.law_begin`, :func:`~visforce.core.law_qrdd.law_qr_ddot`,
:func:`~visforce.core.law.law_end`; the equations are in :mod:`visforce.core.law`'s docstring)
take the controller's belief of the period from ``data``. For a planar arm that belief is
compiled here, from the measured q, qd and the current estimates only (never the plant's truth):
:func:`_planar_belief` (``Jh``, ``Jmh``, ``d_hat``, ``Yf``, ``Ymd``, ``Yki``), :func:`_planar_rates`
(``Jhd``, ``Jmd`` for the directional qr_ddot) and ``Yd`` (the structural regressor of SPEC 8 or
the RBF networks of eq. 57). :func:`law_step_general` strings them into one kernel, the stages
inlined into it by LLVM. :func:`law_step`, which
:class:`~visforce.control.cheah2010.Cheah2010Controller`, :class:`~visforce.fast.FastController`
and the compiled loop (:mod:`visforce.fast.loop`) call, runs it, or, for a 2-link arm with the
structural belief, the same period written out in scalars (:mod:`visforce.core.law2`, equal to
it bit for bit and twice as fast).
A spatial arm's belief runs in Python (Pinocchio) between the compiled stages
(:mod:`visforce.spatial.controller`).
"""

from __future__ import annotations

import numpy as np

from visforce.core import planar
from visforce.core.belief import image_jac, image_jac_dot, image_regressor, normal_regressor
from visforce.core.jit import jit_inline, jit_stage
from visforce.core.law import law_begin, law_end
from visforce.core.law2 import applies, law_step2
from visforce.core.law_model import DYN_RBF, OK, QRDD_DIRECTIONAL
from visforce.core.law_qrdd import law_qr_ddot
from visforce.core.neural_dynamics import rbf_dynamics_regressor
from visforce.core.surface import surface_normal


@jit_stage
def _planar_belief(model, d, q, qd):
    """The planar belief of this period: ``Jh``, ``Jmh``, ``d_hat``, ``Yf``, ``Ymd``,
    ``Yki`` (and the angle cache) from the measured q, qd and the current estimates."""
    planar.angles(q, d.cp, d.sp)  # one cos/sin per joint for every kernel of this period
    image_jac(model, d, q, d.th_ki, d.Jh)
    planar.jac_c(d.th_f, d.cp, d.sp, d.Jmh)
    planar.fk_c(model.lhat, d.cp, d.sp, d.r2)
    surface_normal(model.skind, model.spar, d.r2, d.d_hat)
    planar.Y_f_c(d.cp, d.sp, d.d_hat, d.Yf)
    normal_regressor(model, d, q, d.Ymd)
    image_regressor(model, d, q, qd, d.Yki)


@jit_stage
def _planar_rates(model, d, q, qd):
    """The planar belief's rates ``Jhd``, ``Jmd`` along qd, with the estimates' own rates
    (``tki``, ``tf``) when this sample adapts."""
    n = model.n
    image_jac_dot(model, d, q, qd, d.th_ki, d.Jhd)
    planar.jac_dot_c(d.th_f, d.cp, d.sp, qd, d.Jmd)
    if d.sc[2] != 0.0:
        if d.tki.size > 0:
            image_jac(model, d, q, d.tki, d.cJ)
            for i in range(2):
                for k in range(n):
                    d.Jhd[i, k] += d.cJ[i, k]
        planar.jac_c(d.tf, d.cp, d.sp, d.cJ2)
        for i in range(2):
            for k in range(n):
                d.Jmd[i, k] += d.cJ2[i, k]


# --------------------------------------------------------------------------- the planar law
@jit_inline
def law_step(model, data, q, qd, x, xdot, lam, x_d, xd_d, xdd_d, lam_d, tau):
    """One period of the law for a planar arm (its belief compiled in), in place: writes
    ``tau`` (n,) N m and advances ``data``.

    Parameters
    ----------
    model : LawModel
    data : LawData
    q, qd : (n,) rad, rad/s, measured joint state
    x, xdot : (2,) px, px/s, measured image position and velocity
    lam : float, N, measured contact force
    x_d, xd_d, xdd_d : (2,) px, px/s, px/s^2, the desired image path at this sample
    lam_d : float, N, the desired force
    tau : (n,) out

    Returns
    -------
    int
        :data:`OK`, or :data:`SINGULAR` when ``Jh Jh^T + mu^2 I`` or ``Jmh Jh+`` is exactly
        singular (nothing is updated then, tau is NaN).
    """
    if applies(model):  # n = 2, the structural belief: the same period in scalars
        return law_step2(model, data, q, qd, x, xdot, lam, x_d, xd_d, xdd_d, lam_d, tau)
    return law_step_general(model, data, q, qd, x, xdot, lam, x_d, xd_d, xdd_d, lam_d, tau)


@jit_stage
def law_step_general(model, data, q, qd, x, xdot, lam, x_d, xd_d, xdd_d, lam_d, tau):
    """:func:`law_step` by the general stages, whatever the model (the definition that
    :func:`visforce.core.law2.law_step2` is held to)."""
    d = data
    _planar_belief(model, d, q, qd)
    code = law_begin(model, d, q, qd, x, xdot, lam, x_d, xd_d, lam_d)
    if code != OK:
        tau[:] = np.nan
        return code
    if model.qrdd == QRDD_DIRECTIONAL:
        _planar_rates(model, d, q, qd)
    law_qr_ddot(model, d, qd, xdd_d)
    if model.dyn_kind == DYN_RBF:
        rbf_dynamics_regressor(model.dyn_cq, model.dyn_wq, model.dyn_cv, model.dyn_wv, q, qd,
                               d.qr_dot, d.qa, d.Yd, d.phi_dq, d.phi_dv)  # fmt: skip
    else:
        planar.regressor_d_c(d.cp, d.sp, qd, d.qr_dot, d.qa, model.gravity, d.Yd)
    law_end(model, d, lam, tau)
    return OK
