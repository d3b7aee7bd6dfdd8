"""recorder: writes the simulator's topics to a rosbag2 (MCAP) bag, losslessly in lockstep.

Serialized CDR goes straight from raw subscriptions into :class:`eps_sim.bag.BagWriter`; the
log time of a message is its header stamp (sim time), or the node's sim clock for a message
without a header. Topics: every simulator topic by default (``topics``), plus any other topic
on the graph whose name matches ``topic_regex`` (external nodes), discovered as they appear.

Lossless in lockstep (``lockstep: true``): the recorder takes part in the lockstep. It
publishes ``/recorder/ack`` (sensor_msgs/TimeReference) stamped k once it holds step k of
every topic of ``topics`` (cumulative: it holds every step up to k), and sim_clock lists that
topic among its required ones, normally as ``/recorder/ack:lag=200`` (:data:`ACK_REQUIREMENT`):
sim_clock never runs more than 200 steps ahead of the recording, the lockstep writers and the
recorder's readers keep 1000 samples per topic, so nothing is overwritten before it is taken and
the bag holds exactly one message per topic per step -- and within the lag the recorder is off
the critical path of a step. (Listed without the lag, every step waits for the recorder.) The ack
is published every ``ack_stride`` steps (parameter, default 1; ``eps-sim run``: :data:`ACK_STRIDE`;
it is cumulative), at step 0 and at the run's last step, which sim_clock does not complete before the recorder holds it: when sim_clock is done, the
bag has the whole run.
In one process with the participants (eps_sim.nodes.composed) the recorder takes their samples
from the publishers as they publish (:meth:`RecorderNode.take_in_process`): no DDS delivery,
wake-up or take, the same bytes; other nodes' topics still come over DDS.
Wake-ups: the recorder waits on one topic only, the one that completed the previous step; the
others are taken on that wake (like sim_clock, see eps_sim.lockstep.coordinator).
The ack publisher is created only once every topic of ``topics`` has a publisher and is
subscribed: sim_clock's discovery phase (which waits for a publisher of every required topic)
thereby also waits for the recorder to be ready, however slow DDS discovery is at start-up.
A sample at a step already recorded (a repeated step-0 sample of the start-up handshake) is
recorded once; a step older than the newest recorded but not recorded yet is kept (a late
joiner's transient-local history can arrive after live samples), within the last
``protocol.MEMORY_STEPS`` steps, deeper than any writer's history. The topics of
``topic_regex`` are recorded as they come but are not part of the ack (they need not publish
every step); ``topics`` must publish at every step.

Integrity (lockstep): the bag holds exactly what the participants used. A sample of a topic of
``topics`` is recorded only if it is stamped on the grid, at the step after the last one recorded,
and passes the content check the consuming participant applies (eps_sim.nodes.codecs); a copy
identical to a recorded sample (a re-send answering a repeated tick, a handshake repeat) is
dropped silently. Anything else -- a different sample at a recorded step (a second publisher),
an off-grid stamp, a content the participants reject, a stamp ahead of what the lockstep can
have reached, a gap (a lost sample) -- stops the recorder with one line "lockstep integrity:
..." naming the topic, the step and the topic's publishers, the bag closed with everything
recorded before it, exit status 4. ``stats_file``: the recorder's counts as JSON at its end.

Crash bound: the bag writer flushes a chunk every ``flush_interval_messages`` messages or
``flush_interval_seconds`` (default 2000 messages / 0.5 s); a SIGKILL loses at most that open
chunk and ``eps-sim bag recover`` rebuilds the rest. SIGINT/SIGTERM close the bag cleanly.
``ros2 run eps_sim recorder --ros-args -p out:=bags/run1``.
"""
from __future__ import annotations

import json
import re
import signal
import sys
import threading
import time
from typing import Any, Dict, List, Optional

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node
from rclpy.serialization import deserialize_message

