"""driver_input: manoeuvres or the path-following driver, as a lockstep participant.

Open-loop manoeuvres need no inputs; the closed-loop driver (``path:``) reads /vehicle/odom and
/steering/joint_states stamped k-1. Outputs (stamped k): /driver/handwheel_command (angle mode:
position and velocity; torque mode: effort), then /driver/speed_command (the topic sim_clock
waits for). ``ros2 run eps_sim driver_input``.
"""
from __future__ import annotations

from typing import Any, List

from ..parts import DriverPart
from ..parts.frames import yaw_from_quaternion
from . import codecs
from .common import declare_parameter_sets, run_node
from .participant_node import ParticipantNode


class DriverInputNode(ParticipantNode):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("driver_input", **kwargs)
        declare_parameter_sets(self, self.scenario, ("vehicle.steering", "driver"))
        self.part = DriverPart(self.scenario)
        self.closed_loop = self.part.driver.config.closed_loop
        self.angle_mode = self.part.mode == "angle"
        self.c_odom, self.c_joints = codecs.odom(), codecs.steering_joints()
        self.start([self.raw_input(self.c_odom), self.raw_input(self.c_joints)] if self.closed_loop else [])
        self.c_handwheel, self.c_speed = codecs.handwheel_command(self.part.mode), codecs.speed_command()
        self.pub_handwheel = self.raw_output(self.c_handwheel)
        self.pub_speed = self.raw_output(self.c_speed)  # last: the topic sim_clock waits for

    def compute(self, k: int, inputs: List[Any]) -> None:
        part = self.part
        if k > 0:
            if self.closed_loop:
                odom = self.c_odom.decode(inputs[0])
                joints = self.c_joints.decode(inputs[1])
                o = part.obs
                o.x, o.y = odom[2], odom[3]
                o.psi = yaw_from_quaternion(odom[5], odom[6], odom[7], odom[8])
                o.speed, o.v, o.r = odom[9], odom[10], odom[14]
                o.handwheel_angle, o.handwheel_rate = joints[2], joints[6]
            part.step(k)
        sec, nsec = self.lockstep.stamp_sec_nsec
        if self.angle_mode:
            data = self.c_handwheel.encode(sec, nsec, part.handwheel_angle, part.handwheel_rate)
        else:
            data = self.c_handwheel.encode(sec, nsec, part.handwheel_torque)
        self.pub_handwheel.publish_serialized(data)
        self.pub_speed.publish_serialized(self.c_speed.encode(sec, nsec, part.speed, 0.0, 0.0, 0.0, 0.0, 0.0))


def main(args=None) -> int:
    return run_node(DriverInputNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
