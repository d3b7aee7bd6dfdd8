"""The lockstep protocol: step/stamp arithmetic, the stamping rule, QoS, required-topic bookkeeping.

Contract (one place, everything else in this package implements it):

* ``sim_clock`` is the only ``/clock`` publisher.  Step ``k`` is announced as ``/clock = k*dt``
  (``dt`` an integer number of nanoseconds, default 1 ms).  All arithmetic is done on integer
  nanoseconds -- never on float seconds -- so step ``k`` maps to exactly one stamp and back.
* **Step 0 is the handshake.**  ``sim_clock`` publishes ``/clock 0``; every participant answers
  with its *initial* outputs stamped 0 (computed from its initial state only; there are no inputs
  yet).  While any required step-0 output is missing, ``sim_clock`` repeats ``/clock 0`` every
  ``handshake_period``; a participant that has already answered republishes the same step-0
  bytes (so late DDS matching during start-up cannot lose the first sample).  Consumers ignore
  the repeated step-0 copies silently.
* **Step k >= 1.**  A participant computes step ``k`` only when it holds BOTH ``/clock k`` AND
  every input at the step the rule below names; the outputs are stamped ``k*dt``.  Inputs may
  arrive before or after the tick; the result does not depend on arrival order.
* **Multi-rate.**  A topic produced with period ``n`` (in steps) is computed and published only
  at steps ``k`` with ``k % n == 0``; its value *holds* in between.  A consumer computing step
  ``k`` uses the sample of a period-``n`` input stamped ``input_step(k, n) = ((k-1)//n)*n``, the
  latest step ``<= k-1`` at which the producer published (``k-1`` for ``n == 1``).  A participant
  with period ``m`` computes at ``k % m == 0`` only, from inputs stamped ``input_step(k, n)``.
  ``sim_clock`` requires a period-``n`` topic only at steps with ``k % n == 0``.
* ``sim_clock`` publishes ``/clock k+1`` only when every required topic due at ``k`` has arrived
  stamped ``k``.  A required topic missing for longer than the timeout is reported with its name
  and the step (then error or keep waiting, as configured).
* **End of run.**  When the run ends -- the scenario's last step complete, a timeout, an integrity
  violation, a stop -- ``sim_clock`` publishes one ``diagnostic_msgs/DiagnosticStatus`` on
  :data:`END_OF_RUN_TOPIC` (:func:`qos_end_of_run`; level OK and message ``done`` for a completed
  scenario, else ERROR/WARN and the reason; values ``step``, ``steps``, ``time_ns``) and waits
  up to :data:`END_OF_RUN_ACK_S` for every matched reader to acknowledge it before it exits.
  Every built-in participant and the recorder stop on it (exit status 0); an external node may.
  A participant that has seen no tick yet ignores it (the end of some earlier run).
* **Names.**  Topics are named as at the root namespace (``/clock``, required lists, bags); every
  node gives them to rclpy relative (:func:`ros_name`), so a namespace moves the whole lockstep.

Nothing here imports the simulator's physics.
"""
from __future__ import annotations

import math
import time
from typing import Any, Callable, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple

from builtin_interfaces.msg import Time as TimeMsg
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..wire import NS_PER_S, type_name_of
DEFAULT_DT_NS = 1_000_000          # 1 ms
CLOCK_TOPIC = "/clock"
#: sim_clock's end-of-run signal (see the contract above)
END_OF_RUN_TOPIC = "/sim_clock/end_of_run"
#: how long sim_clock waits for the end-of-run signal to be acknowledged by every reader [s]
END_OF_RUN_ACK_S = 2.0
#: s: a gap this long between two checks of a periodic watch (each due every <= 50 ms) means its process
#: did not run meanwhile (stopped by a signal or a debugger, a frozen VM, stuck in a call): that time
#: counts as no one's waiting (sim_clock's timeouts, eps_sim.runner's watch of sim_clock)
AWAY_S = 1.0


