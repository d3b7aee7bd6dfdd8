"""Offered-QoS records the way rosbag2 Jazzy (metadata version 9) stores them.

rosbag2 records, per topic, the QoS profiles its publishers *offered* (as discovered through the
graph), and writes them twice:

* in ``metadata.yaml``: ``offered_qos_profiles`` is a YAML **sequence** of maps (version 9; it was
  a YAML-in-a-string with integer enums up to version 8);
* in the MCAP channel's metadata, key ``offered_qos_profiles``: the same sequence dumped to a YAML
  string (``YAML::Dump``).

Policies are written by name (``rmw_qos_*_policy_to_str``: ``keep_last``, ``reliable``,
``volatile``, ``automatic``, ..., ``unknown``), durations as ``{sec, nsec}`` with "infinite" =
``RMW_DURATION_INFINITE`` = {sec: 9223372036, nsec: 854775807}.

Nothing here needs rclpy; :func:`from_rclpy` converts ``rclpy.qos.QoSProfile`` objects (e.g. the
``qos_profile`` of ``node.get_publishers_info_by_topic(topic)`` entries, which is exactly what
``ros2 bag record`` stores) by duck typing.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Dict, Iterable, List, Sequence, Tuple, Union

from . import _yaml

NS_PER_S = 1_000_000_000
#: RMW_DURATION_INFINITE (INT64_MAX ns) as rosbag2 writes it
INFINITE_NS = 2**63 - 1

HISTORY = {0: "system_default", 1: "keep_last", 2: "keep_all", 3: "unknown"}
RELIABILITY = {0: "system_default", 1: "reliable", 2: "best_effort", 3: "unknown", 4: "best_available"}
DURABILITY = {0: "system_default", 1: "transient_local", 2: "volatile", 3: "unknown", 4: "best_available"}
LIVELINESS = {0: "system_default", 1: "automatic", 3: "manual_by_topic", 4: "unknown", 5: "best_available"}


def _duration(ns: int) -> Dict[str, int]:
    sec, nsec = divmod(int(ns), NS_PER_S)
    return {"sec": sec, "nsec": nsec}


@dataclass(frozen=True)
class QosProfile:
    """One offered QoS profile (policy names as rosbag2 writes them; durations in ns)."""

    history: str = "unknown"
    depth: int = 0
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline_ns: int = INFINITE_NS
    lifespan_ns: int = INFINITE_NS
    liveliness: str = "automatic"
    liveliness_lease_duration_ns: int = INFINITE_NS
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self):
        for name, table in (("history", HISTORY), ("reliability", RELIABILITY),
                            ("durability", DURABILITY), ("liveliness", LIVELINESS)):
            if getattr(self, name) not in table.values():
                raise ValueError(f"QoS {name} must be one of {sorted(set(table.values()))}, "
                                 f"not {getattr(self, name)!r}")
        if self.depth < 0:
            raise ValueError("QoS depth must be >= 0")

    def to_dict(self) -> Dict[str, Any]:
        """The map rosbag2 writes for this profile (key order as rosbag2's encoder)."""
        return {
            "history": self.history,
            "depth": int(self.depth),
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": _duration(self.deadline_ns),
            "lifespan": _duration(self.lifespan_ns),
            "liveliness": self.liveliness,
            "liveliness_lease_duration": _duration(self.liveliness_lease_duration_ns),
            "avoid_ros_namespace_conventions": bool(self.avoid_ros_namespace_conventions),
        }

    @classmethod
    def from_dict(cls, d: Dict[str, Any]) -> "QosProfile":
        """Inverse of :meth:`to_dict`; also accepts version <= 8 integer enums."""
        def pol(key, table):
            v = d.get(key, "unknown")
            if isinstance(v, bool) or not isinstance(v, (int, str)):
                raise ValueError(f"QoS {key}: {v!r}")
            return table.get(v, "unknown") if isinstance(v, int) else str(v).lower()

        def dur(key):
            v = d.get(key) or {}
            return int(v.get("sec", 0)) * NS_PER_S + int(v.get("nsec", 0))

        return cls(history=pol("history", HISTORY), depth=int(d.get("depth", 0)),
                   reliability=pol("reliability", RELIABILITY), durability=pol("durability", DURABILITY),
                   deadline_ns=dur("deadline"), lifespan_ns=dur("lifespan"),
                   liveliness=pol("liveliness", LIVELINESS),
                   liveliness_lease_duration_ns=dur("liveliness_lease_duration"),
                   avoid_ros_namespace_conventions=bool(d.get("avoid_ros_namespace_conventions", False)))


#: What the graph reports for a default rclpy/rclcpp publisher (reliable, volatile) and so what
#: ``ros2 bag record`` stores for it: discovery does not carry history/depth ("unknown", 0) and
#: the unset durations come back infinite.
DEFAULT_OFFERED = QosProfile()

QosLike = Union[QosProfile, Dict[str, Any], Any]


def _enum_name(value: Any, table: Dict[int, str]) -> str:
    key = getattr(value, "short_key", None)          # rclpy QoSPolicyEnum
    if isinstance(key, str) and key in table.values():
        return key
    return table.get(int(value), "unknown")


def _ns(value: Any) -> int:
    ns = getattr(value, "nanoseconds", value)        # rclpy Duration
    ns = int(ns)
    return ns


def from_rclpy(profile: Any) -> QosProfile:
    """Convert an ``rclpy.qos.QoSProfile`` (or anything with its attributes) to :class:`QosProfile`.

    rclpy's "default" durations (0 ns) are kept as 0, as rosbag2 does for the profile it is
    given; profiles discovered from the graph already carry the infinite values.
    """
    return QosProfile(
        history=_enum_name(profile.history, HISTORY),
        depth=int(profile.depth),
        reliability=_enum_name(profile.reliability, RELIABILITY),
        durability=_enum_name(profile.durability, DURABILITY),
        deadline_ns=_ns(profile.deadline),
        lifespan_ns=_ns(profile.lifespan),
        liveliness=_enum_name(profile.liveliness, LIVELINESS),
        liveliness_lease_duration_ns=_ns(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def normalize(profiles: Union[None, QosLike, Iterable[QosLike]]) -> Tuple[QosProfile, ...]:
    """A tuple of :class:`QosProfile` from None (-> ``(DEFAULT_OFFERED,)``), one profile or many
    (each a :class:`QosProfile`, a rosbag2-style dict or an rclpy ``QoSProfile``)."""
    if profiles is None:
        return (DEFAULT_OFFERED,)
    if isinstance(profiles, (QosProfile, dict)) or hasattr(profiles, "reliability"):
        profiles = [profiles]
    out: List[QosProfile] = []
    for p in profiles:
        if isinstance(p, QosProfile):
            out.append(p)
        elif isinstance(p, dict):
            out.append(QosProfile.from_dict(p))
        else:
            out.append(from_rclpy(p))
    return tuple(out)


def to_list(profiles: Sequence[QosProfile]) -> List[Dict[str, Any]]:
    """The value of ``offered_qos_profiles`` in metadata.yaml (version 9)."""
    return [p.to_dict() for p in profiles]


def to_yaml_string(profiles: Sequence[QosProfile]) -> str:
    """The value of the MCAP channel metadata ``offered_qos_profiles`` (``YAML::Dump`` layout)."""
    return _yaml.dump(to_list(profiles))


def parse(value: Union[str, List[Dict[str, Any]], None]) -> Tuple[QosProfile, ...]:
    """Profiles from either storage form (YAML string or already-parsed list); ``()`` for empty."""
    import yaml

    if value is None or value == "":
        return ()
    if isinstance(value, str):
        value = yaml.safe_load(value)
    if not value:
        return ()
    return tuple(QosProfile.from_dict(d) for d in value)


def offered_qos_from_graph(node: Any, topic: str) -> Tuple[QosProfile, ...]:
    """The offered profiles of the current publishers of ``topic`` (what ``ros2 bag record``
    stores); ``(DEFAULT_OFFERED,)`` if there are none yet."""
    infos = node.get_publishers_info_by_topic(topic)
    profiles = tuple(from_rclpy(i.qos_profile) for i in infos)
    return profiles or (DEFAULT_OFFERED,)
