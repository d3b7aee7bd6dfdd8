"""The pytest toolkit itself (eps_sim.testing, the `pytest11` plugin): deadlines, clean-up, isolation."""
from __future__ import annotations

import os
import time
from pathlib import Path

import pytest
from geometry_msgs.msg import TwistStamped
from rclpy.node import Node
from std_msgs.msg import Header

from eps_sim.testing.clock import SteppedClock
from eps_sim.testing.domains import reserve_domain
from eps_sim.testing.harness import HarnessTimeout, isolated_context

pytest_plugins = ["pytester"]


def test_plugin_is_registered_through_the_entry_point(pytestconfig):
    assert pytestconfig.pluginmanager.has_plugin("eps_sim")


def test_a_hung_participant_fails_within_the_deadline_naming_the_topic(sim_clock):
    sim_clock.watch(TwistStamped, "/nobody/publishes/this")
    t0 = time.monotonic()
    with pytest.raises(HarnessTimeout, match=r"step 0: .*?/nobody/publishes/this"):
        sim_clock.advance(timeout_s=0.5)
    assert time.monotonic() - t0 < 3.0


def test_stepped_clock_advances_a_participant_step_by_step(ros_context, ros_node, ros_executor):
    """A minimal participant (answers each tick with a PointStamped stamped k) driven by the clock."""
    from geometry_msgs.msg import PointStamped
    from rosgraph_msgs.msg import Clock
    answer = Node("answer", context=ros_context)
    pub = answer.create_publisher(PointStamped, "/answer", 10)

    def on_tick(m):
        out = PointStamped()
        out.header.stamp = m.clock
        out.point.x = m.clock.nanosec * 1e-9
        pub.publish(out)
    answer.create_subscription(Clock, "/clock", on_tick, 10)
    ros_executor.add_node(answer)
    ros_executor.add_node(ros_node)
    clock = SteppedClock(ros_node, ros_executor, [(PointStamped, "/answer")], dt=0.001)
    clock.wait_for_subscribers()
    assert clock.advance() == 0
    assert clock.advance(5) == 5
    assert clock.latest["/answer"].point.x == pytest.approx(0.005)
    k = clock.advance_until(lambda: clock.latest["/answer"].point.x >= 0.0095)
    assert k == 10
    answer.destroy_node()


def test_stepped_clock_repeats_a_stalled_tick_like_sim_clock(ros_context, ros_node, ros_executor):
    """A participant that never sees the first tick 3 (lost on a best-effort link): the clock
    repeats it after repair_after_s and the run goes on; without repair the step times out."""
    from geometry_msgs.msg import PointStamped
    from rosgraph_msgs.msg import Clock
    answer = Node("lossy", context=ros_context)
    pub = answer.create_publisher(PointStamped, "/answer", 10)
    lost = []

    def on_tick(m):
        k = round(m.clock.nanosec * 1e-6)
        if k in (3, 7) and k not in lost:
            lost.append(k)
            return
        out = PointStamped()
        out.header.stamp = m.clock
        pub.publish(out)
    answer.create_subscription(Clock, "/clock", on_tick, 10)
    ros_executor.add_node(answer)
    ros_executor.add_node(ros_node)
    clock = SteppedClock(ros_node, ros_executor, [(PointStamped, "/answer")], dt=0.001, repair_after_s=0.02)
    clock.wait_for_subscribers()
    assert clock.advance(5) == 4 and lost == [3] and clock.repeated >= 1
    clock.repair_after_s = None
    with pytest.raises(HarnessTimeout, match=r"step 7: no sample stamped 7 on /answer"):
        clock.advance(5, timeout_s=0.3)
    answer.destroy_node()


@pytest.mark.ros
def test_two_tests_do_not_see_each_others_topics():
    with isolated_context() as a, isolated_context() as b:
        assert a.get_domain_id() != b.get_domain_id()
        na, nb = Node("a", context=a), Node("b", context=b)
        na.create_publisher(Header, "/shared_name", 10)
        time.sleep(0.5)
        assert nb.count_publishers("/shared_name") == 0
        assert na.count_publishers("/shared_name") == 1
        na.destroy_node()
        nb.destroy_node()


#: A participant of another process on the domain of argv[1]: the names of the nodes it sees once it
#: has seen those of argv[2:] (nodes alive there: the positive barrier that discovery ran), within 10 s.
_PROBE = """
import json, sys, time
from rclpy.node import Node
from eps_sim.testing.harness import isolated_context
with isolated_context(int(sys.argv[1])) as ctx:
    probe = Node("probe", context=ctx)
    deadline = time.monotonic() + 10.0
    names = set()
    while not set(sys.argv[2:]) <= names and time.monotonic() < deadline:
        time.sleep(0.1)
        names = {n for n, _ns in probe.get_node_names_and_namespaces()}
    time.sleep(1.0)          # one more look, a second later
    print(json.dumps(sorted(n for n, _ns in probe.get_node_names_and_namespaces())))
"""


