"""Test harness for lockstep nodes, in-process, without launch_testing.

:func:`isolated_context` gives a test its own rclpy Context on a domain id reserved across processes
(:mod:`eps_sim.testing.domains`) with localhost-only discovery, always shut down.
:class:`StepHarness` plays sim_clock and the other participants for one node under test: it
publishes ``/clock k`` and stamped inputs, collects the node's outputs, and waits with a wall-clock
deadline that fails with a message naming what did not arrive (no hanging tests).
"""
from __future__ import annotations

import gc
import os
import threading
import time
from collections import defaultdict
from contextlib import contextmanager
from typing import Any, Callable, Dict, Iterator, List, Optional, Sequence

import rclpy
from rclpy.node import Node

from ..lockstep import protocol
from ..lockstep.loop import LeanLoop
from .domains import reserve_domain

DISCOVERY_RANGE_ENV = "ROS_AUTOMATIC_DISCOVERY_RANGE"
_env_lock = threading.Lock()


class HarnessTimeout(AssertionError):
    """A wait ran past its wall-clock deadline; the message says what was missing."""


@contextmanager
def localhost_discovery() -> Iterator[None]:
    """``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` while the block runs, then the caller's value back.

    rcl reads the variable once, in ``rclpy.init``: a context initialised inside the block keeps
    localhost-only discovery after it.
    """
    with _env_lock:
        before = os.environ.get(DISCOVERY_RANGE_ENV)
        os.environ[DISCOVERY_RANGE_ENV] = "LOCALHOST"
        try:
            yield
        finally:
            if before is None:
                del os.environ[DISCOVERY_RANGE_ENV]
            else:
                os.environ[DISCOVERY_RANGE_ENV] = before


@contextmanager
def isolated_context(domain_id: Optional[int] = None) -> Iterator[rclpy.context.Context]:
    """An initialised rclpy Context, localhost-only discovery; shut down even if the test fails.

    Without ``domain_id`` the context gets a domain reserved for it (released after the shutdown);
    with one it joins that domain (whose reservation is the caller's business).
    """
    lease = reserve_domain() if domain_id is None else None
    ctx = rclpy.Context()
    try:
        with localhost_discovery():
            rclpy.init(context=ctx, domain_id=lease.domain_id if lease is not None else domain_id)
        yield ctx
    finally:
        rclpy.try_shutdown(context=ctx)
        destroy_nodes_of(ctx)
        if lease is not None:
            lease.release()


def destroy_nodes_of(ctx: rclpy.context.Context) -> None:
    """Destroy every node still alive on ``ctx`` (after its shutdown), closing the LeanLoops still open
    on it first.

    A node outlives its context's shutdown: its DDS participant goes on answering discovery and
    offering its transient-local samples until the node is destroyed or garbage-collected. A test's
    nodes are still its locals when its ``with isolated_context()`` ends, a node in a reference cycle
    (its callbacks bound to an object that holds it) waits for the cyclic collector, and one that a
    ``gc.freeze()`` caught (LeanLoop's start of ``spin``) waits forever. The next test that reserved
    the domain then saw it: a node on its graph, a sample on its topics it never sent.
    """
    gc.unfreeze()       # frozen objects are invisible to get_referrers (and never collected)
    holders = gc.get_referrers(ctx)
    holders += [owner for d in holders if isinstance(d, dict) for owner in gc.get_referrers(d)]
    for loop in {id(h): h for h in holders if isinstance(h, LeanLoop)}.values():
        loop.close()    # a loop left open holds its nodes' handles in use: they could not be destroyed
    for node in {id(h): h for h in holders if isinstance(h, Node) and h.context is ctx}.values():
        try:
            node.destroy_node()
        except Exception:  # noqa: BLE001 - destroyed already, or its handle gone: nothing left to do
            pass