def ros_name(topic: str) -> str:
    """The name a node gives rclpy for one of the simulator's topics: relative, so that the
    node's namespace (``-r __ns:=/car1``, ``eps-sim run --namespace``) moves the whole simulator
    (``/clock`` becomes ``/car1/clock``); at the root namespace it resolves to ``topic`` itself.

    The simulator names its topics (the topic table, required lists, bags) at the root, as here.
    """
    return topic.lstrip("/")


def sim_name(namespace: str, resolved: str) -> Optional[str]:
    """The simulator's name of a topic rclpy resolved in ``namespace`` (the inverse of
    :func:`ros_name`), None for a topic outside the namespace."""
    if namespace in ("", "/"):
        return resolved
    return resolved[len(namespace):] if resolved.startswith(namespace + "/") else None


__all__ = [
    "NS_PER_S", "DEFAULT_DT_NS", "CLOCK_TOPIC", "END_OF_RUN_TOPIC", "END_OF_RUN_ACK_S", "OffGridError",
    "ros_name", "sim_name",
    "dt_ns_from_seconds", "step_to_ns", "ns_to_step", "stamp_to_ns", "ns_to_stamp",
    "step_to_stamp", "stamp_to_step", "is_due", "input_step", "StepGrid",
    "check_stamped_type", "qos_lockstep_writer", "qos_lockstep_reader", "qos_coordinator_reader",
    "qos_best_effort_reader", "qos_end_of_run", "qos_clock_writer", "TRANSPORTS",
    "qos_recorder_reader", "qos_free_run", "LOCKSTEP_DEPTH", "RECORDER_DEPTH",
    "RequiredTopics", "REJECT_KINDS", "SampleMemory", "LockstepIntegrityError", "describe_publishers",
    "EXIT_INTEGRITY", "write_json_atomically",
]


class OffGridError(ValueError):
    """A stamp that is not an integer multiple of dt (or of a topic's period)."""


# --------------------------------------------------------------------------------------------
# step <-> stamp arithmetic (exact integer nanoseconds)
# --------------------------------------------------------------------------------------------
def dt_ns_from_seconds(dt_s: float) -> int:
    """Convert a configured dt in seconds to integer nanoseconds; refuses sub-ns dt."""
    ns = round(float(dt_s) * NS_PER_S)
    if ns <= 0 or not math.isclose(ns, float(dt_s) * NS_PER_S, rel_tol=1e-9, abs_tol=1e-3):
        raise ValueError(f"dt={dt_s!r} s is not a positive whole number of nanoseconds")
    return ns


def step_to_ns(k: int, dt_ns: int = DEFAULT_DT_NS) -> int:
    return k * dt_ns


def ns_to_step(ns: int, dt_ns: int = DEFAULT_DT_NS) -> int:
    """Exact inverse of :func:`step_to_ns`; raises :class:`OffGridError` if ns is off the grid."""
    k, rem = divmod(ns, dt_ns)
    if rem:
        raise OffGridError(f"{ns} ns is not a multiple of dt={dt_ns} ns")
    return k


def stamp_to_ns(stamp) -> int:
    """builtin_interfaces/Time (or anything with sec/nanosec) -> integer nanoseconds."""
    return stamp.sec * NS_PER_S + stamp.nanosec


def ns_to_stamp(ns: int, out: Optional[TimeMsg] = None) -> TimeMsg:
    """Integer nanoseconds -> builtin_interfaces/Time; fills ``out`` in place when given."""
    if ns < 0:
        raise ValueError("negative sim time")
    t = TimeMsg() if out is None else out
    t.sec, t.nanosec = divmod(ns, NS_PER_S)
    return t


def step_to_stamp(k: int, dt_ns: int = DEFAULT_DT_NS, out: Optional[TimeMsg] = None) -> TimeMsg:
    return ns_to_stamp(k * dt_ns, out)


