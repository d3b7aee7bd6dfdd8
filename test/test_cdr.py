"""eps_sim.nodes.cdr: fixed-layout CDR encoders/decoders against rclpy and rosbags.

References used: ``rclpy.serialization`` (Fast CDR, garbage padding, over-estimated length) for
interoperability in both directions, and rosbags' ``serialize_cdr`` (zero padding) for the
canonical bytes.
"""
from __future__ import annotations

import math
import random
import struct
import time

import numpy as np
import pytest
from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import TwistStamped, Vector3Stamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_typestore
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState, TimeReference

from eps_sim import wire
from eps_sim.lockstep import protocol
from eps_sim.nodes import cdr, topics

TS = get_typestore(Stores.ROS2_JAZZY)
SEC, NSEC = 12345, 678_000_001


# ----------------------------------------------------------------------------- message builders
def _set_stamp(msg, sec, nsec, frame_id):
    msg.header.stamp.sec = sec
    msg.header.stamp.nanosec = nsec
    msg.header.frame_id = frame_id


def _xyz(v, vals):
    v.x, v.y, v.z = vals


def build_msg(layout: cdr.Layout, sec: int, nsec: int, values, **over):
    """The rclpy message ``layout.encode(sec, nsec, *values)`` is meant to be (``over``: alter
    constants to build non-matching messages)."""
    values = [float(v) for v in values]
    if isinstance(layout, cdr.ClockLayout):
        return Clock(clock=TimeMsg(sec=sec, nanosec=nsec))
    frame = over.get("frame_id", layout.frame_id)
    if isinstance(layout, cdr.JointStateLayout):
        m = JointState()
        _set_stamp(m, sec, nsec, frame)
        names = list(over.get("names", layout.names))
        m.name = names
        n = len(layout.names)
        for i, f in enumerate(layout.array_fields):
            setattr(m, f, values[i * n:(i + 1) * n])
        for f, v in over.get("arrays", {}).items():
            setattr(m, f, v)
        return m
    if isinstance(layout, cdr.Vector3StampedLayout):
        m = Vector3Stamped()
        _set_stamp(m, sec, nsec, frame)
        _xyz(m.vector, values)
        return m
    if isinstance(layout, cdr.WrenchStampedLayout):
        m = WrenchStamped()
        _set_stamp(m, sec, nsec, frame)
        _xyz(m.wrench.force, values[:3])
        _xyz(m.wrench.torque, values[3:])
        return m
    if isinstance(layout, cdr.TwistStampedLayout):
        m = TwistStamped()
        _set_stamp(m, sec, nsec, frame)
        _xyz(m.twist.linear, values[:3])
        _xyz(m.twist.angular, values[3:])
        return m
    if isinstance(layout, cdr.ImuLayout):
        m = Imu()
        _set_stamp(m, sec, nsec, frame)
        q = m.orientation
        q.x, q.y, q.z, q.w = values[:4]
        _xyz(m.angular_velocity, values[4:7])
        _xyz(m.linear_acceleration, values[7:10])
        m.orientation_covariance = list(over.get("orientation_covariance",
                                                 layout.orientation_covariance))
        m.angular_velocity_covariance = list(layout.angular_velocity_covariance)
        m.linear_acceleration_covariance = list(layout.linear_acceleration_covariance)
        return m
    if isinstance(layout, cdr.OdometryLayout):
        m = Odometry()
        _set_stamp(m, sec, nsec, frame)
        m.child_frame_id = over.get("child_frame_id", layout.child_frame_id)
        _xyz(m.pose.pose.position, values[:3])
        q = m.pose.pose.orientation
        q.x, q.y, q.z, q.w = values[3:7]
        _xyz(m.twist.twist.linear, values[7:10])
        _xyz(m.twist.twist.angular, values[10:13])
        m.pose.covariance = list(over.get("pose_covariance", layout.pose_covariance))
        m.twist.covariance = list(layout.twist_covariance)
        return m
    if isinstance(layout, cdr.TimeReferenceLayout):
        m = TimeReference()
        _set_stamp(m, sec, nsec, frame)
        m.time_ref.sec, m.time_ref.nanosec = int(values[0]), int(values[1])
        m.source = over.get("source", layout.source)
        return m
    raise AssertionError(layout)


