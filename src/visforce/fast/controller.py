"""The paper's law as one compiled call per sample, for a user's own loop."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from visforce.fast.kernels import controller_step
from visforce.fast.params import controller_params, controller_unsupported

Array = NDArray[np.float64]


class FastController:
    """The paper's law as one compiled call, for a user's own 1 kHz loop.

    Built from a :class:`~visforce.control.cheah2010.Cheah2010Controller` (structural
    regressors, 2 links, the exact J_hat inverse: anything else, ``jacobian_inverse = "dls"``
    included, raises ValueError rather than run a different law); holds its estimates and
    integrator state in preallocated arrays, so :meth:`step` allocates nothing but the returned
    torque.

    Examples
    --------
    >>> fc = FastController(setup.controller)                        # doctest: +SKIP
    >>> tau = fc.step(q, qd, x, xdot, lam, x_d, xd_d, xdd_d, lam_d)  # doctest: +SKIP
    """

    def __init__(self, controller) -> None:
        why = controller_unsupported(controller)
        if why:
            raise ValueError(f"FastController cannot reproduce this controller: {why}")
        self._p = controller_params(controller)
        est = controller.estimates
        self.theta_ki = np.array(est.theta_ki, dtype=float)
        self.theta_f = np.array(est.theta_f, dtype=float)
        self.theta_md = np.array(est.theta_md, dtype=float)
        self.theta_d = np.array(est.theta_d, dtype=float)
        self.cs = np.zeros(6)
        self.diag = np.zeros(3)
        self._work = np.zeros(40)

    @property
    def dF(self) -> float:
        """The force-error integral Delta F : N s."""
        return float(self.cs[0])

    def step(self, q, qd, x, xdot, lam, x_d, xd_d, xdd_d, lam_d) -> Array:
        """tau : (2,) N m for one sample (arguments as in Measurement and Reference)."""
        tau = np.empty(2)
        gp, K, L_ki, L_d, L_f, L_md, lhat, sh, sg, th0 = self._p
        controller_step(
            q, qd, x, xdot, lam, x_d, xd_d, xdd_d, lam_d, gp, K, L_ki, L_d, L_f, L_md, lhat, sh,
            sg, th0, self.theta_ki, self.theta_f, self.theta_md, self.theta_d, self.cs, tau,
            self.diag, self._work,
        )  # fmt: skip
        return tau
