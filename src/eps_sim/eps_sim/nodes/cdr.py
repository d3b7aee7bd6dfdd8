"""Fixed-layout CDR encoders/decoders for the messages the simulator's nodes exchange.

Why: rclpy's Python <-> C message conversion costs ~50-300 us per ``publish(msg)`` (Odometry
is the worst); ``publisher.handle.publish_raw(cdr_bytes)`` costs ~10 us.  Every message our
nodes exchange has a *fixed layout*: the strings (frame ids, joint names), the sequence
lengths and the covariances never change for a given topic, so the serialized message is a
constant template with a few numbers (stamp + values) at fixed offsets.  A layout object is
built once per (type, constant strings/lengths) and then encodes with ONE ``Struct.pack`` call
and decodes with ONE ``Struct.unpack_from`` call.

Wire format: plain CDR, little endian (XCDR1 "CDR_LE", what Fast DDS / rmw_fastrtps use for
ROS 2 messages).  The 4-byte encapsulation header ``00 01 00 00`` comes first; alignment is
relative to the byte after it; every primitive is aligned to its size; a string is a
``uint32`` length (including the terminating NUL) + UTF-8 bytes + NUL; a sequence is a
``uint32`` count + elements (an empty sequence is only its count -- no alignment for the
elements it does not have); a fixed array has no count.  The encoder writes **zero padding**,
so equal values give equal bytes (byte-identical to ``rosbags``' ``serialize_cdr``; Fast CDR
leaves padding uninitialised).

API (all layouts share it)::

    lay = JointStateLayout(("handwheel", "column"), frame_id="", fields=("position", "velocity"))
    raw = lay.encode(sec, nanosec, p_handwheel, p_column, v_handwheel, v_column)   # -> bytes
    lay.matches(raw)       # -> bool: this raw message has exactly this layout
    lay.decode(raw)        # -> (sec, nanosec, p_handwheel, p_column, v_handwheel, v_column)
    lay.try_decode(raw)    # -> decode(raw) if matches(raw) else None

    lay.fields             # names of encode's arguments == decode's results, in order
    lay.size               # len(encode(...)) (encapsulation header included)
    lay.type_name          # 'sensor_msgs/msg/JointState'
    lay.template           # encode(0, 0, 0.0, ...): the constant bytes, zero padding
    lay.padding_spans      # ((offset, length), ...) of the alignment padding (not compared)
    lay.msg_type()         # the rclpy message class (imported on demand)
    lay.paths              # where a message object holds each field: ('header', 'stamp', 'sec'), ('position', 1)
    lay.extract(msg)       # -> decode's tuple, read from an rclpy or rosbags message object (None: not this layout)

Layouts and their value order (after ``sec, nanosec`` = ``header.stamp``):

* ``JointStateLayout(names, frame_id="", fields=("position", "velocity", "effort"))`` --
  ``fields`` is a subset of position/velocity/effort **in that (message) order**; each listed
  array has ``len(names)`` entries, the others are empty.  Values: all of the first field's
  entries (in ``names`` order), then the next field's, ...; named ``position_column`` (the
  array, then the joint: its index where the name is no identifier).
* ``Vector3StampedLayout(frame_id)`` -- x, y, z.
* ``WrenchStampedLayout(frame_id)`` -- force x, y, z, torque x, y, z.
* ``TwistStampedLayout(frame_id)`` -- linear x, y, z, angular x, y, z.
* ``ImuLayout(frame_id, orientation_covariance=0*9, angular_velocity_covariance=0*9,
  linear_acceleration_covariance=0*9, match_covariance=True)`` -- orientation x, y, z, w,
  angular_velocity x, y, z, linear_acceleration x, y, z.  The covariances are constants.
* ``OdometryLayout(frame_id, child_frame_id, pose_covariance=0*36, twist_covariance=0*36,
  match_covariance=True)`` -- position x, y, z, orientation x, y, z, w, linear x, y, z,
  angular x, y, z.
* ``TimeReferenceLayout(frame_id, source)`` -- time_ref sec, time_ref nanosec.
* ``ClockLayout()`` -- rosgraph_msgs/Clock: only sec, nanosec (same bytes as
  :func:`eps_sim.wire.clock_cdr`).

The stamp of any serialized message, whatever its layout: :mod:`eps_sim.wire`.

``matches(raw)`` checks: the encapsulation id is CDR_LE (``00 01``; the 2 option bytes are
ignored), ``len(raw) >= size``, and every constant byte (string lengths and contents, sequence
counts, covariances unless ``match_covariance=False``) equals the template -- padding bytes are
NOT compared (Fast CDR fills them with garbage).  Trailing bytes beyond ``size`` are accepted:
``rclpy.serialization.serialize_message`` returns Fast DDS's *estimated* size, e.g. 4 extra
garbage bytes per empty double sequence of a JointState; once every count and string length
matches, what follows ``size`` cannot be part of the message.  Anything else -- big endian
(``00 00``), XCDR2, other names/lengths/frames, too short -- gives ``False`` and the caller
deserializes with rclpy instead.  ``matches`` assumes the message *type* is the layout's (the
topic fixes it): it does not tell types apart -- e.g. an empty-frame Vector3Stamped is a byte
prefix of an empty-frame JointState.

``decode(raw)`` does not check anything (call ``matches`` first or use ``try_decode``); it
raises ``struct.error`` on a too-short buffer.  Neither ``encode`` nor ``decode`` validates
values: NaN/inf pass through bit-exactly; range checks of sec (int32) / nanosec (uint32) are
``struct``'s (``struct.error``).  ``encode`` accepts anything ``struct`` accepts for ``d``
(float, int, numpy scalars).
"""
from __future__ import annotations

