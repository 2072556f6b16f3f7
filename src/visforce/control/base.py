"""What a controller sees and what it must offer: measurements in, torque out.

A controller never sees the plant. It is stepped once per control period with a
:class:`Measurement` (what the sensors report) and a :class:`Reference` (the desired image path and
force at that time), and returns the joint torque to hold until the next sample. The same object
runs against the simulator, another plant, or a real 1 kHz loop.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(slots=True)
class Measurement:
    """One sample of the sensors.

    Attributes
    ----------
    t : float, s
    q : (n,) rad, encoder angles
    qd : (n,) rad/s, joint velocities
    x : (m,) px, measured image feature position
    xdot : (m,) px/s, measured image feature velocity
    lam : float, N, measured contact force (positive: the surface pushes the tool)
    """

    t: float
    q: Array
    qd: Array
    x: Array
    xdot: Array
    lam: float


@dataclass(slots=True)
class Reference:
    """The desired motion (image space) and force at one time.

    Attributes
    ----------
    x_d : (m,) px
    xd_d : (m,) px/s
    xdd_d : (m,) px/s^2
    lam_d : float, N
    """

    x_d: Array
    xd_d: Array
    xdd_d: Array
    lam_d: float


@runtime_checkable
class Controller(Protocol):
    """The interface every controller implements: what the simulator steps and what it logs.

    Besides :meth:`reset` and :meth:`step`, the simulators (:func:`visforce.simulate.simulate`
    and the compiled loop) log these attributes at every sample; a controller keeps them current
    (the estimates and ``dF`` as they are *before* the update at that sample, ``s`` and
    ``R_angle`` as the last :meth:`step` left them, their reset values before the first step).
    ``isinstance(c, Controller)`` checks that all of them and the two methods exist.

    Attributes
    ----------
    theta_d : (p,) float64, the dynamic-parameter estimate of ``Y_d`` (possibly empty)
    theta_f : (n_f,) float64, the task-Jacobian (link-length) estimate (possibly empty)
    theta_md : (n_md,) float64, the estimate of the normal's moment term (possibly empty)
    theta_ki : (n_ki,) float64, the image-Jacobian estimate (possibly empty)
    dF : float, N s, the force-error integral
    s : (n,) float64, rad/s, the sliding vector of the last step (NaN where the law has none)
    R_angle : float, rad, the signed angle from d_hat to R d_hat of the last step
    """

    theta_d: Array
    theta_f: Array
    theta_md: Array
    theta_ki: Array
    dF: float
    s: Array
    R_angle: float

    def reset(self) -> None:
        """Return to the initial estimates and zero integrator state."""

    def step(self, meas: Measurement, ref: Reference) -> Array:
        """Compute the torque tau : (n,) N m for this sample and advance the internal state."""
        ...


#: the attributes of :class:`Controller` the simulators log, with their kind
LOGGED_ATTRIBUTES = {
    "theta_d": "array",
    "theta_f": "array",
    "theta_md": "array",
    "theta_ki": "array",
    "dF": "float",
    "s": "array",
    "R_angle": "float",
}
