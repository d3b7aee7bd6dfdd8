"""vehicle_body: the 2-DOF or 3-DOF vehicle with its tyres, as a lockstep participant.

Inputs (stamped k-1): /steering/joint_states (road_wheel position = delta), /driver/speed_command.
Outputs (stamped k): /vehicle/imu, axle wrenches, steering-axis moment, slip, understeer, and
last /vehicle/odom (the topic sim_clock waits for). ``ros2 run eps_sim vehicle_body``.
"""
from __future__ import annotations

from typing import Any, List

from ..driver import make_driver_config
from ..parts import VehiclePart
from ..parts.frames import quaternion_from_roll_yaw
from . import codecs
from .common import declare_parameter_sets, run_node
from .participant_node import ParticipantNode

#: The parameter sets the body uses: the car but its steering, and the driver's speed (the initial speed).
PARAMETER_SETS = ("vehicle.body", "vehicle.tyres", "vehicle.roll_kinematics", "vehicle.suspension", "vehicle.roll",
                  "driver.speed")


class VehicleBodyNode(ParticipantNode):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("vehicle_body", **kwargs)
        scenario = self.scenario
        declare_parameter_sets(self, scenario, PARAMETER_SETS)
        initial_speed = make_driver_config(scenario.driver, str(scenario.path)).speed.speed(0.0)
        self.part = VehiclePart(scenario, initial_speed)
        self.body = self.part.body
        self.axle_loads = scenario.vehicle.body.static_axle_loads()
        self.gravity = scenario.vehicle.body.gravity
        self.c_joints, self.c_speed = codecs.steering_joints(), codecs.speed_command()
        self.start([self.raw_input(self.c_joints), self.raw_input(self.c_speed)])
        self.c_imu, self.c_front, self.c_rear = codecs.vehicle_imu(), codecs.axle_wrench(True), codecs.axle_wrench(False)
        self.c_moment, self.c_slip, self.c_understeer = codecs.steering_axis_moment(), codecs.slip(), codecs.understeer()
        self.c_odom = codecs.odom()
        self.pub_imu = self.raw_output(self.c_imu)
        self.pub_front = self.raw_output(self.c_front)
        self.pub_rear = self.raw_output(self.c_rear)
        self.pub_moment = self.raw_output(self.c_moment)
        self.pub_slip = self.raw_output(self.c_slip)
        self.pub_understeer = self.raw_output(self.c_understeer)
        self.pub_odom = self.raw_output(self.c_odom)  # last: the topic sim_clock waits for

    def compute(self, k: int, inputs: List[Any]) -> None:
        part = self.part
        if k > 0:
            joints = self.c_joints.decode(inputs[0])
            part.road_wheel_angle = joints[5]          # position of joint road_wheel
            part.speed = self.c_speed.decode(inputs[1])[2]
            part.step(k)
        b = self.body
        sec, nsec = self.lockstep.stamp_sec_nsec
        qx, qy, qz, qw = quaternion_from_roll_yaw(b.phi, b.psi)
        self.pub_imu.publish_serialized(self.c_imu.encode(
            sec, nsec, qx, qy, qz, qw, b.phi_dot, 0.0, b.r, 0.0, b.a_y, self.gravity))
        fz_front, fz_rear = self.axle_loads
        self.pub_front.publish_serialized(self.c_front.encode(sec, nsec, 0.0, b.F_yf, fz_front, 0.0, 0.0, b.M_zf))
        self.pub_rear.publish_serialized(self.c_rear.encode(sec, nsec, 0.0, b.F_yr, fz_rear, 0.0, 0.0, b.M_zr))
        self.pub_moment.publish_serialized(self.c_moment.encode(
            sec, nsec, 0.0, b.F_yf, 0.0, 0.0, 0.0, b.steering_axis_moment))
        self.pub_slip.publish_serialized(self.c_slip.encode(sec, nsec, b.alpha_f, b.alpha_r, b.beta))
        self.pub_understeer.publish_serialized(self.c_understeer.encode(
            sec, nsec, b.understeer_angle, b.road_wheel_angle, b.road_wheel_angle - b.understeer_angle))
        self.pub_odom.publish_serialized(self.c_odom.encode(
            sec, nsec, b.x, b.y, 0.0, qx, qy, qz, qw, b.speed, b.v, 0.0, b.phi_dot, 0.0, b.r))


def main(args=None) -> int:
    return run_node(VehicleBodyNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
