"""Every node's 1 Hz status on /diagnostics (diagnostic_updater style), seen by a monitor over ROS."""
from __future__ import annotations

import time
from collections import defaultdict

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

from eps_sim.nodes import topics
from eps_sim.nodes.common import rejection_values
from eps_sim.runner import PARTICIPANTS
from eps_sim.scenario import write_variant
from eps_sim.testing.domains import domain_env
from helpers import DATA, log_tails, start_by_hand, wait_all

NODES = [*PARTICIPANTS, "recorder", "sim_clock"]


def test_rejection_values_name_topic_and_kind_and_sum_them():
    assert rejection_values({"/a": {"stale": 2, "future": 1}, "/b": {"invalid": 4}}) == {
        "rejected": "7", "rejected/a/future": "1", "rejected/a/stale": "2", "rejected/b/invalid": "4"}
    assert rejection_values({}) == {"rejected": "0"}


def monitor(ros_node, qos=None):
    """Every DiagnosticStatus on /diagnostics by node name (``<node>: lockstep``)."""
    from rclpy.qos import QoSProfile
    seen = defaultdict(list)

    def on_array(array: DiagnosticArray):
        for status in array.status:
            seen[status.name.removesuffix(": lockstep")].append(
                (status.level, status.message, {kv.key: kv.value for kv in status.values}, status.hardware_id))
    ros_node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_array, qos or QoSProfile(depth=100))
    return seen


def feed_malformed_joint_states(ros_node, ros_executor, seen, until_level):
    """After vehicle_body's first status, which must be OK (the barrier), publish joint-state samples
    without the steering's joints (stamped 0; again until one is taken) until it reports ``until_level``;
    its first status at that level."""
    from sensor_msgs.msg import JointState

    from eps_sim.lockstep import protocol
    deadline = time.monotonic() + 60
    while not seen["vehicle_body"] and time.monotonic() < deadline:
        ros_executor.spin_once(timeout_sec=0.1)
    assert seen["vehicle_body"] and seen["vehicle_body"][-1][0] == DiagnosticStatus.OK, seen["vehicle_body"]
    publisher = ros_node.create_publisher(JointState, topics.STEERING_JOINTS, protocol.qos_lockstep_writer())
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not any(level == until_level for level, *_ in seen["vehicle_body"]):
        publisher.publish(JointState())
        ros_executor.spin_once(timeout_sec=0.2)
    found = [status for status in seen["vehicle_body"] if status[0] == until_level]
    assert found, seen["vehicle_body"]
    return found[0]


@pytest.mark.ros
@pytest.mark.slow
def test_every_node_reports_its_lockstep_once_a_second(ros_context, ros_node, ros_executor, tmp_path):
    seen = monitor(ros_node)
    ros_executor.add_node(ros_node)
    variant = write_variant(DATA / "short_step.yaml", tmp_path, timing=dict(duration=4.0))
    procs = start_by_hand(variant, tmp_path / "run", domain_env(ros_context.get_domain_id()))
    deadline = time.monotonic() + 120
    while any(p.poll() is None for p in procs.values()) and time.monotonic() < deadline:
        ros_executor.spin_once(timeout_sec=0.1)
    codes = wait_all(procs, 10)
    assert codes == {name: 0 for name in procs}, log_tails(tmp_path / "run")
    assert set(NODES) <= set(seen), sorted(seen)
    for name in NODES:
        statuses = seen[name]
        assert all(hw == "eps_sim" for *_, hw in statuses)
        assert all(level == DiagnosticStatus.OK for level, *_ in statuses), (name, statuses)   # a clean run
        assert {"rejected", "step" if name != "recorder" else "acked"} <= statuses[-1][2].keys(), (name, statuses)
    running = [values for _, message, values, _ in seen["vehicle_body"] if message.startswith("step ")]
    assert running, seen["vehicle_body"]
    assert all(0 <= int(v["step"]) <= 4000 and float(v["real_time_factor"]) >= 0 for v in running)
    assert all(v["steps"] == "4000" and v["rejected"] == "0" for v in running)
    stepping = [m for _, m, _, _ in seen["sim_clock"] if "/4000 (" in m]
    assert stepping and all("x real time" in m for m in stepping), seen["sim_clock"]