from .. import __version__
from ..bag import CHUNK_COMPRESSIONS, BagExistsError, BagWriteError, BagWriter
from ..bag.qos import offered_qos_from_graph
from .. import wire
from ..lockstep import protocol
from ..lockstep.loop import LeanLoop, SubscriptionEntry
from ..nodes import codecs, topics
from ..nodes.cdr import TimeReferenceLayout
from ..nodes.common import (NodeDiagnostics, StartupError, Status, declare_checked, declare_int, declare_scenario,
                            lean_loop, read_only, rejection_values, release_ros, run_node)
from ..driver.driver import make_driver_config
from ..params.schema import to_plain

ACK_TOPIC = "/recorder/ack"
#: how many steps sim_clock may run ahead of the recorder's ack (sim_clock's required entry
#: ``/recorder/ack:lag=N``): the recorder is then off the critical path of a step. Lossless as
#: long as N is below the depth of the lockstep writers' and the recorder's KEEP_LAST queues
#: (protocol.LOCKSTEP_DEPTH): at most N + 1 samples per topic are ever waiting to be taken.
ACK_LAG_STEPS = 200
ACK_REQUIREMENT = f"{ACK_TOPIC}:lag={ACK_LAG_STEPS}"
assert ACK_LAG_STEPS + 1 < protocol.LOCKSTEP_DEPTH
#: the ack is cumulative, so with sim_clock's ``:lag=`` requirement it need not come every step:
#: ``eps-sim run`` gives the recorder ``ack_stride:=ACK_STRIDE`` (a publish and a delivery saved on
#: 19 of 20 steps; sim_clock then sees the recording up to 19 steps later than it is, well within
#: the lag). The parameter's default, 1, suits a consumer that waits for every step.
ACK_STRIDE = 20
assert ACK_STRIDE < ACK_LAG_STEPS
#: how often the recorder looks for a second publisher of a topic it takes in-process [s]
FOREIGN_CHECK_S = 0.1
DEFAULT_FLUSH_MESSAGES = 2000
DEFAULT_FLUSH_SECONDS = 0.5
#: how often the log says which topics the recorder still waits for at start-up [s]
WAITING_REPORT_S = 5.0
#: how often the log says which topics a recorder held at one step lacks while /clock is ahead [s]
HELD_REPORT_S = 2.0
#: Topics never recorded: /clock is implied by the stamps (rosbag2 --use-sim-time style) and
#: the recorder's own ack is bookkeeping.
NEVER = {ACK_TOPIC, protocol.END_OF_RUN_TOPIC, "/rosout", "/parameter_events"}


