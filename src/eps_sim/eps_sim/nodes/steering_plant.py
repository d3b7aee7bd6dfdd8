"""steering_plant: handwheel, torsion bar, column and assist motor, as a lockstep participant.

Inputs (stamped k-1): /driver/handwheel_command, /eps/motor_command, /vehicle/steering_axis_moment
(and /vehicle/imu when a fault's conditional start names the lateral acceleration).
Outputs (stamped k): /steering/motor, /steering/torque_sensor_2 (for a controller that checks the
sensor's two channels), /eps/faults (a scenario with EPS faults: eps_sim.faults), then
/steering/joint_states (the topic sim_clock waits for). ``ros2 run eps_sim steering_plant``.
"""
from __future__ import annotations

from typing import Any, List

from ..control.supervision import checks_two_channels
from ..driver import make_driver_config
from ..faults import PLANT_FAULTS, owned_prefixes
from ..batch.engine import build_parts
from . import codecs
from .exchange import InputSlots, Publication
from .common import declare_parameter_sets, run_node
from .participant_node import ParticipantNode


class SteeringPlantNode(ParticipantNode):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("steering_plant", **kwargs)
        scenario = self.scenario
        declare_parameter_sets(self, scenario, ("vehicle.steering", *owned_prefixes(scenario.faults, PLANT_FAULTS)))
        self.handwheel_mode = make_driver_config(scenario.driver, str(scenario.path)).mode
        _, _, self.part, _ = build_parts(scenario, upto="plant")   # (in the initial state)
        self.column = self.part.column
        taken = (codecs.handwheel_command(self.handwheel_mode), codecs.motor_command(), codecs.steering_axis_moment())
        if "lateral_acceleration" not in self.part.unread_inputs:     # a fault's conditional start reads a_y
            taken += (codecs.vehicle_imu(),)
        self.inputs = InputSlots("plant", taken, self.handwheel_mode, unread=self.part.unread_inputs)
        self.start([self.raw_input(codec) for codec in taken])
        self.motor = Publication(codecs.motor_state(), "plant")
        # the joints' efforts: the handwheel, torsion-bar and motor torques, and the moment on the road wheels
        self.joints = Publication(codecs.steering_joints(), "plant", named=("effort_road_wheel",))
        self.pub_motor = self.raw_output(self.motor.codec)
        # the active EPS faults' bit mask, when the scenario has such faults (eps_sim.faults)
        self.fault_mask = Publication(codecs.eps_faults(), "plant", named=("position_active_faults",)) \
            if self.part.faults is not None else None
        self.pub_faults = self.raw_output(self.fault_mask.codec) if self.fault_mask is not None else None
        # the torque sensor's second channel, for a controller whose supervision compares the two
        self.second_channel = Publication(codecs.torque_sensor_2(), "plant") \
            if checks_two_channels(scenario.controller_params().supervision) else None
        self.pub_second_channel = self.raw_output(self.second_channel.codec) if self.second_channel else None
        self.pub_joints = self.raw_output(self.joints.codec)  # last: the topic sim_clock waits for

    def compute(self, k: int, inputs: List[Any]) -> None:
        part = self.part
        if k > 0:
            self.inputs.fill(inputs, part)
            part.step(k)
        column = self.column
        sec, nsec = self.lockstep.stamp_sec_nsec
        self.pub_motor.publish_serialized(self.motor.encode(sec, nsec, column))
        if self.second_channel is not None:
            self.pub_second_channel.publish_serialized(self.second_channel.encode(sec, nsec, column))
        if self.fault_mask is not None:
            self.pub_faults.publish_serialized(self.fault_mask.encode(
                sec, nsec, column, position_active_faults=part.faults.active_faults))
        self.pub_joints.publish_serialized(self.joints.encode(
            sec, nsec, column, effort_road_wheel=part.steering_axis_moment))


def main(args=None) -> int:
    return run_node(SteeringPlantNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
