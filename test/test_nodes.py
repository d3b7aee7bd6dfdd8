"""Each node in-process with its own Context and domain id, the clock stepped by the test."""
from __future__ import annotations

import contextlib
import math
import re
from typing import Any, Iterator

import pytest
from geometry_msgs.msg import TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from eps_sim.nodes import topics
from eps_sim.nodes.common import StartupError
from eps_sim.nodes.eps_controller import EpsControllerNode
from eps_sim.nodes.steering_plant import SteeringPlantNode
from eps_sim.nodes.vehicle_body import VehicleBodyNode
from eps_sim.parts import ControllerPart, PlantPart, VehiclePart
from eps_sim.scenario import load_scenario
from eps_sim.testing.harness import HarnessTimeout, StepHarness
from eps_sim import paths

SCENARIO = "scenarios/step_steer.yaml"
SPEED = 22.222


def scenario_param(name: str = SCENARIO) -> list[Parameter]:
    return [Parameter("scenario_file", value=name)]


def joint_states(delta: float, theta_c: float = 0.0, omega_c: float = 0.0, torsion: float = 0.0) -> JointState:
    m = JointState()
    m.name = list(topics.STEERING_JOINT_NAMES)
    m.position = [0.0, theta_c, 0.0, delta]
    m.velocity = [0.0, omega_c, 0.0, 0.0]
    m.effort = [0.0, torsion, 0.0, 0.0]
    return m


def speed_command(speed: float = SPEED) -> TwistStamped:
    m = TwistStamped()
    m.twist.linear.x = speed
    return m


@pytest.fixture
def ctx(ros_context):
    """The toolkit's isolated Context (eps_sim pytest plugin)."""
    return ros_context


def make_vehicle(ctx, **overrides):
    params = scenario_param() + [Parameter(k, value=v) for k, v in overrides.items()]
    return VehicleBodyNode(context=ctx, parameter_overrides=params)


@contextlib.contextmanager
def stepped(node, inputs, outputs) -> Iterator[tuple[StepHarness, Any]]:
    """A StepHarness on ``node``: matched, /clock 0 ticked and the first of ``outputs`` at step 0 taken;
    yields the harness and that message. The harness and the node are closed on the way out."""
    try:
        h = StepHarness(node.loop, node.dt_ns, inputs=inputs, outputs=outputs)
        try:
            h.wait_matched()
            h.tick(0)
            yield h, h.wait_for(outputs[0][1], 0)
        finally:
            h.close()
    finally:
        node.close()


def stepped_vehicle(node: VehicleBodyNode):
    """:func:`stepped` on a vehicle_body node: joint states and speed in, /odom (step 0's) and the moment out."""
    return stepped(node, inputs=[(JointState, topics.STEERING_JOINTS), (TwistStamped, topics.SPEED_COMMAND)],
                   outputs=[(Odometry, topics.ODOM), (WrenchStamped, topics.STEERING_AXIS_MOMENT)])


def reference_vehicle() -> VehiclePart:
    return VehiclePart(load_scenario(paths.config_dir() / SCENARIO), SPEED)


def test_vehicle_body_steps_like_the_part(ctx):
    node = make_vehicle(ctx)
    with stepped_vehicle(node) as (h, odom0):
        assert odom0.twist.twist.linear.x == SPEED
        ref = reference_vehicle()
        for k in range(1, 41):
            delta = 0.001 * k
            h.publish(topics.STEERING_JOINTS, joint_states(delta), k - 1)
            h.publish(topics.SPEED_COMMAND, speed_command(), k - 1)
            h.tick(k)
            odom = h.wait_for(topics.ODOM, k)
            moment = h.wait_for(topics.STEERING_AXIS_MOMENT, k)
            ref.road_wheel_angle, ref.speed = delta, SPEED
            ref.step(k)
            assert odom.twist.twist.angular.z == ref.body.r  # bit for bit
            assert odom.twist.twist.linear.y == ref.body.v
            assert odom.pose.pose.position.y == ref.body.y
            assert moment.wrench.torque.z == ref.body.steering_axis_moment
        assert ref.body.r > 0.0  # the car turned left
        assert node.get_clock().now().nanoseconds == 40 * node.dt_ns  # node clock on sim time


def took_tick(h: StepHarness, node, k: int) -> None:
    """Spin until the in-process ``node`` has taken /clock k (its clock is at step k): a "no output"
    check after it cannot pass merely because the node had not got round to the tick yet."""
    h.spin_until(lambda: node.get_clock().now().nanoseconds >= k * h.dt_ns, 5.0,
                 lambda: f"the node never took /clock {k} (its clock: {node.get_clock().now().nanoseconds} ns)")