@pytest.mark.ros
def test_a_participant_without_sim_clock_says_what_it_waits_for(ros_context, ros_node, ros_executor, sim_nodes):
    seen = monitor(ros_node)
    ros_executor.add_node(ros_node)
    sim_nodes("scenarios/step_steer.yaml", names=["vehicle_body"])
    deadline = time.monotonic() + 60
    while not seen["vehicle_body"] and time.monotonic() < deadline:
        ros_executor.spin_once(timeout_sec=0.1)
    level, message, values, _ = seen["vehicle_body"][0]
    assert level == DiagnosticStatus.OK and message == "waiting for sim_clock's /clock (step 0)"
    assert values["step"] == "-1" and values["waiting_for"].startswith("/clock@0")


@pytest.mark.ros
def test_a_rejected_input_is_a_warning_naming_topic_and_kind(ros_context, ros_node, ros_executor, sim_nodes):
    """vehicle_body (strict:=false: it counts instead of failing) given joint-state samples without the
    steering's joints (a malformed input): WARN, "N input messages rejected", and
    rejected/steering/joint_states/invalid = N among its values; before them, the same node said OK (the
    positive barrier of the check)."""
    seen = monitor(ros_node)
    ros_executor.add_node(ros_node)
    sim_nodes("scenarios/step_steer.yaml", names=["vehicle_body"], mode="inprocess", parameters={"strict": False})
    level, message, values, _ = feed_malformed_joint_states(ros_node, ros_executor, seen, DiagnosticStatus.WARN)
    assert message.endswith(f"; {values['rejected']} input messages rejected"), message
    assert int(values.get("rejected/steering/joint_states/invalid", 0)) >= 1, sorted(values.items())
    assert values["rejected"] == values["rejected/steering/joint_states/invalid"], sorted(values.items())


@pytest.mark.ros
def test_an_integrity_violation_is_an_error_naming_it_before_the_node_stops(ros_context, ros_node, ros_executor,
                                                                          sim_nodes):
    """vehicle_body as its own process (strict, the default) given a joint-state sample without the
    steering's joints: its last status is ERROR, "lockstep integrity violation: ..." naming the topic,
    and the process stops with exit status 4; before it, the same node said OK (the positive barrier)."""
    from eps_sim.lockstep import protocol
    seen = monitor(ros_node)
    ros_executor.add_node(ros_node)
    started = sim_nodes("scenarios/step_steer.yaml", names=["vehicle_body"])
    level, message, values, _ = feed_malformed_joint_states(ros_node, ros_executor, seen, DiagnosticStatus.ERROR)
    assert message.startswith("lockstep integrity violation:") and topics.STEERING_JOINTS in message, message
    assert started.procs["vehicle_body"].wait(timeout=30) == protocol.EXIT_INTEGRITY


@pytest.mark.ros
@pytest.mark.slow
def test_a_namespaced_runs_statuses_carry_the_namespace_on_the_absolute_topic(ros_context, ros_node, ros_executor,
                                                                              tmp_path):
    """README: only /diagnostics stays absolute, and the status names carry the namespace
    (``car1/sim_clock: lockstep``): a monitor at the root sees every node of a /car1 run so named."""
    import subprocess
    import sys

    from eps_sim.lockstep import protocol
    seen = monitor(ros_node, protocol.qos_lockstep_reader())   # transient local: a late match gets the last ones
    ros_executor.add_node(ros_node)
    # 30 s simulated: several seconds of wall time, statuses of each node after the monitor matched
    variant = write_variant(DATA / "short_step.yaml", tmp_path, timing=dict(duration=30.0))
    proc = subprocess.Popen([sys.executable, "-m", "eps_sim.cli", "-q", "run", str(variant), "--out",
                             str(tmp_path / "run"), "--namespace", "/car1", "--wall-timeout", "100"],
                            env=domain_env(ros_context.get_domain_id()), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    deadline = time.monotonic() + 120
    while proc.poll() is None and time.monotonic() < deadline:
        ros_executor.spin_once(timeout_sec=0.1)
    output = proc.communicate(timeout=30)[0]
    assert proc.returncode == 0, output
    assert {f"car1/{name}" for name in NODES} <= set(seen), sorted(seen)
    assert not set(NODES) & set(seen), sorted(seen)          # no status without the namespace
    assert any(message.startswith("step ") for _, message, _, _ in seen["car1/vehicle_body"]), seen["car1/vehicle_body"]
