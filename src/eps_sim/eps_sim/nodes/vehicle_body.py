"""vehicle_body: the 2-DOF or 3-DOF vehicle with its tyres, as a lockstep participant.

Inputs (stamped k-1): /steering/joint_states (road_wheel position = delta), /driver/speed_command.
Outputs (stamped k): /vehicle/imu, axle wrenches, steering-axis moment, slip, understeer, and
last /vehicle/odom (the topic sim_clock waits for). ``ros2 run eps_sim vehicle_body``.
"""
from __future__ import annotations

import dataclasses
from typing import Any, List

from geometry_msgs.msg import TwistStamped, Vector3Stamped, WrenchStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Imu, JointState

from ..lockstep.participant import InputSpec
from ..parts import VehiclePart
from ..parts.frames import quaternion_from_roll_yaw
from . import topics
from .common import declare_quantities, run_node
from .participant_node import ParticipantNode

VEHICLE_SECTIONS = ("body", "tyres", "roll_kinematics", "suspension", "roll")


def declare_vehicle(node, vehicle):
    """Declare the body/tyre/roll quantities of ``vehicle`` as ROS parameters ``vehicle.<section>.<name>``."""
    changes = {}
    for section in VEHICLE_SECTIONS:
        value = getattr(vehicle, section)
        if value is not None:
            changes[section] = declare_quantities(node, f"vehicle.{section}", value)
    return dataclasses.replace(vehicle, **changes)


class VehicleBodyNode(ParticipantNode):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("vehicle_body", **kwargs)
        scenario = dataclasses.replace(self.scenario, vehicle=declare_vehicle(self, self.scenario.vehicle))
        from ..driver import make_driver_config
        initial_speed = make_driver_config(scenario.driver, str(scenario.path)).speed.speed(0.0)
        self.part = VehiclePart(scenario, initial_speed)
        self.body = self.part.body
        self.axle_loads = scenario.vehicle.body.static_axle_loads()
        self.gravity = scenario.vehicle.body.gravity
        self.start([
            InputSpec(JointState, topics.STEERING_JOINTS, validate=topics.joint_state_validator(
                topics.STEERING_JOINT_NAMES, ("position", "velocity", "effort"))),
            InputSpec(TwistStamped, topics.SPEED_COMMAND, validate=topics.speed_command_validator),
        ])
        self.pub_imu = self.output(Imu, topics.IMU)
        self.pub_front = self.output(WrenchStamped, topics.FRONT_AXLE_WRENCH)
        self.pub_rear = self.output(WrenchStamped, topics.REAR_AXLE_WRENCH)
        self.pub_moment = self.output(WrenchStamped, topics.STEERING_AXIS_MOMENT)
        self.pub_slip = self.output(Vector3Stamped, topics.SLIP)
        self.pub_understeer = self.output(Vector3Stamped, topics.UNDERSTEER)
        self.pub_odom = self.output(Odometry, topics.ODOM)
        self.msg_odom = Odometry()
        self.msg_odom.header.frame_id = topics.ODOM_FRAME
        self.msg_odom.child_frame_id = topics.BASE_FRAME
        self.msg_imu = Imu()
        self.msg_imu.header.frame_id = topics.BASE_FRAME
        self.msg_front = WrenchStamped()
        self.msg_front.header.frame_id = "front_axle"
        self.msg_rear = WrenchStamped()
        self.msg_rear.header.frame_id = "rear_axle"
        self.msg_moment = WrenchStamped()
        self.msg_moment.header.frame_id = "front_axle"
        self.msg_slip = Vector3Stamped()
        self.msg_slip.header.frame_id = topics.BASE_FRAME
        self.msg_understeer = Vector3Stamped()
        self.msg_understeer.header.frame_id = topics.BASE_FRAME

    def compute(self, k: int, inputs: List[Any]) -> None:
        part = self.part
        if k > 0:
            joints, speed = inputs
            part.road_wheel_angle = joints.position[3]
            part.speed = speed.twist.linear.x
            part.step(k)
        b = self.body
        qx, qy, qz, qw = quaternion_from_roll_yaw(b.phi, b.psi)

        m = self.msg_imu
        q = m.orientation
        q.x, q.y, q.z, q.w = qx, qy, qz, qw
        w = m.angular_velocity
        w.x, w.y, w.z = b.phi_dot, 0.0, b.r
        a = m.linear_acceleration
        a.x, a.y, a.z = 0.0, b.a_y, self.gravity
        self.pub_imu.publish(m)

        for msg, fy, fz, mz, pub in ((self.msg_front, b.F_yf, self.axle_loads[0], b.M_zf, self.pub_front),
                                     (self.msg_rear, b.F_yr, self.axle_loads[1], b.M_zr, self.pub_rear)):
            f = msg.wrench.force
            f.y, f.z = fy, fz
            msg.wrench.torque.z = mz
            pub.publish(msg)

        m = self.msg_moment
        m.wrench.force.y = b.F_yf
        m.wrench.torque.z = b.steering_axis_moment
        self.pub_moment.publish(m)

        v = self.msg_slip.vector
        v.x, v.y, v.z = b.alpha_f, b.alpha_r, b.beta
        self.pub_slip.publish(self.msg_slip)

        v = self.msg_understeer.vector
        v.x, v.y, v.z = b.understeer_angle, b.road_wheel_angle, b.road_wheel_angle - b.understeer_angle
        self.pub_understeer.publish(self.msg_understeer)

        o = self.msg_odom
        p = o.pose.pose
        p.position.x, p.position.y = b.x, b.y
        q = p.orientation
        q.x, q.y, q.z, q.w = qx, qy, qz, qw
        t = o.twist.twist
        t.linear.x, t.linear.y = b.speed, b.v
        t.angular.x, t.angular.z = b.phi_dot, b.r
        self.pub_odom.publish(o)


def main(args=None) -> int:
    return run_node(VehicleBodyNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
