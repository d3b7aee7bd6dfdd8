"""Per-topic codecs: the simulator's messages as CDR bytes in and out, without rclpy conversion.

Each node publishes CDR it encodes itself (:mod:`eps_sim.nodes.cdr`, one ``struct`` call, zero
padding, so re-runs give byte-identical bags) and takes its inputs raw. A received message is
decoded through the topic's fixed layout; a message of the right type with another layout (an
external node's frame id, trailing bytes, big endian) falls back to rclpy deserialization and
the same field extraction; wrong joint names or array lengths, or non-finite values, make the
message invalid (rejected and counted by the participant, never applied).
"""
from __future__ import annotations

import math
from typing import Any, Callable, Optional, Sequence

from rclpy.serialization import deserialize_message

from . import cdr, topics

Values = tuple  # (sec, nanosec, value, ...) as the layout's decode() returns


class TopicCodec:
    """A topic's layout plus the rclpy fallback that extracts the same values from a message."""

    __slots__ = ("topic", "layout", "msg_type", "_extract", "_try_decode", "_positive_first")

    def __init__(self, topic: str, layout: cdr.Layout, extract: Callable[[Any], Optional[Values]],
                 positive_first: bool = False) -> None:
        self.topic = topic
        self.layout = layout
        self.msg_type = layout.msg_type()
        self._extract = extract
        self._try_decode = layout.try_decode
        self._positive_first = positive_first

    def decode(self, raw: bytes) -> Optional[Values]:
        """(sec, nanosec, values...) of a received message, or None if its layout is unusable."""
        values = self._try_decode(raw)
        if values is not None:
            return values
        try:
            return self._extract(deserialize_message(raw, self.msg_type))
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


def _stamp(msg: Any) -> tuple[int, int]:
    return msg.header.stamp.sec, msg.header.stamp.nanosec


def joint_state(topic: str, names: Sequence[str], fields: Sequence[str], frame_id: str = "") -> TopicCodec:
    expected = list(names)
    n = len(expected)
    fields = tuple(fields)

    def extract(msg: Any) -> Optional[Values]:
        if list(msg.name) != expected:
            return None
        out = list(_stamp(msg))
        for f in fields:
            values = getattr(msg, f)
            if len(values) != n:
                return None
            out.extend(float(v) for v in values)
        return tuple(out)
    return TopicCodec(topic, cdr.JointStateLayout(expected, frame_id=frame_id, fields=fields), extract)


def wrench(topic: str, frame_id: str) -> TopicCodec:
    def extract(m: Any) -> Values:
        f, t = m.wrench.force, m.wrench.torque
        return (*_stamp(m), f.x, f.y, f.z, t.x, t.y, t.z)
    return TopicCodec(topic, cdr.WrenchStampedLayout(frame_id), extract)


def twist(topic: str, frame_id: str, positive_first: bool = False) -> TopicCodec:
    def extract(m: Any) -> Values:
        lin, ang = m.twist.linear, m.twist.angular
        return (*_stamp(m), lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)
    return TopicCodec(topic, cdr.TwistStampedLayout(frame_id), extract, positive_first)


def odometry(topic: str, frame_id: str, child_frame_id: str) -> TopicCodec:
    def extract(m: Any) -> Values:
        p, q = m.pose.pose.position, m.pose.pose.orientation
        lin, ang = m.twist.twist.linear, m.twist.twist.angular
        return (*_stamp(m), p.x, p.y, p.z, q.x, q.y, q.z, q.w, lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)
    return TopicCodec(topic, cdr.OdometryLayout(frame_id, child_frame_id, match_covariance=False), extract)


def imu(topic: str, frame_id: str) -> TopicCodec:
    def extract(m: Any) -> Values:
        q, w, a = m.orientation, m.angular_velocity, m.linear_acceleration
        return (*_stamp(m), q.x, q.y, q.z, q.w, w.x, w.y, w.z, a.x, a.y, a.z)
    return TopicCodec(topic, cdr.ImuLayout(frame_id, match_covariance=False), extract)


# ---------------------------------------------------------------------------- the topics
def handwheel_command(mode: str) -> TopicCodec:
    fields = ("position", "velocity") if mode == "angle" else ("effort",)
    return joint_state(topics.HANDWHEEL_COMMAND, topics.HANDWHEEL_JOINT, fields)


def speed_command() -> TopicCodec:
    return twist(topics.SPEED_COMMAND, topics.BASE_FRAME, positive_first=True)


def motor_command() -> TopicCodec:
    return joint_state(topics.MOTOR_COMMAND, topics.MOTOR_JOINT, ("effort",))


def assist_torque() -> TopicCodec:
    return joint_state(topics.ASSIST_TORQUE, topics.ASSIST_COMPONENTS, ("effort",))


def steering_joints() -> TopicCodec:
    return joint_state(topics.STEERING_JOINTS, topics.STEERING_JOINT_NAMES, ("position", "velocity", "effort"))


def motor_state() -> TopicCodec:
    return joint_state(topics.MOTOR_STATE, topics.MOTOR_STATE_NAMES, ("effort",))


def odom() -> TopicCodec:
    return odometry(topics.ODOM, topics.ODOM_FRAME, topics.BASE_FRAME)


def vehicle_imu() -> TopicCodec:
    return imu(topics.IMU, topics.BASE_FRAME)


def axle_wrench(front: bool) -> TopicCodec:
    return wrench(topics.FRONT_AXLE_WRENCH if front else topics.REAR_AXLE_WRENCH,
                  "front_axle" if front else "rear_axle")


def steering_axis_moment() -> TopicCodec:
    return wrench(topics.STEERING_AXIS_MOMENT, "front_axle")


def slip() -> TopicCodec:
    return joint_state(topics.SLIP, topics.SLIP_NAMES, ("position",), frame_id=topics.BASE_FRAME)


def understeer() -> TopicCodec:
    return joint_state(topics.UNDERSTEER, topics.UNDERSTEER_NAMES, ("position",), frame_id=topics.BASE_FRAME)


def every_topic(handwheel_mode: str) -> dict[str, TopicCodec]:
    """The codec of every simulator topic (topics.ALL_TOPICS), by name: what a reader that must
    accept exactly what the participants accept -- the recorder -- checks each sample with."""
    codecs = [handwheel_command(handwheel_mode), speed_command(), motor_command(), assist_torque(),
              steering_joints(), motor_state(), odom(), vehicle_imu(), axle_wrench(True), axle_wrench(False),
              steering_axis_moment(), slip(), understeer()]
    by_topic = {c.topic: c for c in codecs}
    assert set(by_topic) == {t for t, _, _ in topics.ALL_TOPICS}, "a topic of ALL_TOPICS has no codec here"
    return by_topic