def _type_name(msg) -> str:
    mod = type(msg).__module__.split(".")
    return f"{mod[0]}/msg/{type(msg).__name__}"


def to_rosbags(msg):
    """rclpy message -> rosbags message (generic, via the field/type table)."""
    kwargs = {}
    for f, t in msg.get_fields_and_field_types().items():
        v = getattr(msg, f)
        if hasattr(v, "get_fields_and_field_types"):
            kwargs[f] = to_rosbags(v)
        elif "double" in t and ("[" in t or "sequence" in t):
            kwargs[f] = np.array(list(v), dtype=np.float64)
        elif "sequence<string" in t:
            kwargs[f] = list(v)
        else:
            kwargs[f] = v
    return TS.types[_type_name(msg)](**kwargs)


def tree(msg):
    """A comparable, NaN-exact picture of a message (floats as their 8 bytes)."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {f: tree(getattr(msg, f)) for f in msg.get_fields_and_field_types()}
    if isinstance(msg, float):
        return struct.pack("<d", msg)
    if isinstance(msg, str):
        return msg
    if isinstance(msg, (list, tuple)) or hasattr(msg, "__len__"):
        return tuple(tree(float(x)) if isinstance(x, (float, np.floating)) else tree(x)
                     for x in msg)
    return msg


def bits(values):
    return [struct.pack("<d", v) if isinstance(v, float) else v for v in values]


# ----------------------------------------------------------------------------- the cases
COV9 = (-1.0, 0.5, 0.0, 0.0, 2.5, 0.0, 1e-9, 0.0, 3.0)
COV36 = tuple(0.01 * i for i in range(36))

CASES = {
    "js_steering_all": lambda: cdr.JointStateLayout(topics.STEERING_JOINT_NAMES),
    "js_handwheel_pos_vel": lambda: cdr.JointStateLayout(topics.HANDWHEEL_JOINT,
                                                         fields=("position", "velocity")),
    "js_motor_effort": lambda: cdr.JointStateLayout(topics.MOTOR_JOINT, fields=("effort",)),
    "js_assist_effort_frame": lambda: cdr.JointStateLayout(topics.ASSIST_COMPONENTS, "base_link",
                                                           fields=("effort",)),
    "js_velocity_only_odd": lambda: cdr.JointStateLayout(("a", "bc", "def"), "xyz",
                                                         fields=("velocity",)),
    "js_pos_effort_utf8": lambda: cdr.JointStateLayout(("lenkrad_ü", "säule"), "rahmen_ß",
                                                       fields=("position", "effort")),
    "js_empty": lambda: cdr.JointStateLayout((), fields=()),
    **{f"v3_frame{n}": (lambda n=n: cdr.Vector3StampedLayout("f" * n)) for n in range(9)},
    "wrench_front_axle": lambda: cdr.WrenchStampedLayout("front_axle"),
    "wrench_empty_frame": lambda: cdr.WrenchStampedLayout(""),
    "twist_base_link": lambda: cdr.TwistStampedLayout("base_link"),
    "imu_base_link": lambda: cdr.ImuLayout(topics.BASE_FRAME, COV9, COV9[::-1], COV9),
    "imu_zero_cov_odd_frame": lambda: cdr.ImuLayout("imu"),
    "odom": lambda: cdr.OdometryLayout(topics.ODOM_FRAME, topics.BASE_FRAME, COV36, COV36[::-1]),
    "odom_odd_frames": lambda: cdr.OdometryLayout("o", "ba"),
    "odom_empty_frames": lambda: cdr.OdometryLayout(),
    "timeref": lambda: cdr.TimeReferenceLayout("x", "ab"),
    "timeref_sim_clock": lambda: cdr.TimeReferenceLayout("", "sim_clock"),
    "clock": lambda: cdr.ClockLayout(),
}


def sample_values(layout: cdr.Layout, seed: int = 1):
    rng = random.Random(seed)
    n = len(layout.fields) - 2
    if isinstance(layout, cdr.TimeReferenceLayout):
        return [rng.randrange(-2**31, 2**31), rng.randrange(2**32)]
    return [rng.uniform(-1e3, 1e3) for _ in range(n)]


@pytest.fixture(params=list(CASES), ids=list(CASES))
def case(request):
    layout = CASES[request.param]()
    values = sample_values(layout)
    return layout, values, build_msg(layout, SEC, NSEC, values)


# ----------------------------------------------------------------------------- encode -> rclpy
def test_encode_deserializes_with_rclpy_to_exactly_the_fields(case):
    layout, values, expected = case
    raw = layout.encode(SEC, NSEC, *values)
    assert isinstance(raw, bytes) and len(raw) == layout.size
    assert raw[:4] == cdr.CDR_LE_HEADER
    got = deserialize_message(raw, type(expected))
    assert tree(got) == tree(expected)
    # a different stamp / values really change the message
    other = sample_values(layout, seed=2)
    got2 = deserialize_message(layout.encode(SEC + 1, 5, *other), type(expected))
    assert tree(got2) == tree(build_msg(layout, SEC + 1, 5, other))
    assert tree(got2) != tree(got)


def test_encode_is_canonical_rosbags_bytes(case):
    layout, values, expected = case
    ref = bytes(TS.serialize_cdr(to_rosbags(expected), layout.type_name))
    assert layout.encode(SEC, NSEC, *values) == ref
    assert layout.template == bytes(TS.serialize_cdr(to_rosbags(
        build_msg(layout, 0, 0, [0] * (len(layout.fields) - 2))), layout.type_name))


def test_padding_is_zero_and_deterministic(case):
    layout, values, _ = case
    raw = layout.encode(SEC, NSEC, *values)
    for off, n in layout.padding_spans:
        assert raw[off:off + n] == b"\x00" * n
    assert raw == layout.encode(SEC, NSEC, *values)


def test_layout_metadata(case):
    layout, values, expected = case
    assert layout.msg_type() is type(expected)
    assert layout.fields[:2] == ("sec", "nanosec")
    assert len(layout.fields) == len(values) + 2
    assert wire.type_name_of(type(expected)) == layout.type_name


# ----------------------------------------------------------------------------- rclpy -> decode
def test_rclpy_serialized_matches_and_decodes(case):
    layout, values, expected = case
    raw = serialize_message(expected)
    assert len(raw) >= layout.size   # rclpy may append garbage (size estimate), never less
    assert layout.matches(raw)
    assert bits(layout.decode(raw)) == bits([SEC, NSEC, *values])
    assert bits(layout.try_decode(raw)) == bits([SEC, NSEC, *values])
    assert wire.stamp_of(raw) == (SEC, NSEC)


def test_rclpy_joint_state_with_empty_arrays_has_trailing_bytes():
    """The gotcha behind ``len(raw) >= size``: Fast DDS over-estimates empty double sequences."""
    layout = cdr.JointStateLayout(("a",), fields=("position",))
    raw = serialize_message(build_msg(layout, 1, 2, [3.0]))
    assert len(raw) > layout.size
    assert layout.matches(raw) and layout.decode(raw) == (1, 2, 3.0)


def test_garbage_padding_options_and_trailing_bytes_still_match(case):
    layout, values, _ = case
    raw = bytearray(layout.encode(SEC, NSEC, *values))
    for off, n in layout.padding_spans:
        raw[off:off + n] = b"\xa5" * n
    raw[2:4] = b"\x00\x03"               # XCDR1 options (e.g. end padding count): ignored
    raw += b"\xde\xad\xbe\xef"
    raw = bytes(raw)
    assert layout.matches(raw)
    assert bits(layout.decode(raw)) == bits([SEC, NSEC, *values])
    assert layout.matches(memoryview(raw))


def test_nan_inf_and_negative_zero_pass_through_unchanged():
    quiet_payload = struct.unpack("<d", struct.pack("<Q", 0x7FF8_0000_DEAD_BEEF))[0]
    neg_nan = struct.unpack("<d", struct.pack("<Q", 0xFFF8_0000_0000_0001))[0]
    specials = [math.nan, quiet_payload, neg_nan, math.inf, -math.inf, -0.0, 5e-324]
    for make in (CASES["js_steering_all"], CASES["odom"], CASES["imu_base_link"],
                 CASES["v3_frame3"], CASES["wrench_front_axle"], CASES["twist_base_link"]):
        layout = make()
        n = len(layout.fields) - 2
        values = [specials[i % len(specials)] for i in range(n)]
        raw = layout.encode(SEC, NSEC, *values)
        assert layout.matches(raw)
        assert bits(layout.decode(raw)) == bits([SEC, NSEC, *values])
        got = deserialize_message(raw, layout.msg_type())
        assert tree(got) == tree(build_msg(layout, SEC, NSEC, values))
        # and rclpy's own NaNs come back as NaN
        back = layout.decode(serialize_message(got))
        assert math.isnan(back[2]) and (n <= 3 or back[2 + 3] == math.inf)


# ----------------------------------------------------------------------------- non-matching
def _mismatches():
    steer = cdr.JointStateLayout(topics.STEERING_JOINT_NAMES, fields=("position", "velocity"))
    sv = sample_values(steer)
    yield "js other name same length", steer, build_msg(
        steer, SEC, NSEC, sv, names=("handwheel", "column", "assist_motor", "road_wheeX"))
    yield "js names reordered", steer, build_msg(
        steer, SEC, NSEC, sv, names=("column", "handwheel", "assist_motor", "road_wheel"))
    yield "js fewer names", steer, build_msg(
        steer, SEC, NSEC, sv, names=("handwheel", "column", "assist_motor"))
    yield "js extra effort", steer, build_msg(
        steer, SEC, NSEC, sv, arrays={"effort": [0.0] * 4})
    yield "js short velocity", steer, build_msg(
        steer, SEC, NSEC, sv, arrays={"velocity": [0.0] * 3})
    yield "js empty position", steer, build_msg(
        steer, SEC, NSEC, sv, arrays={"position": []})
    yield "js frame", steer, build_msg(steer, SEC, NSEC, sv, frame_id="x")
    motor = cdr.JointStateLayout(topics.MOTOR_JOINT, fields=("effort",))
    yield "js effort moved to position", motor, build_msg(
        motor, SEC, NSEC, [1.0], arrays={"effort": [], "position": [1.0]})
    v3 = cdr.Vector3StampedLayout("base_link")
    yield "v3 frame same length", v3, build_msg(v3, SEC, NSEC, [1, 2, 3], frame_id="base_lonk")
    yield "v3 frame longer", v3, build_msg(v3, SEC, NSEC, [1, 2, 3], frame_id="base_link2")
    yield "v3 frame empty", v3, build_msg(v3, SEC, NSEC, [1, 2, 3], frame_id="")
    odom = cdr.OdometryLayout("odom", "base_link")
    ov = sample_values(odom)
    yield "odom child frame", odom, build_msg(odom, SEC, NSEC, ov, child_frame_id="base_lunk")
    yield "odom frame", odom, build_msg(odom, SEC, NSEC, ov, frame_id="map_")
    yield "odom covariance", odom, build_msg(odom, SEC, NSEC, ov,
                                             pose_covariance=[0.0] * 35 + [1.0])
    imu = cdr.ImuLayout("base_link")
    yield "imu covariance", imu, build_msg(imu, SEC, NSEC, sample_values(imu),
                                           orientation_covariance=[-1.0] + [0.0] * 8)
    tr = cdr.TimeReferenceLayout("x", "ab")
    yield "timeref source", tr, build_msg(tr, SEC, NSEC, [1, 2], source="ac")
    yield "timeref source longer", tr, build_msg(tr, SEC, NSEC, [1, 2], source="abc")


MISMATCHES = list(_mismatches())


@pytest.mark.parametrize("what,layout,msg", MISMATCHES, ids=[m[0] for m in MISMATCHES])
def test_other_constants_do_not_match(what, layout, msg):
    raw = serialize_message(msg)
    assert not layout.matches(raw)
    assert layout.try_decode(raw) is None
    assert wire.stamp_of(raw) == (SEC, NSEC)   # the caller can still peek the stamp


def test_match_covariance_false_ignores_covariances():
    imu = cdr.ImuLayout("base_link", match_covariance=False)
    vals = sample_values(imu)
    raw = serialize_message(build_msg(imu, SEC, NSEC, vals,
                                      orientation_covariance=[-1.0] + [0.0] * 8))
    assert imu.matches(raw) and bits(imu.decode(raw)) == bits([SEC, NSEC, *vals])
    odom = cdr.OdometryLayout("odom", "base_link", match_covariance=False)
    vals = sample_values(odom)
    raw = serialize_message(build_msg(odom, SEC, NSEC, vals, pose_covariance=[2.0] * 36))
    assert odom.matches(raw)
    # ... but still the frames
    raw = serialize_message(build_msg(odom, SEC, NSEC, vals, child_frame_id="base_lunk"))
    assert not odom.matches(raw)


def test_layouts_of_one_type_do_not_match_each_other():
    """Within a message type every layout only matches itself.  (Across types ``matches`` is
    meaningless -- e.g. an empty-frame Vector3Stamped is a prefix of an empty-frame JointState
    -- the topic fixes the type.)"""
    layouts = [make() for make in CASES.values()]
    for a in layouts:
        raw = a.encode(SEC, NSEC, *sample_values(a))
        for b in layouts:
            if b.type_name == a.type_name:
                assert b.matches(raw) == (b is a), (a, b)


def test_big_endian_xcdr2_truncated_do_not_match():
    v3 = cdr.Vector3StampedLayout("base_link")
    msg = build_msg(v3, SEC, NSEC, [1.0, 2.0, 3.0])
    be = bytes(TS.serialize_cdr(to_rosbags(msg), v3.type_name, little_endian=False))
    assert be[:2] == b"\x00\x00"
    assert not v3.matches(be) and v3.try_decode(be) is None
    assert wire.stamp_of(be) == (SEC, NSEC)
    le = v3.encode(SEC, NSEC, 1.0, 2.0, 3.0)
    assert not v3.matches(b"\x00\x07" + le[2:])          # XCDR2 plain LE id
    assert not v3.matches(le[:-1])
    assert not v3.matches(b"")
    assert v3.matches(le[:v3.size])
    with pytest.raises(struct.error, match=r"requires a buffer of at least \d+ bytes"):
        v3.decode(le[:-1])


# ----------------------------------------------------------------------------- misc
@pytest.mark.parametrize("raw, stamp", [
    (cdr.ClockLayout().encode(7, 8), (7, 8)),
    (b"\x00\x01\x00\x00" + struct.pack("<iI", -3, 4), (-3, 4)),     # CDR little endian
    (b"\x00\x07\x00\x00" + struct.pack("<iI", 1, 2), (1, 2)),       # XCDR2-plain little endian
    (b"\x00\x06\x00\x00" + struct.pack(">iI", 5, 6), (5, 6)),       # XCDR2-plain big endian
    (b"\x00\x00\x00\x00" + struct.pack(">iI", 9, 10), (9, 10)),     # CDR big endian
    (b"\x00\x01\x00\x00\x01", None),                              # too short
    (b"\x00\x0a\x00\x00" + bytes(8), None),                        # a parameter list: elsewhere
    (b"\x01\x01\x00\x00" + bytes(8), None),
])
def test_the_wire_reads_and_rewrites_the_stamp_of_every_plain_encapsulation(raw, stamp):
    assert wire.stamp_of(raw) == stamp
    assert wire.peek_stamp_ns(raw) == (None if stamp is None else stamp[0] * wire.NS_PER_S + stamp[1])
    moved = wire.restamp(raw, 3 * wire.NS_PER_S + 4)
    assert moved == raw if stamp is None else (wire.stamp_of(moved) == (3, 4) and moved[12:] == raw[12:])


def test_the_wire_names_message_classes():
    from geometry_msgs.msg import Vector3Stamped
    from rosgraph_msgs.msg import Clock
    assert wire.message_class("geometry_msgs/msg/Vector3Stamped") is Vector3Stamped
    assert wire.message_class("geometry_msgs/Vector3Stamped") is Vector3Stamped
    assert wire.type_name_of(Vector3Stamped) == "geometry_msgs/msg/Vector3Stamped"
    with pytest.raises(ValueError, match="not a message type name"):
        wire.message_class("geometry_msgs//Vector3Stamped")
    assert wire.header_first("geometry_msgs/msg/Vector3Stamped") and not wire.header_first("rosgraph_msgs/msg/Clock")
    assert not wire.header_first("no_such_pkg/msg/Thing") and Clock is wire.message_class("rosgraph_msgs/msg/Clock")
    with pytest.raises(ValueError, match="negative"):
        wire.restamp(cdr.ClockLayout().encode(0, 0), -1)


@pytest.mark.parametrize("ns", [0, 1_000_000, 1_999_999_999, 123 * protocol.NS_PER_S + 7],
                         ids=["zero", "1ms", "just-under-2s", "123s+7ns"])
def test_clock_layout_equals_protocol_clock_cdr(ns):
    clock = cdr.ClockLayout()
    sec, nsec = divmod(ns, protocol.NS_PER_S)
    assert clock.encode(sec, nsec) == wire.clock_cdr(ns)
    assert clock.decode(wire.clock_cdr(ns)) == (sec, nsec)


def test_constructor_and_encode_validation():
    with pytest.raises(ValueError, match=r"\('velocity', 'position'\) must be in message order"):
        cdr.JointStateLayout(("a",), fields=("velocity", "position"))   # not message order
    with pytest.raises(ValueError, match=r"\('position', 'position'\) must be distinct members"):
        cdr.JointStateLayout(("a",), fields=("position", "position"))
    with pytest.raises(ValueError, match=r"\('acceleration',\) must be distinct members"):
        cdr.JointStateLayout(("a",), fields=("acceleration",))
    with pytest.raises(ValueError, match="contains a NUL character"):
        cdr.JointStateLayout(("a\x00b",))
    with pytest.raises(ValueError, match="orientation_covariance needs 9 values, got 8"):
        cdr.ImuLayout("b", orientation_covariance=[0.0] * 8)
    with pytest.raises(ValueError, match="twist_covariance needs 36 values, got 37"):
        cdr.OdometryLayout("o", "b", twist_covariance=[0.0] * 37)
    v3 = cdr.Vector3StampedLayout("b")
    with pytest.raises(TypeError, match="missing 1 required positional argument: 'z'"):
        v3.encode(1, 2, 3.0, 4.0)                      # wrong number of values
    with pytest.raises(struct.error, match="argument out of range"):
        v3.encode(1, -1, 0.0, 0.0, 0.0)                # nanosec is uint32
    with pytest.raises(struct.error, match=r"'i' format requires -2147483648 <= number <= 2147483647"):
        v3.encode(2**31, 0, 0.0, 0.0, 0.0)             # sec is int32
    assert v3.encode(1, 2, 3, 4, np.float32(0.5)) == v3.encode(1, 2, 3.0, 4.0, 0.5)
    # keyword arguments use the field names
    assert v3.encode(sec=1, nanosec=2, x=3.0, y=4.0, z=5.0) == v3.encode(1, 2, 3.0, 4.0, 5.0)


@pytest.mark.ros
def test_dds_round_trip_publish_raw_and_raw_subscription():
    """Our bytes through Fast DDS to a typed subscriber; rclpy's publish() to a raw one."""
    import rclpy
    from rclpy.node import Node
    from eps_sim.testing.harness import isolated_context

    steer = cdr.JointStateLayout(topics.STEERING_JOINT_NAMES)
    odom = cdr.OdometryLayout("odom", "base_link", COV36)
    sv, ov = sample_values(steer), sample_values(odom)
    with isolated_context() as ctx:
        node = Node("cdr_test", context=ctx)
        typed, raw = [], []
        node.create_subscription(JointState, "/cdr_test/js", typed.append, 10)
        node.create_subscription(Odometry, "/cdr_test/odom", raw.append, 10, raw=True)
        pub_js = node.create_publisher(JointState, "/cdr_test/js", 10)
        pub_od = node.create_publisher(Odometry, "/cdr_test/odom", 10)
        ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        deadline = time.monotonic() + 10.0
        while (pub_js.get_subscription_count() < 1 or pub_od.get_subscription_count() < 1) \
                and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        pub_js.handle.publish_raw(steer.encode(SEC, NSEC, *sv))
        pub_od.publish(build_msg(odom, SEC, NSEC, ov))
        while (not typed or not raw) and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        ex.shutdown()
        node.destroy_node()
    assert typed and raw
    assert tree(typed[0]) == tree(build_msg(steer, SEC, NSEC, sv))
    assert odom.matches(raw[0])
    assert bits(odom.decode(raw[0])) == bits([SEC, NSEC, *ov])
