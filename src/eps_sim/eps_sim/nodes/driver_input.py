"""driver_input: manoeuvres or the path-following driver, as a lockstep participant.

Open-loop manoeuvres need no inputs; the closed-loop driver (``path:``) reads /vehicle/odom and
/steering/joint_states stamped k-1. Outputs (stamped k): /driver/handwheel_command (angle mode:
position and velocity; torque mode: effort), /driver/longitudinal_command (a driver with a
longitudinal command: force.x, the longitudinal DOF), then /driver/speed_command (the topic
sim_clock waits for). ``ros2 run eps_sim driver_input``.
"""
from __future__ import annotations

from typing import Any, List

from ..batch.engine import build_parts
from . import codecs
from .exchange import InputSlots, Publication, zeros
from .common import declare_parameter_sets, run_node
from .participant_node import ParticipantNode


class DriverInputNode(ParticipantNode):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("driver_input", **kwargs)
        declare_parameter_sets(self, self.scenario, ("vehicle.steering", "driver"))
        self.part, _, _, _ = build_parts(self.scenario, upto="driver")   # (in the initial state)
        self.closed_loop = self.part.driver.config.closed_loop
        taken = (codecs.odom(), codecs.steering_joints()) if self.closed_loop else ()
        self.inputs = InputSlots("driver", taken, self.part.mode, unread=self.part.unread_inputs)
        self.start([self.raw_input(codec) for codec in taken])
        self.handwheel = Publication(codecs.handwheel_command(self.part.mode), "driver")
        self.speed = Publication(codecs.speed_command(), "driver",   # the forward speed alone
                                 zeros("linear_y", "linear_z", "angular_x", "angular_y", "angular_z"))
        self.pub_handwheel = self.raw_output(self.handwheel.codec)
        self.longitudinal = None            # the longitudinal DOF's force command, when the driver has one
        if self.part.longitudinal is not None:
            self.longitudinal = Publication(codecs.longitudinal_command(), "driver",
                                            zeros("force_y", "force_z", "torque_x", "torque_y", "torque_z"))
            self.pub_longitudinal = self.raw_output(self.longitudinal.codec)
        self.pub_speed = self.raw_output(self.speed.codec)  # last: the topic sim_clock waits for

    def compute(self, k: int, inputs: List[Any]) -> None:
        part = self.part
        if k > 0:
            self.inputs.fill(inputs, part)
            part.step(k)
        sec, nsec = self.lockstep.stamp_sec_nsec
        self.pub_handwheel.publish_serialized(self.handwheel.encode(sec, nsec, part))
        if self.longitudinal is not None:
            self.pub_longitudinal.publish_serialized(self.longitudinal.encode(sec, nsec, part))
        self.pub_speed.publish_serialized(self.speed.encode(sec, nsec, part))


def main(args=None) -> int:
    return run_node(DriverInputNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
