"""Reading rosbag2 MCAP bags: raw CDR (:func:`read_bag`), deserialized (:func:`read_messages`),
``ros2 bag info`` (:func:`bag_summary`, :func:`format_info`).

Errors are :class:`BagError` subclasses with the path and what to do: a missing directory
(:class:`BagNotFoundError`), a recording that was never closed -- no metadata.yaml or an MCAP file
without footer (:class:`BagTruncatedError`: run ``eps-sim bag recover``), a bag without messages
(:class:`BagEmptyError`).
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, Iterable, Iterator, List, Optional, Tuple

from . import _mcap
from .errors import BagEmptyError, BagError, BagNotFoundError, BagTruncatedError
from .metadata import BagMetadata, read_metadata
from .qos import QosProfile

RawMessage = Tuple[str, int, str, bytes]            # topic, log time (ns), type, CDR bytes


@dataclass
class TopicSummary:
    name: str
    type: str
    message_count: int
    serialization_format: str
    offered_qos_profiles: Tuple[QosProfile, ...] = ()
    type_description_hash: str = ""


@dataclass
class BagSummary:
    """What ``ros2 bag info`` shows (from metadata.yaml, as ros2 bag info does)."""

    path: str
    files: List[str]
    bag_size: int
    storage_identifier: str
    ros_distro: str
    duration_ns: int
    start_ns: int
    end_ns: int
    message_count: int
    topics: List[TopicSummary]
    custom_data: Dict[str, str] = field(default_factory=dict)
    version: int = 0

    def format(self) -> str:
        return format_info(self)


def _storage_paths(path) -> Tuple[Path, BagMetadata, List[Path]]:
    bag = Path(path)
    if bag.is_file() and bag.suffix == ".mcap":
        bag = bag.parent
    meta = read_metadata(bag)
    if meta.storage_identifier != "mcap":
        raise BagError(f"{bag}: storage {meta.storage_identifier!r} is not supported (only mcap)")
    if meta.compression_mode:
        raise BagError(f"{bag}: compression mode {meta.compression_mode!r} is not supported")
    paths = []
    for name in meta.relative_file_paths:
        p = bag / Path(name).name
        if not p.is_file():
            raise BagNotFoundError(f"{bag}: storage file {p.name} listed in metadata.yaml is missing")
        paths.append(p)
    if not paths:
        raise BagError(f"{bag}: metadata.yaml lists no storage files")
    return bag, meta, paths


def _check_complete(p: Path) -> None:
    size = p.stat().st_size
    with open(p, "rb") as f:
        if f.read(8) != _mcap.MAGIC:
            raise BagError(f"{p}: not an MCAP file")
        if not _mcap.has_footer(f, size):
            raise BagTruncatedError(f"{p}: truncated (no MCAP footer; the recording was cut off or the "
                                    f"file was damaged) -- run `eps-sim bag recover {p.parent}`")


def read_bag(path, topics: Optional[Iterable[str]] = None) -> Iterator[RawMessage]:
    """(topic, log_time_ns, type, cdr_bytes) of every message, in log-time order.

    The bag is checked before the first message is produced (errors are raised by this call,
    not by the first ``next``).
    """
    bag, meta, paths = _storage_paths(path)
    wanted = None if topics is None else set(topics)
    if wanted is not None:
        unknown = wanted - {t.name for t in meta.topics}
        if unknown:
            raise BagError(f"{bag}: no topic(s) {sorted(unknown)} in the bag "
                           f"(it has {sorted(t.name for t in meta.topics)})")
    for p in paths:
        _check_complete(p)
    if meta.message_count == 0:
        raise BagEmptyError(f"{bag}: the bag holds no messages")
    return _iter_raw(bag, paths, wanted)


def _iter_raw(bag: Path, paths: List[Path], wanted) -> Iterator[RawMessage]:
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    for p in paths:
        with open(p, "rb") as f:
            try:
                reader = make_reader(f)
                for schema, channel, message in reader.iter_messages(
                        topics=None if wanted is None else list(wanted), log_time_order=True):
                    yield channel.topic, message.log_time, schema.name if schema else "", message.data
            except (McapError, ValueError, EOFError) as exc:
                raise BagError(f"{p}: damaged MCAP file ({exc}) -- try `eps-sim bag recover {bag}`") from exc


def bag_types(path) -> Dict[str, Tuple[str, str]]:
    """{type name: (schema encoding, schema text)} of the bag's schemas."""
    from mcap.reader import make_reader

    _, _, paths = _storage_paths(path)
    out: Dict[str, Tuple[str, str]] = {}
    for p in paths:
        _check_complete(p)
        with open(p, "rb") as f:
            summary = make_reader(f).get_summary()
            for s in (summary.schemas.values() if summary else ()):
                out.setdefault(s.name, (s.encoding, s.data.decode("utf-8")))
    return out