def test_vehicle_body_computes_step_k_only_from_inputs_stamped_k_minus_1(ctx):
    node = make_vehicle(ctx)
    with stepped_vehicle(node) as (h, _odom0):
        h.tick(1)  # tick first, inputs later: order must not matter
        took_tick(h, node, 1)             # the positive barrier: the node has the tick, so its silence counts
        with pytest.raises(HarnessTimeout,
                           match=re.escape(f"not within 0.3 s: no message on {topics.ODOM} stamped step 1")):
            h.wait_for(topics.ODOM, 1, timeout_s=0.3)
        h.publish(topics.SPEED_COMMAND, speed_command(), 0)
        h.publish(topics.STEERING_JOINTS, joint_states(0.02), 0)
        odom = h.wait_for(topics.ODOM, 1)
        ref = reference_vehicle()
        ref.road_wheel_angle, ref.speed = 0.02, SPEED
        ref.step(1)
        assert odom.twist.twist.angular.z == ref.body.r


@pytest.mark.parametrize("bad, kind", [
    (lambda m: setattr(m, "position", [0.0, 0.0, 0.0, math.nan]), "invalid"),
    (lambda m: setattr(m, "velocity", [0.0, math.inf, 0.0, 0.0]), "invalid"),
    (lambda m: setattr(m, "position", [0.0, 0.0, 0.01]), "invalid"),
    (lambda m: setattr(m, "name", ["handwheel", "column", "assist_motor", "front_left_wheel"]), "invalid"),
])
def test_bad_messages_are_rejected_counted_and_change_nothing(ctx, bad, kind):
    """With ``strict:=false`` a bad sample is only rejected and counted (the default stops the
    node: see test_a_bad_sample_stops_a_strict_node_naming_topic_step_and_publishers)."""
    node = make_vehicle(ctx, strict=False)
    with stepped_vehicle(node) as (h, _odom0):
        msg = joint_states(0.5)
        bad(msg)
        h.publish(topics.STEERING_JOINTS, msg, 0)
        h.publish(topics.SPEED_COMMAND, speed_command(), 0)
        h.tick(1)
        took_tick(h, node, 1)
        with pytest.raises(HarnessTimeout,
                           match=re.escape(f"not within 0.3 s: no message on {topics.ODOM} stamped step 1")):
            h.wait_for(topics.ODOM, 1, timeout_s=0.3)
        assert node.lockstep.rejected_by_topic[topics.STEERING_JOINTS][kind] == 1
        h.publish(topics.STEERING_JOINTS, joint_states(0.01), 0)  # the good sample of step 0
        odom = h.wait_for(topics.ODOM, 1)
        ref = reference_vehicle()
        ref.road_wheel_angle, ref.speed = 0.01, SPEED
        ref.step(1)
        assert odom.twist.twist.angular.z == ref.body.r  # the bad message did not touch the state


def test_a_bad_sample_stops_a_strict_node_naming_topic_step_and_publishers(ctx):
    from eps_sim.lockstep.protocol import LockstepIntegrityError
    node = make_vehicle(ctx)                                     # strict by default
    with stepped_vehicle(node) as (h, _odom0):
        msg = joint_states(0.5)
        msg.position = [0.0, 0.0, 0.0, math.nan]
        h.publish(topics.STEERING_JOINTS, msg, 0)
        with pytest.raises(LockstepIntegrityError, match=r"vehicle_body: invalid sample on /steering/joint_states "
                                                         r"at step 1: non-finite value; 1 publisher\(s\): /\w+"):
            h.spin_until(lambda: False, 5.0, lambda: "no integrity error")
        assert node.lockstep.rejected_by_topic == {topics.STEERING_JOINTS: {"invalid": 1}}
        assert node.lockstep.steps_computed == 1                  # step 0 only: nothing computed from it


def test_stale_duplicate_and_future_stamps_are_rejected(ctx):
    node = make_vehicle(ctx, strict=False)
    with stepped_vehicle(node) as (h, _odom0):
        for k in (1, 2, 3):
            h.publish(topics.STEERING_JOINTS, joint_states(0.01), k - 1)
            h.publish(topics.SPEED_COMMAND, speed_command(), k - 1)
            h.tick(k)
            h.wait_for(topics.ODOM, k)
        h.publish(topics.STEERING_JOINTS, joint_states(0.9), 2)   # another sample of step 2: duplicate
        h.publish(topics.STEERING_JOINTS, joint_states(0.9), 1)   # ... and of step 1
        h.publish(topics.STEERING_JOINTS, joint_states(0.01), 1)  # the same sample again: a re-send, dropped
        h.publish(topics.STEERING_JOINTS, joint_states(0.9), 50)  # from the future
        h.spin_until(lambda: sum(node.lockstep.rejected_by_topic.get(topics.STEERING_JOINTS, {}).values()) >= 3,
                     5.0, lambda: f"rejections {node.lockstep.rejected_by_topic}")
        counts = node.lockstep.rejected_by_topic[topics.STEERING_JOINTS]
        assert counts == {"duplicate": 2, "future": 1}
        ref = reference_vehicle()
        for k in (1, 2, 3, 4):
            ref.road_wheel_angle, ref.speed = 0.01, SPEED
            ref.step(k)
        h.publish(topics.STEERING_JOINTS, joint_states(0.01), 3)
        h.publish(topics.SPEED_COMMAND, speed_command(), 3)
        h.tick(4)
        assert h.wait_for(topics.ODOM, 4).twist.twist.angular.z == ref.body.r


