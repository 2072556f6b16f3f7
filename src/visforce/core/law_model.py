"""The law's Model/Data: what :func:`visforce.core.law.law_step` *is* (:data:`LawModel`, gains,
option and model kind codes, the initial estimates and the belief's fixed models) and what it is
*doing* (:data:`LawData`, its state and preallocated scratch), with :func:`new_data` and
:func:`law_reset`. Built from a :class:`~visforce.control.cheah2010.Cheah2010Controller` by
:func:`visforce.control.cheah2010.law_model`.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from visforce.core.jit import jit
from visforce.core.linalg import copyto

#: image-model kind codes
IMAGE_STRUCTURAL, IMAGE_RBF, IMAGE_CAMERA = 0, 1, 2
#: normal-error model kind codes
NORMAL_STRUCTURAL, NORMAL_RBF = 0, 1
#: qr_ddot method codes
QRDD_DIRECTIONAL, QRDD_DIFFERENCE, QRDD_NONE = 0, 1, 2
#: safeguard codes
SG_NONE, SG_PROJECTION, SG_SIGMA, SG_DEADZONE = 0, 1, 2, 3
#: law_step return codes
OK, SINGULAR = 0, 1

LawModel = namedtuple(
    "LawModel",
    [
        "n", "dt", "alpha", "beta", "gamma", "K", "L_ki", "L_d", "L_f", "L_md",
        "rot_identity", "qrdd", "adapt", "gravity", "guard_cos", "mu",
        "safeguard", "sigma", "deadzone_px", "radii",
        "th0_ki", "th0_f", "th0_md", "th0_d", "lhat", "skind", "spar",
        "image_kind", "img_centres", "img_width", "cam", "cam_l",
        "normal_kind", "nrm_centres", "nrm_width",
        "k_psi", "q_rest", "q_span",
    ],
)  # fmt: skip
LawModel.__doc__ = """What the law *is*: gains, option codes, the initial estimates and the fixed
models of the belief (immutable). Built by :func:`visforce.control.cheah2010.law_model`."""

LawData = namedtuple(
    "LawData",
    [
        "th_ki", "th_f", "th_md", "th_d", "cs", "prev_Rd", "prev_qr",
        "s", "qr_dot", "Rd", "d_hat", "R_angle",
        "Jh", "Jmh", "Jp", "Gi", "JI", "P", "psi", "Np", "Jv", "xr", "qa",
        "Yd", "Yf", "Ymd", "Yki", "tf", "tmd", "tki", "Jhd", "Jmd", "dJp",
        "vn", "vn2", "v2", "v2b", "r2", "phi_i", "rate_i", "phi_n",
        "cJ", "cJ2", "cJm", "cJI", "u_md", "u_d", "vd", "u_ki", "cp", "sp",
    ],
)  # fmt: skip
LawData.__doc__ = """What the law is *doing*: the estimates and integrator state (``th_*``;
``cs = (dF, has_prev)``, ``prev_Rd``, ``prev_qr``), this sample's diagnostics (``s``,
``qr_dot``, ``Rd``, ``d_hat``, ``R_angle`` (1,)), the angle cache ``cp``, ``sp`` (n,) of this
period's q (:func:`visforce.core.planar.angles`) and preallocated scratch."""


def new_data(model: LawModel) -> LawData:
    """A :class:`LawData` for ``model``, at its initial estimates (see :func:`law_reset`)."""
    n = model.n
    p_ki, p_md, p_d = model.th0_ki.size, model.th0_md.size, model.th0_d.size
    z = np.zeros
    ni = max(model.img_centres.shape[0], 1)
    nn = max(model.nrm_centres.shape[0], 1)
    d = LawData(
        z(p_ki), z(n), z(p_md), z(p_d), z(2), z(2), z(n),
        z(n), z(n), z(2), z(2), z(1),
        z((2, n)), z((2, n)), z((n, 2)), z((2, 2)), z((2, 2)), z((2, 2)), z(n), z(n), z(n),
        z(2), z(n),
        z((n, p_d)), z((n, n)), z((n, p_md)), z((2, p_ki)), z(n), z(p_md), z(p_ki),
        z((2, n)), z((2, n)), z((n, 2)),
        z(n), z(n), z(2), z(2), z(2), z(ni), z(ni), z(nn),
        z((2, n)), z((2, n)), z((2, n)), z((2, 2)), z(p_md), z(p_d), z(p_d), z(p_ki), z(n), z(n),
    )  # fmt: skip
    law_reset(model, d)
    return d


@jit
def law_reset(model, data):
    """Back to the initial estimates, ``dF = 0`` and no history."""
    copyto(data.th_ki, model.th0_ki)
    copyto(data.th_f, model.th0_f)
    copyto(data.th_md, model.th0_md)
    copyto(data.th_d, model.th0_d)
    data.cs[:] = 0.0
    data.prev_Rd[:] = 0.0
    data.prev_qr[:] = 0.0
    data.s[:] = 0.0
    data.qr_dot[:] = 0.0
    data.Rd[:] = 0.0
    data.d_hat[:] = 0.0
    data.R_angle[0] = 0.0
