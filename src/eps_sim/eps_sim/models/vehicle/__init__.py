"""Lateral vehicle models (seed 000 §2; 001 eq. 1.1–1.2) and the fixed-step body stepper.

* :mod:`.bicycle`  — single track, state [v, r] (linear matrices, 001's [beta, r] form, nonlinear).
* :mod:`.roll3dof` — lateral/yaw/roll with roll steer and camber, state [v, r, phi, phi_dot].
* :mod:`.body`     — world-frame kinematics and :class:`VehicleBody`, the per-step hot path.

Conventions: ISO 8855 (x forward, y left, z up; steer + left; roll + right side down, i.e. the
roll of a left turn), SI units, axle tyre quantities. No ROS imports here.
"""
from .bicycle import (AxleTyre, NonlinearBicycle, bicycle_linear_dynamics, bicycle_matrices, bicycle_matrices_beta,
                      bicycle_nonlinear_dynamics, bicycle_rates, require_positive_speed)
from .body import DOFS, VehicleBody, planar_kinematics
from .roll3dof import (NonlinearRoll3dof, roll3dof_linear_dynamics, roll3dof_matrices, roll3dof_nonlinear_dynamics,
                       roll3dof_rates, steady_roll_angle)

__all__ = [
    "DOFS", "AxleTyre", "NonlinearBicycle", "NonlinearRoll3dof", "VehicleBody", "bicycle_linear_dynamics",
    "bicycle_matrices", "bicycle_matrices_beta", "bicycle_nonlinear_dynamics", "bicycle_rates",
    "planar_kinematics", "require_positive_speed", "roll3dof_linear_dynamics", "roll3dof_matrices",
    "roll3dof_nonlinear_dynamics", "roll3dof_rates", "steady_roll_angle",
]
