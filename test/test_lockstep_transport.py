"""Tests of the lean lockstep transport (eps_sim.lockstep): protocol arithmetic, the loop, the
participant helper and the coordinator, in one process (every node on one LeanLoop).

Isolation: each test has its own rclpy Context on a domain id reserved across processes and its own
topic prefix (also for /clock: the classes take ``clock_topic`` for this), localhost-only discovery
(conftest.py sets it for every ``ros`` test).
"""
import itertools
import math
import os
import re
import threading
import time

import pytest
import rclpy
import rclpy.parameter
from rclpy.context import Context
from geometry_msgs.msg import Vector3Stamped
from rosgraph_msgs.msg import Clock
from rclpy.serialization import deserialize_message, serialize_message
from builtin_interfaces.msg import Time as TimeMsg

from eps_sim import wire
from eps_sim.lockstep import protocol
from eps_sim.lockstep.coordinator import Coordinator, DiscoveryTimeout, LockstepTimeout
from eps_sim.lockstep.loop import LeanLoop, LocalSubscription, LocalWriter, StopReason
from eps_sim.lockstep.participant import InputSpec, LockstepParticipant
from eps_sim.testing.domains import reserve_domain
from helpers import isolated_env

DT = 1_000_000
_seq = itertools.count()


class Ros:
    """One test's ROS world: a context on a private domain, a topic prefix, a loop."""

    def __init__(self):
        n = next(_seq)
        self.lease = reserve_domain()
        self.domain = self.lease.domain_id
        self.uid = f"t{os.getpid()}x{n}"
        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=self.domain)
        self.nodes = []
        self.loop = None

    def t(self, topic):
        return f"/{self.uid}{topic}"

    @property
    def clock(self):
        return self.t("/clock")

    def node(self, name):
        node = rclpy.create_node(f"{name}_{self.uid}", context=self.ctx)
        self.nodes.append(node)
        if self.loop is None:
            self.loop = LeanLoop(node)
        else:
            self.loop.add_node(node)
        return node

    def close(self):
        if self.loop is not None:
            self.loop.close()
        for node in self.nodes:
            node.destroy_node()
        self.ctx.try_shutdown()
        self.lease.release()


@pytest.fixture
def ros():
    r = Ros()
    try:
        yield r
    finally:
        r.close()


class Recorder:
    """Raw subscriptions on the test loop: every sample of the given topics, as (step, msg)."""

    def __init__(self, ros, topics):
        self.node = ros.node("rec")
        self.samples = {t: [] for t in topics}
        self.subs = []
        for t in topics:
            self.subs.append(ros.loop.add_subscription(
                self.node, Vector3Stamped, t, self._cb(t), protocol.qos_lockstep_reader(),
                raw=True))

    def _cb(self, topic):
        def cb(raw):
            ns = wire.peek_stamp_ns(raw)
            self.samples[topic].append((ns, deserialize_message(raw, Vector3Stamped)))
        return cb

    def by_step(self, topic, resends=False):
        """{step: x}; the repeated step-0 handshake copies are folded (must be equal), and with
        ``resends`` the repair's re-sent copies of any step too (must be equal as well)."""
        out = {}
        for ns, m in self.samples[topic]:
            assert ns % DT == 0, f"{topic}: off-grid stamp {ns}"
            k = ns // DT
            if k in out:
                assert (k == 0 or resends) and out[k] == m.vector.x, f"{topic}: step {k} published twice"
            out[k] = m.vector.x
        return out


def spin_until(ros, cond, timeout_s=10.0):
    reason = ros.loop.spin(until=cond, timeout_s=timeout_s, poll_s=0.01)
    assert reason == StopReason.CONDITION, f"condition not reached ({reason})"


def make_participant(ros, name, inputs, fn, *, period=1, out_topic=None, transport="reliable"):
    """A participant whose compute publishes one Vector3Stamped with x = fn(k, inputs)."""
    node = ros.node(name)
    msg = Vector3Stamped()
    holder = {}

    def compute(k, values):
        msg.vector.x = float(fn(k, values))
        holder["pub"].publish(msg)

    part = LockstepParticipant(node, ros.loop, inputs, compute, period=period, dt_ns=DT,
                               clock_topic=ros.clock, transport=transport)
    holder["pub"] = part.create_publisher(Vector3Stamped, out_topic or ros.t(f"/{name}/out"))
    return part


# =============================================================================== protocol
def test_step_stamp_arithmetic_is_exact():
    for dt in (1_000_000, 250_000, 1_000_000_007, 333_333):
        for k in (0, 1, 2, 999, 1000, 1001, 10**6 + 7, 3 * 10**9 + 11):
            ns = protocol.step_to_ns(k, dt)
            assert ns == k * dt
            assert protocol.ns_to_step(ns, dt) == k
            st = protocol.step_to_stamp(k, dt)
            assert st.sec * protocol.NS_PER_S + st.nanosec == ns and st.nanosec < protocol.NS_PER_S
            assert protocol.stamp_to_step(st, dt) == k
            assert protocol.stamp_to_ns(st) == ns
    # float accumulation would drift here; integer ns does not
    k = 123_456_789
    assert protocol.step_to_stamp(k).sec == 123_456 and protocol.step_to_stamp(k).nanosec == 789_000_000
    with pytest.raises(protocol.OffGridError, match="1000001 ns is not a multiple of dt=1000000 ns"):
        protocol.ns_to_step(1_000_001, DT)
    out = TimeMsg()
    assert protocol.ns_to_stamp(2_500_000_000, out) is out and (out.sec, out.nanosec) == (2, 500_000_000)
    with pytest.raises(ValueError, match="negative sim time"):
        protocol.ns_to_stamp(-1)
    assert protocol.dt_ns_from_seconds(0.001) == 1_000_000
    assert protocol.dt_ns_from_seconds(2.5e-4) == 250_000
    with pytest.raises(ValueError, match=re.escape("dt=1e-10 s is not a positive whole number of nanoseconds")):
        protocol.dt_ns_from_seconds(1e-10)
    g = protocol.StepGrid(DT)
    assert g.ns(7) == 7_000_000 and g.step(7_000_000) == 7 and g.step_of(g.stamp(7)) == 7


def test_stamping_rule_and_multirate_helpers():
    assert [protocol.input_step(k) for k in (1, 2, 3)] == [0, 1, 2]
    # a period-5 producer holds its value: consumer at k uses the latest multiple of 5 <= k-1
    assert [protocol.input_step(k, 5) for k in range(1, 13)] == [0, 0, 0, 0, 0, 5, 5, 5, 5, 5, 10, 10]
    assert protocol.is_due(10, 5) and not protocol.is_due(11, 5) and protocol.is_due(0, 7)
    with pytest.raises(ValueError, match=re.escape("inputs exist only for k >= 1 (step 0 has none)")):
        protocol.input_step(0)


