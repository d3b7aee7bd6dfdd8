"""A stepped sim clock for tests: the test is sim_clock.

:class:`SteppedClock` publishes ``/clock`` and, after each tick, spins the test's executor until
every required topic has a message stamped with that step; past a wall-clock deadline it fails
the test with a message naming the topic and the step, instead of hanging.  Like sim_clock it
repeats ``/clock 0`` until every topic answered, and repeats a tick k >= 1 whose step stays
incomplete for ``repair_after_s`` (the best-effort transport's repair, see eps_sim.lockstep).
"""
from __future__ import annotations

import time
from typing import Any, Callable, Dict, Iterable, List, Optional, Sequence

from rclpy.executors import Executor
from rclpy.node import Node

from ..lockstep import protocol
from .harness import HarnessTimeout


class SteppedClock:
    """Drive a lockstep from a test: ``advance()``, ``advance(n)``, ``advance_until(pred)``.

    :param node: a node of the test's context that owns the /clock publisher and the watchers.
    :param executor: the executor the test spins (its nodes are the nodes under test).
    :param required: topics (with their message types) whose step-k sample completes step k.
    :param dt: step in seconds.
    :param spin: optional ``spin(timeout_s)`` to call instead of ``executor.spin_once`` (for nodes
        running on eps_sim's LeanLoop).
    :param repair_after_s: repeat a tick k >= 1 whose step is incomplete after this long (None: never).
    """

    def __init__(self, node: Node, executor: Optional[Executor], required: Iterable[tuple[Any, str]] = (),
                 dt: float = 0.001, *, timeout_s: float = 10.0,
                 spin: Optional[Callable[[float], Any]] = None,
                 repair_after_s: Optional[float] = 0.1) -> None:
        from rosgraph_msgs.msg import Clock
        self.node = node
        self.executor = executor
        self.dt_ns = protocol.dt_ns_from_seconds(dt)
        self.timeout_s = timeout_s
        self._spin = spin
        self.repair_after_s = repair_after_s
        self.repeated = 0
        self._clock_msg = Clock
        self._pub = node.create_publisher(Clock, protocol.CLOCK_TOPIC, protocol.qos_lockstep_writer())
        self.k = -1
        self.latest: Dict[str, Any] = {}
        self.steps: Dict[str, int] = {}
        self.required: List[str] = []
        for msg_type, topic in required:
            self.watch(msg_type, topic)

    def watch(self, msg_type: Any, topic: str) -> None:
        """Make ``topic`` required: a step completes when it has a sample stamped that step."""
        self.required.append(topic)
        self.steps[topic] = -1

        def on_msg(msg: Any, topic: str = topic) -> None:
            st = msg.header.stamp
            self.steps[topic] = max(self.steps[topic], (st.sec * protocol.NS_PER_S + st.nanosec) // self.dt_ns)
            self.latest[topic] = msg
        self.node.create_subscription(msg_type, topic, on_msg, protocol.qos_coordinator_reader())

    # ------------------------------------------------------------------ spinning
    def spin_once(self, timeout_s: float) -> None:
        if self._spin is not None:
            self._spin(timeout_s)
        else:
            self.executor.spin_once(timeout_sec=timeout_s)

    def spin_until(self, predicate: Callable[[], bool], timeout_s: Optional[float] = None,
                   what: Callable[[], str] = lambda: "condition") -> None:
        limit = self.timeout_s if timeout_s is None else timeout_s
        deadline = time.monotonic() + limit
        while not predicate():
            left = deadline - time.monotonic()
            if left <= 0:
                raise HarnessTimeout(f"not within {limit:g} s: {what()}")
            self.spin_once(min(left, 0.05))

    def wait_for_subscribers(self, timeout_s: Optional[float] = None) -> None:
        """Wait until /clock has a subscriber and every required topic a publisher."""
        self.spin_until(lambda: self._pub.get_subscription_count() > 0 and all(
            self.node.count_publishers(t) > 0 for t in self.required), timeout_s,
            lambda: "discovery: " + ", ".join(
                [f"/clock subscribers {self._pub.get_subscription_count()}"]
                + [f"{t} publishers {self.node.count_publishers(t)}" for t in self.required]))

    # ------------------------------------------------------------------ stepping
    @property
    def now_ns(self) -> int:
        return max(self.k, 0) * self.dt_ns

    def tick(self, k: int) -> None:
        msg = self._clock_msg()
        msg.clock.sec, msg.clock.nanosec = divmod(k * self.dt_ns, protocol.NS_PER_S)
        self._pub.publish(msg)

    def missing(self, k: int) -> List[str]:
        return [t for t in self.required if self.steps[t] < k]

    def advance(self, n: int = 1, timeout_s: Optional[float] = None) -> int:
        """Publish the next ``n`` ticks, each after the previous step completed; return the step."""
        for _ in range(n):
            k = self.k + 1
            self.tick(k)
            # step 0: the start-up handshake repeats /clock 0 until every participant answered;
            # k >= 1: the repair repeats a stalled tick (participants re-send their last two steps)
            every = 0.05 if k == 0 else self.repair_after_s
            deadline = time.monotonic() + (self.timeout_s if timeout_s is None else timeout_s)
            repeat_at = None if every is None else time.monotonic() + every
            while self.missing(k):
                now = time.monotonic()
                if now > deadline:
                    raise HarnessTimeout(f"step {k}: no sample stamped {k} on {', '.join(self.missing(k))}")
                if repeat_at is not None and now >= repeat_at:
                    self.tick(k)
                    self.repeated += 1
                    repeat_at = now + every
                wake = min(deadline, now + 0.05) if repeat_at is None else min(deadline, repeat_at)
                self.spin_once(max(0.0, wake - now))
            self.k = k
        return self.k

    def catch_up(self, capture: Any, timeout_s: Optional[float] = None) -> None:
        """Spin until every topic of a :class:`~eps_sim.testing.capture.TopicCapture` holds step k.

        The clock's own watchers and a capture are separate subscriptions: right after
        :meth:`advance` returns, a capture may still be one callback behind.
        """
        target = self.now_ns

        def caught_up() -> bool:
            return all(s and s[-1] >= target for s in (capture.stamps(t) for t in capture.types))
        self.spin_until(caught_up, timeout_s, lambda: f"capture behind step {self.k}: " + ", ".join(
            f"{t} at {(capture.stamps(t) or [None])[-1]}" for t in capture.types))

    def advance_until(self, predicate: Callable[[], bool], max_steps: int = 100_000,
                      timeout_s: Optional[float] = None) -> int:
        """Advance until ``predicate()`` holds (checked after each step) within a wall deadline."""
        limit = self.timeout_s if timeout_s is None else timeout_s
        deadline = time.monotonic() + limit
        for _ in range(max_steps):
            if predicate():
                return self.k
            if time.monotonic() > deadline:
                raise HarnessTimeout(f"predicate not true after {limit:g} s (step {self.k})")
            self.advance(timeout_s=max(0.01, deadline - time.monotonic()))
        if predicate():
            return self.k
        raise HarnessTimeout(f"predicate not true after {max_steps} steps (step {self.k})")


def required_from_names(names: Sequence[str]) -> List[tuple[Any, str]]:
    """(type, topic) for simulator topic names (eps_sim.nodes.topics)."""
    from ..nodes import topics
    from ..wire import message_class
    table = {t: type_name for t, type_name, _ in topics.EVERY_TOPIC}
    return [(message_class(table[n]), n) for n in names]