class RecorderNode(Node):
    def __init__(self, *, loop: Optional[LeanLoop] = None, **kwargs: Any) -> None:
        """``loop``: shared with the other nodes of the process (eps_sim.nodes.composed), else its own."""
        super().__init__("recorder", **kwargs)
        scenario = declare_scenario(self)
        self.dt_ns = scenario.timing.dt_ns

        def declare(name, default, description):  # read-only: a change at runtime would not be applied
            declare_checked(self, name, default, read_only(description))
        declare("out", "", "bag directory to write (required)")
        declare("topics", topics.run_topics(scenario), "topics to record (default: every topic of the run)")
        declare("topic_regex", "", "also record every discovered topic whose name matches (external nodes)")
        declare("lockstep", True, "take part in the lockstep (publish /recorder/ack): lossless")
        declare("overwrite", False, "replace an existing bag in `out`")
        declare("flush_interval_messages", DEFAULT_FLUSH_MESSAGES, "close a chunk after this many messages")
        declare("flush_interval_seconds", DEFAULT_FLUSH_SECONDS, "close a chunk after this many wall seconds [s]")
        declare("stats_file", "", "write the recorder's counts (messages, rejections) as JSON here at its end")
        declare("compression", "none", f"MCAP chunk compression: {', '.join(CHUNK_COMPRESSIONS)} (metadata.yaml's "
                "compression_format stays empty, as with rosbag2's MCAP storage presets)")
        self.ack_stride = declare_int(self, "ack_stride", 1, 1, ACK_LAG_STEPS - 1,
                                      "publish /recorder/ack every N steps (and at step 0 and the scenario's last "
                                      "step); it is cumulative, so any N below the lag of sim_clock's "
                                      "'/recorder/ack:lag=L' works")
        self.acks_published = 0
        out = self.get_parameter("out").value
        if not out:
            raise StartupError("parameter 'out': required (the bag directory to write)")
        self.regex = re.compile(self.get_parameter("topic_regex").value) if self.get_parameter(
            "topic_regex").value else None
        self.lockstep = bool(self.get_parameter("lockstep").value)
        compression = self.get_parameter("compression").value
        if compression not in CHUNK_COMPRESSIONS:
            raise StartupError(f"parameter 'compression' = {compression!r}: not supported "
                               f"(use {', '.join(CHUNK_COMPRESSIONS)})")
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
                                    compression=CHUNK_COMPRESSIONS[compression], custom_data=custom)
        except (BagExistsError, BagWriteError) as exc:
            raise StartupError(f"parameter 'out' = {out!r}: {exc}") from None
        self.loop = lean_loop(self, loop)
        self._clock_entry = self.loop.entry(self.loop.use_sim_time(self, self._on_tick))
        self.known_types = {t: type_name for t, type_name, _ in topics.EVERY_TOPIC}
        self.wanted: List[str] = list(self.get_parameter("topics").value or [])
        self.recorded: Dict[str, int] = {}    # topic -> newest step recorded
        self.counts: Dict[str, int] = {}      # topic -> messages written
        self.pending: Dict[str, str] = {}     # topic -> type, waiting for a publisher's QoS
        self.step_arrivals: Dict[int, int] = {}
        self.acked = -1
        self.last_step = scenario.timing.steps   # acked whatever the stride (sim_clock's final step)
        #: topics published in this process (eps_sim.nodes.composed): their bytes come straight from
        #: the publisher (:meth:`take_in_process`), no DDS subscription; topic -> LockstepPublisher
        self.local: Dict[str, Any] = {}
        self._watched: Dict[str, Any] = {}       # in-process topics with a second publisher: checked
        self._memories: Dict[str, protocol.SampleMemory] = {}
        self.write_error: Optional[str] = None
        #: the participants' content checks, per topic; rejections by topic and kind; violations
        self.checks = {t: c.validate for t, c in codecs.every_topic(
            make_driver_config(scenario.driver, str(scenario.path)).mode).items()}
        self.rejected: Dict[str, Dict[str, int]] = {}
        self.integrity: List[str] = []
        self.ack_pub = None   # created once every topic of `topics` is subscribed (see module doc)
        self._publish_ack = None
        self._ack_layout = TimeReferenceLayout(frame_id="", source="recorder")
        self._ack_raw = self._ack_layout.encode(0, 0, 0, 0)
        self._waiting_since = time.monotonic()
        #: (newest complete step, when it was reached, when last reported): :meth:`_report_held`
        self._held = (-1, time.monotonic(), time.monotonic())
        #: wake-up prediction (lockstep): the loop entry of each topic of `topics`, and the
        #: topic whose sample completed the newest acked step
        self._entries: Dict[str, SubscriptionEntry] = {}
        self._trigger: Optional[str] = None
        self._all_active = True
        self.wanted = list(dict.fromkeys(t for t in self.wanted if t not in NEVER))
        for topic in self.wanted:
            self.pending[topic] = self.known_types.get(topic, "")
        self._discovery = self.loop.add_periodic(0.02, self._discover, first_delay_s=0.0)
        self.loop.add_periodic(FOREIGN_CHECK_S, self._poll)
        self.diagnostics = NodeDiagnostics(self, self.loop, self.status, lambda: self.rejected)
        #: sim_clock's end-of-run signal once it came (eps_sim.lockstep.protocol): the bag is closed
        self.end_of_run: Optional[Dict[str, Any]] = None
        self.loop.add_subscription(self, DiagnosticStatus, protocol.END_OF_RUN_TOPIC, self._on_end_of_run,
                                   protocol.qos_end_of_run())

    def take_in_process(self, publishers) -> None:
        """Take the samples of these lockstep publishers (``LockstepPublisher`` objects of nodes in
        this process) from the publishers themselves, as they are published, instead of over DDS:
        the same bytes, in the same order, without a delivery, a wake-up and a take each. A topic
        that gains a second publisher on the graph (a foreign node) is also subscribed to from then
        on, and every sample arriving there must be a copy of the one recorded at its step (the
        same integrity check as over DDS alone: see the module doc)."""
        for pub in publishers:
            if pub.topic in self.pending and pub.topic in self.wanted:
                self.local[pub.topic] = pub

    # ------------------------------------------------------------------ topics
    def _discover(self) -> None:
        if not self.pending and self.regex is None:
            self._discovery.cancel()   # everything subscribed, nothing more to look for
            return
        namespace = self.get_namespace()
        graph = {protocol.sim_name(namespace, name): types for name, types in self.get_topic_names_and_types()}
        graph.pop(None, None)                  # outside this recorder's namespace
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
            if self.count_publishers(protocol.ros_name(topic)) == 0:
                continue
            qos = offered_qos_from_graph(self, protocol.ros_name(topic))
            self.writer.add_topic(topic, type_name, qos=qos)
            self.recorded[topic] = -1
            self.counts[topic] = 0
            callback = self._make_callback(topic, type_name)
            local = self.local.get(topic)
            if local is not None:
                local.taps += (callback,)
            else:
                sub = self.loop.add_subscription(self, wire.message_class(type_name), topic, callback,
                                                 protocol.qos_lockstep_reader(), raw=True)
                if topic in self.wanted:
                    self._entries[topic] = self.loop.entry(sub)
            del self.pending[topic]
        if self.ack_pub is None and self.lockstep:
            if not any(t in self.pending for t in self.wanted):
                self.ack_pub = self.create_publisher(wire.message_class("sensor_msgs/msg/TimeReference"),
                                                     protocol.ros_name(ACK_TOPIC),
                                                     protocol.qos_lockstep_writer())
                self._publish_ack = self.ack_pub.handle.publish_raw
            elif time.monotonic() - self._waiting_since > WAITING_REPORT_S:
                self._waiting_since = time.monotonic()
                self.get_logger().warning(
                    f"waiting for publishers of: {', '.join(t for t in self.wanted if t in self.pending)}")

    def _make_callback(self, topic: str, type_name: str):
        peek = wire.peek_stamp_ns
        dt_ns = self.dt_ns
        write = self.writer.write
        recorded = self.recorded
        counts = self.counts
        arrivals = self.step_arrivals
        in_ack = self.lockstep and topic in self.wanted
        n_ack = len(self.wanted)
        memory = self._memories[topic] = protocol.SampleMemory()
        check = self.checks.get(topic) if in_ack else None
        msg_type = wire.message_class(type_name)

        def on_message(raw: bytes) -> None:
            ns = peek(raw)
            if in_ack:
                if ns is None:
                    st = deserialize_message(raw, msg_type).header.stamp
                    ns = st.sec * protocol.NS_PER_S + st.nanosec
                step, rem = divmod(ns, dt_ns)
                # the common case inline: the next step, on the grid, accepted by the participants'
                # check (it cannot be a copy: the memory holds only steps recorded already)
                if rem or step != recorded[topic] + 1 or (check is not None and check(raw) is not None):
                    step = self._lockstep_step(topic, ns, raw, memory, check)
                    if step is None:
                        return           # an identical copy of a recorded sample
                memory.take(step, raw)
                recorded[topic] = step
                n = arrivals.get(step, 0) + 1
                arrivals[step] = n
                if n == n_ack:           # the step is complete: ack first (it is in hand), then write
                    self._ack(step, topic)
                elif not self._all_active:
                    self._wake_on_all()
            elif ns is None:             # no header: log at the node's sim time
                ns = self.get_clock().now().nanoseconds
            else:
                step, rem = divmod(ns, dt_ns)
                if not rem:
                    if memory.seen(step, raw) is not None:
                        return           # a repeat of a step already recorded (a handshake repeat)
                    # an older step not recorded yet is kept: a late joiner's transient-local history
                    # can arrive after the first live samples (written out of order; readers sort)
                    memory.take(step, raw)
                    if step > recorded[topic]:
                        recorded[topic] = step
            try:
                write(topic, ns, raw)
            except BagWriteError as exc:
                self.write_error = self.write_error or str(exc)    # the first one says why
                self.loop.stop()
                return
            counts[topic] += 1
        return on_message

    def _lockstep_step(self, topic: str, ns: int, raw: bytes, memory: protocol.SampleMemory,
                       check) -> Optional[int]:
        """The step of a sample of a lockstep topic that is to be recorded, None for an identical
        copy of a recorded one; raises LockstepIntegrityError for anything else (see module doc)."""
        step, rem = divmod(ns, self.dt_ns)
        last = self.recorded[topic]
        if rem:
            self._violation(topic, "off_grid", last + 1, f"stamped {ns} ns, not a multiple of dt = {self.dt_ns} ns")
        seen = memory.seen(step, raw)
        if seen:
            return None
        if seen is False:
            self._violation(topic, "duplicate", step, "differs from the sample recorded at that step")
        if step <= last:
            self._violation(topic, "stale", step, f"older than step {last}, already recorded")
        if step > last + 1:
            if step > self.acked + ACK_LAG_STEPS + 1:
                self._violation(topic, "future", step, f"stamped step {step}, ahead of anything the lockstep "
                                f"can have reached (recorded up to step {last})")
            self._violation(topic, "lost", step, f"step {last + 1} never arrived before step {step}: "
                            f"a sample was lost")
        if check is not None:
            why = check(raw)
            if why is not None:
                self._violation(topic, "invalid", step, f"{why} (the participants reject it)")
        return step

    def _violation(self, topic: str, kind: str, step: int, detail: str) -> None:
        d = self.rejected.setdefault(topic, {})
        d[kind] = d.get(kind, 0) + 1
        raise protocol.LockstepIntegrityError(self.get_name(), topic, step, kind, detail,
                                              protocol.describe_publishers(self, topic))

    def _wake_on_all(self) -> None:
        """A sample arrived that did not complete its step: every topic wakes the loop again."""
        for e in self._entries.values():
            e.active = True
        self._all_active = True

    def _arm(self) -> None:
        """Wake on ONE topic only -- the one whose sample completed the previous step, usually
        the last to arrive again -- and take the others (passive) on that wake: ~1-2 wake-ups
        per step instead of one per topic (each ~40-50 us of CPU here). Which topic wakes the
        loop never changes what is recorded, only when it is taken."""
        trigger = self._entries.get(self._trigger) if self._trigger is not None else None
        if trigger is None:
            return
        for e in self._entries.values():
            e.active = False
        trigger.active = True
        self._all_active = False

    def _on_end_of_run(self, msg) -> None:
        """sim_clock ended the run: stop (the bag is closed by :meth:`close`). Its last step waited
        for this recorder's ack of it, so the bag holds the whole run. Ignored before anything was
        recorded: the end of an earlier run."""
        if self.acked < 0 and not any(self.counts.values()):
            return
        self.end_of_run = protocol.read_end_of_run(msg)
        self.get_logger().info(f"sim_clock ended the run at step {self.end_of_run['step']} "
                               f"({self.end_of_run['message']}): closing the bag")
        self.loop.stop()

    def _on_tick(self, ns: int) -> None:
        """sim_clock repeats /clock 0 until every required topic answered: repeat the step-0 ack,
        which sim_clock's (volatile) reader may have missed if it matched after it was sent."""
        if ns == 0 and self.acked == 0 and self._publish_ack is not None:
            self._publish_ack(self._ack_raw)

    def _ack(self, step: int, completed_by: str) -> None:
        """Publish ``/recorder/ack`` stamped ``step``: every topic of ``topics`` is held up to it."""
        arrivals = self.step_arrivals
        if len(arrivals) == 1:
            arrivals.clear()
        else:
            for s in [s for s in arrivals if s <= step]:
                del arrivals[s]
        first = self.acked < 0
        self.acked = step
        if step % self.ack_stride == 0 or step >= self.last_step:
            sec, nsec = divmod(step * self.dt_ns, protocol.NS_PER_S)
            self._ack_raw = self._ack_layout.encode(sec, nsec, sec, nsec)
            self._publish_ack(self._ack_raw)
            self.acks_published += 1
        if first:
            # /clock only matters for the handshake's repeats now (and for the sim time of
            # header-less messages): take it on the wakes the topics cause
            self._clock_entry.active = False
        # the next trigger: the topic whose arrival woke us (a sample taken passively on that
        # wake was there before it, so it does not tell who came last)
        entry = self._entries.get(completed_by)
        trigger = completed_by if entry is not None and entry._in_ws else self._trigger
        if trigger != self._trigger or self._all_active:
            self._trigger = trigger
            self._arm()

    def _poll(self) -> None:
        try:
            self.writer.poll()
        except BagWriteError as exc:
            self.write_error = self.write_error or str(exc)
            self.loop.stop()
        if self.acked >= 0:
            self._report_held(time.monotonic())
        for topic in self.local:
            if topic not in self._watched and topic in self.recorded \
                    and self.count_publishers(protocol.ros_name(topic)) > 1:
                self._watch(topic)

    def _report_held(self, now: float) -> None:
        """Every HELD_REPORT_S that the newest complete step stays the same while /clock is past the
        next one, log the topics that lack it: sim_clock stalls once it is ACK_LAG_STEPS ahead, and
        its timeout names only /recorder/ack; this line says which publisher's samples are missing."""
        step, reached, reported = self._held
        if step != self.acked:
            self._held = (self.acked, now, now)
            return
        if now - reported < HELD_REPORT_S:
            return
        self._held = (step, reached, now)
        clock_step = self.get_clock().now().nanoseconds // self.dt_ns
        if clock_step <= step + 1:
            return                       # the lockstep itself waits (for a participant): nothing is due
        lacking = [f"{t} ({self.count_publishers(protocol.ros_name(t))} publisher(s), newest step "
                   f"{self.recorded.get(t, -1)})" for t in self.wanted if self.recorded.get(t, -1) <= step]
        self.get_logger().warning(
            f"held at step {step} for {now - reached:.1f} s while /clock is at step {clock_step}: no sample "
            f"of step {step + 1} yet from {', '.join(lacking) or 'no topic (all arrived: not acked?)'}")

    def _watch(self, topic: str) -> None:
        """A topic taken in-process has a second publisher: subscribe to it over DDS too. Our own
        samples arrive there after they were recorded (identical copies: dropped); any other sample
        is a violation, as over DDS alone. (A foreign sample sent before this subscription matched
        is not seen here -- nor recorded, nor used: the participants check their own inputs.)"""
        memory = self._memories[topic]
        dt_ns = self.dt_ns
        recorded = self.recorded
        msg_type = self.local[topic].publisher.msg_type

        def on_wire(raw: bytes) -> None:
            ns = wire.peek_stamp_ns(raw)
            if ns is None:
                st = deserialize_message(raw, msg_type).header.stamp
                ns = st.sec * protocol.NS_PER_S + st.nanosec
            step, rem = divmod(ns, dt_ns)
            if rem:
                self._violation(topic, "off_grid", recorded[topic] + 1,
                                f"stamped {ns} ns, not a multiple of dt = {dt_ns} ns")
            seen = memory.seen(step, raw)
            if seen:
                return               # our own sample, recorded when it was published
            if seen is False:
                self._violation(topic, "duplicate", step, "differs from the sample recorded at that step")
            if step <= recorded[topic]:
                self._violation(topic, "stale", step, f"older than step {recorded[topic]}, already recorded")
            self._violation(topic, "future", step, f"stamped step {step}, which this process has not published "
                            f"yet (recorded up to step {recorded[topic]})")
        self._watched[topic] = self.loop.add_subscription(self, msg_type, topic, on_wire,
                                                          protocol.qos_best_effort_reader(), raw=True)

    # ------------------------------------------------------------------ lifecycle
    def spin(self) -> str:
        stop_on_sigint(self.loop)
        try:
            reason = self.loop.spin()
        except protocol.LockstepIntegrityError as exc:
            self.integrity.append(str(exc))
            print(f"[recorder] {exc}", file=sys.stderr)
            self.write_stats()
            raise SystemExit(protocol.EXIT_INTEGRITY) from None
        self.write_stats()
        if self.write_error:
            raise StartupError(f"bag write failed: {self.write_error}")
        return reason

    def status(self) -> Status:
        """The recorder's /diagnostics status: ERROR after a write error or an integrity violation,
        WARN with rejected samples, else OK; messages written, the step acked, what it waits for."""
        waiting = [t for t in self.wanted if t in self.pending]
        values = {"messages": str(sum(self.counts.values())), "acked": str(self.acked),
                  "waiting_for": ", ".join(waiting), "bag": str(self.writer.path), **rejection_values(self.rejected)}
        if self.write_error or self.integrity:
            return Status(DiagnosticStatus.ERROR, self.write_error or self.integrity[0], values)
        message = (f"waiting for publishers of {', '.join(waiting)}" if waiting
                   else f"{values['messages']} messages recorded, step {self.acked} acked")
        if values["rejected"] != "0":
            return Status(DiagnosticStatus.WARN, f"{message}; {values['rejected']} samples rejected", values)
        return Status(DiagnosticStatus.OK, message, values)

    def write_stats(self) -> None:
        path = self.get_parameter("stats_file").value
        if not path:
            return
        stats = {"node": self.get_name(), "messages": dict(self.counts), "acked": self.acked,
                 "acks_published": self.acks_published, "in_process": sorted(self.local),
                 "rejected": self.rejected, "integrity": self.integrity, "write_error": self.write_error}
        try:
            protocol.write_json_atomically(path, stats)
        except OSError as exc:
            print(f"[recorder] cannot write parameter 'stats_file' = {path!r}: {exc.strerror}", file=sys.stderr)

    def close(self) -> None:
        finalized = False
        try:
            try:
                meta = self.writer.close()
            except BagWriteError as exc:   # e.g. the disk filled up writing the summary
                try:
                    if not self.write_error:  # (an earlier write error was reported by spin already)
                        self.write_error = str(exc)
                        print(f"[recorder] error: bag not finalized: {exc}", file=sys.stderr)
                        self.write_stats()
                except OSError:
                    pass                      # stderr may be on the full disk too: the exit status says it
                raise SystemExit(2) from None
            print(f"[recorder] wrote {self.writer.path}: {meta.message_count} messages on "
                  f"{len(self.counts)} topics ({self.loop.wakes} wake-ups)", file=sys.stderr)
            finalized = True
        finally:
            self.loop.close()
            if finalized:
                release_ros(self)     # the bag is whole: a stuck middleware after this changes nothing
            else:
                self.destroy_node()


def stop_on_sigint(loop: LeanLoop) -> None:
    """SIGINT stops ``loop`` instead of raising KeyboardInterrupt wherever the interpreter is: raised
    inside a bag write (between a chunk written and the summary's counts updated) it left a bag whose
    summary contradicts its chunks. For the rest of the process (also while the bag is closed).
    (rclpy's own SIGINT handler is replaced by this; SIGTERM stays rclpy's: it shuts the context
    down, which ends the loop too.)"""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, lambda _signum, _frame: loop.stop())


def main(args=None) -> int:
    return run_node(RecorderNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
