"""Base helper for lockstep participants (driver, EPS controller, plant, vehicle, ...).

A :class:`LockstepParticipant` owns the node's ``/clock`` subscription and one subscription per
input topic, buffers inputs by step index and calls ``compute(k, inputs)`` exactly when it holds
``/clock k`` and every input at the step the stamping rule names (see :mod:`.protocol`):

* **step 0**: called once on the first ``/clock 0`` with ``inputs`` all ``None``; publish the
  initial outputs (stamped 0).  While the handshake repeats ``/clock 0`` the participant
  republishes the *same bytes* itself (``compute`` is not called again).
* **step k >= 1** (``k % period == 0``): ``inputs[i]`` is the sample of input ``i`` stamped
  ``input_step(k, spec.period)`` -- ``k-1`` for a period-1 producer, the held value of a slower
  producer.  Anything published through :meth:`create_publisher` publishers is stamped ``k``.
* off-period steps (``k % period != 0``): nothing is computed or published; the outputs hold.

Input samples are classified on arrival.  Every sample taken is remembered, byte for byte, for
:data:`~.protocol.MEMORY_STEPS` steps (:class:`~.protocol.SampleMemory`): a later copy of a
remembered step is dropped silently when identical (a re-send, however late) and rejected as a
*duplicate* when it differs (a second publisher).  A sample of a step not taken yet is used if it
is the one needed, kept if it is for a later step -- whatever arrived before it -- and rejected
as *future* when it is ahead of the next step this participant can compute (impossible for a
required participant, so a sign of a foreign or broken publisher; check disabled with
``check_future=False`` for participants the coordinator does not wait for); one older than the
step needed that this participant would have had to take is *stale* (an older step it never
needs, e.g. between the steps of a slower consumer, is *superseded*, not a rejection).  Off-grid
stamps (not a multiple of ``dt`` or of the producer's period) and contents ``validate`` refuses
(*invalid*) are rejected.  Rejected samples are dropped and counted in :attr:`rejected`; with
``strict=True`` a rejection -- or a ``/clock`` tick sim_clock cannot have published -- raises
:class:`~.protocol.LockstepIntegrityError` out of ``loop.spin()`` instead, naming the topic,
the step and the topic's publishers: the run would not be the deterministic one.

Wake-ups: the /clock subscription always wakes the loop; the input subscriptions are *passive*
(see :class:`~.loop.SubscriptionEntry`) until the tick of the next step is here and an input is
still missing.  sim_clock publishes tick k only after every required output of k-1 was
published, so the inputs are normally already queued when the tick wakes the process and are
taken in the same wake: ~1 wake-up per step instead of one per sample (each saves ~40-50 us of
CPU on this VM).  Results never depend on this; it only decides who wakes the loop.

Repair (``transport="best_effort"``): inputs and ``/clock`` are read best-effort (no DDS
acknowledgements: ~20 % less CPU per step here), and a lost sample is repaired by the protocol
instead: sim_clock repeats a tick whose step stays incomplete, and on a repeated tick ``k > 0``
every participant re-sends, unchanged, what it published in its last two computed steps
(:meth:`LockstepPublisher.resend`) -- whatever was lost (a tick, an input of k-1, an output of k)
arrives again, also to a participant that was stopped (SIGSTOP, a debugger) while it was sent.
``compute`` never runs twice for a step; a re-sent sample identical to the one taken at its step
is dropped silently (counted in :attr:`resent`, not a rejection).
The first ``/clock 0`` is answered only once every input subscription has a matched publisher
(the handshake repeats ``/clock 0`` until then).  ``transport="reliable"``: reliable,
transient-local readers, no repair needed.

``mode="free_run"`` (for the coordinator's free-run mode): compute on every tick due, with the
newest sample of each input (``None`` until one arrived); documented non-deterministic.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import Any, Callable, Dict, List, Optional, Sequence

from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message, serialize_message

from .. import wire
from . import protocol
from .loop import LeanLoop

__all__ = ["InputSpec", "LockstepParticipant", "LockstepPublisher"]

NS = protocol.NS_PER_S
#: EPS_SIM_TIME_COMPUTE=1 (scripts/bench_lockstep.py --breakdown): count the CPU time of the calling
#: thread in ``compute`` (without the time the process was descheduled in it: a publish may hand the
#: CPU to the reader it wakes); off by default, a reading costs ~1.3 us here
TIME_COMPUTE = os.environ.get("EPS_SIM_TIME_COMPUTE", "0") == "1"
_now_ns = time.thread_time_ns
#: passive inputs (see _arm); EPS_SIM_LOCKSTEP_PASSIVE=0 turns the optimisation off (A/B runs)
PASSIVE_INPUTS = os.environ.get("EPS_SIM_LOCKSTEP_PASSIVE", "1") not in ("0", "false", "no")


@dataclass(frozen=True)
class InputSpec:
    """One input: message type, topic, the producer's period in steps (default 1), and an
    optional content check ``validate(msg) -> reason | None`` (a message with a reason is
    rejected as ``invalid`` before it can touch the participant's state)."""
    msg_type: Any
    topic: str
    period: int = 1
    validate: Optional[Callable[[Any], Optional[str]]] = None
    #: take the sample serialized: ``compute`` (and ``validate``) get the CDR ``bytes``, the stamp
    #: is read from the bytes -- ~2 us per take instead of ~13 us for a Vector3Stamped-sized
    #: message object; decode what you need yourself (e.g. ``struct``).
    raw: bool = False


class _Input:
    __slots__ = ("spec", "topic", "period", "period_ns", "need", "have", "value", "held",
                 "buf", "last", "entry", "memory")

    def __init__(self, spec: InputSpec, dt_ns: int):
        self.spec = spec
        self.topic = spec.topic
        self.period = int(spec.period)
        if self.period < 1:
            raise ValueError(f"{spec.topic}: period must be >= 1")
        self.period_ns = self.period * dt_ns
        self.need = -1          # step of the sample wanted for the step being armed
        self.have = True        # needed sample present
        self.value = None       # the sample used (held between a slow producer's steps)
        self.held = -1          # step of self.value
        self.buf: Dict[int, Any] = {}   # early samples (stamp > need), by step
        self.last = -1          # newest step accepted (free-run mode)
        self.memory = protocol.SampleMemory()   # every sample taken, by step (re-send checks)
        self.entry = None       # the loop's SubscriptionEntry (active/passive; .sub the subscription)


class LockstepPublisher:
    """Publisher of a lockstep output: stamps ``header.stamp`` with the participant's current
    step on publish (``autostamp``), keeps the serialized step-0 sample for the handshake and,
    with repair on, the serialized samples of the last two steps (:meth:`resend`). ``taps``: callables
    given the bytes of each step's sample as it is published (once a step: not its re-sends), for a
    reader in the same process that need not take it back from DDS (the recorder of
    eps_sim.nodes.composed, and the loop's local delivery: LeanLoop.connect_local)."""

    __slots__ = ("_p", "_h", "publisher", "topic", "autostamp", "_step0", "_keep", "_last", "_prev", "taps")

    def __init__(self, participant: "LockstepParticipant", publisher, topic: str, autostamp: bool, keep: bool):
        self._p = participant
        self.publisher = publisher
        self._h = publisher.handle
        self.topic = topic                      # the simulator's name (publisher.topic_name: as resolved)
        self.autostamp = autostamp
        self._step0: Optional[bytes] = None
        self._keep = keep                       # repair on: remember the last two samples
        self._last: Optional[bytes] = None
        self._prev: Optional[bytes] = None
        self.taps: tuple[Callable[[bytes], None], ...] = ()

    def publish(self, msg) -> None:
        p = self._p
        if self.autostamp:
            st = msg.header.stamp
            st.sec = p._sec
            st.nanosec = p._nsec
        if self._keep or p.k == 0 or self.taps:
            self.publish_serialized(serialize_message(msg))
        else:
            self._h.publish(msg)

    def publish_serialized(self, data: bytes) -> None:
        """Publish CDR bytes the caller encoded with the current step's stamp (see ``stamp_sec_nsec``)."""
        self._h.publish_raw(data)
        if self._keep:
            self._prev = self._last
            self._last = data
        if self._p.k == 0:
            self._step0 = data
        for tap in self.taps:
            tap(data)

    def resend(self) -> int:
        """Publish the samples of the last two steps again, unchanged (answer to a repeated tick)."""
        n = 0
        for data in (self._prev, self._last):
            if data is not None:
                self._h.publish_raw(data)
                n += 1
        return n

    def _republish_step0(self) -> None:
        if self._step0 is not None:
            self._h.publish_raw(self._step0)


class LockstepParticipant:
    """Lockstep driver for one node.

    :param node: the participant's node (its clock is put on sim time).
    :param loop: the :class:`LeanLoop` serving it.
    :param inputs: :class:`InputSpec` list; ``compute`` gets the samples in this order.
    :param compute: ``compute(k, inputs)`` -- publish the step-k outputs (``inputs`` is a list
        reused between calls; all ``None`` at k == 0).
    :param period: compute every ``period`` steps (k % period == 0).
    :param dt_ns: step length (must match the coordinator's).
    :param mode: ``"lockstep"`` (default) or ``"free_run"``.
    :param check_future: reject samples stamped beyond the next computable step (default True,
        right for participants the coordinator waits for).
    :param transport: ``"reliable"`` (default) or ``"best_effort"`` (best-effort readers, lost
        samples repaired through repeated ticks -- the coordinator must repair too; see module doc).
    :param input_qos: QoS of the input and /clock subscriptions (default: from ``transport``).
    :param clock_topic: for test isolation only (the contract is ``/clock``).
    :param strict: raise :class:`~.protocol.LockstepIntegrityError` on a rejection instead of
        only counting it (what the simulator's nodes do; see module doc).
    :param on_end: called with sim_clock's end-of-run signal (:func:`~.protocol.read_end_of_run`);
        by default the loop stops, so the participant's ``spin`` returns and its process exits.
    """

    def __init__(self, node: Node, loop: LeanLoop, inputs: Sequence[InputSpec],
                 compute: Callable[[int, List[Any]], Any], *, period: int = 1,
                 dt_ns: int = protocol.DEFAULT_DT_NS, mode: str = "lockstep",
                 check_future: bool = True, transport: str = "reliable",
                 input_qos: Optional[QoSProfile] = None,
                 clock_topic: str = protocol.CLOCK_TOPIC, strict: bool = False,
                 on_end: Optional[Callable[[Dict[str, Any]], Any]] = None):
        if mode not in ("lockstep", "free_run"):
            raise ValueError(f"mode must be 'lockstep' or 'free_run', not {mode!r}")
        if transport not in protocol.TRANSPORTS:
            raise ValueError(f"transport must be one of {protocol.TRANSPORTS}, not {transport!r}")
        if period < 1:
            raise ValueError("period must be >= 1")
        self.node = node
        self.loop = loop
        self.grid = protocol.StepGrid(dt_ns)
        self.dt_ns = dt_ns
        self.period = int(period)
        self.mode = mode
        self.check_future = check_future
        self.strict = strict
        self.clock_topic = clock_topic
        self.transport = transport
        #: repair protocol on (best-effort readers): re-send on repeated ticks, drop identical re-sends
        self.repair = transport == "best_effort" and mode == "lockstep"
        self._compute = compute
        self._inputs: List[_Input] = [_Input(s, dt_ns) for s in inputs]
        self._values: List[Any] = [None] * len(self._inputs)
        self._publishers: List[LockstepPublisher] = []
        #: last computed step (-1 before step 0)
        self.k = -1
        self._sec = 0
        self._nsec = 0
        #: next step to compute
        self.next_k = 0
        #: newest /clock tick seen, as a step (-1 before the first)
        self.tick = -1
        self._missing = 0
        self.steps_computed = 0
        #: CPU time spent in ``compute`` (the node's own Python: physics, encoding, publishing), if
        #: TIME_COMPUTE
        self.compute_ns = 0
        self.rejected: Dict[str, int] = {kind: 0 for kind in protocol.REJECT_KINDS}
        self.rejected_by_topic: Dict[str, Dict[str, int]] = {}
        self.superseded = 0
        #: /clock ticks sim_clock cannot have published (counted under "/clock" too)
        self.clock_rejected = 0
        #: repeated ticks answered (re-sends) / identical re-sent input samples dropped
        self.resends = 0
        self.resent = 0
        #: first /clock 0 ticks left unanswered because an input had no matched publisher yet
        self.deferred = 0
        qos = input_qos or protocol.qos_lockstep_reader(transport=transport if mode == "lockstep" else "reliable")
        for i, inp in enumerate(self._inputs):
            protocol.check_stamped_type(inp.spec.msg_type)
            inp.entry = loop.entry(loop.add_subscription(node, inp.spec.msg_type, inp.topic,
                                                         self._make_input_callback(i), qos, raw=inp.spec.raw,
                                                         passive=(mode == "lockstep" and PASSIVE_INPUTS)))
        self._clock_entry = loop.entry(loop.use_sim_time(node, self._on_tick, qos=qos, clock_topic=clock_topic))
        #: sim_clock's end-of-run signal once it came (protocol.read_end_of_run), else None
        self.end_of_run: Optional[Dict[str, Any]] = None
        self._on_end = on_end
        loop.add_subscription(node, DiagnosticStatus, protocol.END_OF_RUN_TOPIC, self._on_end_of_run,
                              protocol.qos_end_of_run())
        self._arm(0)

    # ------------------------------------------------------------------ outputs
    def create_publisher(self, msg_type, topic: str, *, qos: Optional[QoSProfile] = None,
                         autostamp: bool = True) -> LockstepPublisher:
        """Publisher for a lockstep output (type must start with ``std_msgs/Header header``)."""
        protocol.check_stamped_type(msg_type)
        pub = self.node.create_publisher(msg_type, protocol.ros_name(topic), qos or protocol.qos_lockstep_writer())
        lp = LockstepPublisher(self, pub, topic, autostamp, keep=self.repair)
        self._publishers.append(lp)
        return self.loop.add_local_source(lp)      # its readers in this process: see LeanLoop.connect_local

    @property
    def publishers(self) -> tuple[LockstepPublisher, ...]:
        """The lockstep publishers made by :meth:`create_publisher`."""
        return tuple(self._publishers)

    @property
    def stamp_sec_nsec(self) -> tuple[int, int]:
        """(sec, nanosec) of the current step, for outputs encoded by the caller."""
        return self._sec, self._nsec

    @property
    def stamp_ns(self) -> int:
        """Stamp of the current step (k*dt) in ns."""
        return max(self.k, 0) * self.dt_ns

    def stamp(self, out: Optional[TimeMsg] = None) -> TimeMsg:
        """builtin_interfaces/Time of the current step (filled in place when ``out`` given)."""
        t = TimeMsg() if out is None else out
        t.sec = self._sec
        t.nanosec = self._nsec
        return t

    @property
    def inputs(self) -> Sequence[InputSpec]:
        return tuple(i.spec for i in self._inputs)

    def subscription_of(self, topic: str):
        for inp in self._inputs:
            if inp.topic == topic:
                return inp.entry.sub
        raise KeyError(topic)

    @property
    def clock_subscription(self):
        return self._clock_entry.sub

    # ------------------------------------------------------------------ state machine
    def _arm(self, k: int) -> None:
        """Prepare step k: find, for every input, the sample the rule names."""
        self.next_k = k
        missing = 0
        if k > 0 and self.mode == "lockstep":
            km1 = k - 1
            for inp in self._inputs:
                p = inp.period
                need = km1 if p == 1 else (km1 // p) * p
                inp.need = need
                if inp.held == need:
                    inp.have = True
                    continue
                buf = inp.buf
                if buf:
                    v = buf.pop(need, None)
                    if buf:
                        for s in [s for s in buf if s < need]:
                            del buf[s]
                            self.superseded += 1
                    if v is not None:
                        inp.value = v
                        inp.held = need
                        inp.have = True
                        continue
                inp.have = False
                missing += 1
            # Inputs wake the loop only while the tick is here and they are missing; before the
            # tick they are drained on the tick's wake (sim_clock publishes tick k only after
            # every required output of k-1 was published): ~1 wake per step, not 1 per sample.
            if PASSIVE_INPUTS:
                tick_here = self.tick >= k
                for inp in self._inputs:
                    inp.entry.active = tick_here and not inp.have
        self._missing = missing

    def _make_input_callback(self, i: int):
        inp = self._inputs[i]
        dt_ns = self.dt_ns
        raw = inp.spec.raw
        peek = wire.peek_stamp_ns
        msg_type = inp.spec.msg_type
        validate = inp.spec.validate

        def on_input(msg):
            if validate is not None and validate(msg) is not None:
                self._reject(inp, "invalid", -1, validate(msg))
                return
            if raw:
                ns = peek(msg)
                if ns is None:
                    st = deserialize_message(msg, msg_type).header.stamp
                    ns = st.sec * NS + st.nanosec
            else:
                st = msg.header.stamp
                ns = st.sec * NS + st.nanosec
            s, rem = divmod(ns, dt_ns)
            if rem or s % inp.period:
                self._reject(inp, "off_grid", s, f"stamped {ns} ns, not a multiple of {inp.period_ns} ns")
                return
            if self.mode != "lockstep":
                if s > inp.last:
                    inp.last = s
                    inp.value = msg
                    inp.held = s
                return
            seen = inp.memory.seen(s, msg)
            if seen is not None:
                if seen:
                    self.resent += 1              # a re-send (or a handshake copy of step 0)
                else:
                    self._reject(inp, "duplicate", s, "differs from the sample already taken at that step")
                return
            need = inp.need
            if s < need or (s == need and inp.have):
                if self._needed(inp, s):
                    self._reject(inp, "stale", s, f"older than step {need}, the one needed now")
                else:
                    self.superseded += 1          # a step this participant never uses
                return
            if self.check_future and s > self.next_k:
                self._reject(inp, "future", s, f"ahead of step {self.next_k}, the next this node computes")
                return
            inp.memory.take(s, msg)
            if s == need:
                inp.value = msg
                inp.held = s
                inp.have = True
                if PASSIVE_INPUTS:
                    inp.entry.active = False
                self._missing -= 1
                if self._missing == 0 and self.tick >= self.next_k:
                    self._run()
            else:
                inp.buf[s] = msg
        return on_input

    def _needed(self, inp: _Input, s: int) -> bool:
        """Whether this participant takes input step ``s`` for some step it computes: a step k
        (a multiple of ``period``) with ``input_step(k, inp.period) == s``."""
        if s == 0:
            return False                          # step 0 is the handshake's (copies expected)
        p_in, p = inp.period, self.period
        return s % p_in == 0 and (s + p_in) // p >= -(-(s + 1) // p)

    def _reject(self, inp: _Input, kind: str, s: int, detail: str) -> None:
        self._count(inp.topic, kind)
        self.rejected[kind] += 1
        if self.strict:
            self._violation(inp.topic, kind, s, detail)

    def _count(self, topic: str, kind: str) -> None:
        d = self.rejected_by_topic.setdefault(topic, {})
        d[kind] = d.get(kind, 0) + 1

    def _violation(self, topic: str, kind: str, s: int, detail: str) -> None:
        where = f"stamped step {s}, " if s >= 0 else ""
        raise protocol.LockstepIntegrityError(
            self.node.get_name(), topic, self.next_k, kind, where + detail,
            protocol.describe_publishers(self.node, topic))

    def _reject_tick(self, s: int, detail: str) -> None:
        self.clock_rejected += 1
        self._count(self.clock_topic, "tick")
        if self.strict:
            self._violation(self.clock_topic, "foreign tick", s, detail)

    def _name_second_publisher(self, s: int) -> None:
        """For tick ``s`` ahead of this participant: if one of its outputs has a second publisher on the
        graph, the violation is that publisher's (its sample completed step next_k at sim_clock before
        this node's own), on that topic -- whichever reached sim_clock first, the run fails naming it."""
        node = self.node
        for p in self._publishers:
            if node.count_publishers(protocol.ros_name(p.topic)) > 1:
                self._violation(p.topic, "foreign", -1,
                                f"tick {s} came before this node published step {self.next_k}: sim_clock took "
                                f"the sample of a second publisher of {p.topic} as this node's")

    def _on_end_of_run(self, msg) -> None:
        """sim_clock ended the run: stop the loop (or call ``on_end``); ignored before the first
        tick, since it is then the end of a run this participant was not part of."""
        if self.tick < 0 or self.end_of_run is not None:
            return
        self.end_of_run = protocol.read_end_of_run(msg)
        if self._on_end is not None:
            self._on_end(self.end_of_run)
        else:
            self.loop.stop()

    def _on_tick(self, ns: int) -> None:
        s, rem = divmod(ns, self.dt_ns)
        if rem:
            self._reject_tick(s, f"/clock {ns} ns is not a multiple of dt = {self.dt_ns} ns")
            return
        if s <= self.tick:
            if s == 0 and self.tick == 0:
                for p in self._publishers:          # handshake: repeat step-0 outputs
                    p._republish_step0()
            elif s == self.tick and s > 0:
                if self.repair:
                    self.resends += 1               # repair: what may have been lost, again
                    for p in self._publishers:
                        p.resend()
            else:
                self._reject_tick(s, f"older than tick {self.tick} (sim_clock never goes back)")
            return
        if self.check_future and self.mode == "lockstep" and s > self.next_k:
            # sim_clock publishes tick k+1 only once this participant's output of its next step
            # (next_k) is in: a newer tick is not sim_clock's -- or sim_clock counted another
            # publisher's sample of one of this participant's outputs (then named as that)
            if self.strict:
                self._name_second_publisher(s)
            self._reject_tick(s, f"ahead of step {self.next_k}, which this node has not computed yet")
            return
        if s == 0 and self.repair and not self._inputs_matched():
            self.deferred += 1                      # answered on a later /clock 0 (handshake repeats it)
            return
        self.tick = s
        if self.mode == "lockstep":
            if s >= self.next_k:
                if self._missing == 0:
                    self._run()
                else:
                    for inp in self._inputs:
                        if not inp.have:
                            inp.entry.active = True
        else:
            self._run_free(s)

    def _run(self) -> None:
        """Compute every step that is ready (normally exactly one)."""
        while True:
            k = self.next_k
            self.k = k
            self._sec, self._nsec = divmod(k * self.dt_ns, NS)
            values = self._values
            if k > 0:
                for j, inp in enumerate(self._inputs):
                    values[j] = inp.value
            if TIME_COMPUTE:
                t0 = _now_ns()
                self._compute(k, values)
                self.compute_ns += _now_ns() - t0
            else:
                self._compute(k, values)
            self.steps_computed += 1
            self._arm(k + self.period)
            if self._missing or self.tick < self.next_k:
                return

    def _run_free(self, s: int) -> None:
        if s % self.period:
            return
        self.k = s
        self.next_k = s + self.period
        self._sec, self._nsec = divmod(s * self.dt_ns, NS)
        values = self._values
        for j, inp in enumerate(self._inputs):
            values[j] = inp.value if s > 0 else None
        self._compute(s, values)
        self.steps_computed += 1

    def _inputs_matched(self) -> bool:
        """Every input subscription has a matched publisher (best-effort readers are volatile:
        answering /clock 0 before would let a producer's step-0 sample go by unseen)."""
        unmatched = [inp.topic for inp in self._inputs if inp.entry.sub.get_publisher_count() < 1]
        if unmatched and self.deferred % 100 == 0:
            self.node.get_logger().info(f"/clock 0: waiting for a publisher on {', '.join(unmatched)}")
        return not unmatched

    # ------------------------------------------------------------------ diagnostics
    def waiting_for(self) -> List[str]:
        """What step ``next_k`` still lacks (tick and/or input topics with their step)."""
        out = []
        if self.tick < self.next_k:
            out.append(f"{protocol.CLOCK_TOPIC}@{self.next_k}")
        for inp in self._inputs:
            if not inp.have:
                out.append(f"{inp.topic}@{inp.need}")
        return out
