"""A lean, single-threaded replacement for rclpy's executor, for lockstep nodes.

Why not ``rclpy``'s executors: ``SingleThreadedExecutor.spin_once`` rebuilds its entity lists,
a fresh ``WaitSet`` and a timeout ``Timer`` on every call, filters callback groups, wraps every
callback in a coroutine ``Task`` and takes ONE message per wake -- a few hundred microseconds of
Python per message.  The ``EventsExecutor`` (experimental in Jazzy) busy-spins.

What :class:`LeanLoop` does instead, per wake:

1. ``clear_entities`` + ``add_*`` on ONE ``_rclpy.WaitSet``, allocated again only when the set of
   entities changes (``rcl_wait`` nulls the entries that are not ready, so entries have to be
   re-added before every wait; the allocation is what is done once).  Only *active*
   subscriptions are added (see :class:`SubscriptionEntry`);
2. ``wait_set.wait(timeout_ns)`` -- blocks in C with the GIL released.  Never ``wait(0)``: a
   zero-timeout poll costs 50-90 us on this VM (timer slack);
3. ``get_ready_entities`` and, for every ready subscription, ``take_message`` until it is empty
   (one wake drains every queued sample), calling the plain callback with the message (or the
   serialized ``bytes`` for ``raw`` subscriptions); then every *passive* subscription is
   drained the same way;
4. serves ready services (``service_take_request``/``service_send_response``), rcl timers, and
   wall-clock periodic hooks whose deadline passed.  Services (the parameter services: 7 a node)
   are in the wait set at most every :data:`SERVICE_POLL_NS` (10 ms), and a wait without them
   never lasts longer than that: a request is answered within 10 ms, and the lockstep's many
   wakes per millisecond do not re-add and scan 7-46 services each (in ``single`` composition
   that was 46 ``add_service`` calls a wake).

Local delivery (:meth:`LeanLoop.connect_local`, eps_sim.nodes.composed): between nodes of ONE process
the loop hands a sample from its publisher to its readers itself -- the same bytes, through a queue
the loop drains before it waits, so a callback never runs inside a publish -- instead of a DDS
delivery, wake-up and take each (a write to a matched reader here costs ~6.6 us, ~1.4 us without).
Every sample is still published over DDS for the other processes.  While samples are queued the
loop does not block; it looks at DDS (external participants, services, timers, hooks) every
:data:`LOCAL_POLL_NS`.  A topic delivered in-process that gains a publisher of another process (a
foreign node) is subscribed to over DDS as well from then on (checked every
:data:`FOREIGN_CHECK_S`): every sample arriving there that is not one of this process's own goes
to the same readers, whose checks judge it exactly as over DDS alone.  (A foreign sample sent before
that subscription matched reaches nobody in this process: it is neither used nor recorded.)

Shutdown: a guard condition registered with rclpy's SIGINT handler wakes the wait on Ctrl-C /
SIGTERM, another one is triggered by :meth:`stop` (thread-safe) and by the context's
on-shutdown callback.  ``spin`` returns a :class:`StopReason` instead of raising on
KeyboardInterrupt, ``ExternalShutdownException`` or a shut-down context.

Sim time: :meth:`use_sim_time` subscribes the node to ``/clock`` (reliable, raw), reads the stamp
straight from the CDR bytes and sets the ROS-time override of the node's clock(s) itself; the
node's own ``TimeSource`` subscription (best-effort, depth 1, never taken by this loop) is
destroyed so that it does not cost a second DDS reader per node.

Process-level knobs (all opt-in except the first):

* ``gc_freeze=True`` (default): ``gc.freeze()`` at ``spin`` -- collections triggered by the
  per-step message objects never traverse the start-up heap; ``close()`` unfreezes it (garbage
  frozen with it, e.g. an earlier test's node in a reference cycle, is collectable again).
* CPU affinity (``cpus=`` / ``EPS_SIM_CPUS=1``): pins ALL threads of the process (main and DDS
  threads).  ``eps-sim run`` (scenario ``lockstep.cpu: auto``) gives sim_clock and every
  participant the same ONE CPU: a wake-up across vCPUs costs ~50 us on the VM this was measured
  on, ~3 us on the same CPU, and a lockstep step is a chain of wake-ups.
* ``sched_batch`` (``EPS_SIM_SCHED_BATCH=1``): every thread to ``SCHED_BATCH``.  With more
  runnable threads than cores each DDS wake-up preempts the *publishing* thread in the middle of
  ``publish``; SCHED_BATCH tasks do not preempt on wake-up.  With the one-CPU placement: 1167 vs
  1727 us/step (reliable readers).  Against foreign CPU-bound load on the same CPU it is 2-3x
  SLOWER (the simulator never preempts those either): ``lockstep.sched_batch: false`` then.

Not supported (on purpose): callback groups, coroutines/futures, service *clients*, QoS event
waitables (incompatible-QoS warnings are not printed; a topic with no matched publisher is
reported by the coordinator's timeout instead).  Entities must not be destroyed while the loop
runs (it holds their handles; destruction is deferred until :meth:`close`).
"""
from __future__ import annotations

