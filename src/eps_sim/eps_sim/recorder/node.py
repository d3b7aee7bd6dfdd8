"""recorder: writes the simulator's topics to a rosbag2 (MCAP) bag, losslessly in lockstep.

Serialized CDR goes straight from raw subscriptions into :class:`eps_sim.bag.BagWriter`; the
log time of a message is its header stamp (sim time), or the node's sim clock for a message
without a header. Topics: every simulator topic by default (``topics``), plus any other topic
on the graph whose name matches ``topic_regex`` (external nodes), discovered as they appear.

Lossless in lockstep (``lockstep: true``): the recorder takes part in the lockstep. It
publishes ``/recorder/ack`` (sensor_msgs/TimeReference) stamped k once it holds step k of
every topic of ``topics``, and sim_clock lists that topic among its required ones; so sim_clock
never runs ahead of the recording and the bag holds exactly one message per topic per step.
The ack publisher is created only once every topic of ``topics`` has a publisher and is
subscribed: sim_clock's discovery phase (which waits for a publisher of every required topic)
thereby also waits for the recorder to be ready, however slow DDS discovery is at start-up.
Repeated step-0 samples of the start-up handshake are recorded once. The topics of
``topic_regex`` are recorded as they come but are not part of the ack (they need not publish
every step); ``topics`` must publish at every step.

Crash bound: the bag writer flushes a chunk every ``flush_interval_messages`` messages or
``flush_interval_seconds`` (default 2000 messages / 0.5 s); a SIGKILL loses at most that open
chunk and ``eps-sim bag recover`` rebuilds the rest. SIGINT/SIGTERM close the bag cleanly.
``ros2 run eps_sim recorder --ros-args -p out:=bags/run1``.
"""
from __future__ import annotations

import importlib
import json
import re
import sys
import time
from typing import Any, Dict, List, Optional

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node

from .. import __version__
from ..bag import BagExistsError, BagWriteError, BagWriter
from ..bag.qos import offered_qos_from_graph
from ..lockstep import protocol
from ..lockstep.loop import LeanLoop
from ..nodes import topics
from ..nodes.common import StartupError, declare_scenario, run_node
from ..params.schema import to_plain

ACK_TOPIC = "/recorder/ack"
DEFAULT_FLUSH_MESSAGES = 2000
DEFAULT_FLUSH_SECONDS = 0.5
#: how often the log says which topics the recorder still waits for at start-up [s]
WAITING_REPORT_S = 5.0
#: Topics never recorded: /clock is implied by the stamps (rosbag2 --use-sim-time style) and
#: the recorder's own ack is bookkeeping.
NEVER = {ACK_TOPIC, "/rosout", "/parameter_events"}


def message_class(type_name: str) -> Any:
    """``pkg/msg/Type`` -> the Python message class (for raw subscriptions of any type)."""
    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


class RecorderNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("recorder", **kwargs)
        scenario = declare_scenario(self)
        self.dt_ns = scenario.timing.dt_ns
        self.declare_parameter("out", "", ParameterDescriptor(description="bag directory to write (required)"))
        self.declare_parameter("topics", [t for t, _, _ in topics.ALL_TOPICS], ParameterDescriptor(
            description="topics to record"))
        self.declare_parameter("topic_regex", "", ParameterDescriptor(
            description="also record every discovered topic whose name matches (external nodes)"))
        self.declare_parameter("lockstep", True, ParameterDescriptor(
            description="take part in the lockstep (publish /recorder/ack): lossless"))
        self.declare_parameter("overwrite", False)
        self.declare_parameter("flush_interval_messages", DEFAULT_FLUSH_MESSAGES)
        self.declare_parameter("flush_interval_seconds", DEFAULT_FLUSH_SECONDS)
        out = self.get_parameter("out").value
        if not out:
            raise StartupError("parameter 'out': required (the bag directory to write)")
        self.regex = re.compile(self.get_parameter("topic_regex").value) if self.get_parameter(
            "topic_regex").value else None
        self.lockstep = bool(self.get_parameter("lockstep").value)
        custom = {
            "eps_sim_version": __version__,
            "scenario_file": str(scenario.path),
            "scenario": scenario.path.read_text(encoding="utf-8"),
            "vehicle": json.dumps(to_plain(scenario.vehicle)),
            "dt_ns": str(self.dt_ns),
        }
        if scenario.controller_path is not None:
            custom["controller"] = scenario.controller_path.read_text(encoding="utf-8")
        try:
            self.writer = BagWriter(out, overwrite=bool(self.get_parameter("overwrite").value),
                                    flush_interval_messages=int(self.get_parameter("flush_interval_messages").value),
                                    flush_interval_seconds=float(self.get_parameter("flush_interval_seconds").value),
                                    custom_data=custom)
        except (BagExistsError, BagWriteError) as exc:
            raise StartupError(f"parameter 'out' = {out!r}: {exc}") from None
        self.loop = LeanLoop(self)
        self.loop.use_sim_time(self, self._on_tick)
        self.known_types = {t: protocol.type_name_of(c) for t, c, _ in topics.ALL_TOPICS}
        self.wanted: List[str] = list(self.get_parameter("topics").value or [])
        self.recorded: Dict[str, int] = {}    # topic -> newest step recorded
        self.counts: Dict[str, int] = {}      # topic -> messages written
        self.pending: Dict[str, str] = {}     # topic -> type, waiting for a publisher's QoS
        self.step_arrivals: Dict[int, int] = {}
        self.acked = -1
        self.write_error: Optional[str] = None
        self.ack_pub = None   # created once every topic of `topics` is subscribed (see module doc)
        self._waiting_since = time.monotonic()
        self._ack_msg = message_class("sensor_msgs/msg/TimeReference")()
        self._ack_msg.source = "recorder"
        self.wanted = list(dict.fromkeys(t for t in self.wanted if t not in NEVER))
        for topic in self.wanted:
            self.pending[topic] = self.known_types.get(topic, "")
        self._discovery = self.loop.add_periodic(0.02, self._discover, first_delay_s=0.0)
        self.loop.add_periodic(0.1, self._poll)

    # ------------------------------------------------------------------ topics
    def _discover(self) -> None:
        if not self.pending and self.regex is None:
            self._discovery.cancel()   # everything subscribed, nothing more to look for
            return
        graph = dict(self.get_topic_names_and_types())
        if self.regex is not None:
            for topic, types in graph.items():
                if topic not in NEVER and topic not in self.recorded and topic not in self.pending \
                        and self.regex.search(topic):
                    self.pending[topic] = types[0]
        for topic, type_name in list(self.pending.items()):
            if not type_name:
                if topic not in graph:
                    continue
                type_name = graph[topic][0]
            if self.count_publishers(topic) == 0:
                continue
            qos = offered_qos_from_graph(self, topic)
            self.writer.add_topic(topic, type_name, qos=qos)
            self.recorded[topic] = -1
            self.counts[topic] = 0
            self.loop.add_subscription(self, message_class(type_name), topic, self._make_callback(topic),
                                       protocol.qos_lockstep_reader(), raw=True)
            del self.pending[topic]
        if self.ack_pub is None and self.lockstep:
            if not any(t in self.pending for t in self.wanted):
                self.ack_pub = self.create_publisher(message_class("sensor_msgs/msg/TimeReference"), ACK_TOPIC,
                                                     protocol.qos_lockstep_writer())
            elif time.monotonic() - self._waiting_since > WAITING_REPORT_S:
                self._waiting_since = time.monotonic()
                self.get_logger().warning(
                    f"waiting for publishers of: {', '.join(t for t in self.wanted if t in self.pending)}")

    def _make_callback(self, topic: str):
        peek = protocol.peek_stamp_ns
        dt_ns = self.dt_ns
        write = self.writer.write
        recorded = self.recorded
        counts = self.counts
        arrivals = self.step_arrivals
        in_ack = self.lockstep and topic in self.wanted
        n_ack = len(self.wanted)

        def on_message(raw: bytes) -> None:
            ns = peek(raw)
            if ns is None:  # no header: log at the node's sim time
                ns = self.get_clock().now().nanoseconds
                step = None
            else:
                step, rem = divmod(ns, dt_ns)
                if rem:
                    step = None
                elif step <= recorded[topic]:
                    return  # a handshake repeat of a sample already recorded
            try:
                write(topic, ns, raw)
            except BagWriteError as exc:
                self.write_error = str(exc)
                self.loop.stop()
                return
            counts[topic] += 1
            if step is not None:
                recorded[topic] = step
                if in_ack:
                    n = arrivals.get(step, 0) + 1
                    arrivals[step] = n
                    if n == n_ack:
                        self._ack(step)
        return on_message

    def _on_tick(self, ns: int) -> None:
        """sim_clock repeats /clock 0 until every required topic answered: repeat the step-0 ack,
        which sim_clock's (volatile) reader may have missed if it matched after it was sent."""
        if ns == 0 and self.acked == 0 and self.ack_pub is not None:
            self.ack_pub.publish(self._ack_msg)

    def _ack(self, step: int) -> None:
        for s in [s for s in self.step_arrivals if s <= step]:
            del self.step_arrivals[s]
        self.acked = step
        sec, nsec = divmod(step * self.dt_ns, protocol.NS_PER_S)
        m = self._ack_msg
        m.header.stamp.sec = m.time_ref.sec = sec
        m.header.stamp.nanosec = m.time_ref.nanosec = nsec
        self.ack_pub.publish(m)

    def _poll(self) -> None:
        try:
            self.writer.poll()
        except BagWriteError as exc:
            self.write_error = str(exc)
            self.loop.stop()

    # ------------------------------------------------------------------ lifecycle
    def spin(self) -> str:
        reason = self.loop.spin()
        if self.write_error:
            raise StartupError(f"bag write failed: {self.write_error}")
        return reason

    def close(self) -> None:
        try:
            meta = self.writer.close()
            print(f"[recorder] wrote {self.writer.path}: {sum(self.counts.values())} messages on "
                  f"{len(self.counts)} topics", file=sys.stderr)
            _ = meta
        finally:
            self.loop.close()
            self.destroy_node()


def main(args=None) -> int:
    return run_node(RecorderNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
