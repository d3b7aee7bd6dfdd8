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

Input samples are classified on arrival: off-grid (not a multiple of ``dt`` or of the producer's
period), duplicate (same step as the newest sample taken), stale (older), future (ahead of the
next step this participant can compute -- impossible for a required participant, so a sign of a
foreign or broken publisher; check disabled with ``check_future=False`` for participants the
coordinator does not wait for).  Rejected samples are dropped and counted in :attr:`rejected`.

Wake-ups: the /clock subscription always wakes the loop; the input subscriptions are *passive*
(see :class:`~.loop.SubscriptionEntry`) until the tick of the next step is here and an input is
still missing.  sim_clock publishes tick k only after every required output of k-1 was
published, so the inputs are normally already queued when the tick wakes the process and are
taken in the same wake: ~1 wake-up per step instead of one per sample (each saves ~40-50 us of
CPU on this VM).  Results never depend on this; it only decides who wakes the loop.

``mode="free_run"`` (for the coordinator's free-run mode): compute on every tick due, with the
newest sample of each input (``None`` until one arrived); documented non-deterministic.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Callable, Dict, List, Optional, Sequence

from builtin_interfaces.msg import Time as TimeMsg
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message, serialize_message

from . import protocol
from .loop import LeanLoop

__all__ = ["InputSpec", "LockstepParticipant", "LockstepPublisher"]

NS = protocol.NS_PER_S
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
                 "buf", "last", "sub", "entry")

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
        self.last = -1          # newest step accepted
        self.sub = None
        self.entry = None       # the loop's SubscriptionEntry (active/passive)


class LockstepPublisher:
    """Publisher of a lockstep output: stamps ``header.stamp`` with the participant's current
    step on publish (``autostamp``) and keeps the serialized step-0 sample for the handshake."""

    __slots__ = ("_p", "_h", "publisher", "topic", "autostamp", "_step0")

    def __init__(self, participant: "LockstepParticipant", publisher, autostamp: bool):
        self._p = participant
        self.publisher = publisher
        self._h = publisher.handle
        self.topic = publisher.topic_name
        self.autostamp = autostamp
        self._step0: Optional[bytes] = None

    def publish(self, msg) -> None:
        p = self._p
        if self.autostamp:
            st = msg.header.stamp
            st.sec = p._sec
            st.nanosec = p._nsec
        self._h.publish(msg)
        if p.k == 0:
            self._step0 = serialize_message(msg)

    def publish_serialized(self, data: bytes) -> None:
        """Publish CDR bytes the caller encoded with the current step's stamp (see ``stamp_sec_nsec``)."""
        self._h.publish_raw(data)
        if self._p.k == 0:
            self._step0 = data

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
    :param input_qos: QoS of the input and /clock subscriptions.
    :param clock_topic: for test isolation only (the contract is ``/clock``).
    """

    def __init__(self, node: Node, loop: LeanLoop, inputs: Sequence[InputSpec],
                 compute: Callable[[int, List[Any]], Any], *, period: int = 1,
                 dt_ns: int = protocol.DEFAULT_DT_NS, mode: str = "lockstep",
                 check_future: bool = True, input_qos: Optional[QoSProfile] = None,
                 clock_topic: str = protocol.CLOCK_TOPIC):
        if mode not in ("lockstep", "free_run"):
            raise ValueError(f"mode must be 'lockstep' or 'free_run', not {mode!r}")
        if period < 1:
            raise ValueError("period must be >= 1")
        self.node = node
        self.loop = loop
        self.grid = protocol.StepGrid(dt_ns)
        self.dt_ns = dt_ns
        self.period = int(period)
        self.mode = mode
        self.check_future = check_future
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
        self.rejected: Dict[str, int] = {kind: 0 for kind in protocol.REJECT_KINDS}
        self.rejected_by_topic: Dict[str, Dict[str, int]] = {}
        self.superseded = 0
        self.clock_rejected = 0
        qos = input_qos or protocol.qos_lockstep_reader()
        for i, inp in enumerate(self._inputs):
            protocol.check_stamped_type(inp.spec.msg_type)
            inp.sub = loop.add_subscription(node, inp.spec.msg_type, inp.topic,
                                            self._make_input_callback(i), qos, raw=inp.spec.raw,
                                            passive=(mode == "lockstep" and PASSIVE_INPUTS))
            inp.entry = loop.entry(inp.sub)
        self._clock_sub = loop.use_sim_time(node, self._on_tick, qos=qos, clock_topic=clock_topic)
        self._arm(0)

    # ------------------------------------------------------------------ outputs
    def create_publisher(self, msg_type, topic: str, *, qos: Optional[QoSProfile] = None,
                         autostamp: bool = True) -> LockstepPublisher:
        """Publisher for a lockstep output (type must start with ``std_msgs/Header header``)."""
        protocol.check_stamped_type(msg_type)
        pub = self.node.create_publisher(msg_type, topic, qos or protocol.qos_lockstep_writer())
        lp = LockstepPublisher(self, pub, autostamp)
        self._publishers.append(lp)
        return lp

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
                return inp.sub
        raise KeyError(topic)

    @property
    def clock_subscription(self):
        return self._clock_sub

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
        peek = protocol.peek_stamp_ns
        msg_type = inp.spec.msg_type
        validate = inp.spec.validate

        def on_input(msg):
            if validate is not None and validate(msg) is not None:
                self._reject(inp, "invalid")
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
                self._reject(inp, "off_grid")
                return
            if s <= inp.last:
                if s == 0:
                    return                        # handshake copy of step 0
                self._reject(inp, "duplicate" if s == inp.last else "stale")
                return
            if self.mode != "lockstep":
                inp.last = s
                inp.value = msg
                inp.held = s
                return
            if self.check_future and s > self.next_k:
                self._reject(inp, "future")
                return
            inp.last = s
            need = inp.need
            if s == need and not inp.have:
                inp.value = msg
                inp.held = s
                inp.have = True
                if PASSIVE_INPUTS:
                    inp.entry.active = False
                self._missing -= 1
                if self._missing == 0 and self.tick >= self.next_k:
                    self._run()
            elif s > need:
                inp.buf[s] = msg
            else:
                self.superseded += 1                # slower consumer: not needed
        return on_input

    def _reject(self, inp: _Input, kind: str) -> None:
        self.rejected[kind] += 1
        d = self.rejected_by_topic.setdefault(inp.topic, {})
        d[kind] = d.get(kind, 0) + 1

    def _on_tick(self, ns: int) -> None:
        s, rem = divmod(ns, self.dt_ns)
        if rem:
            self.clock_rejected += 1
            return
        if s <= self.tick:
            if s == 0 and self.tick == 0 and self.k == 0:
                for p in self._publishers:          # handshake: repeat step-0 outputs
                    p._republish_step0()
            else:
                self.clock_rejected += 1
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