import gc
import os
import time
from collections import deque
from contextlib import ExitStack
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

from rclpy.clock_type import ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerGuardCondition

from .. import wire
from . import protocol

__all__ = ["LeanLoop", "StopReason", "PeriodicHook", "SubscriptionEntry", "LocalSubscription", "LocalWriter",
           "set_process_sched_batch", "set_process_affinity", "parse_cpus"]

_ROS_TIME = int(ClockType.ROS_TIME)
_take_clock = None  # rosgraph_msgs.msg.Clock, imported lazily


class StopReason:
    STOPPED = "stopped"            # stop() was called
    CONDITION = "condition"        # the until() predicate became true
    TIMEOUT = "timeout"            # spin(timeout_s=...) elapsed
    SHUTDOWN = "shutdown"          # the rclpy context was shut down
    INTERRUPT = "interrupt"        # KeyboardInterrupt (Ctrl-C)


class PeriodicHook:
    """A wall-clock (monotonic) periodic callback served by the loop; drift-free, skips missed
    periods instead of bursting."""

    __slots__ = ("period_ns", "deadline_ns", "callback", "active", "_loop")

    def __init__(self, period_ns: int, callback: Callable[[], Any], first_ns: int, loop=None):
        self.period_ns = period_ns
        self.deadline_ns = first_ns
        self.callback = callback
        self.active = True
        self._loop = loop

    def cancel(self) -> None:
        self.active = False
        if self._loop is not None:
            self._loop._update_next_deadline()

    def reset(self, delay_s: Optional[float] = None) -> None:
        """Next call one period (or ``delay_s``) from now."""
        d = self.period_ns if delay_s is None else int(delay_s * 1e9)
        self.deadline_ns = time.monotonic_ns() + d
        if self._loop is not None:
            self._loop._update_next_deadline()


class SubscriptionEntry:
    """A subscription served by the loop.  ``active`` (settable at any time, takes effect at
    the next wait): an active subscription is in the wait set and wakes the loop; a passive one
    is not -- it is drained (taken until empty) after every wake caused by something else.

    Passive is for samples that are only needed once some other event has happened, e.g. a
    participant's inputs before its /clock tick (the tick is published only after all of them
    were), or a recorder draining on a periodic hook: each avoided wake saves ~40-50 us of CPU
    here (futex wake-up + context switch in this VM), more than taking the sample itself."""

    __slots__ = ("sub", "handle", "msg_type", "raw", "callback", "active", "_in_ws")

    def __init__(self, sub, msg_type, raw, callback, active=True):
        self.sub = sub
        self.handle = sub.handle
        self.msg_type = msg_type
        self.raw = raw
        self.callback = callback
        self.active = active
        self._in_ws = False


_Sub = SubscriptionEntry


class LocalSubscription:
    """Stands in for the rclpy Subscription of a reader the loop serves from a publisher in this process
    (see *Local delivery*): its node, topic, type, and matched publishers (read from the graph, where
    the local publisher is too)."""

    __slots__ = ("node", "topic_name", "msg_type", "raw", "handle")

    def __init__(self, node: Node, topic_name: str, msg_type, raw: bool):
        self.node = node
        self.topic_name = topic_name
        self.msg_type = msg_type
        self.raw = raw
        self.handle = None

    def get_publisher_count(self) -> int:
        return self.node.count_publishers(self.topic_name)


class LocalWriter:
    """A raw publisher whose samples the loop also hands to its readers in this process: call it with
    the CDR bytes (see :meth:`LeanLoop.add_local_source`)."""

    __slots__ = ("publisher", "taps", "_publish_raw")

    def __init__(self, publisher):
        self.publisher = publisher
        self.taps: tuple[Callable[[bytes], None], ...] = ()
        self._publish_raw = publisher.handle.publish_raw

    def __call__(self, data: bytes) -> None:
        self._publish_raw(data)
        for tap in self.taps:
            tap(data)


class _LocalTopic:
    """A topic with a publisher in this process: its sources (``publisher`` + ``taps``), its local
    readers as (entry, callback of the bytes), and -- once a foreign publisher appeared -- the DDS
    subscription that watches it and the own samples to tell from the foreign ones."""

    __slots__ = ("name", "msg_type", "sources", "readers", "recent", "watch")

    def __init__(self, name: str, msg_type):
        self.name = name
        self.msg_type = msg_type
        self.sources: List[Any] = []
        self.readers: List[Tuple[SubscriptionEntry, Callable[[bytes], Any]]] = []
        self.recent: Optional[Dict[bytes, None]] = None
        self.watch: Optional[SubscriptionEntry] = None


