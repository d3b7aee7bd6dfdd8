"""eps_controller: the column-EPS assist law, as a lockstep participant.

Inputs (stamped k-1): /steering/joint_states (torsion-bar torque = column effort, column angle
and rate), /steering/motor (current), /vehicle/odom (speed). Outputs (stamped k):
/eps/assist_torque (telemetry), then /eps/motor_command (the topic sim_clock waits for).
Replace this node by your own controller: see README "External controllers".
``ros2 run eps_sim eps_controller``.
"""
from __future__ import annotations

from typing import Any, List

from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from ..lockstep.participant import InputSpec
from ..parts import ControllerPart
from . import topics
from .common import run_node
from .participant_node import ParticipantNode


class EpsControllerNode(ParticipantNode):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("eps_controller", **kwargs)
        self.part = ControllerPart(self.scenario)
        self.declare_parameter("output", self.part.output_mode)  # read-only information: current | voltage
        self.start([
            InputSpec(JointState, topics.STEERING_JOINTS, validate=topics.joint_state_validator(
                topics.STEERING_JOINT_NAMES, ("position", "velocity", "effort"))),
            InputSpec(Vector3Stamped, topics.MOTOR_STATE, validate=topics.vector3_validator),
            InputSpec(Odometry, topics.ODOM, validate=topics.odometry_validator),
        ])
        self.pub_assist = self.output(JointState, topics.ASSIST_TORQUE)
        self.pub_command = self.output(JointState, topics.MOTOR_COMMAND)
        self.msg_assist = JointState()
        self.msg_assist.name = list(topics.ASSIST_COMPONENTS)
        self.msg_command = JointState()
        self.msg_command.name = list(topics.MOTOR_JOINT)

    def compute(self, k: int, inputs: List[Any]) -> None:
        part = self.part
        if k > 0:
            joints, motor, odom = inputs
            part.torsion_bar_torque = joints.effort[1]
            part.column_angle = joints.position[1]
            part.column_rate = joints.velocity[1]
            part.motor_current = motor.vector.x
            part.vehicle_speed = odom.twist.twist.linear.x
            part.step(k)
        m = self.msg_assist
        m.effort = [part.assist_torque, part.boost_component, part.damping_component, part.return_component,
                    part.inertia_component]
        self.pub_assist.publish(m)
        self.msg_command.effort = [part.motor_command]
        self.pub_command.publish(self.msg_command)


def main(args=None) -> int:
    return run_node(EpsControllerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
