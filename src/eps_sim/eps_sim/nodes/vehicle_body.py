"""vehicle_body: the 2-DOF or 3-DOF vehicle with its tyres, as a lockstep participant.

Inputs (stamped k-1): /steering/joint_states (road_wheel position = delta), /driver/speed_command
(/driver/longitudinal_command instead with the longitudinal DOF: the speed is then the body's state).
Outputs (stamped k): /vehicle/imu, axle wrenches, steering-axis moment, slip, understeer,
/vehicle/speed_signal and /vehicle/faults (a scenario with such faults: eps_sim.faults), and
last /vehicle/odom (the topic sim_clock waits for); odom -> base_link on /tf every ``tf_period`` steps
where tf2_msgs is installed (not a lockstep output). ``ros2 run eps_sim vehicle_body``.
"""
from __future__ import annotations

from typing import Any, List

from geometry_msgs.msg import TransformStamped
from rclpy.qos import QoSProfile

from ..lockstep import protocol
from ..batch.engine import build_parts
from ..parts.frames import quaternion_from_roll_yaw
from . import codecs, topics
from ..faults import VEHICLE_FAULTS, has_speed_signal_faults, owned_prefixes
from .exchange import InputSlots, Publication, zeros
from .common import declare_int, declare_parameter_sets, run_node
from .participant_node import ParticipantNode

try:        # in a ROS install and the Docker image; not among the PyPI wheels
    from tf2_msgs.msg import TFMessage
except ImportError:
    TFMessage = None

#: tf2_ros.TransformBroadcaster's profile: reliable, volatile, depth 100
TF_QOS = QoSProfile(depth=100)

#: The parameter sets the body uses: the car but its steering, and the driver's speed (the initial speed).
PARAMETER_SETS = ("vehicle.body", "vehicle.tyres", "vehicle.roll_kinematics", "vehicle.suspension", "vehicle.roll",
                  "vehicle.longitudinal", "driver.speed")


class VehicleBodyNode(ParticipantNode):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("vehicle_body", **kwargs)
        scenario = self.scenario
        declare_parameter_sets(self, scenario, PARAMETER_SETS + owned_prefixes(scenario.faults, VEHICLE_FAULTS))
        _, _, _, self.part = build_parts(scenario)          # (in the scenario's initial state)
        self.body = self.part.body
        self.tf_period = declare_int(self, "tf_period", 10, 0, 1_000_000,
                                     "publish odom -> base_link on /tf every `tf_period` steps (0: never; "
                                     "needs tf2_msgs)")
        unread = self.part.unread_inputs
        taken = (codecs.steering_joints(),
                 codecs.speed_command() if "speed" not in unread else codecs.longitudinal_command())
        self.inputs = InputSlots("vehicle", taken, handwheel_mode="", unread=unread)
        self.start([self.raw_input(codec) for codec in taken])
        orientation = ("orientation_x", "orientation_y", "orientation_z", "orientation_w")
        # no pitch, a flat road: those fields are 0 (a_x is 0 too with a prescribed speed)
        imu_fixed = {**zeros("angular_velocity_y"),
                     "linear_acceleration_z": scenario.vehicle.body.gravity}   # specific force: +g at rest, z up
        self.imu = Publication(codecs.vehicle_imu(), "vehicle", imu_fixed, named=orientation)
        wrench_fixed = zeros("torque_x", "torque_y")
        self.front = Publication(codecs.axle_wrench(True), "vehicle", wrench_fixed)
        self.rear = Publication(codecs.axle_wrench(False), "vehicle", wrench_fixed)
        self.moment = Publication(codecs.steering_axis_moment(), "vehicle", {**wrench_fixed, **zeros("force_x", "force_z")})
        self.slip = Publication(codecs.slip(), "vehicle")
        self.understeer = Publication(codecs.understeer(), "vehicle", named=("position_kinematic_steer_angle",))   # l r/u
        self.odom = Publication(codecs.odom(), "vehicle", zeros("position_z", "linear_z", "angular_y"),
                                named=orientation)
        published = [self.imu, self.front, self.rear, self.moment, self.slip, self.understeer]
        if has_speed_signal_faults(scenario.faults):    # the vehicle-speed signal the EPS reads (eps_sim.faults)
            published.append(Publication(codecs.speed_signal(), "vehicle",
                                         zeros("linear_y", "linear_z", "angular_x", "angular_y", "angular_z")))
        self.faults = self.part.faults             # (None without tyre and speed-signal faults)
        if self.faults is not None:                # their bit mask (eps_sim.faults), as the plant's /eps/faults
            published.append(Publication(codecs.vehicle_faults(), "vehicle", named=("position_active_faults",)))
        self.publications = [(self.raw_output(p.codec), p) for p in (*published, self.odom)]
        self.tf = None
        if self.tf_period and TFMessage is None:
            self.get_logger().info("no /tf: tf2_msgs is not installed (it is in a ROS install and the Docker image)")
        elif self.tf_period:
            self.tf = self.create_publisher(TFMessage, protocol.ros_name(topics.TF), TF_QOS)

    def compute(self, k: int, inputs: List[Any]) -> None:
        part = self.part
        if k > 0:
            self.inputs.fill(inputs, part)
            part.step(k)
        body = self.body
        sec, nsec = self.lockstep.stamp_sec_nsec
        qx, qy, qz, qw = quaternion_from_roll_yaw(body.phi, body.psi)
        named = {"orientation_x": qx, "orientation_y": qy, "orientation_z": qz, "orientation_w": qw,
                 "position_kinematic_steer_angle": body.road_wheel_angle - body.understeer_angle}
        if self.faults is not None:
            named["position_active_faults"] = self.faults.active_faults
        for publisher, publication in self.publications:   # odometry last: the topic sim_clock waits for
            publisher.publish_serialized(publication.encode(sec, nsec, body, **named))
        if self.tf is not None and k % self.tf_period == 0:    # for RViz and Foxglove's 3D panel
            self.tf.publish(TFMessage(transforms=[odom_transform(sec, nsec, body.x, body.y, (qx, qy, qz, qw))]))


def odom_transform(sec: int, nsec: int, x: float, y: float, quaternion: tuple[float, float, float, float]):
    """The odom -> base_link transform of /tf: the pose /vehicle/odom carries (x, y; roll and yaw)."""
    t = TransformStamped()
    t.header.stamp.sec, t.header.stamp.nanosec = sec, nsec
    t.header.frame_id, t.child_frame_id = topics.ODOM_FRAME, topics.BASE_FRAME
    t.transform.translation.x, t.transform.translation.y = x, y
    r = t.transform.rotation
    r.x, r.y, r.z, r.w = quaternion
    return t


def main(args=None) -> int:
    return run_node(VehicleBodyNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