def stamp_to_step(stamp, dt_ns: int = DEFAULT_DT_NS) -> int:
    return ns_to_step(stamp.sec * NS_PER_S + stamp.nanosec, dt_ns)


def is_due(k: int, period: int) -> bool:
    """Does a participant/topic with ``period`` (steps) compute/publish at step ``k``?"""
    return k % period == 0


def input_step(k: int, period: int = 1) -> int:
    """The stamp (as a step) of the input sample a consumer uses when computing step ``k >= 1``.

    For a producer of period ``n`` this is the latest step ``<= k-1`` that is a multiple of ``n``.
    """
    if k < 1:
        raise ValueError("inputs exist only for k >= 1 (step 0 has none)")
    return ((k - 1) // period) * period


class StepGrid:
    """``dt`` bound once: the same arithmetic as the free functions, without repeating ``dt``."""

    __slots__ = ("dt_ns",)

    def __init__(self, dt_ns: int = DEFAULT_DT_NS):
        if not isinstance(dt_ns, int) or dt_ns <= 0:
            raise ValueError("dt_ns must be a positive int")
        self.dt_ns = dt_ns

    def ns(self, k: int) -> int:
        return k * self.dt_ns

    def step(self, ns: int) -> int:
        return ns_to_step(ns, self.dt_ns)

    def stamp(self, k: int, out: Optional[TimeMsg] = None) -> TimeMsg:
        return ns_to_stamp(k * self.dt_ns, out)

    def step_of(self, stamp) -> int:
        return ns_to_step(stamp.sec * NS_PER_S + stamp.nanosec, self.dt_ns)

    def seconds(self, k: int) -> float:
        """For display only (float)."""
        return k * self.dt_ns / NS_PER_S

    def __repr__(self) -> str:
        return f"StepGrid(dt_ns={self.dt_ns})"


def check_stamped_type(msg_type) -> None:
    """Lockstep topics must carry ``std_msgs/Header header`` as their FIRST field (the stamp is
    read there, also from raw bytes)."""
    fields = msg_type.get_fields_and_field_types()
    first = next(iter(fields.items()), (None, None))
    if first != ("header", "std_msgs/Header"):
        raise TypeError(
            f"{type_name_of(msg_type)} cannot carry a lockstep stamp: its first field must be "
            f"'std_msgs/Header header' (got {first[0]!r}: {first[1]!r})")


# --------------------------------------------------------------------------------------------
# QoS: the one place the simulator's profiles are defined
# --------------------------------------------------------------------------------------------
#: keep-last depth of lockstep topics.  In lockstep at most ~2 samples per topic are in flight;
#: the depth is the slack a non-required, lagging reader (e.g. the recorder) gets before the
#: writer's KEEP_LAST history overwrites samples it has not acknowledged yet.
LOCKSTEP_DEPTH = 1000
RECORDER_DEPTH = 1000
#: how lockstep samples travel (scenario ``lockstep.transport``): best-effort readers with the
#: repeated-tick repair (see eps_sim.lockstep.participant), or reliable readers
TRANSPORTS = ("best_effort", "reliable")


def qos_best_effort_reader(depth: int = LOCKSTEP_DEPTH) -> QoSProfile:
    """BEST_EFFORT, VOLATILE, KEEP_LAST: matches every writer (reliable or not, any durability)
    and costs no DDS acknowledgements (no heartbeat/ACKNACK traffic, no writer-side repair timers
    per sample); losses are the lockstep protocol's to repair (repeated ticks)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)


def qos_lockstep_writer(depth: int = LOCKSTEP_DEPTH) -> QoSProfile:
    """Publishers of every lockstep topic (/clock: :func:`qos_clock_writer`): RELIABLE, TRANSIENT_LOCAL, KEEP_LAST.

    Reliable = lossless.  Transient-local writers match every reader (volatile or not) and hand
    the history to transient-local readers that match late (start-up races)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def qos_clock_writer() -> QoSProfile:
    """The /clock publisher: RELIABLE, TRANSIENT_LOCAL, KEEP_LAST 1.  Every reader matches it, and
    one that matches late (a monitor, RViz, a node started mid-run) gets the current time only,
    never a burst of older ticks that would run its time backwards.  The lockstep needs no deeper
    history: sim_clock publishes tick k+1 only once every participant has answered tick k, and a
    participant that misses ticks it does not compute at (multi-rate) takes the next one."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def qos_lockstep_reader(depth: int = LOCKSTEP_DEPTH, transport: str = "reliable") -> QoSProfile:
    """Participants' /clock and input subscriptions: RELIABLE, TRANSIENT_LOCAL, KEEP_LAST
    (needs a reliable + transient-local writer: every writer made with :func:`qos_lockstep_writer`
    is), or :func:`qos_best_effort_reader` for ``transport="best_effort"``."""
    if transport == "best_effort":
        return qos_best_effort_reader(depth)
    return qos_lockstep_writer(depth)


def qos_end_of_run() -> QoSProfile:
    """The end-of-run signal's writer and readers: RELIABLE, TRANSIENT_LOCAL, depth 1 (a reader that
    matches while sim_clock waits for the acknowledgements still gets it)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def qos_coordinator_reader(depth: int = LOCKSTEP_DEPTH, transport: str = "reliable") -> QoSProfile:
    """sim_clock's subscriptions to required topics: RELIABLE but VOLATILE, so that an external
    node with a plain reliable (volatile) publisher also matches; start-up races are covered by
    the step-0 handshake's repetition instead of by durability.  ``transport="best_effort"``:
    :func:`qos_best_effort_reader`."""
    if transport == "best_effort":
        return qos_best_effort_reader(depth)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def qos_recorder_reader(depth: int = RECORDER_DEPTH) -> QoSProfile:
    """A recorder of lockstep topics: reliable, TRANSIENT_LOCAL, deep queue.

    Transient-local on purpose: a reader sees its publisher matched (``get_publisher_count``)
    before the *writer* has matched the reader; a volatile reader loses what the writer wrote
    in between (measured: 3 of 10005 samples in one start-up).  Against the transient-local
    lockstep writers the late match replays the history instead.  (A plain volatile publisher
    of an external node needs :func:`qos_coordinator_reader` to match at all.)"""
    return qos_lockstep_reader(depth)


