"""The paper's law as one compiled call per sample, for a user's own loop."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from visforce.control.cheah2010 import law_entry
from visforce.core import law as _law
from visforce.core.jit import fingerprint
from visforce.fast.params import controller_unsupported

Array = NDArray[np.float64]


class FastController:
    """The paper's law as one compiled call, for a user's own 1 kHz loop.

    Built from a :class:`~visforce.control.cheah2010.Cheah2010Controller` (any n, image and
    normal-error model and option: it runs the same :func:`visforce.core.law_planar.law_step`), with
    its own state (the controller it was built from is not advanced). :meth:`step` allocates
    nothing but the returned torque; :meth:`step_into` allocates nothing.

    Examples
    --------
    >>> fc = FastController(setup.controller)                        # doctest: +SKIP
    >>> tau = fc.step(q, qd, x, xdot, lam, x_d, xd_d, xdd_d, lam_d)  # doctest: +SKIP
    """

    def __init__(self, controller) -> None:
        why = controller_unsupported(controller)
        if why:
            raise ValueError(f"FastController cannot reproduce this controller: {why}")
        self.model = controller.model
        self.data = _law.new_data(self.model)
        self.n = self.model.n
        self._call = law_entry(self.model, self.data)
        #: the type fingerprint of step's seven arrays when they need no conversion
        self._fp = fingerprint((np.zeros(1),) * 7)

    # the state, as the controller's attributes
    theta_ki = property(lambda self: self.data.th_ki, doc="(p_ki,) image-kinematic estimates")
    theta_f = property(lambda self: self.data.th_f, doc="(n,) m, link-length estimates")
    theta_md = property(lambda self: self.data.th_md, doc="(p_md,) normal-error estimates")
    theta_d = property(lambda self: self.data.th_d, doc="(p,) dynamic estimates")

    @property
    def dF(self) -> float:
        """The force-error integral Delta F : N s."""
        return float(self.data.cs[0])

    def reset(self) -> None:
        """Back to the initial estimates, ``dF = 0`` and no history."""
        _law.law_reset(self.model, self.data)

    def step_into(self, q, qd, x, xdot, lam, x_d, xd_d, xdd_d, lam_d, tau) -> int:
        """One sample into ``tau`` (n,) N m; returns :data:`visforce.core.law.OK` or
        :data:`~visforce.core.law.SINGULAR`. The arrays must be float64 and C-contiguous and
        ``lam``, ``lam_d`` floats (the compiled entry point takes exactly those types)."""
        return self._call(self.model, self.data, q, qd, x, xdot, lam, x_d, xd_d, xdd_d, lam_d, tau)

    def step(self, q, qd, x, xdot, lam, x_d, xd_d, xdd_d, lam_d) -> Array:
        """tau : (n,) N m for one sample (arguments as in Measurement and Reference).

        The seven arrays go to the compiled law as they are when all are float64, C-contiguous
        and writeable (one type fingerprint of the seven decides, ~0.4 us); anything else -
        lists, integers, strided views - is converted first.

        Raises
        ------
        numpy.linalg.LinAlgError
            When J_hat or J_m_hat J_hat^+ is singular.
        """
        tau = np.empty(self.n)
        arrays = (q, qd, x, xdot, x_d, xd_d, xdd_d)
        if fingerprint(arrays) != self._fp:  # one C call: all float64, C-contiguous, writeable?
            q, qd, x, xdot, x_d, xd_d, xdd_d = (_v(a) for a in arrays)
        if self._call(self.model, self.data, q, qd, x, xdot, float(lam), x_d, xd_d, xdd_d,
                      float(lam_d), tau) != _law.OK:  # fmt: skip
            raise np.linalg.LinAlgError("J_hat or J_m_hat J_hat^+ is singular")
        return tau


def _v(a) -> Array:
    """a as a float64 C-contiguous array (no copy when it is one already)."""
    return np.ascontiguousarray(a, dtype=np.float64)