import struct
from typing import Any, Callable, Iterable, List, Optional, Sequence, Tuple

from ..wire import message_class

__all__ = [
    "CDR_LE_HEADER", "Layout", "JointStateLayout", "Vector3StampedLayout", "WrenchStampedLayout",
    "TwistStampedLayout", "ImuLayout", "OdometryLayout", "TimeReferenceLayout", "ClockLayout",
    "JOINT_STATE_FIELDS",
]

CDR_LE_HEADER = b"\x00\x01\x00\x00"
JOINT_STATE_FIELDS = ("position", "velocity", "effort")

_SIZES = {"d": 8, "i": 4, "I": 4}


class _Builder:
    """Collects the layout as items: ('c', bytes, checked) | ('p', n) | ('v', fmt_char, name).

    ``pos`` is the offset relative to the byte after the encapsulation header (CDR alignment
    origin).
    """

    def __init__(self) -> None:
        self.items: List[tuple] = []
        self.paths: dict[str, tuple] = {}   # variable field -> where a message object holds it
        self.pos = 0

    def align(self, n: int) -> None:
        pad = (-self.pos) % n
        if pad:
            self.items.append(("p", pad))
            self.pos += pad

    def const(self, fmt: str, *values, checked: bool = True) -> None:
        self.align(_SIZES[fmt[-1]])
        data = struct.pack("<" + fmt, *values)
        self.items.append(("c", data, checked))
        self.pos += len(data)

    def u32(self, value: int) -> None:
        self.const("I", value)

    def string(self, s: str) -> None:
        data = s.encode("utf-8")
        if b"\x00" in data:
            raise ValueError(f"string {s!r} contains a NUL character")
        self.u32(len(data) + 1)
        self.items.append(("c", data + b"\x00", True))
        self.pos += len(data) + 1

    def doubles(self, values: Sequence[float], n: int, what: str, checked: bool = True) -> None:
        """A fixed double[n] array of constants."""
        values = [float(v) for v in values]
        if len(values) != n:
            raise ValueError(f"{what} needs {n} values, got {len(values)}")
        self.const(f"{n}d", *values, checked=checked)

    def var(self, ch: str, name: str, path: tuple) -> None:
        """A variable field ``name``, which a message object holds at ``path`` (attribute names,
        an int indexing a sequence)."""
        self.align(_SIZES[ch])
        self.items.append(("v", ch, name))
        self.paths[name] = path
        self.pos += _SIZES[ch]

    def var_doubles(self, prefix: str, at: tuple, components: Iterable[str]) -> None:
        """Doubles ``prefix + c`` for each component ``c``, held at ``at + (c,)`` (``pose.pose.position.x``)."""
        for c in components:
            self.var("d", prefix + c, at + (c,))

    def header(self, frame_id: str) -> None:
        self.var("i", "sec", ("header", "stamp", "sec"))
        self.var("I", "nanosec", ("header", "stamp", "nanosec"))
        self.string(frame_id)


