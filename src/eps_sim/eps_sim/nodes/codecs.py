"""Per-topic codecs: the simulator's messages as CDR bytes in and out, without rclpy conversion.

Each node publishes CDR it encodes itself (:mod:`eps_sim.nodes.cdr`, one ``struct`` call, zero
padding, so re-runs give byte-identical bags) and takes its inputs raw. A received message is
decoded through the topic's fixed layout; a message of the right type with another layout (an
external node's frame id, trailing bytes, big endian) falls back to rclpy deserialization and
the same fields read from the message object (the layout's ``extract``); wrong joint names or
array lengths, or non-finite values, make the message invalid (rejected and counted by the
participant, never applied). :func:`topic_layouts` is the one statement of each topic's layout;
importing this module needs no ROS (rclpy is imported by the fallback).
"""
from __future__ import annotations

import functools
import math
from typing import Optional

from . import cdr, topics

Values = tuple  # (sec, nanosec, value, ...) as the layout's decode() returns


class TopicCodec:
    """A topic's layout, and the rclpy fallback: deserialize, then read the same fields from the
    message object (:meth:`eps_sim.nodes.cdr.Layout.extract`)."""

    __slots__ = ("topic", "layout", "_msg_type", "_try_decode", "_positive_first")

    def __init__(self, topic: str, layout: cdr.Layout, positive_first: bool = False) -> None:
        self.topic = topic
        self.layout = layout
        self._msg_type = None
        self._try_decode = layout.try_decode
        self._positive_first = positive_first

    @property
    def msg_type(self):
        """The rclpy message class (imported on first use: the layouts themselves need no ROS)."""
        if self._msg_type is None:
            self._msg_type = self.layout.msg_type()
        return self._msg_type

    def decode(self, raw: bytes) -> Optional[Values]:
        """(sec, nanosec, values...) of a received message, or None if its layout is unusable."""
        values = self._try_decode(raw)
        if values is not None:
            return values
        from rclpy.serialization import deserialize_message
        try:
            return self.layout.extract(deserialize_message(raw, self.msg_type))
        except Exception:  # noqa: BLE001 - undecodable bytes are an invalid message, not a crash
            return None

    def validate(self, raw: bytes) -> Optional[str]:
        """Why the message is unusable (None when it is fine): the participant's content check."""
        values = self.decode(raw)
        if values is None:
            return f"not the layout of {self.topic} (joint names, array lengths)"
        for v in values[2:]:
            if not math.isfinite(v):
                return "non-finite value"
        if self._positive_first and not values[2] > 0.0:
            return f"{values[2]} is not > 0"
        return None

    def encode(self, sec: int, nanosec: int, *values: float) -> bytes:
        return self.layout.encode(sec, nanosec, *values)


# ---------------------------------------------------------------------------- the topics
def handwheel_fields(mode: str) -> tuple[str, ...]:
    """The JointState arrays /driver/handwheel_command fills: the angle and rate, or the torque."""
    return ("position", "velocity") if mode == "angle" else ("effort",)


def topic_layouts(handwheel_mode: str) -> dict[str, cdr.Layout]:
    """The layout of every simulator topic (topics.EVERY_TOPIC), by name: the one statement of each
    topic's joint names, arrays and frames. ROS-free (the bag analysis reads recordings with it).
    Built once a mode in a process (a layout is immutable; each codec of a node asks for them all,
    and a `single` run's nodes asked 40 times: 760 layouts generated at its start)."""
    return dict(_topic_layouts(handwheel_mode))


