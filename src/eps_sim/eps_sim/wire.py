"""The wire, without ROS: what eps_sim knows about serialized (CDR) messages short of decoding them.

One module for every reader and writer of message bytes -- the lockstep, the nodes, the recorder,
the player and the tests: the header stamp of a serialized message (read, and rewritten in place),
the serialized ``/clock`` sample of a sim time, and message type names with their Python classes
(imported on first use: importing this module needs neither rclpy nor a message package).

The stamp: every stamped message starts with ``std_msgs/Header``, whose first field is
``builtin_interfaces/Time stamp`` (``int32 sec, uint32 nanosec``), and so does
``rosgraph_msgs/Clock``. After the 4-byte encapsulation header (plain CDR ``00 00``/``00 01``,
XCDR2-plain ``00 06``/``00 07``: big/little endian) it is at offset 4, aligned. Other
encapsulations (parameter lists, delimited) put it elsewhere: the functions then return ``None``
and the caller deserializes instead.
"""
from __future__ import annotations

import importlib
import struct
from typing import Any, Optional, Tuple

NS_PER_S = 1_000_000_000
_LE_STAMP = struct.Struct("<iI")
_BE_STAMP = struct.Struct(">iI")
_CLOCK_LE = struct.Struct("<4siI")
_CDR_LE = b"\x00\x01\x00\x00"


def stamp_struct(raw) -> Optional[struct.Struct]:
    """The struct that reads (and writes) the stamp at offset 4 of ``raw``; None if there is none."""
    if len(raw) < 12 or raw[0] != 0:
        return None
    kind = raw[1]
    if kind == 1 or kind == 7:
        return _LE_STAMP
    if kind == 0 or kind == 6:
        return _BE_STAMP
    return None


def stamp_of(raw) -> Optional[Tuple[int, int]]:
    """``(sec, nanosec)`` of the header stamp of ``raw``, or None."""
    st = stamp_struct(raw)
    return None if st is None else st.unpack_from(raw, 4)


def peek_stamp_ns(raw) -> Optional[int]:
    """The header stamp of ``raw`` in ns, or None (on every lockstep sample: :func:`stamp_struct`
    written out, one call less)."""
    if len(raw) < 12 or raw[0] != 0:
        return None
    kind = raw[1]
    if kind == 1 or kind == 7:
        sec, nsec = _LE_STAMP.unpack_from(raw, 4)
    elif kind == 0 or kind == 6:
        sec, nsec = _BE_STAMP.unpack_from(raw, 4)
    else:
        return None
    return sec * NS_PER_S + nsec


def restamp(raw: bytes, ns: int) -> bytes:
    """``raw`` with its header stamp set to ``ns`` (unchanged if it has none :func:`stamp_struct` reads)."""
    if ns < 0:
        raise ValueError("negative stamp")
    st = stamp_struct(raw)
    if st is None:
        return raw
    out = bytearray(raw)
    st.pack_into(out, 4, *divmod(ns, NS_PER_S))
    return bytes(out)


def clock_cdr(ns: int) -> bytes:
    """The serialized (CDR, little endian) ``rosgraph_msgs/Clock`` for sim time ``ns``."""
    sec, nsec = divmod(ns, NS_PER_S)
    return _CLOCK_LE.pack(_CDR_LE, sec, nsec)


def type_name_of(msg_type: Any) -> str:
    """``pkg/msg/Name`` of a generated message class."""
    mod = msg_type.__module__.split(".")
    return f"{mod[0]}/{mod[1]}/{msg_type.__name__}"


def message_class(type_name: str) -> Any:
    """``pkg/msg/Name`` (or ``pkg/Name``) -> the generated Python message class.

    Raises ValueError for a malformed name, ImportError/AttributeError for a type not installed."""
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise ValueError(f"not a message type name: {type_name!r}")
    return getattr(importlib.import_module(f"{parts[0]}.{parts[1]}"), parts[2])


def header_first(type_name: str) -> bool:
    """Does the installed type start with ``std_msgs/Header header`` (its stamp at offset 4)?"""
    try:
        cls = message_class(type_name)
    except (ImportError, AttributeError, ValueError):
        return False
    first = next(iter(cls.get_fields_and_field_types().items()), (None, None))
    return first == ("header", "std_msgs/Header")