def _group(items, keep) -> List[tuple]:
    """Merge runs of non-variable items; ``keep(item)`` says whether a byte run is significant.

    Returns a list of ('c', bytes) | ('x', n) | ('v', ch, name) with adjacent runs merged.
    """
    out: List[tuple] = []
    for it in items:
        if it[0] == "v":
            out.append(it)
            continue
        data = it[1] if it[0] == "c" else b"\x00" * it[1]
        kind = "c" if keep(it) else "x"
        if out and out[-1][0] == kind and kind in ("c", "x"):
            prev = out[-1]
            out[-1] = (kind, prev[1] + data) if kind == "c" else (kind, prev[1] + len(data))
        else:
            out.append((kind, data) if kind == "c" else (kind, len(data)))
    return out


class Layout:
    """A fixed CDR layout: see the module docstring.  Subclasses only describe the fields."""

    type_name = ""
    size: int
    fields: Tuple[str, ...]
    template: bytes
    padding_spans: Tuple[Tuple[int, int], ...]
    encode: Callable[..., bytes]
    decode: Callable[[bytes], tuple]

    def _build(self, b: _Builder) -> None:
        # The encapsulation header: id checked, options ignored.
        items = [("c", CDR_LE_HEADER[:2], True), ("p", 2)] + b.items
        self.fields = tuple(it[2] for it in items if it[0] == "v")
        self.paths = tuple(b.paths[f] for f in self.fields)
        self._kinds = tuple(int if it[1] in "iI" else float for it in items if it[0] == "v")
        spans, pos = [], 0
        for idx, it in enumerate(items):
            n = len(it[1]) if it[0] == "c" else (it[1] if it[0] == "p" else _SIZES[it[1]])
            if it[0] == "p" and idx != 1:          # items[1] = the encapsulation options
                spans.append((pos, n))
            pos += n
        self.padding_spans = tuple(spans)
        if len(set(self.fields)) != len(self.fields):
            raise ValueError(f"duplicate field names {self.fields}")

        # encode: one Struct over the whole message; the constant bytes are 's' arguments.
        enc_fmt = ["<"]
        call_args: List[str] = []
        consts: List[bytes] = []
        # Runs of constants + padding between two variables: one run is one argument (padding
        # written as zeros) -- or, if it is padding only, 'x' (no argument).
        runs: List[list] = []
        for it in items:
            if it[0] == "v":
                runs.append(["v", it[1], it[2]])
            elif runs and runs[-1][0] == "r":
                runs[-1][1].append(it)
            else:
                runs.append(["r", [it]])
        for r in runs:
            if r[0] == "v":
                enc_fmt.append(r[1])
                call_args.append(r[2])
                continue
            data = b"".join(it[1] if it[0] == "c" else b"\x00" * it[1] for it in r[1])
            if any(it[0] == "c" for it in r[1]):
                enc_fmt.append(f"{len(data)}s")
                call_args.append(f"_k{len(consts)}")
                consts.append(data)
            else:
                enc_fmt.append(f"{len(data)}x")
        enc = struct.Struct("".join(enc_fmt))
        self.size = enc.size
        self._enc_struct = enc
        self.encode = _make_encoder(enc.pack, self.fields, call_args, consts)

        # decode: only the variable fields, everything else skipped.
        dec_fmt = ["<"]
        for g in _group(items, lambda it: False):
            dec_fmt.append(g[1] if g[0] == "v" else f"{g[1]}x")
        dec = struct.Struct("".join(dec_fmt))
        assert dec.size == self.size
        self._dec_struct = dec
        self.decode = dec.unpack_from

        # matches: only the checked constants ('s'), variables and padding skipped ('x').
        m_fmt = ["<"]
        expected: List[bytes] = []
        for g in _group([("p", _SIZES[it[1]]) if it[0] == "v" else it for it in items],
                        lambda it: it[0] == "c" and it[2]):
            if g[0] == "c":
                m_fmt.append(f"{len(g[1])}s")
                expected.append(g[1])
            else:
                m_fmt.append(f"{g[1]}x")
        mst = struct.Struct("".join(m_fmt))
        assert mst.size == self.size
        self._match_struct = mst
        self._expected = tuple(expected)
        self.matches = _make_matcher(mst.unpack_from, self.size, self._expected)
        self.try_decode = _make_try_decode(mst.unpack_from, self.size, self._expected,
                                           dec.unpack_from)
        self.template = self.encode(*([0] * len(self.fields)))

    def msg_type(self):
        """The rclpy message class of this layout (imported on first use)."""
        return message_class(self.type_name)

    def extract(self, msg: Any) -> Optional[tuple]:
        """What :meth:`decode` gives for the bytes of ``msg``, read from the message object itself
        (an rclpy message, or a rosbags one: the same attribute names), field by field along
        :attr:`paths`; None if ``msg`` cannot have this layout (JointStateLayout: other joint
        names or array lengths)."""
        return tuple(kind(_follow(msg, path)) for kind, path in zip(self._kinds, self.paths))

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.type_name}, size={self.size}, fields={self.fields})"