def qos_free_run(depth: int = 10) -> QoSProfile:
    """Free-run (latest-value) mode uses the same reliable profiles; a shallow depth is enough
    for readers that only want the newest sample."""
    return qos_lockstep_writer(depth)


# --------------------------------------------------------------------------------------------
# integrity: what a reader remembers of the samples it took, and how a violation is reported
# --------------------------------------------------------------------------------------------
REJECT_KINDS = ("duplicate", "stale", "future", "off_grid", "invalid")
#: exit status of a node (and of ``eps-sim run``) that stopped on a lockstep integrity violation
EXIT_INTEGRITY = 4
#: steps a reader remembers the bytes of every sample it took, per topic (a power of two).  A copy
#: of a remembered step is either identical (a re-send answering a repeated tick: dropped silently)
#: or a foreign/broken sample (rejected).  A participant that was paused answers every repeated
#: tick it slept through on resuming; its copies arrive at most a few hundred steps late, far less
#: than this.
MEMORY_STEPS = 1024


_NOTHING = object()


class SampleMemory:
    """The bytes of the samples taken on one topic over the last :data:`MEMORY_STEPS` steps.

    ``seen(s, data)`` answers: ``None`` (step ``s`` never taken), ``True`` (taken, and ``data``
    is identical -- a re-sent copy), ``False`` (taken, but ``data`` differs -- two publishers, or
    one that changed its mind).  O(1), no allocation: a ring indexed by ``s % MEMORY_STEPS``."""

    __slots__ = ("steps", "data")

    def __init__(self) -> None:
        self.steps: List[int] = [-1] * MEMORY_STEPS
        self.data: List[object] = [None] * MEMORY_STEPS

    def seen(self, s: int, data) -> Optional[bool]:
        j = s & (MEMORY_STEPS - 1)
        if self.steps[j] != s:
            return None
        return data == self.data[j]

    def take(self, s: int, data) -> None:
        j = s & (MEMORY_STEPS - 1)
        self.steps[j] = s
        self.data[j] = data


