"""Reading rosbag2 MCAP bags: raw CDR (:func:`read_bag`), deserialized (:func:`read_messages`),
``ros2 bag info`` (:func:`bag_summary`, :func:`format_info`).

Every file is verified before anything is read from it (:func:`verify_file`: magic, footer,
summary and data-section CRCs, every chunk's CRC, every record's fields, the indexes against
the records, metadata.yaml's count against the file).  Errors are :class:`BagError` subclasses
with the path and what to do: a missing directory (:class:`BagNotFoundError`), a recording that
was never closed -- no metadata.yaml or an MCAP file without footer (:class:`BagTruncatedError`:
run ``eps-sim bag recover``), a damaged file (:class:`BagCorruptError`, which names the first
damaged record), a bag without messages (:class:`BagEmptyError`).
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, Iterable, Iterator, List, Optional, Tuple

from .errors import BagCorruptError, BagEmptyError, BagError, BagNotFoundError, BagTruncatedError
from .metadata import FILENAME as METADATA_FILENAME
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


#: verified files: (path, inode, size, mtime) -> message count (a bag is read several times per command)
_VERIFIED: Dict[Tuple[str, int, int, int], int] = {}


def verify_file(p: Path, bag: Path) -> int:
    """Check every byte of the MCAP file ``p`` that can be checked (see :mod:`.salvage`);
    returns its message count.  BagTruncatedError / BagCorruptError say what is wrong and that
    ``eps-sim bag recover`` keeps what is intact."""
    from .recover import scan_file

    try:
        st = p.stat()
    except OSError as exc:
        raise BagError(f"{p}: cannot read: {exc.strerror or exc}") from None
    key = (str(p.resolve()), st.st_ino, st.st_size, st.st_mtime_ns)
    if key in _VERIFIED:
        return _VERIFIED[key]
    scan = scan_file(p)
    hint = f"run `eps-sim bag recover {bag}` to keep what is intact"
    if scan.truncated:
        raise BagTruncatedError(f"{p}: truncated (no MCAP footer; the recording was cut off or the file was "
                                f"damaged) -- {hint}")
    if scan.problems:
        n = len(scan.problems) - 1
        more = f" (and {n} more problem{'s' if n > 1 else ''})" if n else ""
        raise BagCorruptError(f"{p}: damaged: {scan.problems[0]}{more} -- {hint}")
    if len(_VERIFIED) > 64:
        _VERIFIED.clear()
    _VERIFIED[key] = scan.message_count
    return scan.message_count


def _verify_bag(bag: Path, meta: BagMetadata, paths: List[Path]) -> None:
    counts = {p.name: verify_file(p, bag) for p in paths}
    total = sum(counts.values())
    if total != meta.message_count:
        raise BagCorruptError(f"{bag / METADATA_FILENAME}: says {meta.message_count} messages, the MCAP file(s) "
                              f"hold {total} -- run `eps-sim bag recover {bag}`")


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
    _verify_bag(bag, meta, paths)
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
            except (McapError, ValueError, EOFError, KeyError, IndexError) as exc:
                raise BagCorruptError(f"{p}: damaged MCAP file ({type(exc).__name__}: {exc}) -- run "
                                      f"`eps-sim bag recover {bag}`") from None


def bag_types(path) -> Dict[str, Tuple[str, str]]:
    """{type name: (schema encoding, schema text)} of the bag's schemas."""
    from mcap.reader import make_reader

    bag, meta, paths = _storage_paths(path)
    _verify_bag(bag, meta, paths)
    out: Dict[str, Tuple[str, str]] = {}
    for p in paths:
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
    try:
        store = typestore_for(path)
    except BagError:
        raise
    except Exception as exc:                      # rosbags cannot parse a schema text
        raise BagCorruptError(f"{path}: a message definition in the bag does not parse ({type(exc).__name__}: "
                              f"{exc})") from None

    def gen():
        for topic, t, msgtype, data in raw:
            try:
                msg = deserialize(store, data, msgtype)
            except Exception as exc:              # rosbags' errors for bytes that do not fit the type
                raise BagCorruptError(f"{path}: the {topic} message at log time {t} ns does not deserialize "
                                      f"as {msgtype} ({type(exc).__name__}: {exc})") from None
            yield topic, t, msg

    return gen()


def bag_summary(path) -> BagSummary:
    """The ``ros2 bag info`` facts of the bag at ``path`` (metadata.yaml + file sizes)."""
    bag, meta, paths = _storage_paths(path)
    _verify_bag(bag, meta, paths)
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
