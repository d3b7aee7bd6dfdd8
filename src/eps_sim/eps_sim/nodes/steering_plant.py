"""steering_plant: handwheel, torsion bar, column and assist motor, as a lockstep participant.

Inputs (stamped k-1): /driver/handwheel_command, /eps/motor_command, /vehicle/steering_axis_moment.
Outputs (stamped k): /steering/motor, then /steering/joint_states (the topic sim_clock waits
for). ``ros2 run eps_sim steering_plant``.
"""
from __future__ import annotations

import dataclasses
from typing import Any, List

from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from sensor_msgs.msg import JointState

from ..control import load_assist_params
from ..lockstep.participant import InputSpec
from ..parts import PlantPart
from ..parts.controller_part import MANUAL_CONTROLLER
from .. import paths
from ..driver import make_driver_config
from . import topics
from .common import declare_quantities, run_node
from .participant_node import ParticipantNode


class SteeringPlantNode(ParticipantNode):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("steering_plant", **kwargs)
        vehicle = self.scenario.vehicle
        steering = declare_quantities(self, "vehicle.steering", vehicle.steering)
        scenario = dataclasses.replace(self.scenario, vehicle=dataclasses.replace(vehicle, steering=steering))
        self.handwheel_mode = make_driver_config(scenario.driver, str(scenario.path)).mode
        controller = load_assist_params(scenario.controller_path or paths.config_dir() / MANUAL_CONTROLLER)
        self.part = PlantPart(scenario, handwheel_mode=self.handwheel_mode, motor_mode=controller.output)
        self.column = self.part.column
        angle = self.handwheel_mode == "angle"
        self.start([
            InputSpec(JointState, topics.HANDWHEEL_COMMAND, validate=topics.joint_state_validator(
                topics.HANDWHEEL_JOINT, ("position", "velocity") if angle else ("effort",))),
            InputSpec(JointState, topics.MOTOR_COMMAND,
                      validate=topics.joint_state_validator(topics.MOTOR_JOINT, ("effort",))),
            InputSpec(WrenchStamped, topics.STEERING_AXIS_MOMENT, validate=topics.wrench_validator),
        ])
        self.pub_motor = self.output(Vector3Stamped, topics.MOTOR_STATE)
        self.pub_joints = self.output(JointState, topics.STEERING_JOINTS)
        self.msg_motor = Vector3Stamped()
        self.msg_motor.header.frame_id = "assist_motor"
        self.msg_joints = JointState()
        self.msg_joints.name = list(topics.STEERING_JOINT_NAMES)

    def compute(self, k: int, inputs: List[Any]) -> None:
        part = self.part
        if k > 0:
            handwheel, motor, moment = inputs
            if self.handwheel_mode == "angle":
                part.handwheel_input = handwheel.position[0]
                part.handwheel_rate = handwheel.velocity[0]
            else:
                part.handwheel_input = handwheel.effort[0]
                part.handwheel_rate = 0.0  # unused in torque mode
            part.motor_input = motor.effort[0]
            part.steering_axis_moment = moment.wrench.torque.z
            part.step(k)
        c = self.column
        v = self.msg_motor.vector
        v.x, v.y, v.z = c.motor_current, c.motor_voltage, c.assist_torque_column
        self.pub_motor.publish(self.msg_motor)
        m = self.msg_joints
        m.position = [c.theta_h, c.theta_c, c.theta_m, c.road_wheel_angle]
        m.velocity = [c.omega_h, c.omega_c, c.omega_m, c.road_wheel_rate]
        m.effort = [c.handwheel_torque, c.torsion_bar_torque, c.motor_torque, part.steering_axis_moment]
        self.pub_joints.publish(m)


def main(args=None) -> int:
    return run_node(SteeringPlantNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