def _make_encoder(pack, params: Sequence[str], call_args: Sequence[str],
                  consts: Sequence[bytes]) -> Callable[..., bytes]:
    """``def encode(<params>): return pack(<constants and params interleaved>)`` -- generated so
    the call is one frame + one ``Struct.pack`` with no tuple slicing (measured fastest)."""
    for p in params:
        if not p.isidentifier():
            raise ValueError(f"bad field name {p!r}")
    knames = [f"_k{i}" for i in range(len(consts))]
    src = (f"def _factory(_pack, {', '.join(knames)}):\n"
           f"    def encode({', '.join(params)}):\n"
           f"        return _pack({', '.join(call_args)})\n"
           f"    return encode\n")
    ns: dict = {}
    exec(compile(src, "<eps_sim.nodes.cdr encoder>", "exec"), ns)  # noqa: S102 (own code only)
    return ns["_factory"](pack, *consts)


def _make_matcher(unpack_from, size: int, expected: tuple) -> Callable[[bytes], bool]:
    def matches(raw) -> bool:
        return len(raw) >= size and unpack_from(raw) == expected
    return matches


def _make_try_decode(unpack_from, size: int, expected: tuple, decode):
    def try_decode(raw) -> Optional[tuple]:
        if len(raw) >= size and unpack_from(raw) == expected:
            return decode(raw)
        return None
    return try_decode


_XYZ = ("x", "y", "z")


def _follow(msg: Any, path: tuple) -> Any:
    for step in path:
        msg = msg[step] if type(step) is int else getattr(msg, step)
    return msg


class JointStateLayout(Layout):
    """sensor_msgs/JointState with fixed ``names`` and the arrays ``fields`` filled."""

    type_name = "sensor_msgs/msg/JointState"

    def __init__(self, names: Sequence[str], frame_id: str = "",
                 fields: Sequence[str] = JOINT_STATE_FIELDS) -> None:
        self.names = tuple(names)
        fields = tuple(fields)
        if any(f not in JOINT_STATE_FIELDS for f in fields) or len(set(fields)) != len(fields):
            raise ValueError(f"fields {fields} must be distinct members of {JOINT_STATE_FIELDS}")
        if fields != tuple(f for f in JOINT_STATE_FIELDS if f in fields):
            raise ValueError(f"fields {fields} must be in message order {JOINT_STATE_FIELDS}")
        self.frame_id = frame_id
        self.array_fields = fields
        n = len(self.names)
        b = _Builder()
        b.header(frame_id)
        b.u32(n)
        for name in self.names:
            b.string(name)
        for f in JOINT_STATE_FIELDS:
            if f in fields:
                b.u32(n)
                for i, name in enumerate(self.names):
                    b.var("d", f"{f}_{name if name.isidentifier() else i}", (f, i))
            else:
                b.u32(0)
        self._build(b)

    def extract(self, msg: Any) -> Optional[tuple]:
        n = len(self.names)
        if tuple(msg.name) != self.names or any(len(getattr(msg, f)) != n for f in self.array_fields):
            return None
        return super().extract(msg)


class Vector3StampedLayout(Layout):
    type_name = "geometry_msgs/msg/Vector3Stamped"

    def __init__(self, frame_id: str = "") -> None:
        self.frame_id = frame_id
        b = _Builder()
        b.header(frame_id)
        b.var_doubles("", ("vector",), _XYZ)
        self._build(b)


