"""The nodes' message fields by name (eps_sim.nodes.exchange): each input slot is read from the field
the topic table says carries its source output, and a topic a node publishes needs a value for every
field (an output, a fixed value or one the node names), checked at start-up."""
from __future__ import annotations

import pytest

from eps_sim.nodes import codecs, topics
from eps_sim.nodes.exchange import InputSlots, Publication, zeros


def fields_read(slots: InputSlots) -> dict[str, tuple[str, str]]:
    return {slot: (slots.codecs[i].topic, slots.codecs[i].layout.fields[v]) for i, v, slot in slots.copies}


CONTROLLER_READS = {
    "torsion_bar_torque": (topics.STEERING_JOINTS, "effort_column"),
    "vehicle_speed": (topics.ODOM, "linear_x"),
    "column_angle": (topics.STEERING_JOINTS, "position_column"),
    "column_rate": (topics.STEERING_JOINTS, "velocity_column"),
    "motor_current": (topics.MOTOR_STATE, "effort_motor_current"),
}


def test_the_controller_reads_each_slot_from_the_field_that_carries_it():
    slots = InputSlots("controller", (codecs.steering_joints(), codecs.motor_state(), codecs.odom()), "",
                       unread=("torsion_bar_torque_2", "vehicle_speed_signal"))
    assert fields_read(slots) == CONTROLLER_READS


def test_with_speed_signal_faults_the_controller_reads_the_speed_from_the_signal():
    slots = InputSlots("controller", (codecs.steering_joints(), codecs.motor_state(), codecs.speed_signal()), "",
                       unread=("torsion_bar_torque_2", "vehicle_speed"))
    read = fields_read(slots)
    assert read["vehicle_speed_signal"] == (topics.SPEED_SIGNAL, "linear_x") and "vehicle_speed" not in read


def test_a_controller_checking_two_sensor_channels_reads_the_second_from_its_topic():
    slots = InputSlots("controller", (codecs.steering_joints(), codecs.motor_state(), codecs.odom(),
                                      codecs.torque_sensor_2()), "", unread=("vehicle_speed_signal",))
    assert fields_read(slots) == {**CONTROLLER_READS,
                                  "torsion_bar_torque_2": (topics.TORQUE_SENSOR_2, "effort_torsion_bar")}


@pytest.mark.parametrize("mode, expected", [
    ("angle", {"handwheel_input": "position_handwheel", "handwheel_rate": "velocity_handwheel"}),
    ("torque", {"handwheel_input": "effort_handwheel"}),          # the rate is no input in torque mode
])
def test_the_plant_reads_the_handwheel_field_of_its_mode(mode, expected):
    unread = (("handwheel_rate",) if mode == "torque" else ()) + ("lateral_acceleration",)
    slots = InputSlots("plant", (codecs.handwheel_command(mode), codecs.motor_command(),
                                 codecs.steering_axis_moment()), mode, unread=unread)
    read = fields_read(slots)
    assert {slot: field for slot, (topic, field) in read.items() if topic == topics.HANDWHEEL_COMMAND} == expected
    assert read["steering_axis_moment"] == (topics.STEERING_AXIS_MOMENT, "torque_z")
    assert "lateral_acceleration" not in read


def test_the_plant_reads_the_lateral_acceleration_from_the_imu_when_a_fault_condition_needs_it():
    slots = InputSlots("plant", (codecs.handwheel_command("angle"), codecs.motor_command(),
                                 codecs.steering_axis_moment(), codecs.vehicle_imu()), "angle")
    assert fields_read(slots)["lateral_acceleration"] == (topics.IMU, "linear_acceleration_y")
    with pytest.raises(ValueError, match="lateral_acceleration|a_y"):     # read, but its topic not taken
        InputSlots("plant", (codecs.handwheel_command("angle"), codecs.motor_command(),
                             codecs.steering_axis_moment()), "angle")


def test_the_closed_loop_driver_reads_the_yaw_through_the_quaternion():
    slots = InputSlots("driver", (codecs.odom(), codecs.steering_joints()), "angle")
    assert fields_read(slots)["r"] == (topics.ODOM, "angular_z")          # not the IMU's: not taken
    (index, values, slot, _), = slots.conversions
    assert slot == "psi" and [slots.codecs[index].layout.fields[v] for v in values] == list(topics.ORIENTATION_FIELDS)


def test_a_slot_no_taken_topic_carries_is_an_error_at_start_up():
    with pytest.raises(ValueError, match=r"vehicle.speed is carried by 0 of the topics"):
        InputSlots("controller", (codecs.steering_joints(), codecs.motor_state()), "",
                   unread=("torsion_bar_torque_2", "vehicle_speed_signal"))


def test_a_publication_writes_each_field_by_name():
    class Body:
        speed, v, phi_dot, r, x, y = 20.0, 0.5, 0.01, 0.2, 3.0, 4.0
    odom = Publication(codecs.odom(), "vehicle", zeros("position_z", "linear_z", "angular_y"),
                       named=topics.ORIENTATION_FIELDS)
    raw = odom.encode(1, 2, Body(), orientation_x=0.0, orientation_y=0.0, orientation_z=0.6, orientation_w=0.8)
    decoded = dict(zip(odom.codec.layout.fields, odom.codec.decode(raw)))
    assert decoded == {"sec": 1, "nanosec": 2, "position_x": 3.0, "position_y": 4.0, "position_z": 0.0,
                       "orientation_x": 0.0, "orientation_y": 0.0, "orientation_z": 0.6, "orientation_w": 0.8,
                       "linear_x": 20.0, "linear_y": 0.5, "linear_z": 0.0, "angular_x": 0.01, "angular_y": 0.0,
                       "angular_z": 0.2}


def test_a_field_without_a_value_is_an_error_at_start_up():
    with pytest.raises(ValueError, match="/vehicle/odom position_z: no output of vehicle carries it"):
        Publication(codecs.odom(), "vehicle", named=topics.ORIENTATION_FIELDS)