def stamped(msg: Any, k: int, dt_ns: int) -> Any:
    """Set ``msg.header.stamp`` to step k."""
    sec, nsec = divmod(k * dt_ns, protocol.NS_PER_S)
    msg.header.stamp.sec = sec
    msg.header.stamp.nanosec = nsec
    return msg


class StepHarness:
    """Drive one lockstep node: ``tick(k)``, ``publish(topic, msg, k)``, ``wait_for(topic, k)``."""

    def __init__(self, loop: LeanLoop, dt_ns: int, *, outputs: Sequence[tuple[Any, str]] = (),
                 inputs: Sequence[tuple[Any, str]] = (), name: str = "step_harness") -> None:
        self.loop = loop
        self.dt_ns = dt_ns
        self.node = Node(name, context=loop.context)
        loop.add_node(self.node)
        self._clock_type = _clock_type()
        self._clock_pub = self.node.create_publisher(self._clock_type, protocol.CLOCK_TOPIC,
                                                     protocol.qos_lockstep_writer())
        self._pubs = {topic: self.node.create_publisher(t, topic, protocol.qos_lockstep_writer())
                      for t, topic in inputs}
        self.received: Dict[str, List[Any]] = defaultdict(list)
        for msg_type, topic in outputs:
            loop.add_subscription(self.node, msg_type, topic,
                                  (lambda m, t=topic: self.received[t].append(m)), protocol.qos_lockstep_reader())

    # ------------------------------------------------------------------ waiting
    def spin_until(self, predicate: Callable[[], bool], timeout_s: float, what: Callable[[], str]) -> None:
        deadline = time.monotonic() + timeout_s
        while not predicate():
            left = deadline - time.monotonic()
            if left <= 0:
                raise HarnessTimeout(f"not within {timeout_s:g} s: {what()}")
            self.loop.spin_once(min(left, 0.05))

    def wait_matched(self, timeout_s: float = 10.0) -> None:
        """Wait until every input publisher and /clock has a subscriber and every output a publisher."""
        def ready() -> bool:
            if self._clock_pub.get_subscription_count() == 0:
                return False
            if any(p.get_subscription_count() == 0 for p in self._pubs.values()):
                return False
            return all(self.node.count_publishers(t) > 0 for t in self.received_topics)
        self.spin_until(ready, timeout_s, lambda: f"discovery incomplete: clock subs "
                        f"{self._clock_pub.get_subscription_count()}, inputs "
                        f"{ {t: p.get_subscription_count() for t, p in self._pubs.items()} }, outputs "
                        f"{ {t: self.node.count_publishers(t) for t in self.received_topics} }")

    @property
    def received_topics(self) -> List[str]:
        return [s.topic_name for s in self.node.subscriptions if s.topic_name != protocol.CLOCK_TOPIC]

    def stamp_steps(self, topic: str) -> List[int]:
        return [protocol.ns_to_step(m.header.stamp.sec * protocol.NS_PER_S + m.header.stamp.nanosec, self.dt_ns)
                for m in self.received[topic]]

    def wait_for(self, topic: str, k: int, timeout_s: float = 5.0) -> Any:
        """The first message on ``topic`` stamped k (waits for it)."""
        def found() -> bool:
            return k in self.stamp_steps(topic)
        self.spin_until(found, timeout_s, lambda: f"no message on {topic} stamped step {k} "
                        f"(got steps {self.stamp_steps(topic)[-5:]})")
        return self.received[topic][self.stamp_steps(topic).index(k)]

    # ------------------------------------------------------------------ driving
    def tick(self, k: int) -> None:
        msg = self._clock_type()
        sec, nsec = divmod(k * self.dt_ns, protocol.NS_PER_S)
        msg.clock.sec = sec
        msg.clock.nanosec = nsec
        self._clock_pub.publish(msg)

    def publish(self, topic: str, msg: Any, k: int) -> None:
        self._pubs[topic].publish(stamped(msg, k, self.dt_ns))

    def close(self) -> None:
        self.node.destroy_node()


def _clock_type():
    from rosgraph_msgs.msg import Clock
    return Clock