def test_out_of_range_parameter_stops_the_node_naming_it_and_its_range(ctx):
    with pytest.raises(StartupError, match=r"vehicle\.body\.mass: must be > 0 kg \(got -5\)"):
        make_vehicle(ctx, **{"vehicle.body.mass": -5.0})


def test_parameter_override_reaches_the_model(ctx):
    node = make_vehicle(ctx, **{"vehicle.body.yaw_inertia": 3000.0})
    try:
        assert node.get_parameter("vehicle.body.yaw_inertia").value == 3000.0
        assert node.part.body._vehicle.body.yaw_inertia == 3000.0
        descriptor = node.describe_parameter("vehicle.body.mass")
        assert "kg" in descriptor.description and descriptor.floating_point_range
    finally:
        node.close()


def test_missing_scenario_file_is_a_clear_error(ctx):
    with pytest.raises(StartupError, match="scenario_file.*no such file"):
        VehicleBodyNode(context=ctx, parameter_overrides=scenario_param("scenarios/does_not_exist.yaml"))


def test_steering_plant_steps_like_its_part(ctx):
    plant = SteeringPlantNode(context=ctx, parameter_overrides=scenario_param())
    ref = PlantPart(load_scenario(paths.config_dir() / SCENARIO), "angle", "current")
    with stepped(plant, inputs=[(JointState, topics.HANDWHEEL_COMMAND), (JointState, topics.MOTOR_COMMAND),
                                (WrenchStamped, topics.STEERING_AXIS_MOMENT)],
                 outputs=[(JointState, topics.STEERING_JOINTS), (JointState, topics.MOTOR_STATE)]) as (h, _joints0):
        for k in range(1, 31):
            angle, rate, current = 0.01 * k, 10.0, 2.0
            h.publish(topics.HANDWHEEL_COMMAND, JointState(name=["handwheel"], position=[angle], velocity=[rate]), k - 1)
            h.publish(topics.MOTOR_COMMAND, JointState(name=["assist_motor"], effort=[current]), k - 1)
            moment = WrenchStamped()
            moment.wrench.torque.z = -0.5
            h.publish(topics.STEERING_AXIS_MOMENT, moment, k - 1)
            h.tick(k)
            joints = h.wait_for(topics.STEERING_JOINTS, k)
            motor = h.wait_for(topics.MOTOR_STATE, k)
            ref.handwheel_input, ref.handwheel_rate, ref.motor_input, ref.steering_axis_moment = angle, rate, current, -0.5
            ref.step(k)
            c = ref.column
            assert list(joints.position) == [c.theta_h, c.theta_c, c.theta_m, c.road_wheel_angle]
            assert list(joints.effort) == [c.handwheel_torque, c.torsion_bar_torque, c.motor_torque, -0.5]
            assert list(motor.name) == ["motor_current", "motor_voltage", "assist_torque_column"]
            assert list(motor.effort) == [c.motor_current, c.motor_voltage, c.assist_torque_column]
            assert motor.effort[0] == current
        assert ref.column.theta_c > 0.0


def test_eps_controller_steps_like_its_part(ctx):
    node = EpsControllerNode(context=ctx, parameter_overrides=scenario_param())
    ref = ControllerPart(load_scenario(paths.config_dir() / SCENARIO))
    with stepped(node, inputs=[(JointState, topics.STEERING_JOINTS), (JointState, topics.MOTOR_STATE),
                               (Odometry, topics.ODOM)],
                 outputs=[(JointState, topics.MOTOR_COMMAND), (JointState, topics.ASSIST_TORQUE)]) as (h, _command0):
        for k in range(1, 31):
            torsion, theta_c, omega_c = 0.2 * k, 0.002 * k, 0.5
            h.publish(topics.STEERING_JOINTS, joint_states(theta_c / 15, theta_c, omega_c, torsion), k - 1)
            h.publish(topics.MOTOR_STATE, JointState(name=list(topics.MOTOR_STATE_NAMES), effort=[0.0] * 3), k - 1)
            odom = Odometry()
            odom.twist.twist.linear.x = SPEED
            h.publish(topics.ODOM, odom, k - 1)
            h.tick(k)
            command = h.wait_for(topics.MOTOR_COMMAND, k)
            assist = h.wait_for(topics.ASSIST_TORQUE, k)
            ref.torsion_bar_torque, ref.column_angle, ref.column_rate = torsion, theta_c, omega_c
            ref.motor_current, ref.vehicle_speed = 0.0, SPEED
            ref.step(k)
            assert command.effort[0] == ref.motor_command
            assert assist.effort[0] == ref.assist_torque
        assert ref.motor_command > 0.0  # assists to the left when the driver twists left
