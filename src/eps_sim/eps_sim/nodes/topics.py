"""The simulator's topics: names, message types, and which field carries which quantity.

This module is the topic table of README.md in code: every node publishes and unpacks through
these constants, so a field is mapped in one place. Units are SI, frames REP 103 / ISO 8855
(x forward, y left, z up; positive angles and torques turn to the left). Message *content*
checks (finite values, array lengths, joint names) are the codecs' (eps_sim.nodes.codecs): a
message that fails one is rejected and counted by the receiving node, never applied.
"""
from __future__ import annotations

from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped, Vector3Stamped, WrenchStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Imu, JointState

CLOCK = "/clock"
DIAGNOSTICS = "/diagnostics"

# driver_input
HANDWHEEL_COMMAND = "/driver/handwheel_command"   # JointState [handwheel]: angle mode pos/vel, torque mode effort
SPEED_COMMAND = "/driver/speed_command"           # TwistStamped: twist.linear.x = speed [m/s]
# eps_controller
MOTOR_COMMAND = "/eps/motor_command"              # JointState [assist_motor]: effort = current [A] or voltage [V]
ASSIST_TORQUE = "/eps/assist_torque"              # JointState ASSIST_COMPONENTS: effort = column torque [N*m]
# steering_plant
STEERING_JOINTS = "/steering/joint_states"        # JointState STEERING_JOINT_NAMES
MOTOR_STATE = "/steering/motor"                   # Vector3Stamped: x current [A], y voltage [V], z assist at column [N*m]
# vehicle_body
ODOM = "/vehicle/odom"                            # Odometry odom -> base_link
IMU = "/vehicle/imu"                              # Imu base_link
FRONT_AXLE_WRENCH = "/vehicle/front_axle/wrench"  # WrenchStamped front_axle: force.y F_yf, force.z F_zf, torque.z M_zf
REAR_AXLE_WRENCH = "/vehicle/rear_axle/wrench"    # WrenchStamped rear_axle
STEERING_AXIS_MOMENT = "/vehicle/steering_axis_moment"  # WrenchStamped front_axle: torque.z M_sa, force.y F_yf
SLIP = "/vehicle/slip"                            # Vector3Stamped: x alpha_f, y alpha_r, z beta [rad]
UNDERSTEER = "/vehicle/understeer"                # Vector3Stamped: x delta - l r/u, y delta, z l r/u [rad]

HANDWHEEL_JOINT = ("handwheel",)
MOTOR_JOINT = ("assist_motor",)
STEERING_JOINT_NAMES = ("handwheel", "column", "assist_motor", "road_wheel")
ASSIST_COMPONENTS = ("assist_total", "boost", "damping", "active_return", "inertia_compensation")

ODOM_FRAME = "odom"
BASE_FRAME = "base_link"

#: The topic each built-in participant publishes last in its step: sim_clock's default
#: required list (config/ros/sim_clock.yaml), one per participant.
PARTICIPANT_TOPICS = {
    "driver_input": SPEED_COMMAND,
    "eps_controller": MOTOR_COMMAND,
    "steering_plant": STEERING_JOINTS,
    "vehicle_body": ODOM,
}

#: (topic, type, publisher) for the README topic table and the recorder's default list.
ALL_TOPICS: tuple[tuple[str, Any, str], ...] = (
    (HANDWHEEL_COMMAND, JointState, "driver_input"),
    (SPEED_COMMAND, TwistStamped, "driver_input"),
    (ASSIST_TORQUE, JointState, "eps_controller"),
    (MOTOR_COMMAND, JointState, "eps_controller"),
    (MOTOR_STATE, Vector3Stamped, "steering_plant"),
    (STEERING_JOINTS, JointState, "steering_plant"),
    (IMU, Imu, "vehicle_body"),
    (FRONT_AXLE_WRENCH, WrenchStamped, "vehicle_body"),
    (REAR_AXLE_WRENCH, WrenchStamped, "vehicle_body"),
    (STEERING_AXIS_MOMENT, WrenchStamped, "vehicle_body"),
    (SLIP, Vector3Stamped, "vehicle_body"),
    (UNDERSTEER, Vector3Stamped, "vehicle_body"),
    (ODOM, Odometry, "vehicle_body"),
)

__all__ = [name for name in dir() if name.isupper()] + ["DiagnosticArray"]
