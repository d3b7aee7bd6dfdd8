"""The publisher QoS of a replayed topic, from the bag's recorded ``offered_qos_profiles``.

Like ``ros2 bag play``: the player offers what the recorded publishers offered.

* reliability / durability: the recorded value when every recorded publisher agrees; when they
  disagree, the most *compatible* offer (reliable if any was reliable -- a reliable writer
  matches reliable and best-effort readers; transient_local if any was -- it matches volatile
  and transient-local readers), with a warning.  eps_sim's lockstep writers record as
  reliable + transient_local, which the live nodes' readers require.
* history / depth: discovery never carries them (bags say ``unknown``, 0), so keep-last with
  ``default_depth`` (the lockstep depth, 1000: the slack a lagging reader such as the recorder
  gets); a recorded keep_last/keep_all with a depth is used as recorded.
* deadline / lifespan / liveliness lease: as recorded when finite and non-zero, else the default
  (infinite); liveliness kind as recorded.
"""
from __future__ import annotations

from typing import List, Optional, Sequence, Tuple

from rclpy.duration import Duration
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                       ReliabilityPolicy)

from ..bag.qos import INFINITE_NS, QosProfile as BagQos

_REL = {"reliable": ReliabilityPolicy.RELIABLE, "best_effort": ReliabilityPolicy.BEST_EFFORT}
_DUR = {"transient_local": DurabilityPolicy.TRANSIENT_LOCAL, "volatile": DurabilityPolicy.VOLATILE}
_LIV = {"automatic": LivelinessPolicy.AUTOMATIC, "manual_by_topic": LivelinessPolicy.MANUAL_BY_TOPIC}


def _finite(ns: int) -> bool:
    return 0 < ns < INFINITE_NS


def replay_qos(profiles: Sequence[BagQos], default_depth: int = 1000) -> Tuple[QoSProfile, List[str]]:
    """(rclpy QoSProfile to publish with, warnings) for one topic's recorded profiles."""
    warnings: List[str] = []
    rels = {p.reliability for p in profiles if p.reliability in _REL}
    durs = {p.durability for p in profiles if p.durability in _DUR}
    if len(rels) > 1:
        warnings.append(f"recorded publishers disagree on reliability ({', '.join(sorted(rels))}): "
                        f"offering reliable")
    if len(durs) > 1:
        warnings.append(f"recorded publishers disagree on durability ({', '.join(sorted(durs))}): "
                        f"offering transient_local")
    reliability = ReliabilityPolicy.RELIABLE if ("reliable" in rels or not rels) else ReliabilityPolicy.BEST_EFFORT
    durability = DurabilityPolicy.TRANSIENT_LOCAL if "transient_local" in durs else DurabilityPolicy.VOLATILE
    first: Optional[BagQos] = profiles[0] if profiles else None
    kwargs = dict(reliability=reliability, durability=durability)
    if first is not None and first.history == "keep_all":
        kwargs["history"] = HistoryPolicy.KEEP_ALL
    else:
        depth = first.depth if (first is not None and first.history == "keep_last" and first.depth > 0) \
            else default_depth
        kwargs.update(history=HistoryPolicy.KEEP_LAST, depth=int(depth))
    if first is not None:
        if _finite(first.deadline_ns):
            kwargs["deadline"] = Duration(nanoseconds=first.deadline_ns)
        if _finite(first.lifespan_ns):
            kwargs["lifespan"] = Duration(nanoseconds=first.lifespan_ns)
        if first.liveliness in _LIV:
            kwargs["liveliness"] = _LIV[first.liveliness]
        if _finite(first.liveliness_lease_duration_ns):
            kwargs["liveliness_lease_duration"] = Duration(nanoseconds=first.liveliness_lease_duration_ns)
        kwargs["avoid_ros_namespace_conventions"] = bool(first.avoid_ros_namespace_conventions)
    return QoSProfile(**kwargs), warnings


def describe(qos: QoSProfile) -> str:
    """Short text, e.g. ``reliable/transient_local/keep_last(1000)``."""
    hist = "keep_all" if qos.history == HistoryPolicy.KEEP_ALL else f"keep_last({qos.depth})"
    return f"{qos.reliability.short_key}/{qos.durability.short_key}/{hist}"