def describe_publishers(node, topic: str, settle_s: float = 2.0) -> str:
    """Every publisher of ``topic`` on the graph, by node name and endpoint gid (for reports).

    A new publisher's endpoint is known (DDS discovery) before its node name is (the ROS graph
    learns names through ``ros_discovery_info``, a little later): on this failure path, wait up to
    ``settle_s`` for the names, polling the graph the RMW keeps up to date on its own threads."""
    deadline = time.monotonic() + settle_s
    while True:
        try:
            infos = node.get_publishers_info_by_topic(ros_name(topic))
        except Exception:  # noqa: BLE001 - the context may be going down
            return "publishers unknown"
        unknown = any(info.node_name.startswith("_NODE_NAME_UNKNOWN") for info in infos)
        if not unknown or time.monotonic() > deadline:
            break
        time.sleep(0.05)
    if not infos:
        return "no publisher on the graph now"
    names = []
    for info in infos:
        gid = "".join(f"{b:02x}" for b in bytes(info.endpoint_gid)[:16])
        if info.node_name.startswith("_NODE_NAME_UNKNOWN"):
            names.append(f"a node whose name is not known yet (gid {gid})")
        else:
            names.append(f"{info.node_namespace.rstrip('/')}/{info.node_name} (gid {gid})")
    return f"{len(infos)} publisher(s): " + ", ".join(names)


def write_json_atomically(path: str, data) -> None:
    """Write ``data`` as JSON to ``path`` through a temporary file and a rename: a reader (or a
    SIGKILL during the write) sees the old file or the whole new one, never half of it."""
    import json
    import os
    tmp = f"{path}.tmp{os.getpid()}"
    try:
        with open(tmp, "w", encoding="utf-8") as f:
            json.dump(data, f, indent=2)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


class LockstepIntegrityError(RuntimeError):
    """A sample that would make the run differ from the deterministic one: a second publisher's
    sample on a lockstep topic or on ``/clock``, a stamp no participant can have published (off
    the grid, ahead of the lockstep), a content the consumers reject, or a lost sample the
    protocol cannot repair.  Carries the topic, the step and a one-line reason."""

    def __init__(self, who: str, topic: str, step: int, kind: str, detail: str, publishers: str = ""):
        self.who, self.topic, self.step, self.kind, self.detail = who, topic, step, kind, detail
        self.publishers = publishers
        text = f"lockstep integrity: {who}: {kind} sample on {topic} at step {step}: {detail}"
        super().__init__(text + (f"; {publishers}" if publishers else ""))


# --------------------------------------------------------------------------------------------
# required-topic bookkeeping (the coordinator's barrier)
# --------------------------------------------------------------------------------------------