def typestore_for(path):
    """A rosbags typestore with the Jazzy standard types plus every type the bag defines."""
    from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    extra = {}
    for name, (encoding, text) in bag_types(path).items():
        if name in store.fielddefs:
            continue
        if encoding == "ros2msg":
            extra.update(get_types_from_msg(text, name))
        elif encoding == "ros2idl":
            for part in text.split("=" * 80 + "\n")[1:]:
                extra.update(get_types_from_idl(part.split("\n", 1)[1]))
    extra = {k: v for k, v in extra.items() if k not in store.fielddefs}
    if extra:
        store.register(extra)
    return store


def deserialize(store, data: bytes, msgtype: str):
    """rosbags CDR deserialization that also accepts more than 3 bytes of trailing padding
    (``rclpy.serialization.serialize_message`` returns the *estimated* size, which for messages
    ending in empty sequences of 8-byte types is longer than the data)."""
    from rosbags.serde import SerdeError

    try:
        return store.deserialize_cdr(data, msgtype)
    except SerdeError as exc:
        if "size mismatch" not in str(exc):
            raise
        msgdef = store.get_msgdef(msgtype)
        func = msgdef.deserialize_cdr_le if data[1] else msgdef.deserialize_cdr_be
        return func(memoryview(data)[4:], 0, msgdef.cls, store)[0]


def read_messages(path, topics: Optional[Iterable[str]] = None) -> Iterator[Tuple[str, int, object]]:
    """(topic, log_time_ns, message) with messages deserialized by rosbags (its dataclasses)."""
    raw = read_bag(path, topics)
    store = typestore_for(path)

    def gen():
        for topic, t, msgtype, data in raw:
            yield topic, t, deserialize(store, data, msgtype)

    return gen()


def bag_summary(path) -> BagSummary:
    """The ``ros2 bag info`` facts of the bag at ``path`` (metadata.yaml + file sizes)."""
    bag, meta, paths = _storage_paths(path)
    for p in paths:
        _check_complete(p)
    return BagSummary(
        path=str(bag), files=[p.name for p in paths], bag_size=sum(os.path.getsize(p) for p in paths),
        storage_identifier=meta.storage_identifier, ros_distro=meta.ros_distro,
        duration_ns=meta.duration_ns, start_ns=meta.starting_time_ns, end_ns=meta.end_time_ns,
        message_count=meta.message_count,
        topics=[TopicSummary(t.name, t.type, t.message_count, t.serialization_format, t.offered_qos_profiles,
                             t.type_description_hash) for t in meta.topics],
        custom_data=dict(meta.custom_data), version=meta.version)


# -- ros2 bag info layout (rosbag2_py format_bag_metadata.cpp) ---------------------------------

def _file_size(n: int) -> str:
    units = ["B", "KiB", "MiB", "GiB", "TiB"]
    size, i = float(n), 0
    while size >= 1024 and i < 4:
        size /= 1024
        i += 1
    return f"{size:.0f} {units[i]}" if i == 0 else f"{size:.1f} {units[i]}"


def _seconds(ns: int) -> str:
    ms = ns // 1_000_000
    return f"{ms // 1000}.{ms % 1000:03d}"


def _time_point(ns: int) -> str:
    ms = ns // 1_000_000
    tm = time.localtime(ms // 1000)
    return f"{time.strftime('%b %e %Y %H:%M:%S', tm)}.{ms % 1000:03d} ({_seconds(ns)})"


def format_info(s: BagSummary) -> str:
    """The text ``ros2 bag info`` prints for the bag."""
    pad = " " * 19
    lines = ["", "Files:             " + (s.files[0] if s.files else "")]
    lines += [pad + f for f in s.files[1:]]
    lines += [f"Bag size:          {_file_size(s.bag_size)}",
              f"Storage id:        {s.storage_identifier}",
              f"ROS Distro:        {s.ros_distro or 'unknown'}",
              f"Duration:          {_seconds(s.duration_ns)}s",
              f"Start:             {_time_point(s.start_ns)}",
              f"End:               {_time_point(s.end_ns)}",
              f"Messages:          {s.message_count}"]
    topic_lines = [f"Topic: {t.name} | Type: {t.type} | Count: {t.message_count} | "
                   f"Serialization Format: {t.serialization_format}" for t in s.topics]
    lines.append("Topic information: " + (topic_lines[0] if topic_lines else ""))
    lines += [pad + line for line in topic_lines[1:]]
    lines += ["Service:           0", "Service information: "]
    return "\n".join(lines) + "\n"