class WrenchStampedLayout(Layout):
    type_name = "geometry_msgs/msg/WrenchStamped"

    def __init__(self, frame_id: str = "") -> None:
        self.frame_id = frame_id
        b = _Builder()
        b.header(frame_id)
        b.var_doubles("force_", ("wrench", "force"), _XYZ)
        b.var_doubles("torque_", ("wrench", "torque"), _XYZ)
        self._build(b)


class TwistStampedLayout(Layout):
    type_name = "geometry_msgs/msg/TwistStamped"

    def __init__(self, frame_id: str = "") -> None:
        self.frame_id = frame_id
        b = _Builder()
        b.header(frame_id)
        b.var_doubles("linear_", ("twist", "linear"), _XYZ)
        b.var_doubles("angular_", ("twist", "angular"), _XYZ)
        self._build(b)


class ImuLayout(Layout):
    """sensor_msgs/Imu; the three covariance arrays are constants (checked by ``matches``
    unless ``match_covariance=False``)."""

    type_name = "sensor_msgs/msg/Imu"

    def __init__(self, frame_id: str = "",
                 orientation_covariance: Sequence[float] = (0.0,) * 9,
                 angular_velocity_covariance: Sequence[float] = (0.0,) * 9,
                 linear_acceleration_covariance: Sequence[float] = (0.0,) * 9,
                 match_covariance: bool = True) -> None:
        self.frame_id = frame_id
        self.orientation_covariance = tuple(float(v) for v in orientation_covariance)
        self.angular_velocity_covariance = tuple(float(v) for v in angular_velocity_covariance)
        self.linear_acceleration_covariance = tuple(
            float(v) for v in linear_acceleration_covariance)
        b = _Builder()
        b.header(frame_id)
        b.var_doubles("orientation_", ("orientation",), "xyzw")
        b.doubles(self.orientation_covariance, 9, "orientation_covariance", match_covariance)
        b.var_doubles("angular_velocity_", ("angular_velocity",), _XYZ)
        b.doubles(self.angular_velocity_covariance, 9, "angular_velocity_covariance",
                  match_covariance)
        b.var_doubles("linear_acceleration_", ("linear_acceleration",), _XYZ)
        b.doubles(self.linear_acceleration_covariance, 9, "linear_acceleration_covariance",
                  match_covariance)
        self._build(b)


class OdometryLayout(Layout):
    """nav_msgs/Odometry; pose/twist covariances (36 doubles each) are constants."""

    type_name = "nav_msgs/msg/Odometry"

    def __init__(self, frame_id: str = "", child_frame_id: str = "",
                 pose_covariance: Sequence[float] = (0.0,) * 36,
                 twist_covariance: Sequence[float] = (0.0,) * 36,
                 match_covariance: bool = True) -> None:
        self.frame_id = frame_id
        self.child_frame_id = child_frame_id
        self.pose_covariance = tuple(float(v) for v in pose_covariance)
        self.twist_covariance = tuple(float(v) for v in twist_covariance)
        b = _Builder()
        b.header(frame_id)
        b.string(child_frame_id)
        b.var_doubles("position_", ("pose", "pose", "position"), _XYZ)
        b.var_doubles("orientation_", ("pose", "pose", "orientation"), "xyzw")
        b.doubles(self.pose_covariance, 36, "pose_covariance", match_covariance)
        b.var_doubles("linear_", ("twist", "twist", "linear"), _XYZ)
        b.var_doubles("angular_", ("twist", "twist", "angular"), _XYZ)
        b.doubles(self.twist_covariance, 36, "twist_covariance", match_covariance)
        self._build(b)


class TimeReferenceLayout(Layout):
    type_name = "sensor_msgs/msg/TimeReference"

    def __init__(self, frame_id: str = "", source: str = "") -> None:
        self.frame_id = frame_id
        self.source = source
        b = _Builder()
        b.header(frame_id)
        b.var("i", "time_ref_sec", ("time_ref", "sec"))
        b.var("I", "time_ref_nanosec", ("time_ref", "nanosec"))
        b.string(source)
        self._build(b)


class ClockLayout(Layout):
    """rosgraph_msgs/Clock (same bytes as :func:`eps_sim.wire.clock_cdr`)."""

    type_name = "rosgraph_msgs/msg/Clock"

    def __init__(self) -> None:
        b = _Builder()
        b.var("i", "sec", ("clock", "sec"))
        b.var("I", "nanosec", ("clock", "nanosec"))
        self._build(b)