def test_cdr_stamp_peek_and_clock_bytes():
    m = Vector3Stamped()
    m.header.stamp.sec, m.header.stamp.nanosec = 12, 345_678_000
    m.header.frame_id = "base_link"
    raw = serialize_message(m)
    assert wire.peek_stamp_ns(raw) == 12_345_678_000
    c = deserialize_message(wire.clock_cdr(7_000_123_456), Clock)
    assert (c.clock.sec, c.clock.nanosec) == (7, 123_456)
    assert wire.clock_cdr(5 * DT) == serialize_message(Clock(clock=protocol.step_to_stamp(5)))
    assert wire.peek_stamp_ns(b"\x00\x01") is None and wire.peek_stamp_ns(b"\x00\x0b" + bytes(12)) is None
    protocol.check_stamped_type(Vector3Stamped)
    with pytest.raises(TypeError, match="rosgraph_msgs/msg/Clock cannot carry a lockstep stamp"):
        protocol.check_stamped_type(Clock)
    assert wire.type_name_of(Vector3Stamped) == "geometry_msgs/msg/Vector3Stamped"
    assert wire.message_class("geometry_msgs/msg/Vector3Stamped") is Vector3Stamped


@pytest.mark.parametrize("first, booked, rejected", [
    (b"mine", b"mine", {}),                                  # the handshake's repeats of one publisher
    (b"mine", b"foreign", {"duplicate": {"/a": 1}}),         # another step-0 sample wins the booking
    (b"foreign", b"mine", {"duplicate": {"/a": 1}}),
], ids=["one-publisher", "other-at-booking", "other-before"])
def test_a_step0_copy_unlike_the_first_before_the_handshake_is_a_duplicate(first, booked, rejected):
    """Copies of step 0 that come before step 0 is armed are not booked; the first is remembered, so a
    different one -- before the arming or as the sample that would be booked -- is a duplicate, not a
    silent win for whichever publisher answered first after the arming."""
    r = protocol.RequiredTopics(["/a"])
    r.arrived(0, 0, first)                                   # before begin(0): the handshake's early copy
    r.arrived(0, 0, first)
    assert r.rejected_counts() == {}
    r.begin(0)
    assert r.arrived(0, 0, booked) is (first == booked)
    assert r.rejected_counts() == rejected
    if first != booked:
        assert r.arrived(0, 0, first) and r.memory[0].seen(0, first)   # the first publisher's copy is booked


def test_required_topics_bookkeeping():
    topics, periods, types, lags = protocol.parse_required(["/a", "/b:2", ("c", 3, "geometry_msgs/msg/Vector3Stamped")])
    assert topics == ["/a", "/b", "/c"] and periods == {"/b": 2, "/c": 3}
    assert types == {"/c": "geometry_msgs/msg/Vector3Stamped"}
    r = protocol.RequiredTopics(topics, periods)

    def arrived(i, s, data=None):                               # the same bytes for the same (topic, step)
        return r.arrived(i, s, data if data is not None else f"{i}:{s}".encode())
    assert r.begin(0) == 3
    assert not arrived(0, 0) and not arrived(1, 0) and arrived(2, 0)
    assert r.begin(1) == 1 and r.missing() == ["/a"]           # b (2) and c (3) not due
    assert not arrived(1, 1)                                    # /b at 1: not due -> future
    assert arrived(0, 1)
    assert r.begin(2) == 2 and sorted(r.missing()) == ["/a", "/b"]
    assert not arrived(0, 1, b"another")                        # a different sample of step 1: duplicate
    assert not arrived(0, 1)                                    # an identical copy (a re-send): not rejected
    assert not arrived(0, 5)                                    # future
    assert not arrived(0, 0)                                    # late handshake copy: ignored
    assert not arrived(0, 2) and not arrived(0, 2, b"x")        # ok, then duplicate
    assert arrived(1, 2)
    assert r.begin(3) == 2
    assert not arrived(1, 1)                                    # stale
    c = r.rejected_counts()
    assert c == {"duplicate": {"/a": 2}, "future": {"/a": 1, "/b": 1}, "stale": {"/b": 1}}
    assert r.resent == [2, 0, 0]                                # the copy of step 1 and of step 0
    with pytest.raises(ValueError, match=re.escape("duplicate required topics in ('/a', '/a')")):
        protocol.RequiredTopics(["/a", "/a"])
    big = protocol.RequiredTopics(["/a", "/gate", "/c"], {"/gate": 100_001, "/c": 7})   # lcm > table
    assert [big.due_at(k) for k in (0, 1, 7, 100_001, 700_007)] == [(0, 1, 2), (0,), (0, 2), (0, 1), (0, 1, 2)]
    assert big.begin(100_001) == 2 and sorted(big.missing()) == ["/a", "/gate"]



def test_a_lagged_cumulative_ack_may_run_behind_by_its_lag_only():
    topics, periods, types, lags = protocol.parse_required(["/a", "/ack:lag=3"])
    assert topics == ["/a", "/ack"] and lags == {"/ack": 3} and periods == {}
    with pytest.raises(ValueError, match="lag must be an integer"):
        protocol.parse_required(["/ack:lag=x"])
    with pytest.raises(ValueError, match="period 1"):
        protocol.RequiredTopics(["/ack"], {"/ack": 2}, {"/ack": 3})
    r = protocol.RequiredTopics(topics, periods, lags)
    assert r.begin(0) == 2                                      # the handshake needs the ack of 0 exactly
    assert not r.arrived(0, 0) and r.arrived(1, 0)
    for k in (1, 2, 3):                                         # ack of 0 covers steps up to 0 + 3
        assert r.begin(k) == 1 and r.missing() == ["/a"] and r.arrived(0, k)
    assert r.begin(4) == 2 and r.missing() == ["/a", "/ack"]    # now it holds step 4 up
    assert not r.arrived(1, 0)                                  # a repeat does not count
    assert not r.arrived(1, 1)                                  # newer: accepted, still needed for /a
    assert r.missing() == ["/a"] and r.arrived(0, 4)
    assert r.begin(5) == 2 and not r.arrived(1, 6)              # cannot ack a step not yet ticked
    assert r.rejected_counts() == {"future": {"/ack": 1}}
    assert not r.arrived(1, 3) and r.arrived(0, 5)              # acks may skip steps (cumulative)
    assert r.begin(6) == 1 and not r.needs(1) and r.needs(0)