class RequiredTopics:
    """Which required topics are still missing at the current step.

    Topics are indexed 0..n-1 in the configured order.  :meth:`begin` arms step ``k``;
    :meth:`arrived` books one sample and returns True when the step is complete.  No allocation
    per step: the due-lists of multi-rate configurations are precomputed per residue class.

    Arrival classification for topic ``i`` at current step ``k``, sample step ``s``:
      * ``s == k`` and due and not yet booked -> counts;
      * ``s`` equal to the topic's last booked step -> duplicate;
      * ``s < k`` otherwise -> stale;   ``s > k`` or ``s == k`` while not due -> future.
    Extra copies of step 0 (the handshake repeats it) are not counted, nor is a copy identical,
    byte for byte, to the sample booked at its step (a re-send answering a repeated tick, however
    late it arrives: see :class:`SampleMemory`); a *different* sample at a booked step is a
    duplicate, and so is a step-0 copy that differs from the first one that came before step 0 was
    armed (two publishers answering the handshake: whichever came first after arming would
    otherwise be booked).

    A topic with a *lag* L (``lags``, period 1) is a cumulative acknowledgement, like the
    recorder's ``/recorder/ack`` ("I hold every step up to s"): step k needs a sample stamped
    at least ``max(0, k - L)`` -- exactly 0 at the handshake -- so its publisher may run up to
    L steps behind the barrier without holding it up; a newer sample (s <= k) counts, an older
    or repeated one is a duplicate/stale rejection. At the ``final`` step (if set: the run's last)
    a lagged topic needs a sample stamped ``final`` itself: the last step is complete only once
    its publisher holds every step (the recorder has taken the whole run).
    """

    __slots__ = ("topics", "periods", "lags", "index", "last", "k", "pending", "_due_lists", "_lcm",
                 "_distinct", "_by_mask", "final",
                 "_due_now", "rejected", "accepted", "resent", "memory", "early", "on_reject")

    def __init__(self, topics: Sequence[str], periods: Optional[Mapping[str, int]] = None,
                 lags: Optional[Mapping[str, int]] = None):
        topics = tuple(topics)
        if len(set(topics)) != len(topics):
            raise ValueError(f"duplicate required topics in {topics}")
        periods = dict(periods or {})
        unknown = set(periods) - set(topics)
        if unknown:
            raise ValueError(f"periods given for topics that are not required: {sorted(unknown)}")
        self.topics: Tuple[str, ...] = topics
        self.periods: Tuple[int, ...] = tuple(int(periods.get(t, 1)) for t in topics)
        if any(p < 1 for p in self.periods):
            raise ValueError("periods must be >= 1")
        lags = dict(lags or {})
        unknown = set(lags) - set(topics)
        if unknown:
            raise ValueError(f"lags given for topics that are not required: {sorted(unknown)}")
        self.lags: Tuple[int, ...] = tuple(int(lags.get(t, 0)) for t in topics)
        for t, lag, period in zip(topics, self.lags, self.periods):
            if lag < 0:
                raise ValueError(f"{t}: lag must be >= 0, not {lag}")
            if lag and period != 1:
                raise ValueError(f"{t}: a lagged (cumulative) topic must have period 1, not {period}")
        self.index: Dict[str, int] = {t: i for i, t in enumerate(topics)}
        self.last: List[int] = [-1] * len(topics)      # last booked step per topic
        self.accepted: List[int] = [0] * len(topics)
        self.rejected: Dict[str, List[int]] = {kind: [0] * len(topics) for kind in REJECT_KINDS}
        #: identical re-sent copies (answers to repeated ticks), not rejections
        self.resent: List[int] = [0] * len(topics)
        self.memory: List[SampleMemory] = [SampleMemory() for _ in topics]
        #: the first step-0 copy of each topic that came before step 0 was armed (_NOTHING: none): a
        #: different one, before or at the booking, is a duplicate (a second publisher at the handshake)
        self.early: List[object] = [_NOTHING] * len(topics)
        #: called as ``on_reject(i, s, kind)`` after a rejection is counted (e.g. to fail the run)
        self.on_reject: Optional[Callable[[int, int, str], None]] = None
        lcm = 1
        for p in self.periods:
            lcm = lcm * p // math.gcd(lcm, p)
        self._lcm = lcm
        # due lists without per-step allocation: a table per residue of the lcm, or (lcm too
        # large) one cached tuple per combination of "period p is due" bits
        self._distinct = tuple(sorted(set(self.periods)))
        self._by_mask: Dict[int, Tuple[int, ...]] = {}
        if lcm <= 4096:
            self._due_lists: Optional[Tuple[Tuple[int, ...], ...]] = tuple(
                tuple(i for i, p in enumerate(self.periods) if r % p == 0) for r in range(lcm))
        else:
            self._due_lists = None
        self._due_now: Tuple[int, ...] = ()
        self.k = -1
        self.pending = 0
        #: the run's last step, where a lagged topic needs the step itself (None: no such step)
        self.final: Optional[int] = None

    def __len__(self) -> int:
        return len(self.topics)

    def due_at(self, k: int) -> Tuple[int, ...]:
        if self._due_lists is not None:
            return self._due_lists[k % self._lcm]
        mask = 0
        for j, p in enumerate(self._distinct):
            if k % p == 0:
                mask |= 1 << j
        due = self._by_mask.get(mask)
        if due is None:
            due = tuple(i for i, p in enumerate(self.periods) if k % p == 0)
            self._by_mask[mask] = due
        return due

    def begin(self, k: int) -> int:
        """Arm step k; returns the number of topics still missing (0 -> nothing due)."""
        self.k = k
        due = self.due_at(k)
        self._due_now = due
        last = self.last
        lags = self.lags
        final = k == self.final
        pending = 0
        for i in due:                     # topic i needs a sample stamped >= max(0, k - lag)
            if last[i] < (k if final else k - lags[i] if k > lags[i] else 0):
                pending += 1
        self.pending = pending
        return pending

    def need(self, i: int) -> int:
        """The step topic i's newest sample must have reached for the current step:
        ``max(0, k - lag)`` (lag 0 or the final step: k)."""
        k = self.k
        return k if k == self.final else max(0, k - self.lags[i])

    def needs(self, i: int) -> bool:
        """Whether topic i still holds up the current step: due, and its newest sample older than
        :meth:`need`."""
        return self.k % self.periods[i] == 0 and self.last[i] < self.need(i)

    def arrived(self, i: int, s: int, data=None) -> bool:
        """Book a sample (``data``: its bytes) of topic i stamped at step s.  True iff it completed
        the current step."""
        k = self.k
        if self.lags[i]:
            return self._arrived_lagged(i, s, data)
        if s == k and self.last[i] != k and k % self.periods[i] == 0:
            if s == 0 and self.early[i] is not _NOTHING and self.early[i] != data:
                self._count_rejection(i, 0, "duplicate")    # not the step-0 sample seen before
                return False
            self.last[i] = k
            self.memory[i].take(s, data)
            self.accepted[i] += 1
            self.pending -= 1
            return self.pending == 0
        self._reject(i, s, data)
        return False

    def _arrived_lagged(self, i: int, s: int, data) -> bool:
        k = self.k
        last = self.last[i]
        if last < s <= k:
            need = self.need(i)
            self.last[i] = s
            self.memory[i].take(s, data)
            self.accepted[i] += 1
            if last < need <= s:
                self.pending -= 1
                return self.pending == 0
            return False
        self._reject(i, s, data)
        return False

    def held_by_exact_topic(self) -> bool:
        """A topic without a lag holds the current step up (a lagging cumulative ack alone does not)."""
        lags = self.lags
        return any(not lags[i] and self.needs(i) for i in self._due_now)

    def _reject(self, i: int, s: int, data) -> None:
        seen = self.memory[i].seen(s, data)
        if seen:
            self.resent[i] += 1   # an identical copy: a re-send, or a handshake repeat of step 0
            return
        if s == 0 and seen is None:   # a step-0 copy the handshake repeated before step 0 was booked
            if self.early[i] is _NOTHING:
                self.early[i] = data
            elif self.early[i] != data:
                self._count_rejection(i, 0, "duplicate")
            return
        self._count_rejection(i, s, self.kind_of(i, s, seen))

    def _count_rejection(self, i: int, s: int, kind: str) -> None:
        self.rejected[kind][i] += 1
        if self.on_reject is not None:
            self.on_reject(i, s, kind)

    def kind_of(self, i: int, s: int, seen: Optional[bool]) -> str:
        """How a sample at step s that is not booked is rejected (``seen``: see SampleMemory)."""
        if seen is False or s == self.last[i]:
            return "duplicate"
        if s < self.k:
            return "stale"
        return "future"           # ahead of the barrier, or at k while the topic is not due

    def off_grid(self, i: int, ns: int = -1) -> None:
        self.rejected["off_grid"][i] += 1
        if self.on_reject is not None:
            self.on_reject(i, ns, "off_grid")

    @property
    def complete(self) -> bool:
        return self.pending == 0

    def missing(self) -> List[str]:
        """Names of the topics due at the current step that have not arrived."""
        return [self.topics[i] for i in self._due_now if self.needs(i)]

    def rejected_counts(self) -> Dict[str, Dict[str, int]]:
        """{kind: {topic: count}} with zero entries left out."""
        out: Dict[str, Dict[str, int]] = {}
        for kind, counts in self.rejected.items():
            d = {self.topics[i]: c for i, c in enumerate(counts) if c}
            if d:
                out[kind] = d
        return out

    def total_rejected(self) -> int:
        return sum(sum(v) for v in self.rejected.values())


