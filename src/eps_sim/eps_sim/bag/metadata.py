"""``metadata.yaml`` of a rosbag2 bag, version 9 (rosbag2 Jazzy), as ``ros2 bag record`` writes it.

Field list and types (rosbag2_storage ``yaml.hpp`` ``convert<BagMetadata>::encode``, in order):

.. code-block:: yaml

    rosbag2_bagfile_information:
      version: 9                                  # int
      storage_identifier: mcap                    # str
      duration: {nanoseconds: int}                # last - first message log time
      starting_time: {nanoseconds_since_epoch: int}
      message_count: int
      topics_with_message_count:                  # list
        - topic_metadata:
            name: str
            type: str                             # pkg/msg/Type
            serialization_format: cdr
            offered_qos_profiles: [ {history: str, depth: int, reliability: str, durability: str,
                                     deadline: {sec, nsec}, lifespan: {sec, nsec}, liveliness: str,
                                     liveliness_lease_duration: {sec, nsec},
                                     avoid_ros_namespace_conventions: bool}, ... ]
            type_description_hash: RIHS01_...
          message_count: int
      compression_format: ""                      # str ("" = none)
      compression_mode: ""                        # str ("" = none)
      relative_file_paths: [str]                  # file names relative to the bag directory
      files:
        - {path: str, starting_time: {nanoseconds_since_epoch: int}, duration: {nanoseconds: int},
           message_count: int}
      custom_data: {str: str} or ~                # ~ when empty
      ros_distro: jazzy
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

import yaml

from . import _yaml
from .errors import BagError, BagNotFoundError, BagTruncatedError
from .qos import QosProfile, parse as parse_qos, to_list

VERSION = 9
STORAGE_IDENTIFIER = "mcap"
ROS_DISTRO = "jazzy"
FILENAME = "metadata.yaml"


@dataclass
class TopicInfo:
    name: str
    type: str
    serialization_format: str = "cdr"
    offered_qos_profiles: Tuple[QosProfile, ...] = ()
    type_description_hash: str = ""
    message_count: int = 0


@dataclass
class FileInfo:
    path: str
    starting_time_ns: int
    duration_ns: int
    message_count: int


@dataclass
class BagMetadata:
    topics: List[TopicInfo]
    files: List[FileInfo]
    starting_time_ns: int
    duration_ns: int
    message_count: int
    custom_data: Dict[str, str] = field(default_factory=dict)
    version: int = VERSION
    storage_identifier: str = STORAGE_IDENTIFIER
    compression_format: str = ""
    compression_mode: str = ""
    ros_distro: str = ROS_DISTRO

    @property
    def relative_file_paths(self) -> List[str]:
        return [f.path for f in self.files]

    @property
    def end_time_ns(self) -> int:
        return self.starting_time_ns + self.duration_ns

    def to_dict(self) -> Dict[str, Any]:
        """The ``rosbag2_bagfile_information`` map (key order as rosbag2's encoder)."""
        return {
            "version": int(self.version),
            "storage_identifier": self.storage_identifier,
            "duration": {"nanoseconds": int(self.duration_ns)},
            "starting_time": {"nanoseconds_since_epoch": int(self.starting_time_ns)},
            "message_count": int(self.message_count),
            "topics_with_message_count": [
                {"topic_metadata": {"name": t.name, "type": t.type,
                                    "serialization_format": t.serialization_format,
                                    "offered_qos_profiles": to_list(t.offered_qos_profiles),
                                    "type_description_hash": t.type_description_hash},
                 "message_count": int(t.message_count)}
                for t in self.topics],
            "compression_format": self.compression_format,
            "compression_mode": self.compression_mode,
            "relative_file_paths": self.relative_file_paths,
            "files": [{"path": f.path,
                       "starting_time": {"nanoseconds_since_epoch": int(f.starting_time_ns)},
                       "duration": {"nanoseconds": int(f.duration_ns)},
                       "message_count": int(f.message_count)} for f in self.files],
            "custom_data": dict(self.custom_data) or None,
            "ros_distro": self.ros_distro,
        }

    def dump(self) -> str:
        """The metadata.yaml text."""
        return _yaml.dump({"rosbag2_bagfile_information": self.to_dict()}) + "\n"

    def serialized_metadata(self) -> str:
        """The ``serialized_metadata`` value of the MCAP ``rosbag2`` metadata record
        (``YAML::Dump`` of the BagMetadata map, without the top-level key)."""
        return _yaml.dump(self.to_dict())


def write_metadata(bag_dir: Path, meta: BagMetadata, *, fsync: bool = True) -> Path:
    """Write ``bag_dir/metadata.yaml`` atomically (temp file + rename); returns its path."""
    path = Path(bag_dir) / FILENAME
    tmp = path.with_name(FILENAME + ".tmp")
    data = meta.dump().encode("utf-8")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    try:
        view = memoryview(data)
        while view:
            n = os.write(fd, view)
            view = view[n:]
        if fsync:
            os.fsync(fd)
    finally:
        os.close(fd)
    os.replace(tmp, path)
    if fsync:
        _fsync_dir(path.parent)
    return path


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _get(d: Dict[str, Any], key: str, typ, where: str):
    if not isinstance(d, dict) or key not in d:
        raise BagError(f"{where}: missing key {key!r}")
    value = d[key]
    if typ is not None and not isinstance(value, typ) or isinstance(value, bool) and typ is int:
        raise BagError(f"{where}: {key} must be {getattr(typ, '__name__', typ)}, got {value!r}")
    return value


def read_metadata(bag_dir: Path) -> BagMetadata:
    """Parse ``bag_dir/metadata.yaml`` (version <= 9) with clear errors."""
    bag_dir = Path(bag_dir)
    if not bag_dir.exists():
        raise BagNotFoundError(f"{bag_dir}: no such bag directory")
    if not bag_dir.is_dir():
        raise BagError(f"{bag_dir}: not a bag directory (a rosbag2 bag is a directory)")
    path = bag_dir / FILENAME
    if not path.is_file():
        storage = sorted(p.name for p in bag_dir.glob("*.mcap"))
        if storage:
            raise BagTruncatedError(f"{bag_dir}: no {FILENAME} next to {', '.join(storage)}: the recording "
                                    f"was not closed (crash?); run `eps-sim bag recover {bag_dir}`")
        raise BagNotFoundError(f"{bag_dir}: not a bag (no {FILENAME}, no .mcap file)")
    where = str(path)
    try:
        doc = yaml.load(path.read_text(encoding="utf-8"), Loader=_yaml.LOADER)
    except yaml.YAMLError as exc:
        from ..params.yamlfile import yaml_error_text
        raise BagError(f"{where}: unreadable: invalid YAML: {yaml_error_text(exc)}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise BagError(f"{where}: unreadable: {exc}") from None
    return metadata_from_info(_get(doc, "rosbag2_bagfile_information", dict, where), where)


def metadata_from_info(info: Dict[str, Any], where: str) -> BagMetadata:
    """The ``rosbag2_bagfile_information`` map (also the MCAP ``rosbag2`` record's
    ``serialized_metadata``) as BagMetadata; BagError names ``where`` and the bad key."""
    if not isinstance(info, dict):
        raise BagError(f"{where}: not a rosbag2 metadata map")
    version = _get(info, "version", int, where)
    if version > VERSION:
        raise BagError(f"{where}: metadata version {version} is newer than supported ({VERSION})")
    topics = []
    for i, entry in enumerate(_get(info, "topics_with_message_count", list, where)):
        w = f"{where}: topics_with_message_count[{i}]"
        tm = _get(entry, "topic_metadata", dict, w)
        try:
            profiles = parse_qos(tm.get("offered_qos_profiles"))
        except (ValueError, TypeError, yaml.YAMLError) as exc:
            raise BagError(f"{w}: offered_qos_profiles: {exc}") from None
        topics.append(TopicInfo(name=_get(tm, "name", str, w), type=_get(tm, "type", str, w),
                                serialization_format=_get(tm, "serialization_format", str, w),
                                offered_qos_profiles=profiles,
                                type_description_hash=str(tm.get("type_description_hash", "") or ""),
                                message_count=_get(entry, "message_count", int, w)))
    rel = _get(info, "relative_file_paths", list, where)
    files = []
    for i, f in enumerate(info.get("files") or []):
        w = f"{where}: files[{i}]"
        files.append(FileInfo(path=_get(f, "path", str, w),
                              starting_time_ns=_get(_get(f, "starting_time", dict, w),
                                                    "nanoseconds_since_epoch", int, w),
                              duration_ns=_get(_get(f, "duration", dict, w), "nanoseconds", int, w),
                              message_count=_get(f, "message_count", int, w)))
    if not files:          # version < 5 bags list only the paths
        files = [FileInfo(str(p), 0, 0, 0) for p in rel]
    custom = info.get("custom_data") or {}
    if not isinstance(custom, dict):
        raise BagError(f"{where}: custom_data must be a map, got {custom!r}")
    return BagMetadata(
        topics=topics, files=files,
        starting_time_ns=_get(_get(info, "starting_time", dict, where), "nanoseconds_since_epoch", int, where),
        duration_ns=_get(_get(info, "duration", dict, where), "nanoseconds", int, where),
        message_count=_get(info, "message_count", int, where),
        custom_data={str(k): str(v) for k, v in custom.items()},
        version=version,
        storage_identifier=_get(info, "storage_identifier", str, where),
        compression_format=str(info.get("compression_format", "") or ""),
        compression_mode=str(info.get("compression_mode", "") or ""),
        ros_distro=str(info.get("ros_distro", "") or ""),
    )


def build_metadata(file_name: str, topics: Sequence[TopicInfo], start_ns: Optional[int],
                   end_ns: Optional[int], custom_data: Dict[str, str]) -> BagMetadata:
    """Metadata for a single-file bag from the per-topic counts and the log-time range."""
    count = sum(t.message_count for t in topics)
    start = int(start_ns) if count and start_ns is not None else 0
    duration = int(end_ns - start_ns) if count and start_ns is not None and end_ns is not None else 0
    return BagMetadata(topics=list(topics), files=[FileInfo(file_name, start, duration, count)],
                       starting_time_ns=start, duration_ns=duration, message_count=count,
                       custom_data=dict(custom_data))