class _Srv:
    __slots__ = ("srv", "handle", "request_type", "response_type", "callback")

    def __init__(self, srv, callback):
        self.srv = srv
        self.handle = srv.handle
        self.request_type = srv.srv_type.Request
        self.response_type = srv.srv_type.Response
        self.callback = callback


class _Tmr:
    __slots__ = ("timer", "handle", "callback")

    def __init__(self, timer, callback):
        self.timer = timer
        self.handle = timer.handle
        self.callback = callback


class LeanLoop:
    """Single-threaded wait/dispatch loop on one rcl wait set.

    ``LeanLoop(node)`` serves ``node`` (more nodes of the same context: :meth:`add_node`).
    Subscriptions, services and timers to be served are registered explicitly (``add_*``) or,
    for services the node already has (parameter services, type description), automatically
    when ``serve_node_services`` is true.
    """

    def __init__(self, node: Node, *, serve_node_services: bool = True,
                 sched_batch: Optional[bool] = None, gc_freeze: bool = True,
                 cpus: Optional[Sequence[int]] = None):
        if sched_batch is None:
            sched_batch = os.environ.get("EPS_SIM_SCHED_BATCH", "0") not in ("0", "false", "no", "")
        if cpus is None:
            cpus = parse_cpus(os.environ.get("EPS_SIM_CPUS", ""))
        self._sched_batch = sched_batch
        self._gc_freeze = gc_freeze
        self._cpus = tuple(cpus) if cpus else ()
        if sched_batch:
            set_process_sched_batch()
        if self._cpus:
            set_process_affinity(self._cpus)
        self._context = node.context
        self._ctx_handle = node.context.handle
        self._nodes: List[Node] = []
        self._subs: List[_Sub] = []
        self._srvs: List[_Srv] = []
        self._tmrs: List[_Tmr] = []
        self._periodic: List[PeriodicHook] = []
        self._next_deadline = 0
        self._srv_due = 0               # when the services go into the wait set again
        self._serve_node_services = serve_node_services
        self._dirty = True
        self._ws = None
        self._sub_by_ptr: Dict[int, _Sub] = {}
        self._srv_by_ptr: Dict[int, _Srv] = {}
        self._tmr_by_ptr: Dict[int, _Tmr] = {}
        self._pins = ExitStack()
        self._stop_requested = False
        self._closed = False
        #: local delivery (connect_local): None while off; resolved topic name -> _LocalTopic
        self._local: Optional[Dict[str, _LocalTopic]] = None
        self._local_sources: List[Any] = []
        self._local_entries: List[_Sub] = []
        self._local_queue: deque = deque()
        self._local_poll_due = 0
        with self._ctx_handle:
            self._wake_gc = _rclpy.GuardCondition(self._ctx_handle)
        self._sigint_gc = SignalHandlerGuardCondition(self._context)
        self._context.on_shutdown(self._on_context_shutdown)
        #: wakes (wait returns) and dispatched entities, for diagnostics
        self.wakes = 0
        self.dispatched = 0
        self.add_node(node)

    # ------------------------------------------------------------------ registration
    @property
    def context(self):
        return self._context

    @property
    def nodes(self) -> Sequence[Node]:
        return tuple(self._nodes)

    def add_node(self, node: Node) -> None:
        if node.context is not self._context:
            raise ValueError("all nodes of a LeanLoop must share one context")
        if node in self._nodes:
            return
        self._nodes.append(node)
        if self._serve_node_services:
            for srv in node.services:
                self.attach_service(srv)

    def add_subscription(self, node: Node, msg_type, topic: str, callback: Callable[[Any], Any],
                         qos: QoSProfile, *, raw: bool = False, passive: bool = False):
        """Create a subscription on ``node`` served by this loop.  ``callback(msg)`` gets the
        message, or the serialized ``bytes`` if ``raw``; ``passive``: see
        :class:`SubscriptionEntry`.  Returns the rclpy Subscription (its loop entry:
        :meth:`entry`).  ``topic`` is the simulator's name, subscribed relative to the node's
        namespace (:func:`~.protocol.ros_name`).  With local delivery on and a publisher of the
        topic in this process, a :class:`LocalSubscription` (see *Local delivery*)."""
        if self._local is not None:
            local = self._local.get(node.resolve_topic_name(protocol.ros_name(topic)))
            if local is not None and local.msg_type is msg_type:
                e = SubscriptionEntry(LocalSubscription(node, local.name, msg_type, raw), msg_type, raw, callback,
                                      active=not passive)
                self._add_local_reader(local, e)
                return e.sub
        sub = node.create_subscription(msg_type, protocol.ros_name(topic), callback, qos, raw=raw)
        self.attach_subscription(sub, callback, raw=raw, passive=passive)
        return sub

    def attach_subscription(self, sub, callback: Optional[Callable[[Any], Any]] = None, *,
                            raw: Optional[bool] = None,
                            passive: bool = False) -> SubscriptionEntry:
        """Serve an existing rclpy Subscription (its own callback unless one is given)."""
        for s in self._subs:
            if s.sub is sub:
                return s
        e = SubscriptionEntry(sub, sub.msg_type, sub.raw if raw is None else raw,
                              callback or sub.callback, active=not passive)
        self._subs.append(e)
        self._dirty = True
        return e

    def entry(self, sub) -> SubscriptionEntry:
        """The loop's entry of a served subscription (to switch it active/passive; its ``sub`` is the
        subscription, also after :meth:`connect_local` replaced it by a :class:`LocalSubscription`)."""
        for s in self._subs:
            if s.sub is sub:
                return s
        for s in self._local_entries:
            if s.sub is sub:
                return s
        raise KeyError(f"subscription {sub.topic_name} is not served by this loop")

    # ------------------------------------------------------------------ local delivery
    def add_local_source(self, source):
        """Register a publisher of this process whose samples its local readers are to get from it
        once :meth:`connect_local` is on: ``source.publisher`` (the rclpy Publisher) and
        ``source.taps`` (a tuple of callables of the bytes, which ``source`` calls for every sample
        it publishes: a :class:`LocalWriter`, or eps_sim.lockstep.participant.LockstepPublisher).
        Returns ``source``."""
        self._local_sources.append(source)
        if self._local is not None:
            self._connect_source(source)
        return source

    def connect_local(self) -> None:
        """Turn local delivery on (see *Local delivery*; before :meth:`spin`): every reader served
        here of a topic with a registered source of the same type gets its samples from the loop,
        and its DDS subscription is destroyed (the entry's ``sub`` becomes a
        :class:`LocalSubscription`); readers and sources added later are connected as they come."""
        if self._local is not None:
            return
        self._local = {}
        for source in self._local_sources:
            self._connect_source(source)
        for e in list(self._subs):
            local = self._local.get(e.sub.topic_name)
            if local is None or local.msg_type is not e.msg_type:
                continue
            node = next(n for n in self._nodes if e.sub in n.subscriptions)
            old = e.sub
            e.sub = LocalSubscription(node, local.name, e.msg_type, e.raw)
            e.handle = None
            self._subs.remove(e)
            self._dirty = True
            node.destroy_subscription(old)
            self._add_local_reader(local, e)
        self.add_periodic(FOREIGN_CHECK_S, self._check_foreign)

    @property
    def local_topics(self) -> Dict[str, int]:
        """Topic -> number of readers in this process it is delivered to locally (diagnostics)."""
        return {name: len(t.readers) for name, t in (self._local or {}).items()}

    def _connect_source(self, source) -> None:
        pub = source.publisher
        local = self._local.get(pub.topic_name)
        if local is None:
            local = self._local[pub.topic_name] = _LocalTopic(pub.topic_name, pub.msg_type)
        elif local.msg_type is not pub.msg_type:
            return                                  # another type on the name: DDS would not match it either
        local.sources.append(source)
        source.taps += tuple(self._tap(cb) for _, cb in local.readers)
        if local.recent is not None:
            source.taps += (self._remember(local),)

    def _add_local_reader(self, local: _LocalTopic, e: _Sub) -> None:
        cb = e.callback if e.raw else _deserializing(e.callback, e.msg_type)
        local.readers.append((e, cb))
        self._local_entries.append(e)
        tap = self._tap(cb)
        for source in local.sources:
            source.taps += (tap,)

    def _tap(self, cb: Callable[[bytes], Any]) -> Callable[[bytes], None]:
        append = self._local_queue.append

        def tap(data: bytes) -> None:
            append((cb, data))
        return tap

    @staticmethod
    def _remember(local: _LocalTopic) -> Callable[[bytes], None]:
        recent = local.recent

        def remember(data: bytes) -> None:
            recent[data] = None
            if len(recent) > WATCH_MEMORY:
                del recent[next(iter(recent))]
        return remember

    def _check_foreign(self) -> None:
        """Watch every topic delivered locally that has a publisher outside this process too."""
        graph = self._nodes[0]
        for local in self._local.values():
            if local.readers and local.watch is None and graph.count_publishers(local.name) > len(local.sources):
                self._watch(local)

    def _watch(self, local: _LocalTopic) -> None:
        local.recent = {}
        remember = self._remember(local)
        for source in local.sources:
            source.taps += (remember,)
        recent = local.recent
        readers = local.readers

        def on_wire(raw: bytes) -> None:
            if raw in recent:
                return                  # this process's own sample: its readers had it in-process
            for _, cb in readers:
                cb(raw)
        node = local.readers[0][0].sub.node
        sub = node.create_subscription(local.msg_type, local.name, on_wire, protocol.qos_best_effort_reader(),
                                       raw=True)
        local.watch = self.attach_subscription(sub, on_wire, raw=True)

    def _drain_local(self, deadline_ns: int) -> int:
        """Run the queued local deliveries (and those they cause) until none is left, stop() or
        ``deadline_ns``."""
        q = self._local_queue
        pop = q.popleft
        n = 0
        while q and not self._stop_requested:
            cb, data = pop()
            cb(data)
            n += 1
            if not n & 63 and time.monotonic_ns() >= deadline_ns:
                break
        self.dispatched += n
        return n

    def add_service(self, node: Node, srv_type, name: str,
                    callback: Callable[[Any, Any], Any]):
        """Create a service on ``node``; ``callback(request, response) -> response``."""
        srv = node.create_service(srv_type, name, callback)
        self.attach_service(srv)
        return srv

    def attach_service(self, srv, callback: Optional[Callable[[Any, Any], Any]] = None) -> None:
        for s in self._srvs:
            if s.srv is srv:
                return
        self._srvs.append(_Srv(srv, callback or srv.callback))
        self._dirty = True

    def attach_timer(self, timer, callback: Optional[Callable[[], Any]] = None) -> None:
        """Serve an rcl timer made with ``node.create_timer`` (on the node's clock: with sim
        time it fires on sim time, never before the first /clock)."""
        self._tmrs.append(_Tmr(timer, callback or timer.callback))
        self._dirty = True

    def add_periodic(self, period_s: float, callback: Callable[[], Any], *,
                     first_delay_s: Optional[float] = None) -> PeriodicHook:
        """Wall-clock periodic hook (for watchdogs, pacing, diagnostics)."""
        period_ns = max(1, int(period_s * 1e9))
        first = period_ns if first_delay_s is None else int(first_delay_s * 1e9)
        hook = PeriodicHook(period_ns, callback, time.monotonic_ns() + first, self)
        self._periodic.append(hook)
        self._update_next_deadline()
        return hook

    # ------------------------------------------------------------------ sim time
    def use_sim_time(self, node: Node, on_tick: Optional[Callable[[int], Any]] = None, *,
                     qos: Optional[QoSProfile] = None, clock_topic: str = protocol.CLOCK_TOPIC):
        """Make ``node``'s clock follow ``/clock`` through this loop.

        Sets ``use_sim_time`` to True (so the clock reads 0 and timers are frozen until the
        first tick), replaces the node's TimeSource subscription by a reliable raw one served
        here, and on every tick sets the ROS-time override of the node's clocks and calls
        ``on_tick(ns)``.  ``clock_topic`` exists for test isolation only (the contract is
        ``/clock``).  Returns the subscription."""
        if not node.has_parameter("use_sim_time"):
            node.declare_parameter("use_sim_time", True)
        if not node.get_parameter("use_sim_time").value:
            node.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, True)])
        self._drop_time_source_subscription(node)
        setter = _SimTimeSetter(node)
        global _take_clock
        if _take_clock is None:
            from rosgraph_msgs.msg import Clock as _take_clock_cls
            _take_clock = _take_clock_cls
        peek = wire.peek_stamp_ns
        set_ns = setter.set_ns

        if on_tick is None:
            def cb(raw):
                ns = peek(raw)
                if ns is None:
                    ns = _deserialized_clock_ns(raw)
                set_ns(ns)
        else:
            def cb(raw):
                ns = peek(raw)
                if ns is None:
                    ns = _deserialized_clock_ns(raw)
                set_ns(ns)
                on_tick(ns)
        return self.add_subscription(node, _take_clock, clock_topic, cb,
                                     qos or protocol.qos_lockstep_reader(), raw=True)

    @staticmethod
    def _drop_time_source_subscription(node: Node) -> None:
        ts = getattr(node, "_time_source", None)
        sub = getattr(ts, "_clock_sub", None)
        if sub is not None:
            node.destroy_subscription(sub)
            ts._clock_sub = None

    @staticmethod
    def sim_time_setter(node: Node) -> Callable[[int], None]:
        """``set_ns(ns)`` that sets the ROS-time override of ``node``'s clocks (for a node that
        publishes /clock itself and so must not subscribe to it)."""
        if not node.has_parameter("use_sim_time"):
            node.declare_parameter("use_sim_time", True)
        if not node.get_parameter("use_sim_time").value:
            node.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, True)])
        LeanLoop._drop_time_source_subscription(node)
        return _SimTimeSetter(node).set_ns

    # ------------------------------------------------------------------ control
    def stop(self) -> None:
        """Make spin() return (thread-safe; also from callbacks)."""
        self._stop_requested = True
        try:
            self._wake_gc.trigger_guard_condition()
        except Exception:  # noqa: BLE001 - already destroyed
            pass

    def _on_context_shutdown(self) -> None:
        try:
            self._wake_gc.trigger_guard_condition()
        except Exception:  # noqa: BLE001
            pass

    @property
    def ok(self) -> bool:
        return not self._closed and self._ctx_handle.ok()

    # ------------------------------------------------------------------ waiting
    def _rebuild(self) -> None:
        self._pins.close()
        self._pins = ExitStack()
        if self._serve_node_services:
            for node in self._nodes:
                for srv in node.services:
                    if not any(s.srv is srv for s in self._srvs):
                        self._srvs.append(_Srv(srv, srv.callback))
        for group in (self._subs, self._srvs, self._tmrs):
            for e in group:
                self._pins.enter_context(e.handle)
        self._pins.enter_context(self._ctx_handle)
        self._ws = _rclpy.WaitSet(len(self._subs), 2, len(self._tmrs), 0, len(self._srvs), 0,
                                  self._ctx_handle)
        self._sub_by_ptr = {s.handle.pointer: s for s in self._subs}
        self._srv_by_ptr = {s.handle.pointer: s for s in self._srvs}
        self._tmr_by_ptr = {t.handle.pointer: t for t in self._tmrs}
        self._sub_entries = tuple(self._subs)
        self._srv_handles = tuple(s.handle for s in self._srvs)
        self._tmr_handles = tuple(t.handle for t in self._tmrs)
        self._dirty = False

    def spin_once(self, timeout_s: Optional[float] = None) -> int:
        """Wait up to ``timeout_s`` (None: until something happens) and dispatch everything
        ready.  Returns the number of entities dispatched.  Raises ExternalShutdownException
        when the context is shut down."""
        if self._closed:
            raise RuntimeError("LeanLoop is closed")
        if timeout_s is None:
            return self._spin_once_ns(-1)
        return self._spin_once_ns(max(0, int(timeout_s * 1e9)))

    def _spin_once_ns(self, timeout_ns: int) -> int:
        if self._local_queue:
            now = time.monotonic_ns()
            if now < self._local_poll_due:
                return self._drain_local(self._local_poll_due)
            self._local_poll_due = now + LOCAL_POLL_NS
            return self._poll(now)              # a look at DDS, then the queue again
        if self._dirty:
            self._rebuild()
        periodic = self._periodic
        srv_handles = self._srv_handles
        if periodic or srv_handles:
            now = time.monotonic_ns()
        if periodic:
            until = self._next_deadline - now
            if until <= 0:                      # no wait(0): it costs ~50-90 us here
                n = self._drain_passive()           # first: hooks see the drained state
                n += self._run_periodic(now)
                self.dispatched += n
                return n
            if timeout_ns < 0 or until < timeout_ns:
                timeout_ns = until
        serve = False
        if srv_handles:
            until = self._srv_due - now
            if until <= 0:
                serve = True
                self._srv_due = now + SERVICE_POLL_NS
            elif timeout_ns < 0 or until < timeout_ns:
                timeout_ns = until              # then a wait with the services
        ws = self._ws
        ws.clear_entities()
        passive = False
        for e in self._sub_entries:
            if e.active:
                ws.add_subscription(e.handle)
                e._in_ws = True
            else:
                e._in_ws = False
                passive = True
        if serve:
            for h in srv_handles:
                ws.add_service(h)
        for h in self._tmr_handles:
            ws.add_timer(h)
        ws.add_guard_condition(self._wake_gc)
        ws.add_guard_condition(self._sigint_gc.handle)
        ws.wait(timeout_ns)
        self.wakes += 1
        if not self._ctx_handle.ok():
            raise ExternalShutdownException()
        n = 0
        ready = ws.get_ready_entities("subscription")
        if ready:
            by_ptr = self._sub_by_ptr
            for ptr in ready:
                n += _take_all(by_ptr[ptr])
        if passive:                      # drain what was not waited on (state at wait time)
            n += self._drain_passive(True)
        if serve:
            ready = ws.get_ready_entities("service")
            for ptr in ready:
                n += self._serve(self._srv_by_ptr[ptr])
        if self._tmr_handles:
            ready = ws.get_ready_entities("timer")
            for ptr in ready:
                t = self._tmr_by_ptr[ptr]
                if t.handle.is_timer_ready():
                    t.handle.call_timer()
                    t.callback()
                    n += 1
        if periodic:
            now = time.monotonic_ns()
            if now >= self._next_deadline:
                n += self._run_periodic(now)
        self.dispatched += n
        return n

    def _poll(self, now: int) -> int:
        """Serve DDS without waiting, while local deliveries are queued: take every subscription's
        queue, serve the services (every SERVICE_POLL_NS), ready timers and due hooks.  No wait, not
        even ``wait(0)``: a blocking call hands the CPU to any other runnable process for its time
        slice (measured with the suite running alongside: 2 ms per ``wait(0)``)."""
        if self._dirty:
            self._rebuild()
        if not self._ctx_handle.ok():
            raise ExternalShutdownException()
        n = 0
        for s in self._sub_entries:
            n += _take_all(s)
        if self._srvs and now >= self._srv_due:
            self._srv_due = now + SERVICE_POLL_NS
            for srv in self._srvs:
                n += self._serve(srv)
        for t in self._tmrs:
            if t.handle.is_timer_ready():
                t.handle.call_timer()
                t.callback()
                n += 1
        if self._periodic and now >= self._next_deadline:
            n += self._run_periodic(now)
        self.dispatched += n
        return n

    def _drain_passive(self, marked: bool = False) -> int:
        """Take everything queued on passive subscriptions (``marked``: those left out of the
        last wait, whatever their flag is now)."""
        n = 0
        for s in self._sub_entries:
            if (not s._in_ws) if marked else (not s.active):
                n += _take_all(s)
        return n

    @staticmethod
    def _serve(s: _Srv) -> int:
        n = 0
        while True:
            request, header = s.handle.service_take_request(s.request_type)
            if header is None:
                return n
            response = s.callback(request, s.response_type())
            s.handle.service_send_response(response, header.request_id)
            n += 1

    def _run_periodic(self, now: int) -> int:
        n = 0
        try:
            for h in tuple(self._periodic):
                if not h.active:
                    self._periodic.remove(h)
                    continue
                if h.deadline_ns <= now:
                    h.deadline_ns += h.period_ns
                    if h.deadline_ns <= now:            # missed periods: skip, don't burst
                        h.deadline_ns = now + h.period_ns
                    h.callback()
                    n += 1
        finally:
            self._update_next_deadline()
        return n

    def _update_next_deadline(self) -> None:
        live = [h.deadline_ns for h in self._periodic if h.active]
        if len(live) != len(self._periodic):
            self._periodic[:] = [h for h in self._periodic if h.active]
        self._next_deadline = min(live) if live else 0

    def spin(self, until: Optional[Callable[[], bool]] = None,
             timeout_s: Optional[float] = None, poll_s: Optional[float] = None) -> str:
        """Dispatch until stop(), ``until()`` is true (checked after every wake, and at least
        every ``poll_s`` if given -- for conditions that other threads change), ``timeout_s``
        elapsed, Ctrl-C, or context shutdown.  Returns a :class:`StopReason` value; exceptions
        raised by callbacks propagate."""
        if self._closed:
            raise RuntimeError("LeanLoop is closed")
        poll_ns = None if poll_s is None else max(1, int(poll_s * 1e9))
        self._stop_requested = False
        deadline = None if timeout_s is None else time.monotonic_ns() + int(timeout_s * 1e9)
        if self._sched_batch:
            set_process_sched_batch()       # threads created since __init__
        if self._cpus:
            set_process_affinity(self._cpus)
        if self._gc_freeze:
            gc.freeze()
        try:
            while True:
                if self._stop_requested:
                    return StopReason.STOPPED
                if until is not None and until():
                    return StopReason.CONDITION
                if deadline is None:
                    self._spin_once_ns(SHUTDOWN_POLL_NS if poll_ns is None else min(poll_ns, SHUTDOWN_POLL_NS))
                else:
                    left = deadline - time.monotonic_ns()
                    if left <= 0:
                        return StopReason.TIMEOUT
                    self._spin_once_ns(min(left, SHUTDOWN_POLL_NS) if poll_ns is None
                                       else min(left, poll_ns, SHUTDOWN_POLL_NS))
        except KeyboardInterrupt:
            return StopReason.INTERRUPT
        except ExternalShutdownException:
            return StopReason.SHUTDOWN
        finally:
            self._stop_requested = False

    # ------------------------------------------------------------------ teardown
    def close(self) -> None:
        """Release the handles and guard conditions (the nodes stay; destroy them after)."""
        if self._closed:
            return
        self._closed = True
        if self._gc_freeze:
            gc.unfreeze()   # what spin() froze is collectable again (a process that goes on: a test run)
        self._pins.close()
        self._ws = None
        self._local_queue.clear()
        try:
            self._sigint_gc.destroy()
        except Exception:  # noqa: BLE001
            pass
        # drop it now: its __del__ destroys again, which fails harmlessly only while the
        # interpreter is not shutting down
        self._sigint_gc = None
        try:
            self._wake_gc.destroy_when_not_in_use()
        except Exception:  # noqa: BLE001
            pass

    def __enter__(self) -> "LeanLoop":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


