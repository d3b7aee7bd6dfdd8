"""Controllers of the EPS motor (ROS-free): the assist law and its lookup tables.

:class:`AssistController` turns torsion-bar torque, vehicle speed, column angle and rate into
a motor current (or voltage) command; its parameters come from config/controllers/*.yaml via
:func:`load_assist_params`.
"""
from .assist import (CONTROLLER_FORMAT, ActiveReturnParams, AssistController, AssistParams, AssistSettings,
                     InertiaCompensationParams, assist_params_from_mapping, first_order_gain, load_assist_params)
from .tables import BoostCurve, SpeedSchedule, TableError, parse_boost_curve, parse_speed_schedule

__all__ = ["ActiveReturnParams", "AssistController", "AssistParams", "AssistSettings", "BoostCurve",
           "CONTROLLER_FORMAT", "InertiaCompensationParams", "SpeedSchedule", "TableError",
           "assist_params_from_mapping", "first_order_gain", "load_assist_params", "parse_boost_curve",
           "parse_speed_schedule"]