def test_the_final_step_waits_for_a_lagged_ack_to_reach_it():
    """The run's last step is complete only once the cumulative ack holds it: the recorder has the
    whole run when sim_clock says done (before, the last <= lag steps could be cut off)."""
    r = protocol.RequiredTopics(["/a", "/ack"], {}, {"/ack": 3})
    r.final = 5
    assert r.begin(0) == 2 and r.arrived(0, 0) is False and r.arrived(1, 0)
    assert r.begin(3) == 1 and r.arrived(0, 3)                  # the ack of 0 covers steps up to 3
    assert r.begin(4) == 2 and not r.arrived(1, 2) and r.arrived(0, 4)
    assert r.begin(5) == 2 and r.need(1) == 5 and r.missing() == ["/a", "/ack"]   # 2 + 3 would do, not at the end
    assert not r.arrived(0, 5) and not r.arrived(1, 4)          # an ack of 4 is not enough at the end
    assert r.missing() == ["/ack"] and r.arrived(1, 5)
    assert r.rejected_counts() == {}


# =============================================================================== loop
@pytest.fixture
def timekeeper(ros):
    """A node on the test's loop (``ros.loop`` is made with its first node)."""
    return ros.node("timekeeper")


def test_loop_sim_time_drives_the_clock_and_the_timers(ros, timekeeper):
    node = timekeeper
    clock_pub = node.create_publisher(Clock, ros.clock, protocol.qos_lockstep_writer())
    ticks = []
    sub = ros.loop.use_sim_time(node, ticks.append, clock_topic=ros.clock)
    assert node.get_parameter("use_sim_time").value is True
    assert node.get_clock().now().nanoseconds == 0           # before the first /clock: 0
    assert [s.topic_name for s in node.subscriptions] == [ros.clock]   # TimeSource's one is gone
    fired = []
    timer = node.create_timer(0.005, lambda: fired.append(node.get_clock().now().nanoseconds))
    ros.loop.attach_timer(timer)
    ros.loop.spin(timeout_s=0.05)
    assert not fired                                          # sim time frozen at 0
    spin_until(ros, lambda: sub.get_publisher_count() >= 1)
    for k in range(0, 11):
        clock_pub.publish(Clock(clock=protocol.step_to_stamp(k)))
    spin_until(ros, lambda: len(ticks) == 11)
    assert ticks == [k * DT for k in range(11)]
    assert node.get_clock().now().nanoseconds == 10 * DT
    ros.loop.spin(timeout_s=0.05)
    assert fired and all(t % DT == 0 and t > 0 for t in fired)


def test_loop_passive_subscription_never_wakes_it_and_is_drained_when_something_else_does(ros, timekeeper):
    node = timekeeper
    got = []
    probe = ros.loop.add_subscription(node, Vector3Stamped, ros.t("/probe"), got.append,
                                      protocol.qos_lockstep_reader(), passive=True)
    probe_pub = node.create_publisher(Vector3Stamped, ros.t("/probe"), protocol.qos_lockstep_writer())
    spin_until(ros, lambda: probe.get_publisher_count() >= 1 and probe_pub.get_subscription_count() >= 1)
    probe_pub.publish(Vector3Stamped())
    probe_pub.publish(Vector3Stamped())
    time.sleep(0.05)
    t0 = time.monotonic()
    ros.loop.spin_once(timeout_s=0.3)
    assert time.monotonic() - t0 >= 0.25                # queued samples did not wake the loop
    spin_until(ros, lambda: len(got) == 2)              # ... but were taken after the wake
    ros.loop.entry(probe).active = True
    probe_pub.publish(Vector3Stamped())
    t0 = time.monotonic()
    assert ros.loop.spin_once(timeout_s=5.0) == 1 and time.monotonic() - t0 < 2.0   # now it wakes


def test_parse_cpus_reads_a_cpu_list():
    from eps_sim.lockstep.loop import parse_cpus
    assert parse_cpus("") == () and parse_cpus("1") == (1,) and parse_cpus("0-2,5") == (0, 1, 2, 5)


def test_loop_serves_a_service_call_from_another_context(ros, timekeeper):
    from std_srvs.srv import Trigger
    node = timekeeper
    served = []

    def on_ping(req, resp):
        served.append(1)
        resp.success, resp.message = True, "pong"
        return resp
    ros.loop.add_service(node, Trigger, "~/ping", on_ping)
    result = {}

    def client():
        ctx = Context()
        rclpy.init(context=ctx, domain_id=ros.domain)
        cn = rclpy.create_node(f"client_{ros.uid}", context=ctx)
        try:
            cli = cn.create_client(Trigger, f"/{node.get_name()}/ping")
            from rclpy.executors import SingleThreadedExecutor
            ex = SingleThreadedExecutor(context=ctx)
            ex.add_node(cn)
            assert cli.wait_for_service(timeout_sec=10.0)
            fut = cli.call_async(Trigger.Request())
            ex.spin_until_future_complete(fut, timeout_sec=10.0)
            result["resp"] = fut.result()
        finally:
            cn.destroy_node()
            ctx.try_shutdown()
    th = threading.Thread(target=client)
    th.start()
    spin_until(ros, lambda: bool(served) and not th.is_alive(), 20.0)
    th.join()
    assert result["resp"].success and result["resp"].message == "pong"


def test_loop_stops_on_stop_then_on_context_shutdown_from_another_thread(ros, timekeeper):
    threading.Timer(0.1, ros.loop.stop).start()
    assert ros.loop.spin(timeout_s=5.0) == StopReason.STOPPED
    threading.Timer(0.1, ros.ctx.try_shutdown).start()
    t0 = time.monotonic()
    assert ros.loop.spin(timeout_s=5.0) == StopReason.SHUTDOWN
    assert time.monotonic() - t0 < 2.0


# =============================================================================== lockstep
def run_counter_pair(ros, steps=200):
    """Coordinator + A (counter) + B (A's step k-1 value + 1); returns (recorder, coord, a, b)."""
    a_topic, b_topic = ros.t("/a/out"), ros.t("/b/out")
    seen_b = []

    def fb(k, v):
        if k == 0:
            return -1.0
        seen_b.append((k, protocol.stamp_to_ns(v[0].header.stamp)))
        return v[0].vector.x + 1
    a = make_participant(ros, "a", [], lambda k, v: k)
    b = make_participant(ros, "b", [InputSpec(Vector3Stamped, a_topic)], fb)
    rec = Recorder(ros, [a_topic, b_topic])
    cn = ros.node("sim_clock")
    coord = Coordinator(cn, ros.loop, [a_topic, b_topic], dt_ns=DT, max_steps=steps,
                        timeout_s=5.0, clock_topic=ros.clock,
                        types={a_topic: Vector3Stamped})     # /b/out: type from the graph
    assert ros.loop.spin(timeout_s=30.0) == StopReason.STOPPED
    spin_until(ros, lambda: all(len(rec.by_step(t)) == steps + 1 for t in (a_topic, b_topic)))
    return rec, coord, a, b, seen_b