#: longest single wait inside spin() [ns].  On SIGTERM rclpy triggers the signal guard condition and
#: shuts the context down; measured here, in about 1 of 4 cases the wait wakes for the guard
#: condition while the context is still up, and nothing wakes it again afterwards: spin() would
#: hang.  So spin() never waits longer than this before it looks at the context again (an idle
#: loop wakes 4 times a second; a running lockstep, every ms anyway, never notices).
SHUTDOWN_POLL_NS = 250_000_000
#: services go into the wait set at most this often [ns] (and a wait without them is no longer):
#: a service request waits at most this long for its answer
SERVICE_POLL_NS = 10_000_000
#: local delivery: while samples of this process are queued, the loop looks at DDS (external
#: participants, services, rcl timers, hooks, signals) at most this long apart [ns]
LOCAL_POLL_NS = 5_000_000
#: local delivery: how often the loop looks for a publisher outside this process of a topic it
#: delivers in-process [s]
FOREIGN_CHECK_S = 0.1
#: local delivery: own samples remembered per watched topic, to tell them from a foreign publisher's
WATCH_MEMORY = 4096


def _take_all(s: SubscriptionEntry) -> int:
    """Take every sample queued on ``s``, calling its callback on each; how many."""
    take = s.handle.take_message
    msg_type = s.msg_type
    raw = s.raw
    cb = s.callback
    n = 0
    while True:
        m = take(msg_type, raw)
        if m is None:
            return n
        cb(m[0])
        n += 1