def parse_required(spec: Iterable) -> Tuple[List[str], Dict[str, int], Dict[str, str]]:
    """Parse a configured list of required topics.

    Items are ``"/topic"``, ``"/topic:period"`` or ``"/topic:period:pkg/msg/Type"`` strings, or
    ``(topic, period[, type_name])`` tuples; a string may end in ``":lag=L"`` (a cumulative
    acknowledgement allowed to run L steps behind, see :class:`RequiredTopics`), e.g.
    ``"/recorder/ack:lag=200"``.  Returns (topics, periods, type_names, lags)."""
    topics: List[str] = []
    periods: Dict[str, int] = {}
    types: Dict[str, str] = {}
    lags: Dict[str, int] = {}
    for item in spec:
        lag = None
        if isinstance(item, str):
            parts = item.split(":")
            if len(parts) > 1 and parts[-1].startswith("lag="):
                text = parts.pop()[4:]
                try:
                    lag = int(text)
                except ValueError:
                    raise ValueError(f"required topic {item!r}: lag must be an integer number of steps, "
                                     f"not {text!r}") from None
        else:
            parts = list(item)
        topic = str(parts[0])
        if not topic.startswith("/"):
            topic = "/" + topic
        topics.append(topic)
        if len(parts) > 1 and parts[1] not in ("", None):
            periods[topic] = int(parts[1])
        if len(parts) > 2 and parts[2]:
            t = parts[2]
            types[topic] = t if isinstance(t, str) else type_name_of(t)
        if lag is not None:
            lags[topic] = lag
    return topics, periods, types, lags


__all__.append("parse_required")


# --------------------------------------------------------------------------------------------
# the end-of-run signal
# --------------------------------------------------------------------------------------------
def end_of_run_message(level: bytes, message: str, step: int, steps: Optional[int], dt_ns: int):
    """The DiagnosticStatus sim_clock publishes on :data:`END_OF_RUN_TOPIC` (``level``:
    ``DiagnosticStatus.OK``, ``WARN`` or ``ERROR``; ``step`` the last completed step, ``steps`` the
    scenario's last)."""
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
    values = {"step": step, "steps": "" if steps is None else steps, "time_ns": max(step, 0) * dt_ns}
    return DiagnosticStatus(level=level, name="sim_clock: end of run", message=message,
                            values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])


def read_end_of_run(msg) -> Dict[str, Any]:
    """An end-of-run message as ``{"level", "message", "step", "steps", "time_ns"}`` (level: bytes)."""
    values = {kv.key: kv.value for kv in msg.values}
    return {"level": bytes(msg.level), "message": msg.message, "step": int(values.get("step", -1)),
            "steps": int(values["steps"]) if values.get("steps") else None,
            "time_ns": int(values.get("time_ns", 0))}


__all__ += ["end_of_run_message", "read_end_of_run"]
