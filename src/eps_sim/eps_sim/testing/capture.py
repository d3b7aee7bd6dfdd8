"""Capture topics during a test and hand the messages back (and optionally keep them as a bag)."""
from __future__ import annotations

from bisect import bisect_left
from collections import defaultdict
from pathlib import Path
from typing import Any, Dict, Iterable, List, Optional

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.serialization import serialize_message

from .. import wire
from ..lockstep import protocol


class TopicCapture:
    """Subscribe (reliable, deep history) to ``topics`` and keep every message in stamp order.

    Two readers per topic: a transient-local one, which gets what a transient-local writer (every
    simulator node, scripts/external_eps_controller.py) wrote before that writer had matched it -- a
    reader sees the publisher before the writer sees the reader, and a volatile reader alone lost such
    a sample (CI: a controller's step-1 command, 1000 of 1001) -- and a volatile one, which matches a
    plain (volatile) publisher too. A message both deliver is kept once. A message stamped no later
    than the newest one the same reader delivered is a repeat -- of the lockstep's start-up handshake
    (participants re-send step 0 until everyone answered) or of a repair (on a repeated tick they
    re-send their last two steps): it is counted in ``repeats`` (per reader) and not kept, so
    ``messages[topic]`` holds one message per step.
    """

    def __init__(self, node: Node, topics: Iterable[tuple[Any, str]]) -> None:
        self.node = node
        self.messages: Dict[str, List[Any]] = defaultdict(list)
        self.types: Dict[str, Any] = {}
        self.repeats: Dict[str, int] = defaultdict(int)
        quiet = SubscriptionEventCallbacks(incompatible_qos=lambda event: None)   # a volatile writer: the other reader
        for msg_type, topic in topics:
            self.types[topic] = msg_type
            stamps: List[int] = []      # of messages[topic], ascending
            node.create_subscription(msg_type, topic, self._make_callback(topic, stamps),
                                     protocol.qos_recorder_reader(depth=10_000), event_callbacks=quiet)
            node.create_subscription(msg_type, topic, self._make_callback(topic, stamps),
                                     protocol.qos_coordinator_reader(depth=10_000))

    def _make_callback(self, topic: str, stamps: List[int]):
        """One reader's callback: its repeats counted, a stamp the other reader brought first dropped."""
        kept = self.messages[topic]
        newest = [-1]

        def on_message(msg: Any) -> None:
            st = msg.header.stamp
            ns = st.sec * protocol.NS_PER_S + st.nanosec
            if ns <= newest[0]:
                self.repeats[topic] += 1
                return
            newest[0] = ns
            at = bisect_left(stamps, ns)
            if at < len(stamps) and stamps[at] == ns:
                return
            stamps.insert(at, ns)
            kept.insert(at, msg)
        return on_message

    def __getitem__(self, topic: str) -> List[Any]:
        return self.messages[topic]

    def stamps(self, topic: str) -> List[int]:
        return [m.header.stamp.sec * protocol.NS_PER_S + m.header.stamp.nanosec for m in self.messages[topic]]

    def values(self, topic: str, getter) -> List[float]:
        """``[getter(msg) for msg in messages[topic]]``, e.g. ``lambda m: m.twist.twist.angular.z``."""
        return [getter(m) for m in self.messages[topic]]

    def save_bag(self, path: str | Path) -> Optional[Path]:
        """Write what was captured to a rosbag2 bag (log time = header stamp)."""
        from ..bag import BagWriter
        path = Path(path)
        with BagWriter(path, overwrite=True) as writer:
            for topic, msgs in self.messages.items():
                writer.add_topic(topic, wire.type_name_of(self.types[topic]))
                for m in msgs:
                    writer.write(topic, m.header.stamp.sec * protocol.NS_PER_S + m.header.stamp.nanosec,
                                 serialize_message(m))
        return path