def _deserializing(callback: Callable[[Any], Any], msg_type) -> Callable[[bytes], Any]:
    def deliver(data: bytes) -> Any:
        return callback(deserialize_message(data, msg_type))
    return deliver


def parse_cpus(text: str) -> Tuple[int, ...]:
    """'1' / '0,1' / '0-1' -> (cpu, ...); '' -> ()."""
    out: List[int] = []
    for part in filter(None, (p.strip() for p in str(text).split(","))):
        if "-" in part:
            a, b = part.split("-", 1)
            out.extend(range(int(a), int(b) + 1))
        else:
            out.append(int(part))
    return tuple(out)


def set_process_affinity(cpus: Sequence[int]) -> int:
    """Pin every thread of this process (main thread AND the DDS threads) to ``cpus``.

    The launcher (``eps-sim run``, eps_sim.runner.placement) gives all lockstep processes the
    same CPU: no cross-CPU wake-up on the step's critical path (see the module doc)."""
    if not hasattr(os, "sched_setaffinity"):
        return 0
    cpus = set(int(c) for c in cpus)
    n = 0
    try:
        tids = os.listdir("/proc/self/task")
    except OSError:
        tids = ["0"]
    for t in tids:
        try:
            os.sched_setaffinity(int(t), cpus)
            n += 1
        except (OSError, ValueError):
            pass
    return n


