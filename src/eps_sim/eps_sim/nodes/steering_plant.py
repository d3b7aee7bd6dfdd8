"""steering_plant: handwheel, torsion bar, column and assist motor, as a lockstep participant.

Inputs (stamped k-1): /driver/handwheel_command, /eps/motor_command, /vehicle/steering_axis_moment.
Outputs (stamped k): /steering/motor, then /steering/joint_states (the topic sim_clock waits
for). ``ros2 run eps_sim steering_plant``.
"""
from __future__ import annotations

from typing import Any, List

from ..driver import make_driver_config
from ..parts import PlantPart
from . import codecs
from .common import declare_parameter_sets, run_node
from .participant_node import ParticipantNode


class SteeringPlantNode(ParticipantNode):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("steering_plant", **kwargs)
        scenario = self.scenario
        declare_parameter_sets(self, scenario, ("vehicle.steering",))
        self.handwheel_mode = make_driver_config(scenario.driver, str(scenario.path)).mode
        motor_mode = scenario.controller_params().output
        self.part = PlantPart(scenario, handwheel_mode=self.handwheel_mode, motor_mode=motor_mode)
        self.column = self.part.column
        self.c_handwheel, self.c_motor = codecs.handwheel_command(self.handwheel_mode), codecs.motor_command()
        self.c_moment = codecs.steering_axis_moment()
        self.start([self.raw_input(self.c_handwheel), self.raw_input(self.c_motor), self.raw_input(self.c_moment)])
        self.c_motor_state, self.c_joints = codecs.motor_state(), codecs.steering_joints()
        self.pub_motor = self.raw_output(self.c_motor_state)
        self.pub_joints = self.raw_output(self.c_joints)  # last: the topic sim_clock waits for
        self.angle_mode = self.handwheel_mode == "angle"

    def compute(self, k: int, inputs: List[Any]) -> None:
        part = self.part
        if k > 0:
            handwheel = self.c_handwheel.decode(inputs[0])
            if self.angle_mode:
                part.handwheel_input, part.handwheel_rate = handwheel[2], handwheel[3]
            else:
                part.handwheel_input, part.handwheel_rate = handwheel[2], 0.0  # rate unused in torque mode
            part.motor_input = self.c_motor.decode(inputs[1])[2]
            part.steering_axis_moment = self.c_moment.decode(inputs[2])[7]  # torque.z
            part.step(k)
        c = self.column
        sec, nsec = self.lockstep.stamp_sec_nsec
        self.pub_motor.publish_serialized(self.c_motor_state.encode(
            sec, nsec, c.motor_current, c.motor_voltage, c.assist_torque_column))
        self.pub_joints.publish_serialized(self.c_joints.encode(
            sec, nsec, c.theta_h, c.theta_c, c.theta_m, c.road_wheel_angle,
            c.omega_h, c.omega_c, c.omega_m, c.road_wheel_rate,
            c.handwheel_torque, c.torsion_bar_torque, c.motor_torque, part.steering_axis_moment))


def main(args=None) -> int:
    return run_node(SteeringPlantNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
