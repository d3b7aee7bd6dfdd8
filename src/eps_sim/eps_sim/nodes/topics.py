"""The simulator's topics: names, message types, and which field carries which quantity.

This module is the topic table of README.md in code: every node publishes and unpacks through
these constants, so a field is mapped in one place. Units are SI, frames REP 103 / ISO 8855
(x forward, y left, z up; positive angles and torques turn to the left). Message *content*
checks (finite values, array lengths, joint names) are the codecs' (eps_sim.nodes.codecs): a
message that fails one is rejected and counted by the receiving node, never applied.
"""
from __future__ import annotations

from typing import Collection

JOINT_STATE = "sensor_msgs/msg/JointState"
TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
WRENCH_STAMPED = "geometry_msgs/msg/WrenchStamped"
ODOMETRY = "nav_msgs/msg/Odometry"
IMU_TYPE = "sensor_msgs/msg/Imu"

CLOCK = "/clock"
DIAGNOSTICS = "/diagnostics"
TF = "/tf"   # tf2_msgs/TFMessage odom -> base_link, where tf2_msgs is installed (vehicle_body tf_period; not recorded)

# driver_input
HANDWHEEL_COMMAND = "/driver/handwheel_command"   # JointState [handwheel]: angle mode pos/vel, torque mode effort
SPEED_COMMAND = "/driver/speed_command"           # TwistStamped: twist.linear.x = speed [m/s]
LONGITUDINAL_COMMAND = "/driver/longitudinal_command"  # WrenchStamped base_link: force.x = F_x [N] (longitudinal DOF)
# eps_controller
MOTOR_COMMAND = "/eps/motor_command"              # JointState [assist_motor]: effort = current [A] or voltage [V]
ASSIST_TORQUE = "/eps/assist_torque"              # JointState ASSIST_COMPONENTS: effort = column torque [N*m]
STATUS = "/eps/status"                            # JointState STATUS_NAMES: position (supervision)
# steering_plant
STEERING_JOINTS = "/steering/joint_states"        # JointState STEERING_JOINT_NAMES
MOTOR_STATE = "/steering/motor"                   # JointState MOTOR_STATE_NAMES: effort = current [A], voltage [V], assist at column [N*m]
TORQUE_SENSOR_2 = "/steering/torque_sensor_2"    # JointState [torsion_bar]: effort = 2nd sensor channel [N*m]
FAULTS = "/eps/faults"                            # JointState [active_faults]: position = active faults' bit mask
# vehicle_body
ODOM = "/vehicle/odom"                            # Odometry odom -> base_link
IMU = "/vehicle/imu"                              # Imu base_link
SPEED_SIGNAL = "/vehicle/speed_signal"            # TwistStamped: twist.linear.x = vehicle-speed signal [m/s]
VEHICLE_FAULTS = "/vehicle/faults"                # JointState [active_faults]: position = active vehicle faults' bit mask
FRONT_AXLE_WRENCH = "/vehicle/front_axle/wrench"  # WrenchStamped front_axle: force.x F_xf, force.y F_yf, force.z F_zf, torque.z M_zf
REAR_AXLE_WRENCH = "/vehicle/rear_axle/wrench"    # WrenchStamped rear_axle
STEERING_AXIS_MOMENT = "/vehicle/steering_axis_moment"  # WrenchStamped front_axle: torque.z M_sa, force.y F_yf
SLIP = "/vehicle/slip"                            # JointState SLIP_NAMES: position = alpha_f, alpha_r, beta [rad]
UNDERSTEER = "/vehicle/understeer"                # JointState UNDERSTEER_NAMES: position = delta - l r/u, delta, l r/u [rad]

HANDWHEEL_JOINT = ("handwheel",)
MOTOR_JOINT = ("assist_motor",)
STEERING_JOINT_NAMES = ("handwheel", "column", "assist_motor", "road_wheel")
ASSIST_COMPONENTS = ("assist_total", "boost", "damping", "active_return", "inertia_compensation")
#: Named values, not joints: a JointState names each entry, so a viewer shows
#: /vehicle/slip/front_slip_angle/position, not /vehicle/slip/vector/x (no standard stamped message
#: holds named scalars, and a custom interface cannot be built against the PyPI wheels)
MOTOR_STATE_NAMES = ("motor_current", "motor_voltage", "assist_torque_column")
#: /eps/faults: the bit mask of the scenario's EPS faults (eps_sim.faults: all but the tyres') active in
#: the plant's step, bit i for faults[i] of the scenario (a float64 holds it exactly: at most 32 faults)
FAULT_NAMES = ("active_faults",)
#: /eps/status: the supervision's state (0 normal, 1 derating, 2 ramping out, 3 safe state), the monitor
#: that tripped (0 none, 1 current tracking, 2 torque-sensor range, 3 torque-sensor rate), the assist
#: scale (1) and the estimated winding temperature [degC] (eps_sim.control.supervision)
STATUS_NAMES = ("supervision_state", "tripped_monitor", "assist_scale", "winding_temperature")
SLIP_NAMES = ("front_slip_angle", "rear_slip_angle", "sideslip_angle")
UNDERSTEER_NAMES = ("understeer_angle", "road_wheel_angle", "kinematic_steer_angle")

