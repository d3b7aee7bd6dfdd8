"""driver_input: manoeuvres or the path-following driver, as a lockstep participant.

Open-loop manoeuvres need no inputs; the closed-loop driver (``path:``) reads /vehicle/odom and
/steering/joint_states stamped k-1. Outputs (stamped k): /driver/handwheel_command (angle mode:
position and velocity; torque mode: effort), then /driver/speed_command (the topic sim_clock
waits for). ``ros2 run eps_sim driver_input``.
"""
from __future__ import annotations

from typing import Any, List

from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from ..lockstep.participant import InputSpec
from ..parts import DriverPart
from ..parts.frames import yaw_from_quaternion
from . import topics
from .common import run_node
from .participant_node import ParticipantNode


class DriverInputNode(ParticipantNode):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("driver_input", **kwargs)
        self.part = DriverPart(self.scenario)
        self.closed_loop = self.part.driver.config.closed_loop
        inputs = []
        if self.closed_loop:
            inputs = [InputSpec(Odometry, topics.ODOM, validate=topics.odometry_validator),
                      InputSpec(JointState, topics.STEERING_JOINTS, validate=topics.joint_state_validator(
                          topics.STEERING_JOINT_NAMES, ("position", "velocity", "effort")))]
        self.start(inputs)
        self.pub_handwheel = self.output(JointState, topics.HANDWHEEL_COMMAND)
        self.pub_speed = self.output(TwistStamped, topics.SPEED_COMMAND)
        self.msg_handwheel = JointState()
        self.msg_handwheel.name = list(topics.HANDWHEEL_JOINT)
        self.msg_speed = TwistStamped()
        self.msg_speed.header.frame_id = topics.BASE_FRAME
        self.angle_mode = self.part.mode == "angle"

    def compute(self, k: int, inputs: List[Any]) -> None:
        part = self.part
        if k > 0:
            if self.closed_loop:
                odom, joints = inputs
                o = part.obs
                pose = odom.pose.pose
                q = pose.orientation
                o.x, o.y = pose.position.x, pose.position.y
                o.psi = yaw_from_quaternion(q.x, q.y, q.z, q.w)
                twist = odom.twist.twist
                o.speed, o.v, o.r = twist.linear.x, twist.linear.y, twist.angular.z
                o.handwheel_angle, o.handwheel_rate = joints.position[0], joints.velocity[0]
            part.step(k)
        m = self.msg_handwheel
        if self.angle_mode:
            m.position = [part.handwheel_angle]
            m.velocity = [part.handwheel_rate]
        else:
            m.effort = [part.handwheel_torque]
        self.pub_handwheel.publish(m)
        self.msg_speed.twist.linear.x = part.speed
        self.pub_speed.publish(self.msg_speed)


def main(args=None) -> int:
    return run_node(DriverInputNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
