"""eps_controller: the column-EPS assist law, as a lockstep participant.

Inputs (stamped k-1): /steering/joint_states (torsion-bar torque = column effort, column angle
and rate), /steering/motor (current), /vehicle/odom (speed; /vehicle/speed_signal instead in a scenario
with vehicle-speed signal faults), and /steering/torque_sensor_2 (the sensor's second channel) for a
supervision that compares the two. Outputs (stamped k):
/eps/assist_torque (telemetry), /eps/status (a controller file with supervision), then
/eps/motor_command (the topic sim_clock waits for).
Replace this node by your own controller: see README "External controllers".
``ros2 run eps_sim eps_controller``.
"""
from __future__ import annotations

from typing import Any, List

from ..batch.engine import build_parts
from . import codecs
from .exchange import InputSlots, Publication
from .common import declare_checked, declare_parameter_sets, read_only, run_node
from .participant_node import ParticipantNode


class EpsControllerNode(ParticipantNode):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("eps_controller", **kwargs)
        declare_parameter_sets(self, self.scenario, ("vehicle.steering", "controller"))
        _, self.part, _, _ = build_parts(self.scenario, upto="controller")   # (in the initial state)
        declare_checked(self, "output", self.part.output_mode, read_only(
            "information: the controller file's motor command, current | voltage"))
        unread = self.part.unread_inputs
        taken = (codecs.steering_joints(), codecs.motor_state())
        taken += (codecs.odom(),) if "vehicle_speed" not in unread else (codecs.speed_signal(),)   # speed faults
        if "torsion_bar_torque_2" not in unread:    # a supervision comparing the sensor's channels
            taken += (codecs.torque_sensor_2(),)
        self.inputs = InputSlots("controller", taken, handwheel_mode="", unread=self.part.unread_inputs)
        self.start([self.raw_input(codec) for codec in taken])
        self.assist = Publication(codecs.assist_torque(), "controller")
        self.command = Publication(codecs.motor_command(), "controller")
        self.pub_assist = self.raw_output(self.assist.codec)
        # the supervision's telemetry, when the controller file has supervision
        self.status = Publication(codecs.eps_status(), "controller") if self.part.supervisor is not None else None
        self.pub_status = self.raw_output(self.status.codec) if self.status is not None else None
        self.pub_command = self.raw_output(self.command.codec)  # last: the topic sim_clock waits for

    def compute(self, k: int, inputs: List[Any]) -> None:
        part = self.part
        if k > 0:
            self.inputs.fill(inputs, part)
            part.step(k)
        sec, nsec = self.lockstep.stamp_sec_nsec
        self.pub_assist.publish_serialized(self.assist.encode(sec, nsec, part))
        if self.status is not None:
            self.pub_status.publish_serialized(self.status.encode(sec, nsec, part))
        self.pub_command.publish_serialized(self.command.encode(sec, nsec, part))


def main(args=None) -> int:
    return run_node(EpsControllerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
