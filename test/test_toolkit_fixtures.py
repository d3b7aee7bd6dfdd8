"""The eps_sim pytest plugin's fixtures, used as a user would: sim_nodes in-process, sim_clock driving
them and failing by its deadline naming the topic and step, topic_capture and --eps-sim-keep-bags (in
an inner pytest session), and the isolation of ros_context with a positive control on the same domain.
"""
from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Header

from eps_sim.bag import read_messages
from eps_sim.testing.clock import required_from_names
from eps_sim.testing.harness import HarnessTimeout, isolated_context
from eps_sim.testing.sim import InProcessNodes
from eps_sim.testing.signals import assert_within_band

pytestmark = pytest.mark.ros

SCENARIO = Path(__file__).resolve().parent / "data" / "short_step.yaml"
# short_step.yaml: handwheel angle 0 until 0.2 s, a step of rise time 0.15 s to 0.4 rad; 1 ms steps
STEP_START, STEP_END, AMPLITUDE, DT_NS = 0.2, 0.35, 0.4, 1_000_000
NS = 1_000_000_000
SIM_TOPICS = ["/driver/speed_command", "/eps/motor_command", "/steering/joint_states", "/vehicle/odom"]


def watch_all(sim_clock, topics=SIM_TOPICS) -> None:
    for msg_type, topic in required_from_names(topics):
        sim_clock.watch(msg_type, topic)


def test_inprocess_nodes_run_the_scenario_step_by_step(sim_nodes, sim_clock, topic_capture):
    nodes = sim_nodes(SCENARIO, mode="inprocess")
    assert isinstance(nodes, InProcessNodes) and set(nodes.nodes) == {
        "driver_input", "eps_controller", "steering_plant", "vehicle_body"}
    watch_all(sim_clock)
    capture = topic_capture([(JointState, "/driver/handwheel_command"), (Odometry, "/vehicle/odom")])
    sim_clock.wait_for_subscribers(timeout_s=60)
    assert sim_clock.advance() == 0
    assert sim_clock.advance(400) == 400                      # ticks 0..400: 0.4 s of sim time
    sim_clock.catch_up(capture)
    nodes.check()
    assert sim_clock.now_ns == 400 * DT_NS
    for topic in capture.types:                               # one message per step, none lost, none twice
        assert capture.stamps(topic) == [k * DT_NS for k in range(401)], topic
    t = np.array(capture.stamps("/driver/handwheel_command")) * 1e-9
    angle = np.array(capture.values("/driver/handwheel_command", lambda m: m.position[0]))
    assert_within_band(t[t < STEP_START], angle[t < STEP_START], -1e-12, 1e-12)    # the scenario's step
    assert_within_band(t, angle, -1e-12, AMPLITUDE + 1e-12)
    assert_within_band(t, angle, AMPLITUDE - 1e-9, AMPLITUDE + 1e-9, after=STEP_END + 1e-6)
    yaw_rate = np.array(capture.values("/vehicle/odom", lambda m: m.twist.twist.angular.z))
    assert_within_band(t[t <= STEP_START], yaw_rate[t <= STEP_START], 0.0, 0.0)     # straight until the step,
    assert yaw_rate[-1] > 0.01                                                     # then the car turns left


def test_advance_until_stops_at_the_first_step_the_predicate_holds(sim_nodes, sim_clock):
    sim_nodes(SCENARIO, mode="inprocess")
    watch_all(sim_clock)
    sim_clock.wait_for_subscribers(timeout_s=60)

    def turning() -> bool:
        odom = sim_clock.latest.get("/vehicle/odom")
        return odom is not None and odom.twist.twist.angular.z > 0.001
    k = sim_clock.advance_until(turning, max_steps=1000)
    assert turning() and sim_clock.k == k and STEP_START * 1000 < k < 400
    with pytest.raises(HarnessTimeout, match=rf"predicate not true after 5 steps \(step {k + 5}\)"):
        sim_clock.advance_until(lambda: False, max_steps=5)