def test_coordinator_and_two_participants_200_steps(ros):
    steps = 200
    rec, coord, a, b, seen_b = run_counter_pair(ros, steps)
    assert coord.done and coord.completed == steps and coord.stats()["step"] == steps
    av, bv = rec.by_step(ros.t("/a/out")), rec.by_step(ros.t("/b/out"))
    assert sorted(av) == list(range(steps + 1)) == sorted(bv)     # every step, stamped k*dt
    assert all(av[k] == k for k in av)
    assert bv[0] == -1.0 and all(bv[k] == av[k - 1] + 1 for k in range(1, steps + 1))
    assert seen_b == [(k, (k - 1) * DT) for k in range(1, steps + 1)]   # inputs stamped k-1
    assert a.steps_computed == b.steps_computed == steps + 1
    assert sum(a.rejected.values()) == sum(b.rejected.values()) == 0
    assert coord.required.total_rejected() == 0
    node_b = b.node
    assert node_b.get_clock().now().nanoseconds == steps * DT     # node clock on sim time


def _dynamics(steps):
    """Reference replay of the three-participant system of test_deterministic_..."""
    A, B, C = {0: 0.5}, {0: -0.25}, {0: 1.0}
    for k in range(1, steps + 1):
        c_held = C[((k - 1) // 3) * 3]
        A[k] = math.sin(A[k - 1] * 1.7 + B[k - 1]) + 0.1 * c_held
        B[k] = math.cos(A[k - 1] - 0.3 * B[k - 1]) * 0.9
        if k % 3 == 0:
            C[k] = 0.5 * C[k - 3] + math.tanh(A[k - 1])
    return A, B, C


def run_three(ros, steps, local=False):
    """A, B and C (period 3) of _dynamics; ``local``: the loop's local delivery on (one process)."""
    ta, tb, tc = ros.t("/a/out"), ros.t("/b/out"), ros.t("/c/out")

    def fa(k, v):
        if k == 0:
            return 0.5
        return math.sin(v[0].vector.x * 1.7 + v[1].vector.x) + 0.1 * v[2].vector.x

    def fb(k, v):
        return -0.25 if k == 0 else math.cos(v[0].vector.x - 0.3 * v[1].vector.x) * 0.9

    c_state = {"c": 1.0}

    def fc(k, v):
        if k > 0:
            c_state["c"] = 0.5 * c_state["c"] + math.tanh(v[0].vector.x)
        return c_state["c"]
    make_participant(ros, "a", [InputSpec(Vector3Stamped, ta), InputSpec(Vector3Stamped, tb),
                                InputSpec(Vector3Stamped, tc, period=3)], fa)
    make_participant(ros, "b", [InputSpec(Vector3Stamped, ta), InputSpec(Vector3Stamped, tb)], fb)
    c = make_participant(ros, "c", [InputSpec(Vector3Stamped, ta)], fc, period=3)
    rec = Recorder(ros, [ta, tb, tc])
    coord = Coordinator(ros.node("sim_clock"), ros.loop, [ta, tb, f"{tc}:3"], dt_ns=DT,
                        max_steps=steps, timeout_s=5.0, clock_topic=ros.clock)
    if local:
        ros.loop.connect_local()
    assert ros.loop.spin(timeout_s=30.0) == StopReason.STOPPED
    n_c = steps // 3 + 1
    spin_until(ros, lambda: len(rec.by_step(ta)) == steps + 1 and len(rec.by_step(tb)) == steps + 1
               and len(rec.by_step(tc)) == n_c)
    assert coord.required.total_rejected() == 0 and c.steps_computed == n_c
    return rec.by_step(ta), rec.by_step(tb), rec.by_step(tc)


@pytest.mark.ros
def test_deterministic_across_runs_with_a_multirate_participant():
    steps = 150
    runs = []
    for _ in range(2):
        r = Ros()
        try:
            runs.append(run_three(r, steps))
        finally:
            r.close()
    assert runs[0] == runs[1]                           # bit for bit
    A, B, C = _dynamics(steps)
    a, b, c = runs[0]
    assert a == A and b == B                           # computed from step k-1 inputs exactly
    assert c == C and sorted(c) == list(range(0, steps + 1, 3))   # period 3: k % 3 == 0 only


def test_missing_participant_reported_with_topic_and_step(ros):
    ta, tg = ros.t("/a/out"), ros.t("/ghost/out")
    make_participant(ros, "a", [], lambda k, v: k)
    ghost = ros.node("ghost")
    ghost.create_publisher(Vector3Stamped, tg, protocol.qos_lockstep_writer())   # never answers
    coord = Coordinator(ros.node("sim_clock"), ros.loop, [ta, tg], dt_ns=DT, timeout_s=0.4,
                        on_timeout="error", clock_topic=ros.clock)
    t0 = time.monotonic()
    with pytest.raises(LockstepTimeout, match=r"lockstep stalled at step 0 \(t=") as ei:
        ros.loop.spin(timeout_s=10.0)
    waited = time.monotonic() - t0
    assert ei.value.step == 0 and ei.value.topics == [tg]
    assert tg in str(ei.value) and "step 0" in str(ei.value) and ta not in str(ei.value)
    assert 0.4 <= ei.value.report.waited_s < 1.5 and waited < 5.0
    assert coord.state == "failed"


def test_the_step0_handshake_has_its_own_longer_timeout(ros):
    """Start-up may include late DDS discovery: step 0 waits handshake_timeout_s, later steps timeout_s."""
    ta, tg = ros.t("/a/out"), ros.t("/ghost/out")
    make_participant(ros, "a", [], lambda k, v: k)
    ghost = ros.node("ghost")
    ghost.create_publisher(Vector3Stamped, tg, protocol.qos_lockstep_writer())   # never answers
    Coordinator(ros.node("sim_clock"), ros.loop, [ta, tg], dt_ns=DT, timeout_s=0.2, handshake_timeout_s=1.2,
                on_timeout="error", clock_topic=ros.clock)
    with pytest.raises(LockstepTimeout, match=r"lockstep stalled at step 0 \(t=") as ei:
        ros.loop.spin(timeout_s=10.0)
    assert ei.value.step == 0 and ei.value.topics == [tg]
    assert 1.2 <= ei.value.report.waited_s < 3.0


@pytest.mark.parametrize("last_acked, max_steps, stalled_at, needs", [
    (2, None, 8, 3),       # 2 + 5 steps ahead, then the ack holds the barrier
    (8, 10, 10, 10),       # within the lag, but the run's last step needs the ack of itself
])
def test_a_lagged_ack_holds_the_barrier_beyond_its_lag_and_at_the_last_step(ros, last_acked, max_steps,
                                                                           stalled_at, needs):
    ta, tack = ros.t("/a/out"), ros.t("/acker/ack")
    make_participant(ros, "a", [], lambda k, v: k)
    node = ros.node("acker")
    msg = Vector3Stamped()

    def compute(k, v):
        if k <= last_acked:                           # acks steps 0..last_acked, then stops
            pub.publish(msg)
    part = LockstepParticipant(node, ros.loop, [], compute, dt_ns=DT, clock_topic=ros.clock)
    pub = part.create_publisher(Vector3Stamped, tack)
    coord = Coordinator(ros.node("sim_clock"), ros.loop, [ta, f"{tack}:lag=5"], dt_ns=DT, timeout_s=0.3,
                        on_timeout="error", clock_topic=ros.clock, max_steps=max_steps)
    with pytest.raises(LockstepTimeout, match=rf"lockstep stalled at step {stalled_at} \(t=") as ei:
        ros.loop.spin(timeout_s=10.0)
    assert coord.completed == stalled_at - 1 and not coord.done
    assert ei.value.step == stalled_at and ei.value.topics == [tack]
    assert f"cumulative: needs stamp >= step {needs}" in str(ei.value)


def test_participant_stopping_mid_run_is_reported_and_waiting_continues(ros):
    ta, tb = ros.t("/a/out"), ros.t("/b/out")
    node = ros.node("a")
    msg = Vector3Stamped()

    def compute(k, v):
        if k <= 50:                                   # then a goes silent
            pub.publish(msg)
    part = LockstepParticipant(node, ros.loop, [], compute, dt_ns=DT, clock_topic=ros.clock)
    pub = part.create_publisher(Vector3Stamped, ta)
    make_participant(ros, "b", [InputSpec(Vector3Stamped, ta)], lambda k, v: k)
    reports = []

    def on_timeout(rep):
        reports.append(rep)
        if len(reports) == 2:
            ros.loop.stop()
    coord = Coordinator(ros.node("sim_clock"), ros.loop, [ta, tb], dt_ns=DT, timeout_s=0.25,
                        on_timeout=on_timeout, clock_topic=ros.clock)
    assert ros.loop.spin(timeout_s=10.0) == StopReason.STOPPED
    assert [r.step for r in reports] == [51, 51]          # kept waiting, reported again
    assert all(r.missing == [ta] and r.matched_publishers[ta] == 1 for r in reports)
    assert coord.completed == 50 and coord.state == "running"


def test_discovery_timeout_names_the_topic(ros):
    tn = ros.t("/nobody/out")
    Coordinator(ros.node("sim_clock"), ros.loop, [tn], dt_ns=DT, discovery_timeout_s=0.3,
                clock_topic=ros.clock)
    with pytest.raises(DiscoveryTimeout, match=tn):
        ros.loop.spin(timeout_s=5.0)


def hand_driven(ros, transport="reliable"):
    """Participant b (x of step k-1 plus 1) on input /x, driven by hand: returns (b, its output
    topic, a recorder of it, tick(k), x(stamp_ns, value))."""
    tx, tb = ros.t("/x"), ros.t("/b/out")
    drv = ros.node("driver")
    clock_pub = drv.create_publisher(Clock, ros.clock, protocol.qos_lockstep_writer())
    x_pub = drv.create_publisher(Vector3Stamped, tx, protocol.qos_lockstep_writer())
    b = make_participant(ros, "b", [InputSpec(Vector3Stamped, tx)],
                         lambda k, v: -1.0 if k == 0 else v[0].vector.x + 1, transport=transport)
    rec = Recorder(ros, [tb])
    spin_until(ros, lambda: clock_pub.get_subscription_count() >= 1
               and x_pub.get_subscription_count() >= 1 and rec.subs[0].get_publisher_count() >= 1)

    def tick(k):
        clock_pub.publish(Clock(clock=protocol.step_to_stamp(k)))

    def x(ns, value):
        m = Vector3Stamped()
        m.header.stamp = protocol.ns_to_stamp(ns)
        m.vector.x = float(value)
        x_pub.publish(m)
    return b, tb, rec, tick, x


def test_rejects_duplicate_stale_future_and_off_grid_inputs(ros):
    """Drive a participant by hand: ticks and input samples from the test, outputs recorded."""
    tx = ros.t("/x")
    b, tb, rec, tick, x = hand_driven(ros)

    def outputs(n):
        spin_until(ros, lambda: len(rec.by_step(tb)) >= n)
        return rec.by_step(tb)

    tick(0)
    assert outputs(1) == {0: -1.0}
    x(0, 10)
    tick(1)
    assert outputs(2)[1] == 11.0
    x(1 * DT, 20)
    x(1 * DT, 99)                                    # duplicate: dropped
    tick(2)
    assert outputs(3)[2] == 21.0
    x(2 * DT, 30)
    x(1 * DT, 98)                                    # another sample of a step taken: duplicate
    x(1 * DT, 20)                                    # an identical copy (a re-send): dropped silently
    x(10 * DT, 97)                                   # future: b can compute at most step 3
    x(2 * DT + 1, 96)                                # off the dt grid
    tick(3)
    tick(3)                                          # repeated tick: no recomputation
    tick(2)                                          # older than the newest tick: not sim_clock's
    assert outputs(4)[3] == 31.0
    spin_until(ros, lambda: sum(b.rejected.values()) == 4 and b.clock_rejected == 1)
    assert b.rejected == {"duplicate": 2, "stale": 0, "future": 1, "off_grid": 1, "invalid": 0}
    assert b.rejected_by_topic == {tx: {"duplicate": 2, "future": 1, "off_grid": 1}, ros.clock: {"tick": 1}}
    assert b.resent == 1
    ros.loop.spin(timeout_s=0.05)
    assert rec.by_step(tb) == {0: -1.0, 1: 11.0, 2: 21.0, 3: 31.0} and b.steps_computed == 4


def test_coordinator_counts_duplicate_outputs(ros):
    ta = ros.t("/a/out")
    node = ros.node("a")
    msg = Vector3Stamped()

    def compute(k, v):
        msg.vector.x = 1.0
        pub.publish(msg)
        msg.vector.x = 2.0
        pub.publish(msg)                               # the same step twice, with another value
    part = LockstepParticipant(node, ros.loop, [], compute, dt_ns=DT, clock_topic=ros.clock)
    pub = part.create_publisher(Vector3Stamped, ta)
    coord = Coordinator(ros.node("sim_clock"), ros.loop, [ta], dt_ns=DT, max_steps=30,
                        timeout_s=5.0, clock_topic=ros.clock)
    assert ros.loop.spin(timeout_s=10.0) == StopReason.STOPPED
    spin_until(ros, lambda: coord.required.rejected_counts().get("duplicate", {}).get(ta, 0) >= 30)
    ros.loop.spin(timeout_s=0.05)
    # steps 0..29 are duplicates -- step 0 too: a handshake repeat is ignored only when it is
    # the same sample (30 ends the run, its second sample may come after)
    assert coord.required.rejected_counts()["duplicate"][ta] in (30, 31)
    assert coord.completed == 30


def test_a_step_asked_for_during_the_handshake_counts_from_step_0(ros):
    """step(3) before the start-up handshake is complete: the run holds at step 3, three steps after
    the step it is held at once started (step 0 is the handshake's, not one of the three)."""
    ta = ros.t("/a/out")
    make_participant(ros, "a", [], lambda k, v: k)
    coord = Coordinator(ros.node("sim_clock"), ros.loop, [ta], dt_ns=DT, max_steps=40, timeout_s=5.0,
                        start_paused=True, clock_topic=ros.clock)
    assert coord.state == "discovery"
    coord.step(3)
    spin_until(ros, lambda: coord.completed == 3)
    ros.loop.spin(timeout_s=0.2)
    assert coord.completed == 3 and coord.paused and coord.k == 3


def test_pause_resume_and_step_n(ros):
    ta = ros.t("/a/out")
    a = make_participant(ros, "a", [], lambda k, v: k)
    cn = ros.node("sim_clock")
    coord = Coordinator(cn, ros.loop, [ta], dt_ns=DT, max_steps=40, timeout_s=5.0,
                        start_paused=True, clock_topic=ros.clock)
    spin_until(ros, lambda: coord.state == "running" and coord.completed == 0)
    ros.loop.spin(timeout_s=0.1)
    assert coord.completed == 0 and a.steps_computed == 1        # held after the handshake
    coord.step(5)
    spin_until(ros, lambda: coord.completed == 5)
    ros.loop.spin(timeout_s=0.1)
    assert coord.completed == 5 and coord.paused and coord.k == 5
    # the same through the services (called from another context)
    from std_srvs.srv import Trigger
    cn.set_parameters([rclpy.parameter.Parameter("step_n", value=7)])
    result = {}

    def client():
        ctx = Context()
        rclpy.init(context=ctx, domain_id=ros.domain)
        n = rclpy.create_node(f"client_{ros.uid}", context=ctx)
        try:
            from rclpy.executors import SingleThreadedExecutor
            ex = SingleThreadedExecutor(context=ctx)
            ex.add_node(n)
            cli = n.create_client(Trigger, f"/{cn.get_name()}/step")
            assert cli.wait_for_service(timeout_sec=10.0)
            fut = cli.call_async(Trigger.Request())
            ex.spin_until_future_complete(fut, timeout_sec=10.0)
            result["step"] = fut.result()
        finally:
            n.destroy_node()
            ctx.try_shutdown()
    th = threading.Thread(target=client)
    th.start()
    spin_until(ros, lambda: coord.completed == 12 and not th.is_alive(), 20.0)
    th.join()
    assert result["step"].success
    ros.loop.spin(timeout_s=0.1)
    assert coord.completed == 12 and coord.paused
    coord.pause()
    coord.resume()
    assert ros.loop.spin(timeout_s=10.0) == StopReason.STOPPED and coord.completed == 40
    assert a.steps_computed == 41


def test_free_run_paces_ticks_and_participants_follow(ros):
    ta, tb = ros.t("/a/out"), ros.t("/b/out")
    make_participant(ros, "a", [], lambda k, v: k)
    node = ros.node("b")
    got = []
    msg = Vector3Stamped()

    def compute(k, v):
        got.append((k, None if v[0] is None else protocol.stamp_to_ns(v[0].header.stamp)))
        pub.publish(msg)
    part = LockstepParticipant(node, ros.loop, [InputSpec(Vector3Stamped, ta)], compute,
                               dt_ns=DT, mode="free_run", clock_topic=ros.clock)
    pub = part.create_publisher(Vector3Stamped, tb)
    coord = Coordinator(ros.node("sim_clock"), ros.loop, [ta, tb], dt_ns=DT, max_steps=60,
                        mode="free_run", rate=2.0, clock_topic=ros.clock)
    t0 = time.monotonic()
    assert ros.loop.spin(timeout_s=20.0) == StopReason.STOPPED
    assert coord.completed == 60
    # 60 ticks at 2x real time of 1 ms: >= ~30 ms of pacing after start-up
    assert time.monotonic() - t0 >= 0.025
    ks = [k for k, _ in got]
    assert ks == sorted(set(ks)) and ks[0] == 0
    assert all(s is None or s % DT == 0 for _, s in got)


_SIGNAL_SCRIPT = r"""
import sys, time
import rclpy
from eps_sim.lockstep.loop import LeanLoop
rclpy.init(domain_id=int(sys.argv[1]))
node = rclpy.create_node("sig_" + sys.argv[2])
loop = LeanLoop(node)
t0 = [0.0]
def spinning():
    t0[0] = time.monotonic()
    print("spinning", flush=True)        # the test sends the signal once it reads this
loop.add_periodic(3600.0, spinning, first_delay_s=0.1)
reason = loop.spin()
print(reason, round(time.monotonic() - t0[0], 2), flush=True)
loop.close()
node.destroy_node()
rclpy.try_shutdown()
"""


@pytest.mark.ros
@pytest.mark.parametrize("sig, reason", [("SIGINT", StopReason.INTERRUPT),
                                         ("SIGTERM", StopReason.SHUTDOWN)])
def test_signals_end_spin_cleanly(sig, reason):
    """A signal from outside (as Ctrl-C or `kill` send it) while spin() waits ends it at once."""
    import signal
    import subprocess
    import sys
    n = next(_seq)
    env = isolated_env()
    proc = subprocess.Popen([sys.executable, "-c", _SIGNAL_SCRIPT, env["ROS_DOMAIN_ID"], f"{os.getpid()}x{n}"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        assert proc.stdout.readline().strip() == "spinning"
        proc.send_signal(getattr(signal, sig))
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    got, waited = out.split()
    assert got == reason and float(waited) < 5.0


# =============================================================================== repair (best effort)
class Lossy:
    """Stands in for a publisher handle and loses the first sample of each listed step, as a
    best-effort link may: the repair protocol has to bring it back."""

    def __init__(self, publish_raw, steps):
        self.forward = publish_raw
        self.lose = set(steps)
        self.lost = []

    def publish_raw(self, data):
        k = wire.peek_stamp_ns(data) // DT
        if k in self.lose:
            self.lose.discard(k)
            self.lost.append(k)
            return
        self.forward(data)


def test_best_effort_lockstep_repairs_lost_outputs_and_a_lost_tick(ros):
    """A's outputs of steps 50 and 51 and the tick of step 120 never arrive: sim_clock repeats the
    stalled ticks, A re-sends, and the run ends with exactly the reliable run's values, every step
    computed once, nothing counted as a rejection."""
    steps = 200
    a_topic, b_topic = ros.t("/a/out"), ros.t("/b/out")
    a = make_participant(ros, "a", [], lambda k, v: k, transport="best_effort")
    b = make_participant(ros, "b", [InputSpec(Vector3Stamped, a_topic)],
                         lambda k, v: -1.0 if k == 0 else v[0].vector.x + 1, transport="best_effort")
    lossy_a = a._publishers[0]._h = Lossy(a._publishers[0]._h.publish_raw, [50, 51])
    rec = Recorder(ros, [a_topic, b_topic])
    coord = Coordinator(ros.node("sim_clock"), ros.loop, [a_topic, b_topic], dt_ns=DT, max_steps=steps,
                        timeout_s=5.0, clock_topic=ros.clock, types={a_topic: Vector3Stamped,
                                                                      b_topic: Vector3Stamped},
                        transport="best_effort", repair_after_s=0.02)
    lossy_clock = Lossy(coord._pub_raw, [120])
    coord._pub_raw = lossy_clock.publish_raw
    assert ros.loop.spin(timeout_s=30.0) == StopReason.STOPPED
    spin_until(ros, lambda: all(len(rec.by_step(t, resends=True)) == steps + 1 for t in (a_topic, b_topic)))
    assert lossy_a.lost == [50, 51] and lossy_clock.lost == [120]
    av, bv = rec.by_step(a_topic, resends=True), rec.by_step(b_topic, resends=True)
    assert all(av[k] == k for k in range(steps + 1))
    assert bv[0] == -1.0 and all(bv[k] == av[k - 1] + 1 for k in range(1, steps + 1))
    assert a.steps_computed == b.steps_computed == steps + 1          # nothing computed twice
    stats = coord.stats()
    assert stats["repairs"] >= 3 and stats["transport"] == "best_effort"   # steps 50, 51, 120
    # a repeated tick 50 / 51 is a repeat for both (they re-send); the repeated tick 120 is the
    # first tick 120 they see (the original was lost): they compute, nothing to re-send
    assert a.resends >= 2 and b.resends >= 2
    assert sum(a.rejected.values()) == sum(b.rejected.values()) == 0
    assert coord.required.total_rejected() == 0
    assert b.resent >= 1                                  # A's re-sent step-49/50 copies, dropped silently


def test_best_effort_participant_answers_a_repeated_tick_and_still_rejects_conflicts(ros):
    """Drive a best-effort participant by hand: an identical re-send of an input is dropped
    silently, a different sample with the same stamp is a duplicate; a repeated tick makes it
    re-send its last two steps' outputs, unchanged, without computing again."""
    b, tb, rec, tick, x = hand_driven(ros, "best_effort")
    tick(0)
    spin_until(ros, lambda: len(rec.samples[tb]) >= 1)
    x(0, 10)
    tick(1)
    x(1 * DT, 20)
    spin_until(ros, lambda: len(rec.samples[tb]) >= 2)
    x(1 * DT, 20)                                     # identical re-send: dropped silently
    x(1 * DT, 99)                                     # same stamp, other content: a duplicate
    tick(2)
    spin_until(ros, lambda: len(rec.samples[tb]) >= 3)
    tick(2)                                           # repeated tick: re-send steps 1 and 2
    spin_until(ros, lambda: len(rec.samples[tb]) >= 5)
    ros.loop.spin(timeout_s=0.05)
    assert [ns // DT for ns, _ in rec.samples[tb]] == [0, 1, 2, 1, 2]
    assert rec.by_step(tb, resends=True) == {0: -1.0, 1: 11.0, 2: 21.0}
    assert b.steps_computed == 3 and b.resends == 1 and b.resent == 1 and b.clock_rejected == 0
    assert b.rejected == {"duplicate": 1, "stale": 0, "future": 0, "off_grid": 0, "invalid": 0}


def test_best_effort_participant_answers_tick0_only_once_its_inputs_have_a_publisher(ros):
    """Best-effort readers are volatile: a step-0 sample published before the reader matched is
    gone, so the first /clock 0 waits for a matched publisher on every input (the handshake
    repeats /clock 0 meanwhile)."""
    tx, tb = ros.t("/x"), ros.t("/b/out")
    b = make_participant(ros, "b", [InputSpec(Vector3Stamped, tx)],
                         lambda k, v: -1.0 if k == 0 else v[0].vector.x + 1, transport="best_effort")
    rec = Recorder(ros, [tb])
    drv = ros.node("driver")
    clock_pub = drv.create_publisher(Clock, ros.clock, protocol.qos_lockstep_writer())
    spin_until(ros, lambda: clock_pub.get_subscription_count() >= 1 and rec.subs[0].get_publisher_count() >= 1)
    for _ in range(3):
        clock_pub.publish(Clock(clock=protocol.step_to_stamp(0)))
        ros.loop.spin(timeout_s=0.05)
    assert b.deferred >= 1 and b.steps_computed == 0 and rec.samples[tb] == []
    x_pub = drv.create_publisher(Vector3Stamped, tx, protocol.qos_lockstep_writer())
    spin_until(ros, lambda: b.subscription_of(tx).get_publisher_count() >= 1)
    clock_pub.publish(Clock(clock=protocol.step_to_stamp(0)))
    spin_until(ros, lambda: len(rec.samples[tb]) >= 1)
    assert b.steps_computed == 1 and rec.by_step(tb) == {0: -1.0}
    _ = x_pub


def test_an_unknown_transport_is_refused(ros):
    node = ros.node("p")
    with pytest.raises(ValueError, match="transport must be one of"):
        LockstepParticipant(node, ros.loop, [], lambda k, v: None, dt_ns=DT, clock_topic=ros.clock,
                            transport="fast")
    with pytest.raises(ValueError, match="transport must be one of"):
        Coordinator(ros.node("sim_clock"), ros.loop, [ros.t("/a")], dt_ns=DT, clock_topic=ros.clock,
                    transport="fast")


# =============================================================================== local delivery
@pytest.mark.ros
def test_local_delivery_gives_the_same_lockstep_without_a_dds_reader_between_the_nodes():
    steps = 150
    r = Ros()
    try:
        local = run_three(r, steps, local=True)
        topics = [r.t(t) for t in ("/a/out", "/b/out", "/c/out")] + [r.clock]
        # every reader of the test's topics is served in-process: no DDS subscription is left on the graph
        assert {t: r.nodes[0].count_subscribers(t) for t in topics} == {t: 0 for t in topics}
        # readers: /a/out a, b, c, the recorder and sim_clock; /b/out a, b, both; /c/out a, both; /clock a, b, c
        assert r.loop.local_topics == {r.t("/a/out"): 5, r.t("/b/out"): 4, r.t("/c/out"): 3, r.clock: 3}
        assert all(isinstance(e.sub, LocalSubscription) for e in r.loop._local_entries)
    finally:
        r.close()
    A, B, C = _dynamics(steps)
    assert local == (A, B, C)             # the result of DDS delivery (test_deterministic_...), bit for bit


def test_local_delivery_judges_a_foreign_publishers_samples_as_over_dds(ros):
    """A topic delivered in-process that gains a publisher in another participant is watched over DDS:
    the foreign sample reaches the reader's checks (a duplicate here), this process's own samples do
    not reach it twice."""
    tx, tb = ros.t("/x"), ros.t("/b/out")
    drv = ros.node("driver")
    tick = ros.loop.add_local_source(LocalWriter(drv.create_publisher(Clock, ros.clock, protocol.qos_lockstep_writer())))
    send_x = ros.loop.add_local_source(LocalWriter(drv.create_publisher(Vector3Stamped, tx,
                                                                        protocol.qos_lockstep_writer())))
    b = make_participant(ros, "b", [InputSpec(Vector3Stamped, tx)],
                         lambda k, v: -1.0 if k == 0 else v[0].vector.x + 1)
    rec = Recorder(ros, [tb])
    ros.loop.connect_local()
    assert isinstance(b.subscription_of(tx), LocalSubscription) and drv.count_subscribers(tx) == 0

    def x(step, value):
        m = Vector3Stamped()
        m.header.stamp = protocol.step_to_stamp(step)
        m.vector.x = float(value)
        return serialize_message(m)
    tick(wire.clock_cdr(0))
    send_x(x(0, 10))
    tick(wire.clock_cdr(DT))
    spin_until(ros, lambda: len(rec.samples[tb]) == 2)
    assert rec.by_step(tb) == {0: -1.0, 1: 11.0}
    foreign = Ros.__new__(Ros)          # a second participant on the same domain: another process's view
    foreign.ctx = Context()
    rclpy.init(context=foreign.ctx, domain_id=ros.domain)
    try:
        fnode = rclpy.create_node(f"foreign_{ros.uid}", context=foreign.ctx)
        fpub = fnode.create_publisher(Vector3Stamped, tx, protocol.qos_lockstep_writer())
        spin_until(ros, lambda: fpub.get_subscription_count() >= 1)     # the loop's watch matched it
        send_x(x(1, 20))                                                 # own sample: in-process only
        tick(wire.clock_cdr(2 * DT))
        spin_until(ros, lambda: len(rec.samples[tb]) == 3)
        fpub.publish(deserialize_message(x(1, 99), Vector3Stamped))     # another sample of step 1
        spin_until(ros, lambda: b.rejected["duplicate"] == 1)
        assert b.rejected_by_topic == {tx: {"duplicate": 1}} and b.resent == 0
        assert rec.by_step(tb) == {0: -1.0, 1: 11.0, 2: 21.0}
        fnode.destroy_node()
    finally:
        foreign.ctx.try_shutdown()


def test_a_tick_ahead_names_a_second_publisher_of_the_participants_output(ros):
    """sim_clock moves on when the sample it waits for comes -- also from a second, foreign publisher of a
    participant's output; the participant then sees a tick ahead of it, and its error is that publisher's,
    on that topic (a foreign publisher of a participant's output is named so whichever of the two samples
    reached sim_clock first), not a foreign tick."""
    tb = ros.t("/b/out")
    drv = ros.node("driver")
    clock_pub = drv.create_publisher(Clock, ros.clock, protocol.qos_lockstep_writer())
    node = ros.node("b")
    msg = Vector3Stamped()
    holder = {}

    def compute(k, values):
        holder["pub"].publish(msg)
    b = LockstepParticipant(node, ros.loop, [], compute, dt_ns=DT, clock_topic=ros.clock, strict=True)
    holder["pub"] = b.create_publisher(Vector3Stamped, tb)
    foreign = ros.node("foreign_b")
    foreign.create_publisher(Vector3Stamped, tb, protocol.qos_lockstep_writer())
    spin_until(ros, lambda: clock_pub.get_subscription_count() >= 1 and node.count_publishers(tb) == 2)
    clock_pub.publish(Clock(clock=protocol.step_to_stamp(0)))
    spin_until(ros, lambda: b.steps_computed == 1)
    clock_pub.publish(Clock(clock=protocol.step_to_stamp(5)))          # ahead of step 1
    with pytest.raises(protocol.LockstepIntegrityError,
                       match=re.escape(f"foreign sample on {tb} at step 1: tick 5 came before this node published "
                                       f"step 1: sim_clock took the sample of a second publisher")) as err:
        ros.loop.spin(timeout_s=5.0)
    assert err.value.topic == tb and "foreign_b" in err.value.publishers, str(err.value)


@pytest.fixture
def clock_jumps(monkeypatch):
    """``jump(s, after_s)``: every monotonic clock reading of this process leaps ``s`` ahead ``after_s``
    from now, as a process stopped (SIGSTOP, a debugger) for ``s`` sees it on its return."""
    import threading
    real, real_s = time.monotonic_ns, time.monotonic
    offset = [0]
    monkeypatch.setattr(time, "monotonic_ns", lambda: real() + offset[0])
    monkeypatch.setattr(time, "monotonic", lambda: real_s() + offset[0] / 1e9)

    def jump(s: float, after_s: float) -> None:
        threading.Timer(after_s, lambda: offset.__setitem__(0, int(s * 1e9))).start()
    return jump


def test_time_sim_clock_did_not_run_is_not_counted_against_discovery(ros, clock_jumps):
    """Stopped for 5 s 0.2 s into its wait for a publisher (discovery timeout 0.6 s), sim_clock times out
    after 0.6 s of its own running (0.4 more after its return), not at once on its return."""
    tn = ros.t("/nobody/out")
    Coordinator(ros.node("sim_clock"), ros.loop, [tn], dt_ns=DT, discovery_timeout_s=0.6, clock_topic=ros.clock)
    clock_jumps(5.0, after_s=0.2)
    t0 = time.perf_counter()
    with pytest.raises(DiscoveryTimeout, match=tn):
        ros.loop.spin(timeout_s=20.0)
    assert time.perf_counter() - t0 > 0.5


def test_time_sim_clock_did_not_run_is_not_counted_against_a_step(ros, clock_jumps):
    """Stopped for 5 s while it waits for a step (timeout 0.4 s): the report counts only the time it ran."""
    ta, tg = ros.t("/a/out"), ros.t("/ghost/out")
    make_participant(ros, "a", [], lambda k, v: k)
    ros.node("ghost").create_publisher(Vector3Stamped, tg, protocol.qos_lockstep_writer())   # never answers
    Coordinator(ros.node("sim_clock"), ros.loop, [ta, tg], dt_ns=DT, timeout_s=0.4, handshake_timeout_s=0.4,
                on_timeout="error", clock_topic=ros.clock)
    spin_until(ros, lambda: ros.node("sim_clock").count_publishers(tg) >= 1)
    clock_jumps(5.0, after_s=0.1)
    with pytest.raises(LockstepTimeout, match=r"lockstep stalled at step 0") as ei:
        ros.loop.spin(timeout_s=20.0)
    assert 0.4 <= ei.value.report.waited_s < 2.0, ei.value.report.waited_s