def _node_names_seen(domain: int, *barrier: str) -> set[str]:
    import json
    import subprocess
    import sys
    proc = subprocess.run([sys.executable, "-c", _PROBE, str(domain), *barrier], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0, proc.stderr
    names = set(json.loads(proc.stdout)) - {"probe"}
    assert set(barrier) <= names, f"another process on domain {domain} never saw {barrier}: it saw {names}"
    return names


def _left_alive(ctx, name: str) -> Node:
    """A node in a reference cycle, its handles pinned by a LeanLoop whose spin froze it (gc.freeze)."""
    from eps_sim.lockstep.loop import LeanLoop
    node = Node(name, context=ctx)
    loop = LeanLoop(node)
    loop.add_subscription(node, Header, "/left_alive", lambda message: None, 10)
    node.cycle = (node, loop)
    loop.spin(timeout_s=0.05)
    return node


@pytest.mark.ros
def test_a_node_still_alive_when_its_isolated_context_ends_is_gone_from_the_domain():
    """A test's node that it neither destroys nor whose loop it closes, and still references, must not
    outlive the test's context: the next test to reserve the domain would see it on its graph and take
    its transient-local samples. The control, the same node on a context only shut down, stays (and is
    the barrier: once another process sees it, it would see the other too)."""
    import rclpy
    kept = []
    with isolated_context() as ctx:
        domain = ctx.get_domain_id()
        kept.append(_left_alive(ctx, "left_alive"))
        control_ctx = rclpy.Context()
        rclpy.init(context=control_ctx, domain_id=domain)
        kept.append(_left_alive(control_ctx, "control"))
        rclpy.try_shutdown(context=control_ctx)
        _node_names_seen(domain, "left_alive", "control")
    try:
        with reserve_domain([domain]):
            seen_after = _node_names_seen(domain, "control")
        assert seen_after == {"control"}, seen_after
        assert kept[0].context is ctx       # referenced all along: destroyed, not collected
    finally:
        kept[1].cycle[1].close()
        kept[1].destroy_node()


INNER_TEST = '''
import os, time
from pathlib import Path

def test_inner_fails(ros_context, sim_nodes, ros_node):
    nodes = sim_nodes("scenarios/step_steer.yaml", names=("vehicle_body", "steering_plant"), mode="process")
    Path(os.environ["EPS_SIM_TEST_OUT"], "pids").write_text(" ".join(str(p.pid) for p in nodes.procs.values()))
    Path(os.environ["EPS_SIM_TEST_OUT"], "domain").write_text(str(ros_context.get_domain_id()))
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and ros_node.count_publishers("/vehicle/odom") == 0:
        time.sleep(0.1)
    assert ros_node.count_publishers("/vehicle/odom") == 1
    assert False, "this test fails on purpose"
'''


@pytest.mark.ros
def test_a_failing_test_still_cleans_up_processes_nodes_and_context(pytester, tmp_path, monkeypatch):
    monkeypatch.setenv("EPS_SIM_TEST_OUT", str(tmp_path))
    pytester.makepyfile(test_inner=INNER_TEST)
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider")
    result.assert_outcomes(failed=1)
    pids = [int(p) for p in (tmp_path / "pids").read_text().split()]
    assert len(pids) == 2
    for pid in pids:  # reaped: gone from the process table
        assert not Path(f"/proc/{pid}").exists(), f"process {pid} leaked"
    domain = int((tmp_path / "domain").read_text())
    with reserve_domain([domain]), isolated_context(domain) as ctx:   # the inner run gave it back
        probe = Node("probe", context=ctx)
        time.sleep(1.0)
        names = {n for n, _ns in probe.get_node_names_and_namespaces()} - {"probe"}
        probe.destroy_node()
    assert names == set(), f"nodes left on the graph: {names}"


@pytest.mark.ros
def test_capture_is_kept_as_a_bag_for_a_failing_test(pytester, tmp_path, monkeypatch):
    monkeypatch.setenv("EPS_SIM_TEST_OUT", str(tmp_path))
    pytester.makepyfile(test_capture='''
import os, time
from pathlib import Path
from geometry_msgs.msg import Vector3Stamped

def test_capture_fails(ros_node, topic_capture, ros_executor, tmp_path):
    cap = topic_capture([(Vector3Stamped, "/probe")])
    pub = ros_node.create_publisher(Vector3Stamped, "/probe", 10)
    deadline = time.monotonic() + 5
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        ros_executor.spin_once(timeout_sec=0.05)
    pub.publish(Vector3Stamped())
    while not cap["/probe"] and time.monotonic() < deadline:
        ros_executor.spin_once(timeout_sec=0.05)
    Path(os.environ["EPS_SIM_TEST_OUT"], "tmp").write_text(str(tmp_path))
    assert False
''')
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider", "-s")
    result.assert_outcomes(failed=1)
    inner_tmp = Path((tmp_path / "tmp").read_text())
    assert (inner_tmp / "capture_0" / "metadata.yaml").exists()
    result.stdout.fnmatch_lines(["*kept the captured topics as a bag*"])


_ = os