ODOM_FRAME = "odom"
BASE_FRAME = "base_link"

#: Which message field carries which part output (eps_sim.parts: ``part.output``), as
#: ``(part, output, topic, field)``; a field is named as in the topic's CDR layout
#: (eps_sim.nodes.cdr: ``position_column`` is the column joint's position). With the wiring table
#: (eps_sim.parts.wiring) this gives every node's inputs and outputs (eps_sim.nodes.exchange).
#: Fields no output carries (the orientations, the moment the plant was given as
#: effort_road_wheel) the nodes compute and name themselves.
CARRIERS: tuple[tuple[str, str, str, str], ...] = (
    ("driver", "handwheel_angle", HANDWHEEL_COMMAND, "position_handwheel"),   # angle mode
    ("driver", "handwheel_rate", HANDWHEEL_COMMAND, "velocity_handwheel"),    # angle mode
    ("driver", "handwheel_torque", HANDWHEEL_COMMAND, "effort_handwheel"),    # torque mode
    ("driver", "speed", SPEED_COMMAND, "linear_x"),
    ("driver", "longitudinal_force", LONGITUDINAL_COMMAND, "force_x"),
    ("controller", "motor_command", MOTOR_COMMAND, "effort_assist_motor"),
    ("controller", "assist_torque", ASSIST_TORQUE, "effort_assist_total"),
    ("controller", "boost_component", ASSIST_TORQUE, "effort_boost"),
    ("controller", "damping_component", ASSIST_TORQUE, "effort_damping"),
    ("controller", "return_component", ASSIST_TORQUE, "effort_active_return"),
    ("controller", "inertia_component", ASSIST_TORQUE, "effort_inertia_compensation"),
    ("controller", "supervision_state", STATUS, "position_supervision_state"),
    ("controller", "tripped_monitor", STATUS, "position_tripped_monitor"),
    ("controller", "assist_scale", STATUS, "position_assist_scale"),
    ("controller", "winding_temperature", STATUS, "position_winding_temperature"),
    ("plant", "theta_h", STEERING_JOINTS, "position_handwheel"),
    ("plant", "theta_c", STEERING_JOINTS, "position_column"),
    ("plant", "theta_m", STEERING_JOINTS, "position_assist_motor"),
    ("plant", "road_wheel_angle", STEERING_JOINTS, "position_road_wheel"),
    ("plant", "omega_h", STEERING_JOINTS, "velocity_handwheel"),
    ("plant", "omega_c", STEERING_JOINTS, "velocity_column"),
    ("plant", "omega_m", STEERING_JOINTS, "velocity_assist_motor"),
    ("plant", "road_wheel_rate", STEERING_JOINTS, "velocity_road_wheel"),
    ("plant", "handwheel_torque", STEERING_JOINTS, "effort_handwheel"),
    ("plant", "torsion_bar_torque", STEERING_JOINTS, "effort_column"),
    ("plant", "torsion_bar_torque_2", TORQUE_SENSOR_2, "effort_torsion_bar"),
    ("plant", "motor_torque", STEERING_JOINTS, "effort_assist_motor"),
    ("plant", "motor_current", MOTOR_STATE, "effort_motor_current"),
    ("plant", "motor_voltage", MOTOR_STATE, "effort_motor_voltage"),
    ("plant", "assist_torque_column", MOTOR_STATE, "effort_assist_torque_column"),
    ("vehicle", "x", ODOM, "position_x"),
    ("vehicle", "y", ODOM, "position_y"),
    ("vehicle", "speed", ODOM, "linear_x"),
    ("vehicle", "speed_signal", SPEED_SIGNAL, "linear_x"),
    ("vehicle", "v", ODOM, "linear_y"),
    ("vehicle", "phi_dot", ODOM, "angular_x"),
    ("vehicle", "r", ODOM, "angular_z"),
    ("vehicle", "phi_dot", IMU, "angular_velocity_x"),
    ("vehicle", "r", IMU, "angular_velocity_z"),
    ("vehicle", "a_x", IMU, "linear_acceleration_x"),
    ("vehicle", "a_y", IMU, "linear_acceleration_y"),
    ("vehicle", "F_xf", FRONT_AXLE_WRENCH, "force_x"),
    ("vehicle", "F_yf", FRONT_AXLE_WRENCH, "force_y"),
    ("vehicle", "F_zf", FRONT_AXLE_WRENCH, "force_z"),
    ("vehicle", "M_zf", FRONT_AXLE_WRENCH, "torque_z"),
    ("vehicle", "F_xr", REAR_AXLE_WRENCH, "force_x"),
    ("vehicle", "F_yr", REAR_AXLE_WRENCH, "force_y"),
    ("vehicle", "F_zr", REAR_AXLE_WRENCH, "force_z"),
    ("vehicle", "M_zr", REAR_AXLE_WRENCH, "torque_z"),
    ("vehicle", "F_yf", STEERING_AXIS_MOMENT, "force_y"),
    ("vehicle", "steering_axis_moment", STEERING_AXIS_MOMENT, "torque_z"),
    ("vehicle", "alpha_f", SLIP, "position_front_slip_angle"),
    ("vehicle", "alpha_r", SLIP, "position_rear_slip_angle"),
    ("vehicle", "beta", SLIP, "position_sideslip_angle"),
    ("vehicle", "understeer_angle", UNDERSTEER, "position_understeer_angle"),
    ("vehicle", "road_wheel_angle", UNDERSTEER, "position_road_wheel_angle"),
)
#: The yaw a subscriber reads from /vehicle/odom (eps_sim.parts.wiring's ``psi@quaternion``).
ORIENTATION_FIELDS = ("orientation_x", "orientation_y", "orientation_z", "orientation_w")

