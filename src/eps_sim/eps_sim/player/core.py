"""The replay engine: :class:`BagPlayer` publishes a :class:`~.plan.ReplayPlan` on a LeanLoop.

Three modes (``plan.mode``), see :mod:`eps_sim.player` for who owns the clock in each:

* ``free`` -- wall-paced at ``rate`` (0 = as fast as possible), ``/clock`` from bag time;
* ``lockstep`` -- a lockstep participant of a live sim_clock: on ``/clock k`` publish the bag's
  step-k messages (stamped k*dt); repeat the step-0 bytes on every repeated ``/clock 0``, and
  the last two steps' bytes on a repeated ``/clock k`` (sim_clock's repair, best-effort transport);
* ``own_clock`` -- the player is sim_clock (an :class:`~eps_sim.lockstep.Coordinator` on its
  node): it publishes the bag's step-k messages, then ``/clock k``, and waits until every
  required topic of the live nodes has arrived stamped k before step k+1.

Messages go out as the recorded CDR bytes (``Publisher.publish(bytes)`` -> ``publish_raw``);
only the header stamp is rewritten, in lockstep modes with a start offset.
"""
from __future__ import annotations

import time
from typing import Any, Dict, Iterator, List, Optional, Tuple

from rclpy.duration import Duration
from rclpy.node import Node

from .. import wire
from ..lockstep import protocol
from ..lockstep.coordinator import Coordinator
from ..lockstep.loop import LeanLoop
from .plan import PlayerError, ReplayPlan, ReplayTopic
from .qos import describe, replay_qos

__all__ = ["BagPlayer"]

#: free replay at full speed publishes this many time groups per loop wake (so that services,
#: Ctrl-C and the other loop entities are still served)
MAX_BATCH = 200
#: how long the end of a replay waits for reliable readers to acknowledge everything [s]
ACK_WAIT_S = 2.0
#: own-clock mode: period of the step-0 repetition while the handshake is not complete [s]
HANDSHAKE_PERIOD_S = 0.05


