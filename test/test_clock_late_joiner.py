"""/clock for a node that joins a running simulation (a monitor, RViz, a node started mid-run): it
gets the current time and then every newer tick, never a burst of old ones that would run its time
backwards (protocol.qos_clock_writer: transient-local with a history of one)."""
from __future__ import annotations

import re
import time

import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from eps_sim.lockstep import protocol
from eps_sim.scenario import write_variant
from eps_sim.testing.domains import domain_env
from helpers import DATA, log_tails, start_by_hand, wait_all


def test_the_clock_writer_keeps_only_the_current_time_for_late_readers():
    qos = protocol.qos_clock_writer()
    assert (qos.depth, qos.reliability, qos.durability) == (1, ReliabilityPolicy.RELIABLE,
                                                            DurabilityPolicy.TRANSIENT_LOCAL)


@pytest.mark.ros
@pytest.mark.slow
def test_a_late_subscriber_sees_the_current_time_then_only_newer_ticks(ros_context, ros_node, ros_executor, tmp_path):
    variant = write_variant(DATA / "short_step.yaml", tmp_path, timing=dict(duration=30.0))
    procs = start_by_hand(variant, tmp_path / "run", domain_env(ros_context.get_domain_id()))
    ros_executor.add_node(ros_node)
    try:
        clock_log = tmp_path / "run" / "logs" / "sim_clock.log"
        deadline = time.monotonic() + 90
        while max(map(int, re.findall(r"step (\d+)/30000", clock_log.read_text())), default=0) < 1500:
            assert time.monotonic() < deadline and procs["sim_clock"].poll() is None, log_tails(tmp_path / "run")
            time.sleep(0.2)                       # (sim_clock's progress line) past step 1000: a deep history is full
        ticks = {"transient_local": [], "volatile": []}
        for durability, name in ((DurabilityPolicy.VOLATILE, "volatile"),     # the volatile one first
                                 (DurabilityPolicy.TRANSIENT_LOCAL, "transient_local")):
            ros_node.create_subscription(
                Clock, "/clock", lambda msg, seen=ticks[name]: seen.append(protocol.stamp_to_ns(msg.clock)),
                QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, durability=durability))
        deadline = time.monotonic() + 30
        while min(len(t) for t in ticks.values()) < 200:
            assert time.monotonic() < deadline, {k: len(v) for k, v in ticks.items()}
            ros_executor.spin_once(timeout_sec=0.1)
    finally:
        for p in procs.values():
            p.terminate()
        wait_all(procs, 20)
    late, fresh = ticks["transient_local"], ticks["volatile"]
    assert all(b > a for a, b in zip(late, late[1:])), "the late subscriber's time went backwards"
    dt = protocol.DEFAULT_DT_NS
    assert late[0] >= 1000 * dt
    # the transient-local reader, subscribed after the volatile one (which gets only ticks published
    # after it matched), starts at the current tick, not at one 999 steps older (a history of 1000)
    assert late[0] > fresh[0] - 100 * dt, (late[:3], fresh[:3])