#: The topic each built-in participant publishes last in its step: sim_clock's default
#: required list (config/ros/sim_clock.yaml), one per participant.
PARTICIPANT_TOPICS = {
    "driver_input": SPEED_COMMAND,
    "eps_controller": MOTOR_COMMAND,
    "steering_plant": STEERING_JOINTS,
    "vehicle_body": ODOM,
}

#: (topic, type name, publisher) of every run, for the README topic table and the recorder's default
#: list; the message class of a type name: eps_sim.wire.message_class (this module imports no ROS package).
ALL_TOPICS: tuple[tuple[str, str, str], ...] = (
    (HANDWHEEL_COMMAND, JOINT_STATE, "driver_input"),
    (SPEED_COMMAND, TWIST_STAMPED, "driver_input"),
    (ASSIST_TORQUE, JOINT_STATE, "eps_controller"),
    (MOTOR_COMMAND, JOINT_STATE, "eps_controller"),
    (MOTOR_STATE, JOINT_STATE, "steering_plant"),
    (STEERING_JOINTS, JOINT_STATE, "steering_plant"),
    (IMU, IMU_TYPE, "vehicle_body"),
    (FRONT_AXLE_WRENCH, WRENCH_STAMPED, "vehicle_body"),
    (REAR_AXLE_WRENCH, WRENCH_STAMPED, "vehicle_body"),
    (STEERING_AXIS_MOMENT, WRENCH_STAMPED, "vehicle_body"),
    (SLIP, JOINT_STATE, "vehicle_body"),
    (UNDERSTEER, JOINT_STATE, "vehicle_body"),
    (ODOM, ODOMETRY, "vehicle_body"),
)
#: The topics a run adds when its scenario has EPS faults (the steering_plant publishes them every step).
FAULT_TOPICS: tuple[tuple[str, str, str], ...] = ((FAULTS, JOINT_STATE, "steering_plant"),)
#: The topics a run adds when its controller has supervision (the eps_controller publishes them every step;
#: an external controller may publish its own status there).
STATUS_TOPICS: tuple[tuple[str, str, str], ...] = ((STATUS, JOINT_STATE, "eps_controller"),)
#: The topics a run adds when its controller checks the torque sensor's two channels against each other
#: (the steering_plant publishes the second every step; the first is /steering/joint_states' column effort).
SECOND_CHANNEL_TOPICS: tuple[tuple[str, str, str], ...] = ((TORQUE_SENSOR_2, JOINT_STATE, "steering_plant"),)
#: The topics a run adds when its scenario has vehicle-speed signal faults (the vehicle_body publishes the
#: signal every step; the controller then reads the speed from it instead of the odometry).
SPEED_SIGNAL_TOPICS: tuple[tuple[str, str, str], ...] = ((SPEED_SIGNAL, TWIST_STAMPED, "vehicle_body"),)
#: The topics a run adds when its scenario has tyre or speed-signal faults (the vehicle_body publishes their
#: bit mask every step, as the steering_plant the EPS faults' on /eps/faults).
VEHICLE_FAULT_TOPICS: tuple[tuple[str, str, str], ...] = ((VEHICLE_FAULTS, JOINT_STATE, "vehicle_body"),)
#: The topics a run adds when its driver commands a longitudinal force (the longitudinal DOF: the driver_input
#: publishes it every step, before /driver/speed_command; the vehicle_body reads it instead of the speed).
LONGITUDINAL_TOPICS: tuple[tuple[str, str, str], ...] = ((LONGITUDINAL_COMMAND, WRENCH_STAMPED, "driver_input"),)
#: Every topic the simulator can publish (the type of each: the recorder, the bag readers, the layouts).
EVERY_TOPIC = ALL_TOPICS + FAULT_TOPICS + STATUS_TOPICS + SECOND_CHANNEL_TOPICS + SPEED_SIGNAL_TOPICS \
    + VEHICLE_FAULT_TOPICS + LONGITUDINAL_TOPICS


