"""eps_controller: the column-EPS assist law, as a lockstep participant.

Inputs (stamped k-1): /steering/joint_states (torsion-bar torque = column effort, column angle
and rate), /steering/motor (current), /vehicle/odom (speed). Outputs (stamped k):
/eps/assist_torque (telemetry), then /eps/motor_command (the topic sim_clock waits for).
Replace this node by your own controller: see README "External controllers".
``ros2 run eps_sim eps_controller``.
"""
from __future__ import annotations

from typing import Any, List

from ..parts import ControllerPart
from . import codecs
from .common import declare_checked, declare_parameter_sets, read_only, run_node
from .participant_node import ParticipantNode


class EpsControllerNode(ParticipantNode):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("eps_controller", **kwargs)
        declare_parameter_sets(self, self.scenario, ("vehicle.steering", "controller"))
        self.part = ControllerPart(self.scenario)
        declare_checked(self, "output", self.part.output_mode, read_only(
            "information: the controller file's motor command, current | voltage"))
        self.c_joints, self.c_motor, self.c_odom = codecs.steering_joints(), codecs.motor_state(), codecs.odom()
        self.start([self.raw_input(self.c_joints), self.raw_input(self.c_motor), self.raw_input(self.c_odom)])
        self.c_assist, self.c_command = codecs.assist_torque(), codecs.motor_command()
        self.pub_assist = self.raw_output(self.c_assist)
        self.pub_command = self.raw_output(self.c_command)  # last: the topic sim_clock waits for

    def compute(self, k: int, inputs: List[Any]) -> None:
        part = self.part
        if k > 0:
            joints = self.c_joints.decode(inputs[0])
            part.column_angle = joints[3]          # position of joint column
            part.column_rate = joints[7]           # velocity of joint column
            part.torsion_bar_torque = joints[11]   # effort of joint column = torsion-bar torque
            part.motor_current = self.c_motor.decode(inputs[1])[2]
            part.vehicle_speed = self.c_odom.decode(inputs[2])[9]  # twist.linear.x
            part.step(k)
        sec, nsec = self.lockstep.stamp_sec_nsec
        self.pub_assist.publish_serialized(self.c_assist.encode(
            sec, nsec, part.assist_torque, part.boost_component, part.damping_component, part.return_component,
            part.inertia_component))
        self.pub_command.publish_serialized(self.c_command.encode(sec, nsec, part.motor_command))


def main(args=None) -> int:
    return run_node(EpsControllerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
