"""What a controller sees and what it must offer: measurements in, torque out.

A controller never sees the plant. It is stepped once per control period with a
:class:`Measurement` (what the sensors report) and a :class:`Reference` (the desired image path and
force at that time), and returns the joint torque to hold until the next sample. The same object
runs against the simulator, another plant, or a real 1 kHz loop.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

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


class Controller(Protocol):
    """The interface every controller implements."""

    def reset(self) -> None:
        """Return to the initial estimates and zero integrator state."""

    def step(self, meas: Measurement, ref: Reference) -> Array:
        """Compute the torque tau : (n,) N m for this sample and advance the internal state."""
        ...
