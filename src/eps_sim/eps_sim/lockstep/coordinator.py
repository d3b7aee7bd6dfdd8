"""The sim_clock core: the only /clock publisher and the lockstep barrier.

Lockstep (default, deterministic):

1. *discovery* -- wait until every required topic has a matched publisher (its message type is
   read from the ROS graph when not configured), at most ``discovery_timeout_s``;
2. *handshake* -- publish ``/clock 0`` and repeat it every ``handshake_period_s`` until every
   required topic has arrived stamped 0 (participants answer with their initial outputs);
3. *run* -- when every required topic due at step k has arrived stamped k, publish
   ``/clock k+1`` (immediately, from the subscription callback that completed the step).

Wake-ups: per step sim_clock waits on ONE required topic -- the one that completed the previous
step, usually the slowest again -- and takes the others (passive subscriptions) on that wake;
an early arrival of another topic re-activates all missing ones.  ~1.5-2 wake-ups per step
instead of one per participant; the barrier itself is unchanged.

Repair (``transport="best_effort"``): the required topics are read best-effort, and the
participants' inputs too (see :mod:`.participant`); a step still incomplete ``repair_after_s``
after its tick gets the tick again (every ``repair_after_s`` while it stays incomplete), which
makes every participant re-send its last two steps' outputs -- a lost tick, input or output
arrives again.  Cumulative (``:lag=``) topics stay reliable.  Counted in ``stats()["repairs"]``.

A required topic missing for ``timeout_s`` (``handshake_timeout_s`` at step 0) is reported (:class:`LockstepTimeout`, message names
the topics, the step, and whether any publisher is matched at all): ``on_timeout="error"``
raises it out of ``loop.spin()``, ``"warn"`` logs it and keeps waiting (reported again every
``timeout_s``), or pass a callable ``f(report)``.

Pause / resume / step-N: :meth:`pause`, :meth:`resume`, :meth:`step` (also as std_srvs/Trigger
services ``~/pause``, ``~/resume``, ``~/step`` -- the last advances ``step_n`` steps, an integer
parameter of the node, default 1 -- and std_srvs/SetBool ``~/set_paused``).  Pausing takes
effect at the next step boundary: the barrier of the current step completes, the next tick is
not published until resumed.

Free-run (``mode="free_run"``, NOT deterministic): ticks are published on a wall-clock schedule,
``dt / rate`` apart, without waiting for anybody; participants compute with the newest values
they have.  For interactive use only.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Union

from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message

from .. import wire
from . import protocol
from .loop import LeanLoop, LocalWriter

__all__ = ["Coordinator", "LockstepTimeout", "TimeoutReport", "DiscoveryTimeout"]

def _away_ns(last_ns: int, now_ns: int, period_ns: int) -> int:
    """How late (ns) a periodic check due every ``period_ns`` comes when it is over protocol.AWAY_S late
    (the process did not run meanwhile), else 0."""
    late_ns = now_ns - last_ns - period_ns
    return late_ns if late_ns > protocol.AWAY_S * 1e9 else 0
#: wake on the predicted last topic only (see _arm_acks); EPS_SIM_LOCKSTEP_PASSIVE=0: off
PREDICT_LAST = os.environ.get("EPS_SIM_LOCKSTEP_PASSIVE", "1") not in ("0", "false", "no")


@dataclass
class TimeoutReport:
    step: int
    stamp_ns: int
    missing: List[str]
    waited_s: float
    matched_publishers: Dict[str, int] = field(default_factory=dict)
    #: the step each missing cumulative (``:lag=L``) topic needs a stamp of at least (step - lag)
    needs: Dict[str, int] = field(default_factory=dict)

    def __str__(self) -> str:
        parts = []
        for t in self.missing:
            n = self.matched_publishers.get(t, -1)
            need = f", cumulative: needs stamp >= step {self.needs[t]}" if t in self.needs else ""
            parts.append(f"{t} ({'no matched publisher' if n == 0 else f'{n} publisher(s)'}{need})")
        return (f"lockstep stalled at step {self.step} (t={self.stamp_ns / 1e9:.6f} s): "
                f"no sample stamped {self.step} after {self.waited_s:.3f} s from "
                + ", ".join(parts))


class LockstepTimeout(RuntimeError):
    def __init__(self, report: TimeoutReport):
        super().__init__(str(report))
        self.report = report
        self.step = report.step
        self.topics = list(report.missing)


class DiscoveryTimeout(RuntimeError):
    pass


class Coordinator:
    """sim_clock's core.  ``required`` items: ``"/topic"``, ``"/topic:period"``,
    ``"/topic:period:pkg/msg/Type"`` or tuples ``(topic, period[, type])``.

    :param timeout_s: wall seconds a step k >= 1 may wait for its required topics.
    :param handshake_timeout_s: the same for the step-0 handshake (default ``timeout_s``; never
        less): nodes that have just started may still be discovering each other (Fast DDS
        re-announces a participant every few seconds if its first announcements were missed).
    :param types: optional ``{topic: message class or 'pkg/msg/Type'}``; topics without a type
        get it from the graph during discovery.
    :param max_steps: stop (``loop.stop()``) once step ``max_steps`` is complete; that last step
        also waits for every lagged (cumulative) topic to reach it (the recorder holds the whole run).
    :param start_paused: hold after the handshake (step 0) until resumed/stepped.
    :param on_step: optional ``f(k)`` called when step k completes (not on the fast path when
        None).
    :param transport: ``"reliable"`` (default) or ``"best_effort"`` (with the repair above; the
        participants must use the same transport).
    :param repair_after_s: best-effort transport: how long a step may stay incomplete before its
        tick is repeated.
    :param clock_topic: for test isolation only (the contract is ``/clock``).
    :param strict: a rejected sample on a required topic (a different sample at a booked step,
        a stale, future or off-grid stamp) raises :class:`~.protocol.LockstepIntegrityError` out
        of ``loop.spin()``, naming the topic, the step and the topic's publishers; otherwise it
        is only counted.  sim_clock runs strict: such a sample means a second publisher or a
        broken one, and the run would not be the deterministic one.
    """

    def __init__(self, node: Node, loop: LeanLoop, required: Sequence[Any], *,
                 dt_ns: int = protocol.DEFAULT_DT_NS,
                 types: Optional[Mapping[str, Any]] = None,
                 timeout_s: float = 5.0,
                 handshake_timeout_s: Optional[float] = None,
                 on_timeout: Union[str, Callable[[TimeoutReport], Any]] = "error",
                 max_steps: Optional[int] = None,
                 start_paused: bool = False,
                 mode: str = "lockstep",
                 rate: float = 1.0,
                 handshake_period_s: float = 0.05,
                 discovery_timeout_s: float = 30.0,
                 discovery_period_s: float = 0.02,
                 services: bool = True,
                 on_step: Optional[Callable[[int], Any]] = None,
                 transport: str = "reliable",
                 repair_after_s: float = 0.1,
                 clock_topic: str = protocol.CLOCK_TOPIC,
                 strict: bool = False):
        if mode not in ("lockstep", "free_run"):
            raise ValueError(f"mode must be 'lockstep' or 'free_run', not {mode!r}")
        if not (isinstance(on_timeout, str) and on_timeout in ("error", "warn")) \
                and not callable(on_timeout):
            raise ValueError("on_timeout must be 'error', 'warn' or a callable")
        if rate <= 0:
            raise ValueError("rate must be > 0")
        if transport not in protocol.TRANSPORTS:
            raise ValueError(f"transport must be one of {protocol.TRANSPORTS}, not {transport!r}")
        if repair_after_s <= 0:
            raise ValueError("repair_after_s must be > 0")
        self.node = node
        self.loop = loop
        self.dt_ns = dt_ns
        self.grid = protocol.StepGrid(dt_ns)
        self.mode = mode
        self.rate = float(rate)
        self.timeout_s = float(timeout_s)
        self.handshake_timeout_s = self.timeout_s if handshake_timeout_s is None else max(
            self.timeout_s, float(handshake_timeout_s))
        self.on_timeout = on_timeout
        self.max_steps = max_steps
        self.handshake_period_s = handshake_period_s
        self.discovery_timeout_s = discovery_timeout_s
        self.on_step = on_step
        self.transport = transport
        self.repair = transport == "best_effort" and mode == "lockstep"
        self._repair_ns = int(repair_after_s * 1e9)
        self._repeats = 0            # repetitions of the current tick
        self.repairs = 0
        topics, periods, type_names, lags = protocol.parse_required(required)
        for t, v in (types or {}).items():
            type_names[t if t.startswith("/") else "/" + t] = v
        self.required = protocol.RequiredTopics(topics, periods, lags)
        if mode == "lockstep":
            self.required.final = max_steps    # the last step waits for every lagging ack to reach it
        if strict:
            self.required.on_reject = self._integrity_violation
        self._types: Dict[str, Any] = {}
        for t, v in type_names.items():
            if t not in self.required.index:
                raise ValueError(f"type given for {t}, which is not required")
            self._types[t] = wire.message_class(v) if isinstance(v, str) else v
        self._subs: Dict[str, Any] = {}      # topic -> the loop's entry (.sub: the subscription)
        self._entries: List[Any] = [None] * len(self.required)
        self._last_i = -1            # the topic that completed the previous step
        self._acks_all_active = True
        self._pub = node.create_publisher(_clock_type(), protocol.ros_name(clock_topic),
                                          protocol.qos_clock_writer())
        self._pub_raw = loop.add_local_source(LocalWriter(self._pub))  # ticks to readers in this process too
        self._set_sim_time = LeanLoop.sim_time_setter(node)
        self.state = "discovery"
        self.k = -1                  # newest tick published
        self.completed = -1          # newest step whose barrier completed
        self.paused = bool(start_paused)
        self._budget: Optional[int] = None     # steps left of a step(n) request
        self._waiting_release = False          # barrier done, next tick held (pause/budget)
        self._t_tick = 0
        self._t_first = None
        self._t_first_unix = None   # wall-clock time (comparable across processes) the stepping began
        self._t_last = None
        self.timeouts = 0
        self.ticks_published = 0
        self._discovery_t0 = self._t_discover = time.monotonic_ns()
        self._discovery_period_ns = int(discovery_period_s * 1e9)
        self._undiscovered: List[str] = list(topics)   # required topics without a matched publisher yet
        self._hook = loop.add_periodic(discovery_period_s, self._discover, first_delay_s=0.0)
        self._watchdog = None
        self._free_hook = None
        if services:
            self._make_services()
        for t in topics:
            if t in self._types:
                self._subscribe(t)

    # ------------------------------------------------------------------ setup
    def _subscribe(self, topic: str) -> None:
        msg_type = self._types[topic]
        protocol.check_stamped_type(msg_type)
        i = self.required.index[topic]
        # free-run waits for nobody: the subscription only serves discovery (matched count)
        cb = self._make_ack(i, msg_type) if self.mode == "lockstep" else _ignore
        # cumulative acks stay reliable: their publisher (the recorder) does not take part in repair
        transport = "best_effort" if self.repair and not self.required.lags[i] else "reliable"
        self._entries[i] = self._subs[topic] = self.loop.entry(self.loop.add_subscription(
            self.node, msg_type, topic, cb, protocol.qos_coordinator_reader(transport=transport), raw=True))

    def _make_ack(self, i: int, msg_type):
        required = self.required
        arrived = required.arrived
        dt_ns = self.dt_ns
        peek = wire.peek_stamp_ns
        advance = self._advance

        def on_ack(raw):
            ns = peek(raw)
            if ns is None:
                st = deserialize_message(raw, msg_type).header.stamp
                ns = st.sec * protocol.NS_PER_S + st.nanosec
            s, rem = divmod(ns, dt_ns)
            if rem:
                required.off_grid(i, ns)
                return
            if arrived(i, s, raw):
                self._last_i = i
                advance()
            elif not self._acks_all_active:
                self._activate_missing_acks()
        return on_ack

    def _arm_acks(self) -> None:
        """Wake on ONE required topic only -- the one that completed the previous step (usually
        the slowest again); the others are drained on that wake.  Any other arrival before it
        makes every missing topic wake the loop again.  Saves a wake-up (~40-50 us CPU here)
        per participant and step; arrival order never changes results, only who wakes us."""
        p = self._last_i
        entries = self._entries
        required = self.required
        if not PREDICT_LAST or p < 0 or entries[p] is None or required.lags[p] or required.last[p] == self.k \
                or p not in required._due_now:
            self._activate_missing_acks()
            return
        for e in entries:
            if e is not None:
                e.active = False
        entries[p].active = True
        self._acks_all_active = False

    def _activate_missing_acks(self) -> None:
        entries = self._entries
        required = self.required
        for j in required._due_now:
            e = entries[j]
            if e is not None:
                # a lagged (cumulative) topic wakes us only while it holds the step up
                e.active = not required.lags[j] or required.needs(j)
        self._acks_all_active = True

    def _discover(self) -> None:
        """Periodic during discovery: types from the graph, matched publishers, then start."""
        if self.state != "discovery":
            return
        missing = []
        for t in self.required.topics:
            if t not in self._subs:
                infos = self.node.get_publishers_info_by_topic(protocol.ros_name(t))
                if infos:
                    self._types[t] = wire.message_class(infos[0].topic_type)
                    self._subscribe(t)
                missing.append(t)
            elif self._subs[t].sub.get_publisher_count() < 1:
                missing.append(t)
        self._undiscovered = missing
        now = time.monotonic_ns()
        self._discovery_t0 += _away_ns(self._t_discover, now, self._discovery_period_ns)   # (not counted: see protocol.AWAY_S)
        self._t_discover = now
        if missing:
            if now - self._discovery_t0 > self.discovery_timeout_s * 1e9:
                raise DiscoveryTimeout(
                    f"required topics without a matched publisher after "
                    f"{self.discovery_timeout_s:.1f} s: {', '.join(missing)}")
            return
        self._hook.cancel()
        self._start()

    def _start(self) -> None:
        if self.mode == "free_run":
            self.state = "running"
            self._publish_tick(0)
            self._t_free0 = time.monotonic_ns()
            self._free_hook = self.loop.add_periodic(
                self.dt_ns / self.rate / 1e9, self._free_tick)
            return
        self.state = "handshake"
        period = min(self.timeout_s / 20.0, 0.05)
        if self.repair:
            period = min(period, self._repair_ns / 2e9)
        self._watchdog = self.loop.add_periodic(period, self._check_timeout)
        self._watch_period_ns = int(period * 1e9)
        self._t_watch = time.monotonic_ns()
        self._hook = self.loop.add_periodic(self.handshake_period_s, self._repeat_tick0)
        self.required.begin(0)
        self._publish_tick(0)
        if self.required.complete:
            self._advance()

    def _repeat_tick0(self) -> None:
        if self.state == "handshake" and not self.required.complete:
            self._pub_raw(wire.clock_cdr(0))
        else:
            self._hook.cancel()

    # ------------------------------------------------------------------ the fast path
    def _publish_tick(self, k: int) -> None:
        ns = k * self.dt_ns
        self.k = k
        self._set_sim_time(ns)
        self._t_tick = time.monotonic_ns()
        self._repeats = 0
        self._pub_raw(wire.clock_cdr(ns))
        self.ticks_published += 1

    def _advance(self) -> None:
        """Called when the barrier of step self.k is complete: publish the next tick(s)."""
        required = self.required
        while True:
            k = self.k
            self.completed = k
            handshake_done = k == 0 and self.state == "handshake"
            if handshake_done:
                self.state = "running"
                self._t_first = time.perf_counter()
                self._t_first_unix = time.time()
            if self.on_step is not None:
                self.on_step(k)
            if self.max_steps is not None and k >= self.max_steps:
                self._t_last = time.perf_counter()
                self.state = "done"
                self.loop.stop()
                return
            if self._budget is not None and not handshake_done:   # step(n) asked in the handshake: n after step 0
                if self._budget <= 0:
                    self._budget = None
                    self.paused = True
                else:
                    self._budget -= 1
            if self.paused:
                self._waiting_release = True
                return
            k += 1
            if required.begin(k):
                self.k = k
                self._arm_acks()
                self._publish_tick(k)
                return
            self._publish_tick(k)       # nothing due at k: complete at once

    def _free_tick(self) -> None:
        if self.paused or self.state != "running":
            return
        k = self.k + 1
        self._publish_tick(k)
        self.completed = k
        if self._t_first is None:
            self._t_first = time.perf_counter()
        if self.on_step is not None:
            self.on_step(k)
        if self.max_steps is not None and k >= self.max_steps:
            self._t_last = time.perf_counter()
            self.state = "done"
            self.loop.stop()
        elif self._budget is not None:
            self._budget -= 1
            if self._budget <= 0:
                self._budget = None
                self.paused = True

    # ------------------------------------------------------------------ watchdog
    def _check_timeout(self) -> None:
        now = time.monotonic_ns()
        # sim_clock not running (a SIGSTOP of it, a debugger): what it waits for may be here, not yet taken,
        # and its participants are not to blame for that time; the wait counts from its return
        self._t_tick += _away_ns(self._t_watch, now, self._watch_period_ns)
        self._t_watch = now
        if self.state not in ("handshake", "running") or self._waiting_release:
            return
        if self.required.complete:
            return
        waited_ns = now - self._t_tick
        # repair: repeat the tick of a step held up by a participant (not by a lagging recorder ack)
        if self.repair and self.state == "running" and waited_ns >= (self._repeats + 1) * self._repair_ns \
                and self.required.held_by_exact_topic():
            self._repeat_tick()
        limit_s = self.handshake_timeout_s if self.state == "handshake" else self.timeout_s
        if waited_ns < limit_s * 1e9:
            return
        report = self.timeout_report(waited_ns / 1e9)
        self.timeouts += 1
        self._t_tick = time.monotonic_ns()       # report again after another timeout
        self._repeats = 0
        if self.on_timeout == "error":
            self.state = "failed"
            raise LockstepTimeout(report)
        if self.on_timeout == "warn":
            self.node.get_logger().error(str(report))
        else:
            self.on_timeout(report)

    def _repeat_tick(self) -> None:
        """Repair: publish the stalled step's tick again; the participants answer with re-sends."""
        self._repeats += 1
        self.repairs += 1
        self._activate_missing_acks()
        self._pub_raw(wire.clock_cdr(self.k * self.dt_ns))

    def _integrity_violation(self, i: int, s: int, kind: str) -> None:
        topic = self.required.topics[i]
        detail = {"duplicate": f"a sample stamped step {s} differs from the one already taken",
                  "stale": f"stamped step {s}, older than any step the lockstep still needs",
                  "future": f"stamped step {s}, ahead of the lockstep (no participant can have computed it)",
                  "off_grid": f"stamped {s} ns, not a multiple of dt = {self.dt_ns} ns"}[kind]
        self.state = "failed"
        raise protocol.LockstepIntegrityError(self.node.get_name(), topic, self.k, kind, detail,
                                              protocol.describe_publishers(self.node, topic))

    def timeout_report(self, waited_s: float = 0.0) -> TimeoutReport:
        missing = self.required.missing()
        matched = {}
        for t in missing:
            entry = self._subs.get(t)
            matched[t] = entry.sub.get_publisher_count() if entry is not None else 0
        required = self.required
        needs = {t: required.need(required.index[t]) for t in missing if required.lags[required.index[t]]}
        return TimeoutReport(self.k, self.k * self.dt_ns, missing, waited_s, matched, needs)

    # ------------------------------------------------------------------ control
    def pause(self) -> None:
        self.paused = True

    def resume(self) -> None:
        self._budget = None
        self._release()

    def step(self, n: int = 1) -> None:
        """Advance n more steps, then pause."""
        if n < 1:
            return
        self._budget = n - 1 if self.mode == "lockstep" else n
        self._release()

    def _release(self) -> None:
        self.paused = False
        if self._waiting_release and self.state == "running":
            self._waiting_release = False
            self._t_tick = time.monotonic_ns()
            k = self.k + 1
            if self.required.begin(k):
                self.k = k
                self._arm_acks()
                self._publish_tick(k)
            else:
                self._publish_tick(k)
                self._advance()

    def _make_services(self) -> None:
        from std_srvs.srv import SetBool, Trigger
        node = self.node
        if not node.has_parameter("step_n"):
            node.declare_parameter("step_n", 1)

        def on_pause(req, resp):
            self.pause()
            resp.success = True
            resp.message = f"pausing after step {self.k}"
            return resp

        def on_resume(req, resp):
            self.resume()
            resp.success = True
            resp.message = f"running from step {self.k}"
            return resp

        def on_step(req, resp):
            n = int(node.get_parameter("step_n").value or 1)
            self.step(n)
            resp.success = True
            resp.message = f"stepping {n} from step {self.k}"
            return resp

        def on_set_paused(req, resp):
            if req.data:
                self.pause()
            else:
                self.resume()
            resp.success = True
            resp.message = f"paused={self.paused} at step {self.k}"
            return resp

        self.loop.add_service(node, Trigger, "~/pause", on_pause)
        self.loop.add_service(node, Trigger, "~/resume", on_resume)
        self.loop.add_service(node, Trigger, "~/step", on_step)
        self.loop.add_service(node, SetBool, "~/set_paused", on_set_paused)

    # ------------------------------------------------------------------ running / stats
    def run(self, timeout_s: Optional[float] = None) -> str:
        """Spin the loop until max_steps, stop(), Ctrl-C or shutdown."""
        return self.loop.spin(timeout_s=timeout_s)

    @property
    def done(self) -> bool:
        return self.state == "done"

    def wall_time_s(self) -> Optional[float]:
        """Wall time from the end of the handshake (step 0) to the last completed step."""
        if self._t_first is None:
            return None
        end = self._t_last if self._t_last is not None else time.perf_counter()
        return end - self._t_first

    def progress(self) -> Dict[str, Any]:
        """Where the run is, for a progress report: ``state`` (discovery, handshake, running, done,
        failed), ``step`` (the newest completed), ``steps`` (the last one, or None), ``paused`` and
        ``waiting_for``: the required topics without a publisher yet (discovery), or those due at
        the current step that have not arrived (handshake, running)."""
        if self.state == "discovery":
            waiting = list(self._undiscovered)
        elif self.state in ("handshake", "running") and not self.required.complete:
            waiting = self.required.missing()
        else:
            waiting = []
        return {"state": self.state, "step": self.completed, "steps": self.max_steps, "paused": self.paused,
                "waiting_for": waiting}

    def stats(self) -> Dict[str, Any]:
        wall = self.wall_time_s()
        steps = max(self.completed, 0)
        out = {"state": self.state, "step": self.completed, "ticks": self.ticks_published,
               "timeouts": self.timeouts, "rejected": self.required.rejected_counts(),
               "transport": self.transport, "repairs": self.repairs, "resent": sum(self.required.resent)}
        if self._t_first_unix is not None:
            out["stepping_began_unix"] = self._t_first_unix
        if wall and steps:
            out["us_per_step"] = wall / steps * 1e6
            out["rtf"] = steps * self.dt_ns / 1e9 / wall
        return out


def _ignore(_raw) -> None:
    pass


def _clock_type():
    from rosgraph_msgs.msg import Clock
    return Clock


_ = Parameter  # re-exported for users building parameter overrides