class BagPlayer:
    """Publish ``plan`` from ``node`` on ``loop``.  Create it, then :meth:`run` (or :meth:`start`
    and spin the loop yourself: :attr:`done` turns True at the end of a free/own-clock replay).

    Publishers are created in the constructor (so that discovery starts at once); nothing is
    published before :meth:`start`.
    """

    def __init__(self, node: Node, loop: LeanLoop, plan: ReplayPlan):
        self.node = node
        self.loop = loop
        self.plan = plan
        self.mode = plan.mode
        self.options = plan.options
        self.log = node.get_logger()
        self._pubs: Dict[int, Any] = {}
        self._raw: Dict[int, Any] = {}
        self.qos: Dict[str, Any] = {}
        for t in plan.topics:
            try:
                msg_type = wire.message_class(t.type)
            except (ImportError, AttributeError, ValueError):
                raise PlayerError(f"{t.name}: message type {t.type} is not installed here") from None
            qos, warnings = replay_qos(t.qos, self.options.qos_depth)
            for w in warnings:
                self.log.warning(f"{t.name}: {w}")
            pub = node.create_publisher(msg_type, protocol.ros_name(t.out), qos)   # moves with the namespace
            self._pubs[t.index] = pub
            self._raw[t.index] = pub.handle.publish_raw
            self.qos[t.out] = qos
        self._clock_pub = None
        if self.mode == "own_clock":
            pass                              # the Coordinator creates /clock
        elif self.mode == "free" and self.options.clock:
            from rosgraph_msgs.msg import Clock
            self._clock_pub = node.create_publisher(Clock, protocol.ros_name(protocol.CLOCK_TOPIC),
                                                    protocol.qos_lockstep_writer())
        #: messages published per (published) topic name
        self.published: Dict[str, int] = {t.out: 0 for t in plan.topics}
        self.clock_published = 0
        self.steps_published = 0       # lockstep modes: steps (or free: time groups) published
        self.loops = 0
        self.done = False
        self.started = False
        self.k = -1                    # lockstep modes: newest step published
        self.t_first: Optional[float] = None
        self.t_last: Optional[float] = None
        self.coordinator: Optional[Coordinator] = None
        self._step0: List[Tuple[int, bytes]] = []
        self._iter: Optional[Iterator[Tuple[int, List[Tuple[ReplayTopic, bytes]]]]] = None
        self._next: Optional[Tuple[int, List[Tuple[ReplayTopic, bytes]]]] = None
        self._hook = None
        self._exhausted_logged = False
        self.clock_rejected = 0
        self.resends = 0
        self._recent: Tuple[List, List] = ([], [])     # the last two steps published (repair re-sends)
        #: own-clock mode, when a list: every completed step's sample of each required topic is
        #: appended as (topic, k * dt_ns, CDR bytes) (``eps-sim replay --through`` records them)
        self.captured: Optional[List[Tuple[str, int, bytes]]] = None

    # ------------------------------------------------------------------ public
    def describe(self) -> str:
        p = self.plan
        topics = ", ".join(f"{t.name}" + (f"->{t.out}" if t.out != t.name else "") + f" [{describe(self.qos[t.out])}]"
                           for t in p.topics)
        window = f"bag time {p.first_ns / 1e9:.3f}..{p.end_ns / 1e9:.3f} s"
        if self.mode == "free":
            pace = "as fast as possible" if not self.options.rate else f"at {self.options.rate:g}x real time"
            how = f"free replay {pace}, " + ("publishing /clock" if self._clock_pub else "no /clock")
        elif self.mode == "lockstep":
            how = (f"lockstep participant (dt {p.dt_ns / 1e6:g} ms, step 0 = bag {p.base_ns / 1e9:.3f} s); "
                   f"list {p.last_topic} in sim_clock's required_topics")
        else:
            how = (f"lockstep clock owner (dt {p.dt_ns / 1e6:g} ms, steps 0..{p.last_step}) waiting for "
                   f"{', '.join(self.options.required)}")
        return f"replaying {p.path}: {how}; {window}; topics: {topics}"

    def start(self) -> None:
        if self.started:
            return
        self.started = True
        self.log.info(self.describe())
        if self.mode == "free":
            self._start_free()
        elif self.mode == "lockstep":
            self._start_lockstep()
        else:
            self._start_own_clock()

    def run(self, timeout_s: Optional[float] = None) -> str:
        """Start and spin until done (free / own-clock) or stopped (lockstep: until Ctrl-C or
        shutdown).  Exceptions of the lockstep (LockstepTimeout, DiscoveryTimeout) propagate."""
        self.start()
        reason = self.loop.spin(until=lambda: self.done, timeout_s=timeout_s)
        if self.done:
            self.wait_for_acks()
        return reason

    def wait_for_acks(self, timeout_s: float = ACK_WAIT_S) -> bool:
        """Block until reliable readers acknowledged everything published (bounded)."""
        deadline = time.monotonic() + timeout_s
        ok = True
        for pub in list(self._pubs.values()) + ([self._clock_pub] if self._clock_pub else []):
            left = max(0.0, deadline - time.monotonic())
            try:
                ok = pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))) and ok
            except Exception:  # noqa: BLE001 - best effort (context shutting down)
                ok = False
        return ok

    def stats(self) -> Dict[str, Any]:
        wall = None if self.t_first is None or self.t_last is None else self.t_last - self.t_first
        out: Dict[str, Any] = {"mode": self.mode, "messages": sum(self.published.values()),
                               "published": dict(self.published), "groups": self.steps_published,
                               "wall_s": wall}
        if self.mode != "free":
            out["last_step"] = self.k
        if self.coordinator is not None:
            out["lockstep"] = self.coordinator.stats()
        if self.loops:
            out["loops"] = self.loops
        return out

    # ------------------------------------------------------------------ publishing
    def _publish(self, msgs: List[Tuple[ReplayTopic, bytes]], keep: Optional[List] = None) -> None:
        raw = self._raw
        published = self.published
        for topic, data in msgs:
            raw[topic.index](data)
            published[topic.out] += 1
            if keep is not None:
                keep.append((topic.index, data))
        self.steps_published += 1
        self.t_last = time.perf_counter()
        if self.t_first is None:
            self.t_first = self.t_last

    def _republish_step0(self) -> None:
        raw = self._raw
        for i, data in self._step0:
            raw[i](data)

    def _finish(self) -> None:
        self.done = True
        if self._hook is not None:
            self._hook.cancel()
        self.loop.stop()

    # ------------------------------------------------------------------ free replay
    def _start_free(self) -> None:
        self._iter = self.plan.groups()
        self._next = next(self._iter, None)
        self._t0: Optional[int] = None
        self._last_clock = -1
        self._hook = self.loop.add_periodic(3600.0, self._free_step, first_delay_s=self.options.delay)

    def _free_step(self) -> None:
        now = time.monotonic_ns()
        if self._t0 is None:
            self._t0 = now
        rate = float(self.options.rate)
        first = self.plan.first_ns
        clock = self._clock_pub.handle.publish_raw if self._clock_pub is not None else None
        n = 0
        while True:
            item = self._next
            if item is None:
                if self.options.loop:
                    self.loops += 1
                    self._iter = self.plan.groups()
                    self._next = next(self._iter, None)
                    self._t0 = time.monotonic_ns()
                    self._last_clock = -1
                    self._hook.reset(0.0)
                    return
                self._finish()
                return
            t, msgs = item
            if rate > 0:
                due = self._t0 + int((t - first) / rate)
                if due > now:
                    now = time.monotonic_ns()
                    if due > now:
                        self._hook.reset((due - now) / 1e9)
                        return
            elif n >= MAX_BATCH:
                self._hook.reset(0.0)
                return
            if clock is not None and t != self._last_clock:
                clock(wire.clock_cdr(t))
                self._last_clock = t
                self.clock_published += 1
            self._publish(msgs)
            self._next = next(self._iter, None)
            n += 1

    # ------------------------------------------------------------------ lockstep participant
    def _start_lockstep(self) -> None:
        self._iter = self.plan.steps()
        self._next = next(self._iter, None)
        self.loop.use_sim_time(self.node, self._on_tick)

    def _publish_through(self, k: int) -> None:
        """Publish every pending bag step <= k (normally exactly step k)."""
        while self._next is not None and self._next[0] <= k:
            step, msgs = self._next
            self._publish(msgs, self._step0 if step == 0 else None)
            self._recent = (self._recent[1], msgs)
            self._next = next(self._iter, None)
        self.k = max(self.k, k)
        if self._next is None and not self._exhausted_logged:
            self._exhausted_logged = True
            self.log.info(f"bag exhausted at step {k}: nothing more to publish "
                          f"(published {sum(self.published.values())} messages)")

    def _on_tick(self, ns: int) -> None:
        k, rem = divmod(ns, self.plan.dt_ns)
        if rem:
            self.clock_rejected += 1
            return
        if k <= self.k:
            if k == 0 and self.k == 0:
                self._republish_step0()         # handshake: same bytes again
            elif k == self.k:
                self.resends += 1               # a repeated tick (repair): the last two steps again
                for msgs in self._recent:
                    for topic, data in msgs:
                        self._raw[topic.index](data)
            else:
                self.clock_rejected += 1
            return
        self._publish_through(k)

    # ------------------------------------------------------------------ own clock
    def _start_own_clock(self) -> None:
        p = self.plan
        self._iter = p.steps()
        self._next = next(self._iter, None)
        self._publish_through(0)               # step 0 (transient-local; repeated in the handshake)
        self.coordinator = Coordinator(
            self.node, self.loop, list(self.options.required), dt_ns=p.dt_ns, timeout_s=self.options.timeout,
            on_timeout="error", max_steps=p.last_step, on_step=self._on_step,
            discovery_timeout_s=self.options.discovery_timeout,
            strict=True)   # as sim_clock: a sample the participants did not send fails the replay, named
        self._hook = self.loop.add_periodic(HANDSHAKE_PERIOD_S, self._repeat_step0)

    def _repeat_step0(self) -> None:
        c = self.coordinator
        if c is not None and c.state in ("discovery", "handshake"):
            self._republish_step0()
        elif self._hook is not None:
            self._hook.cancel()
            self._hook = None

    def _on_step(self, k: int) -> None:
        """Step k is complete; the coordinator publishes /clock k+1 right after this returns:
        publish the bag's step k+1 first."""
        if self.captured is not None:
            required = self.coordinator.required
            slot = k & (protocol.MEMORY_STEPS - 1)
            for topic, memory in zip(required.topics, required.memory):
                if memory.steps[slot] == k:
                    self.captured.append((topic, k * self.plan.dt_ns, bytes(memory.data[slot])))
        if k >= self.plan.last_step:
            self.k = max(self.k, k)
            self.done = True
            return
        self._publish_through(k + 1)
