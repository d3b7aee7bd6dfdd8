"""Capture topics during a test and hand the messages back (and optionally keep them as a bag)."""
from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any, Dict, Iterable, List, Optional

from rclpy.node import Node
from rclpy.serialization import serialize_message

from .. import wire
from ..lockstep import protocol


class TopicCapture:
    """Subscribe (reliable, deep history) to ``topics`` and keep every message in order.

    A message stamped no later than the newest one kept on the same topic is a repeat -- of the
    lockstep's start-up handshake (participants re-send step 0 until everyone answered) or of a
    repair (on a repeated tick they re-send their last two steps): it is counted in ``repeats``
    and not kept, so ``messages[topic]`` holds one message per step.
    """

    def __init__(self, node: Node, topics: Iterable[tuple[Any, str]]) -> None:
        self.node = node
        self.messages: Dict[str, List[Any]] = defaultdict(list)
        self.types: Dict[str, Any] = {}
        self.repeats: Dict[str, int] = defaultdict(int)
        for msg_type, topic in topics:
            self.types[topic] = msg_type
            node.create_subscription(msg_type, topic, self._make_callback(topic),
                                     protocol.qos_coordinator_reader(depth=10_000))

    def _make_callback(self, topic: str):
        kept = self.messages[topic]
        newest = [-1]

        def on_message(msg: Any) -> None:
            st = msg.header.stamp
            ns = st.sec * protocol.NS_PER_S + st.nanosec
            if ns <= newest[0]:
                self.repeats[topic] += 1
                return
            newest[0] = ns
            kept.append(msg)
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
