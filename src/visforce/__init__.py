"""visforce: adaptive vision and force tracking control with constraint uncertainty.

An implementation of Cheah, Hou, Zhao & Slotine, "Adaptive Vision and Force Tracking Control for
Robots With Constraint Uncertainty", IEEE/ASME Trans. Mechatronics 15(3), 2010: the plant (a
planar arm on a rigid constraint surface), an uncalibrated camera, sensors, the paper's adaptive
controller and the analysis (metrics, the Lyapunov function of eq. (40), figures).

Units throughout: metres, radians, seconds, newtons, pixels (px).
"""

from visforce.camera import Camera
from visforce.control.cheah2010 import (
    Cheah2010Controller,
    ControllerOptions,
    Gains,
    InitialEstimates,
)
from visforce.plant import ConstrainedPlant
from visforce.robot import PlanarArm
from visforce.runlog import RunLog
from visforce.scenario import Scenario, load_scenario
from visforce.simulate import simulate
from visforce.surface import PlaneSurface, SineSurface, Surface

__version__ = "0.1.0"

__all__ = [
    "Camera",
    "Cheah2010Controller",
    "ConstrainedPlant",
    "ControllerOptions",
    "Gains",
    "InitialEstimates",
    "PlanarArm",
    "PlaneSurface",
    "RunLog",
    "Scenario",
    "SineSurface",
    "Surface",
    "load_scenario",
    "simulate",
    "__version__",
]