@functools.lru_cache(maxsize=None)
def _topic_layouts(handwheel_mode: str) -> dict[str, cdr.Layout]:
    joint_state, base = cdr.JointStateLayout, topics.BASE_FRAME
    layouts = {
        topics.HANDWHEEL_COMMAND: joint_state(topics.HANDWHEEL_JOINT, fields=handwheel_fields(handwheel_mode)),
        topics.SPEED_COMMAND: cdr.TwistStampedLayout(base),
        topics.MOTOR_COMMAND: joint_state(topics.MOTOR_JOINT, fields=("effort",)),
        topics.ASSIST_TORQUE: joint_state(topics.ASSIST_COMPONENTS, fields=("effort",)),
        topics.STEERING_JOINTS: joint_state(topics.STEERING_JOINT_NAMES),
        topics.MOTOR_STATE: joint_state(topics.MOTOR_STATE_NAMES, fields=("effort",)),
        topics.ODOM: cdr.OdometryLayout(topics.ODOM_FRAME, base, match_covariance=False),
        topics.IMU: cdr.ImuLayout(base, match_covariance=False),
        topics.FRONT_AXLE_WRENCH: cdr.WrenchStampedLayout("front_axle"),
        topics.REAR_AXLE_WRENCH: cdr.WrenchStampedLayout("rear_axle"),
        topics.STEERING_AXIS_MOMENT: cdr.WrenchStampedLayout("front_axle"),
        topics.SLIP: joint_state(topics.SLIP_NAMES, frame_id=base, fields=("position",)),
        topics.UNDERSTEER: joint_state(topics.UNDERSTEER_NAMES, frame_id=base, fields=("position",)),
        topics.FAULTS: joint_state(topics.FAULT_NAMES, fields=("position",)),
        topics.STATUS: joint_state(topics.STATUS_NAMES, fields=("position",)),
        topics.TORQUE_SENSOR_2: joint_state(("torsion_bar",), fields=("effort",)),
        topics.SPEED_SIGNAL: cdr.TwistStampedLayout(base),
        topics.VEHICLE_FAULTS: joint_state(topics.FAULT_NAMES, fields=("position",)),
        topics.LONGITUDINAL_COMMAND: cdr.WrenchStampedLayout(base),
    }
    assert set(layouts) == {t for t, _, _ in topics.EVERY_TOPIC}, "a topic of EVERY_TOPIC has no layout here"
    return layouts


def codec(topic: str, handwheel_mode: str = "angle") -> TopicCodec:
    """The codec of one simulator topic (its layout of :func:`topic_layouts`); the speed command's
    speed must be > 0."""
    return TopicCodec(topic, topic_layouts(handwheel_mode)[topic], positive_first=topic == topics.SPEED_COMMAND)


def every_topic(handwheel_mode: str) -> dict[str, TopicCodec]:
    """The codec of every simulator topic, by name: what a reader that must accept exactly what the
    participants accept -- the recorder -- checks each sample with."""
    return {topic: codec(topic, handwheel_mode) for topic in topic_layouts(handwheel_mode)}


def handwheel_command(mode: str) -> TopicCodec:
    return codec(topics.HANDWHEEL_COMMAND, mode)


def speed_command() -> TopicCodec:
    return codec(topics.SPEED_COMMAND)


def longitudinal_command() -> TopicCodec:
    return codec(topics.LONGITUDINAL_COMMAND)


def motor_command() -> TopicCodec:
    return codec(topics.MOTOR_COMMAND)


def assist_torque() -> TopicCodec:
    return codec(topics.ASSIST_TORQUE)


def steering_joints() -> TopicCodec:
    return codec(topics.STEERING_JOINTS)


def motor_state() -> TopicCodec:
    return codec(topics.MOTOR_STATE)


def eps_faults() -> TopicCodec:
    return codec(topics.FAULTS)


def vehicle_faults() -> TopicCodec:
    return codec(topics.VEHICLE_FAULTS)


def eps_status() -> TopicCodec:
    return codec(topics.STATUS)


def torque_sensor_2() -> TopicCodec:
    return codec(topics.TORQUE_SENSOR_2)


def speed_signal() -> TopicCodec:
    return codec(topics.SPEED_SIGNAL)


def odom() -> TopicCodec:
    return codec(topics.ODOM)


def vehicle_imu() -> TopicCodec:
    return codec(topics.IMU)


def axle_wrench(front: bool) -> TopicCodec:
    return codec(topics.FRONT_AXLE_WRENCH if front else topics.REAR_AXLE_WRENCH)


def steering_axis_moment() -> TopicCodec:
    return codec(topics.STEERING_AXIS_MOMENT)


def slip() -> TopicCodec:
    return codec(topics.SLIP)


def understeer() -> TopicCodec:
    return codec(topics.UNDERSTEER)
