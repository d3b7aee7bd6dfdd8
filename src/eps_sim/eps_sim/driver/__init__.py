"""The driver: open-loop manoeuvres (ISO 7401, ISO 4138, ISO 13674-1, FMVSS 126) and a
closed-loop path-following driver on the ISO 3888-1 double lane change, in handwheel angle or
torque mode, with a speed profile. ROS-free: the driver node and the batch engine call the same
``Driver.step(k, obs)``. See eps_sim.driver.driver for the ``driver:`` YAML format.
"""
from .driver import DRIVER_KEYS, MODES, Driver, DriverCommand, DriverConfig, DriverObservation, make_driver_config
from .lane_change import (CourseSection, DoubleLaneChangeCourse, DoubleLaneChangeParams, PathFollowingDriver,
                          PreviewSteeringController, iso3888_1_lane_widths, make_path_params)
from .manoeuvres import (MANOEUVRE_TYPES, MODE_UNITS, Chirp, Constant, Manoeuvre, NoSteer, Ramp, Sine,
                         SineWithDwell, SlowlyIncreasingSteer, Step, Weave, make_manoeuvre)
from .speed import ConstantSpeed, SpeedProfile, SpeedTable, make_speed_profile

__all__ = [
    "Chirp", "Constant", "ConstantSpeed", "CourseSection", "DRIVER_KEYS", "DoubleLaneChangeCourse",
    "DoubleLaneChangeParams", "Driver", "DriverCommand", "DriverConfig", "DriverObservation", "MANOEUVRE_TYPES",
    "MODES", "MODE_UNITS", "Manoeuvre", "NoSteer", "PathFollowingDriver", "PreviewSteeringController", "Ramp",
    "Sine", "SineWithDwell", "SlowlyIncreasingSteer", "SpeedProfile", "SpeedTable", "Step", "Weave",
    "iso3888_1_lane_widths", "make_driver_config", "make_manoeuvre", "make_path_params", "make_speed_profile",
]
