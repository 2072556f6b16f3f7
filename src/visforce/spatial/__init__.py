"""URDF arms in three dimensions through Pinocchio: the truth (:mod:`.arm`), loading
(:mod:`.urdf`) and the linear parameterisations the adaptive law needs (:mod:`.regressor`)."""

from visforce.spatial.arm import SpatialArm
from visforce.spatial.regressor import Y_SL, Y_f, nominal_theta_d, theta_f, true_theta_d
from visforce.spatial.urdf import load_arm

__all__ = ["SpatialArm", "load_arm", "Y_SL", "Y_f", "true_theta_d", "nominal_theta_d", "theta_f"]