def recorded_topics(with_faults: bool, with_status: bool = False, with_second_channel: bool = False,
                    with_speed_signal: bool = False, with_vehicle_faults: bool = False,
                    with_longitudinal: bool = False) -> list[str]:
    """The recorder's default topics: ALL_TOPICS, FAULT_TOPICS for a scenario with EPS faults,
    STATUS_TOPICS for a controller with supervision, SECOND_CHANNEL_TOPICS for a channel check,
    SPEED_SIGNAL_TOPICS for vehicle-speed signal faults, VEHICLE_FAULT_TOPICS for any vehicle faults,
    LONGITUDINAL_TOPICS for a driver with a longitudinal command."""
    table = ALL_TOPICS + (FAULT_TOPICS if with_faults else ()) + (STATUS_TOPICS if with_status else ()) \
        + (SECOND_CHANNEL_TOPICS if with_second_channel else ()) + (SPEED_SIGNAL_TOPICS if with_speed_signal else ()) \
        + (VEHICLE_FAULT_TOPICS if with_vehicle_faults else ()) + (LONGITUDINAL_TOPICS if with_longitudinal else ())
    return [t for t, _, _ in table]


def run_topics(scenario, replaced: Collection[str] = (), required: Collection[str] = ()) -> list[str]:
    """The topics a run of ``scenario`` (eps_sim.scenario.Scenario) has every step: the recorder's default.
    ``replaced``: built-in nodes a user's node stands in for (an external controller for eps_controller):
    of their topics only those ``required`` of the stand-in (sim_clock's list, e.g. /eps/motor_command);
    the others (:func:`optional_topics`) only the built-in node is sure to publish."""
    from ..control.supervision import checks_two_channels
    from ..driver import make_driver_config
    from ..faults import has_eps_faults, has_speed_signal_faults, has_vehicle_faults
    supervision = scenario.controller_params().supervision
    names = recorded_topics(with_faults=has_eps_faults(scenario.faults),
                            with_status=supervision is not None,
                            with_second_channel=checks_two_channels(supervision),
                            with_speed_signal=has_speed_signal_faults(scenario.faults),
                            with_vehicle_faults=has_vehicle_faults(scenario.faults),
                            with_longitudinal=make_driver_config(scenario.driver, str(scenario.path)).longitudinal
                            is not None)
    optional = optional_topics(replaced, required)
    return [t for t in names if t not in optional]


def optional_topics(replaced: Collection[str], required: Collection[str] = ()) -> tuple[str, ...]:
    """The topics of the built-in nodes ``replaced`` that are not ``required`` of their stand-ins (an
    external controller's assist torque and status): recorded if they come, not waited for."""
    return tuple(t for t, _, publisher in EVERY_TOPIC if publisher in replaced and t not in required)

__all__ = [name for name in dir() if name.isupper()] + ["optional_topics", "recorded_topics", "run_topics"]