def test_a_node_that_never_publishes_fails_naming_the_topic_and_the_step(sim_nodes, sim_clock):
    sim_nodes(SCENARIO, names=("driver_input", "eps_controller", "steering_plant"), mode="inprocess")
    watch_all(sim_clock)                                       # /vehicle/odom included: no vehicle_body
    with pytest.raises(HarnessTimeout, match=r"not within 0\.5 s: discovery: .*/vehicle/odom publishers 0"):
        sim_clock.wait_for_subscribers(timeout_s=0.5)
    with pytest.raises(HarnessTimeout, match=r"step 0: no sample stamped 0 on .*/vehicle/odom"):
        sim_clock.advance_until(lambda: False, timeout_s=0.5)


def test_a_capture_that_stays_behind_fails_naming_the_topic(sim_clock, topic_capture):
    capture = topic_capture([(TwistStamped, "/nobody/publishes/this")])
    with pytest.raises(HarnessTimeout, match=r"capture behind step -1: /nobody/publishes/this at None"):
        sim_clock.catch_up(capture, timeout_s=0.2)


def stamped(step: int) -> Header:
    return Header(stamp=Time(sec=step * DT_NS // NS, nanosec=step * DT_NS % NS))


def spin_until(ros_executor, done, timeout_s: float = 10.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not done() and time.monotonic() < deadline:
        ros_executor.spin_once(timeout_sec=0.05)


def test_a_capture_keeps_what_a_transient_local_writer_sent_before_it_matched(ros_node, ros_executor,
                                                                             topic_capture):
    """Steps 0-4 are written before the capture exists (the extreme case of a reader that sees the
    publisher before the writer sees the reader): a transient-local writer hands them over, each once,
    in order, and the steps after them follow."""
    from eps_sim.lockstep import protocol
    publisher = ros_node.create_publisher(TwistStamped, "/capture/late", protocol.qos_lockstep_writer())
    for step in range(5):
        publisher.publish(TwistStamped(header=stamped(step)))
    capture = topic_capture([(TwistStamped, "/capture/late")])
    ros_executor.add_node(ros_node)
    spin_until(ros_executor, lambda: len(capture["/capture/late"]) >= 5)
    for step in range(5, 8):
        publisher.publish(TwistStamped(header=stamped(step)))
    spin_until(ros_executor, lambda: len(capture["/capture/late"]) >= 8)
    spin_until(ros_executor, lambda: False, timeout_s=0.3)     # a copy from the second reader would come now
    assert capture.stamps("/capture/late") == [step * DT_NS for step in range(8)]


def test_a_capture_keeps_a_plain_volatile_publishers_messages(ros_node, ros_executor, topic_capture):
    """A user's publisher with rclpy's default QoS (volatile) matches the capture's volatile reader."""
    publisher = ros_node.create_publisher(TwistStamped, "/capture/volatile", 10)
    capture = topic_capture([(TwistStamped, "/capture/volatile")])
    ros_executor.add_node(ros_node)
    spin_until(ros_executor, lambda: publisher.get_subscription_count() >= 1)
    assert publisher.get_subscription_count() == 1      # the transient-local reader does not match it
    for step in range(3):
        publisher.publish(TwistStamped(header=stamped(step)))
    spin_until(ros_executor, lambda: len(capture["/capture/volatile"]) >= 3)
    assert capture.stamps("/capture/volatile") == [0, DT_NS, 2 * DT_NS]


@pytest.mark.parametrize("kw, message", [
    pytest.param(dict(mode="threads"), "mode must be 'process' or 'inprocess', not 'threads'", id="bad-mode"),
    pytest.param(dict(mode="process", parameters={"x": 1.0}), "parameters are only supported in-process",
                 id="parameters-in-a-process"),
    pytest.param(dict(mode="inprocess", names=("bogus",)), "unknown simulator node 'bogus'", id="unknown-node"),
])
def test_sim_nodes_refuses_a_bad_request(sim_nodes, kw, message):
    with pytest.raises(ValueError, match=message):
        sim_nodes(SCENARIO, **kw)


def test_two_contexts_do_not_see_each_others_topics_though_discovery_works():
    """Positive control: a third context on the *same* domain as the publisher sees it (so discovery
    had time and works); only then is the other context's empty view evidence of isolation."""
    with isolated_context() as a, isolated_context() as b, isolated_context(a.get_domain_id()) as same:
        assert a.get_domain_id() != b.get_domain_id()
        publisher, other, peer = Node("a", context=a), Node("b", context=b), Node("peer", context=same)
        try:
            publisher.create_publisher(Header, "/shared_name", 10)
            deadline = time.monotonic() + 10.0
            while peer.count_publishers("/shared_name") == 0 and time.monotonic() < deadline:
                time.sleep(0.05)
            assert peer.count_publishers("/shared_name") == 1, "discovery did not work on the same domain"
            assert other.count_publishers("/shared_name") == 0
            assert "a" not in {n for n, _ns in other.get_node_names_and_namespaces()}
        finally:
            for node in (publisher, other, peer):
                node.destroy_node()


# ------------------------------------------------------------------------------- --eps-sim-keep-bags
INNER = textwrap.dedent('''
    import os
    import time
    from pathlib import Path

    from geometry_msgs.msg import Vector3Stamped


    def publish_one(request, ros_node, ros_executor, topic_capture, tmp_path):
        Path(os.environ["INNER_OUT"], request.node.name).write_text(str(tmp_path))
        cap = topic_capture([(Vector3Stamped, "/probe")])
        pub = ros_node.create_publisher(Vector3Stamped, "/probe", 10)
        deadline = time.monotonic() + 10
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            ros_executor.spin_once(timeout_sec=0.05)
        msg = Vector3Stamped()
        msg.header.stamp.nanosec = 7_000_000
        msg.vector.x = 1.5
        pub.publish(msg)
        while not cap["/probe"] and time.monotonic() < deadline:
            ros_executor.spin_once(timeout_sec=0.05)
        assert len(cap["/probe"]) == 1


    def test_passes(request, ros_node, ros_executor, topic_capture, tmp_path):
        publish_one(request, ros_node, ros_executor, topic_capture, tmp_path)


    def test_fails(request, ros_node, ros_executor, topic_capture, tmp_path):
        publish_one(request, ros_node, ros_executor, topic_capture, tmp_path)
        assert False, "fails on purpose"
''')


def inner_session(tmp_path: Path, *flags: str) -> tuple[subprocess.CompletedProcess, dict[str, Path]]:
    """Run INNER in its own pytest process; (the result, each inner test's tmp_path)."""
    work = tmp_path / "inner"
    work.mkdir()
    (work / "test_inner.py").write_text(INNER)
    env = dict(os.environ, INNER_OUT=str(work))
    proc = subprocess.run([sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "-s", "-q",
                           f"--basetemp={tmp_path / 'basetemp'}", *flags, "test_inner.py"],
                          cwd=work, env=env, capture_output=True, text=True, timeout=300)
    return proc, {name: Path((work / name).read_text()) for name in ("test_passes", "test_fails")}


def kept_bag(test_tmp: Path):
    """The messages of the bag topic_capture kept for a test (plugin.py: <tmp_path>/capture_0), or None."""
    bag = test_tmp / "capture_0"
    if not (bag / "metadata.yaml").exists():
        return None
    return [(topic, t, m.vector.x) for topic, t, m in read_messages(bag)]


@pytest.mark.parametrize("flags, kept", [
    pytest.param((), {"test_passes": False, "test_fails": True}, id="default"),
    pytest.param(("--eps-sim-keep-bags",), {"test_passes": True, "test_fails": True}, id="keep-bags"),
])
def test_keep_bags_keeps_every_capture_and_a_failing_test_keeps_its_own(tmp_path, flags, kept):
    proc, tmp_of = inner_session(tmp_path, *flags)
    assert "1 failed, 1 passed" in proc.stdout, proc.stdout + proc.stderr
    for name, keep in kept.items():
        bag = kept_bag(tmp_of[name])
        if keep:
            assert bag == [("/probe", 7_000_000, 1.5)], name
            assert f"eps_sim: kept the captured topics as a bag: {tmp_of[name] / 'capture_0'}" in proc.stdout
        else:
            assert bag is None and not (tmp_of[name] / "capture_0").exists(), name
            assert str(tmp_of[name] / "capture_0") not in proc.stdout