def set_process_sched_batch() -> int:
    """Put every SCHED_OTHER thread of this process in SCHED_BATCH (see module doc).  Threads
    created afterwards by these threads inherit it.  Returns the number of threads changed."""
    if not hasattr(os, "SCHED_BATCH"):
        return 0
    n = 0
    try:
        tids = os.listdir("/proc/self/task")
    except OSError:
        tids = [str(os.getpid())]
    param = os.sched_param(0)
    for t in tids:
        try:
            tid = int(t)
            if os.sched_getscheduler(tid) == os.SCHED_OTHER:
                os.sched_setscheduler(tid, os.SCHED_BATCH, param)
                n += 1
        except (OSError, ValueError):
            pass
    return n


class _SimTimeSetter:
    """Sets the ROS-time override of a node's clock(s) from integer ns, cheaply."""

    __slots__ = ("_node", "_assoc", "_n", "_handles")

    def __init__(self, node: Node):
        self._node = node
        ts = getattr(node, "_time_source", None)
        self._assoc = getattr(ts, "_associated_clocks", None)
        self._n = -1
        self._handles: tuple = ()
        self._refresh()

    def _refresh(self) -> None:
        clocks = {self._node.get_clock()}
        if self._assoc is not None:
            clocks.update(self._assoc)
        self._handles = tuple(c.handle for c in clocks)
        self._n = -1 if self._assoc is None else len(self._assoc)

    def set_ns(self, ns: int) -> None:
        if self._assoc is not None and len(self._assoc) != self._n:
            self._refresh()
        tp = _rclpy.rcl_time_point_t(ns, _ROS_TIME)
        for h in self._handles:
            h.set_ros_time_override(tp)


def _deserialized_clock_ns(raw: bytes) -> int:
    from rclpy.serialization import deserialize_message
    msg = deserialize_message(raw, _take_clock)
    return msg.clock.sec * protocol.NS_PER_S + msg.clock.nanosec
