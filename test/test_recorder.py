"""The recorder node mid-run: SIGKILL (then `eps-sim bag recover`) and SIGINT leave a valid bag."""
from __future__ import annotations

import signal
import subprocess
import threading
import time
from collections import defaultdict
from pathlib import Path

import pytest

from eps_sim.bag import read_bag, recover_bag
from eps_sim.bag.writer import DEFAULT_CHUNK_SIZE
from eps_sim.runner import EXIT_NODE_FAILED, run_scenario
from eps_sim.scenario import load_scenario, write_variant

from helpers import DATA, isolated_env, run_python_m

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def long_scenario(directory: Path):
    """The short step steer lasting a minute, in the file the nodes read (a Scenario changed in memory
    only would leave them running the 1 s file: the run could end before the signal)."""
    return load_scenario(write_variant(DATA / "short_step.yaml", directory, timing={"duration": 60.0}))


def when_bag_reaches(tmp_path, size_bytes, action):
    """An ``on_started`` for run_scenario: ``action(procs)`` in a thread once the bag file has
    ``size_bytes`` on disk (that far into the run); returns (on_started, done event)."""
    done = threading.Event()

    def on_started(procs):
        def later():
            mcap = tmp_path / "bag" / "bag_0.mcap"
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline and not (mcap.exists() and mcap.stat().st_size > size_bytes):
                time.sleep(0.005)
            done.set()
            action(procs)
        threading.Thread(target=later, daemon=True).start()
    return on_started, done


#: The bag's size on disk at which the recorder is signalled: past two whole chunks, so that at least one
#: chunk is complete on disk (st_size grows page by page while a chunk's one ``write`` is copied, and a
#: SIGKILL ends that write short: the chunk being written is torn, and recovery drops it, by design).
SIGNAL_AT_BYTES = 2 * DEFAULT_CHUNK_SIZE + 300_000


def signal_recorder_midrun(tmp_path, sig):
    on_started, done = when_bag_reaches(tmp_path, SIGNAL_AT_BYTES, lambda procs: procs["recorder"].send_signal(sig))
    result = run_scenario(long_scenario(tmp_path), tmp_path, env=isolated_env(), wall_timeout_s=120, on_started=on_started,
                          composition="processes")
    assert done.is_set()
    return result


def steps_per_topic(bag):
    stamps = defaultdict(list)
    for topic, t, _type, _data in read_bag(bag):
        stamps[topic].append(t)
    return stamps


def assert_contiguous_from_zero(stamps, dt_ns=1_000_000):
    assert len(stamps) == 13
    for topic, ts in stamps.items():
        assert ts == [k * dt_ns for k in range(len(ts))], topic
        assert len(ts) > 100, topic


def test_sigkill_mid_run_then_recover_keeps_every_message_up_to_the_lost_tail(tmp_path):
    result = signal_recorder_midrun(tmp_path, signal.SIGKILL)
    assert result.returncode != 0 and "recorder" in result.message  # the run reports the dead node
    assert not (tmp_path / "bag" / "metadata.yaml").exists()
    report = recover_bag(tmp_path / "bag")
    assert (tmp_path / "bag" / "metadata.yaml").exists()
    stamps = steps_per_topic(tmp_path / "bag")
    assert_contiguous_from_zero(stamps)
    assert sum(len(v) for v in stamps.values()) == sum(report.messages_per_topic.values())
    info = run_python_m("eps_sim.cli", "bag", "info", tmp_path / "bag", timeout=60)
    assert info.returncode == 0 and "/vehicle/odom" in info.stdout


def test_sigint_mid_run_closes_the_bag_cleanly(tmp_path):
    result = signal_recorder_midrun(tmp_path, signal.SIGINT)
    # the recorder stops cleanly (its own exit 0), but the run has lost a participant: reported, not silent
    assert result.returncode == EXIT_NODE_FAILED and result.failed == ["recorder"], result.message
    assert "node recorder exited early" in result.message
    assert (tmp_path / "bag" / "metadata.yaml").exists()
    assert_contiguous_from_zero(steps_per_topic(tmp_path / "bag"))


def test_recorder_refuses_to_overwrite_an_existing_bag(tmp_path):
    (tmp_path / "bag").mkdir()
    (tmp_path / "bag" / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    # the recorder itself (`eps-sim run` refuses an OUT holding a bag before it starts any node)
    from eps_sim.runner import node_command
    cmd = node_command("recorder", DATA / "short_step.yaml", [f"out:={tmp_path / 'bag'}"])
    proc = subprocess.run(cmd, env=isolated_env(), capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "exist" in proc.stdout + proc.stderr


def test_recorder_joins_the_lockstep_only_once_every_topic_is_subscribed(ros_context, ros_node, tmp_path):
    """The ack publisher appears only when every listed topic has a publisher and is subscribed, so
    sim_clock's discovery phase waits for a recorder whose DDS discovery is slow (no step-0 stall)."""
    from geometry_msgs.msg import Vector3Stamped
    from rclpy.parameter import Parameter

    from eps_sim.lockstep import protocol
    from eps_sim.recorder.node import ACK_TOPIC, RecorderNode

    topics = ["/eps_sim_test/rec_a", "/eps_sim_test/rec_b"]
    params = [Parameter("scenario_file", value="scenarios/step_steer.yaml"),
              Parameter("out", value=str(tmp_path / "bag")), Parameter("topics", value=topics)]
    recorder = RecorderNode(context=ros_context, parameter_overrides=params)
    try:
        pub_a = ros_node.create_publisher(Vector3Stamped, topics[0], protocol.qos_lockstep_writer())
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline:         # one of two topics has a publisher: not ready
            recorder.loop.spin_once(0.02)
        assert topics[0] in recorder.recorded and topics[1] in recorder.pending
        assert recorder.ack_pub is None and ros_node.count_publishers(ACK_TOPIC) == 0
        pub_b = ros_node.create_publisher(Vector3Stamped, topics[1], protocol.qos_lockstep_writer())
        deadline = time.monotonic() + 15.0
        while time.monotonic() < deadline and ros_node.count_publishers(ACK_TOPIC) == 0:
            recorder.loop.spin_once(0.02)
        assert ros_node.count_publishers(ACK_TOPIC) == 1 and not recorder.pending
        _ = (pub_a, pub_b)
    finally:
        recorder.close()


def test_a_free_running_recorder_keeps_a_step_that_arrives_after_newer_ones_and_each_step_once(
        ros_context, ros_node, tmp_path):
    """Without lockstep the recorder keeps every step it has not recorded, in whatever order they
    come (a late joiner's transient-local history can arrive after the first live samples), and
    drops a repeat of a recorded step; the bag reads in stamp order."""
    from geometry_msgs.msg import Vector3Stamped
    from rclpy.parameter import Parameter
    from rclpy.serialization import deserialize_message

    from eps_sim.lockstep import protocol
    from eps_sim.recorder.node import RecorderNode

    topic = "/eps_sim_test/free_order"
    params = [Parameter("scenario_file", value="scenarios/step_steer.yaml"), Parameter("lockstep", value=False),
              Parameter("out", value=str(tmp_path / "bag")), Parameter("topics", value=[topic])]
    recorder = RecorderNode(context=ros_context, parameter_overrides=params)
    pub = ros_node.create_publisher(Vector3Stamped, topic, protocol.qos_lockstep_writer())
    dt_ns = recorder.dt_ns

    def publish(step, x):
        msg = Vector3Stamped()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(step * dt_ns, protocol.NS_PER_S)
        msg.vector.x = x
        pub.publish(msg)

    def spin_until(until, seconds=15.0):
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline and not until():
            recorder.loop.spin_once(0.02)
    try:
        spin_until(lambda: pub.get_subscription_count() > 0)
        publish(5, 5.0)
        spin_until(lambda: recorder.counts[topic] == 1)
        for step in (3, 4, 5, 0):                 # two older steps, a repeat of 5, an older one
            publish(step, float(step) + (0.5 if step == 5 else 0.0))
        spin_until(lambda: recorder.counts[topic] == 4)
        spin_until(lambda: False, seconds=0.5)     # (the repeat of 5 would land meanwhile)
        assert recorder.counts[topic] == 4 and recorder.recorded[topic] == 5
    finally:
        recorder.close()
    got = [(t, deserialize_message(data, Vector3Stamped).vector.x) for _topic, t, _type, data in read_bag(tmp_path / "bag")]
    assert got == [(0, 0.0), (3 * dt_ns, 3.0), (4 * dt_ns, 4.0), (5 * dt_ns, 5.0)]


def test_a_recorder_held_at_a_step_while_the_clock_is_ahead_names_the_topic_it_lacks(ros_context, ros_node,
                                                                                     tmp_path, capfd):
    """sim_clock's stall names only /recorder/ack; the recorder itself says, every HELD_REPORT_S,
    which topic lacks the next step, how many publishers it has and its newest step -- and says
    nothing while /clock is not past that step (the lockstep then waits for a participant)."""
    from geometry_msgs.msg import Vector3Stamped
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock

    from eps_sim.lockstep import protocol
    from eps_sim.recorder.node import HELD_REPORT_S, RecorderNode

    topics = ["/eps_sim_test/held_a", "/eps_sim_test/held_b"]
    params = [Parameter("scenario_file", value="scenarios/step_steer.yaml"),
              Parameter("out", value=str(tmp_path / "bag")), Parameter("topics", value=topics)]
    recorder = RecorderNode(context=ros_context, parameter_overrides=params)
    pubs = [ros_node.create_publisher(Vector3Stamped, t, protocol.qos_lockstep_writer()) for t in topics]
    clock = ros_node.create_publisher(Clock, "/clock", protocol.qos_clock_writer())
    dt_ns = recorder.dt_ns

    def publish(pub, step):
        msg = Vector3Stamped()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(step * dt_ns, protocol.NS_PER_S)
        pub.publish(msg)

    def tick(step):
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(step * dt_ns, protocol.NS_PER_S)
        clock.publish(msg)

    def spin_for(seconds, until=lambda: False):
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline and not until():
            recorder.loop.spin_once(0.02)
    try:
        spin_for(15.0, until=lambda: not recorder.pending and recorder.ack_pub is not None)
        assert not recorder.pending
        for step in range(4):
            tick(step)
            for pub in pubs:
                publish(pub, step)
        publish(pubs[0], 4)                       # step 4 of held_a only
        tick(4)
        spin_for(10.0, until=lambda: recorder.acked == 3 and recorder.recorded[topics[0]] == 4)
        assert recorder.acked == 3 and recorder.recorded[topics[0]] == 4   # the barrier: all taken
        spin_for(HELD_REPORT_S + 0.5)             # /clock at step 4: the lockstep waits, no report
        assert "held at step" not in capfd.readouterr().err
        for step in range(5, 8):
            tick(step)
            publish(pubs[0], step)
        spin_for(HELD_REPORT_S + 0.5)
        err = capfd.readouterr().err
        assert "held at step 3 for" in err and "while /clock is at step 7" in err, err
        assert "no sample of step 4 yet from /eps_sim_test/held_b (1 publisher(s), newest step 3)" in err, err
        assert "held_a" not in err.split("held at step", 1)[1]
    finally:
        recorder.close()


def test_a_stalled_recorder_holds_sim_clock_within_the_lag_and_loses_nothing(tmp_path):
    """SIGSTOP the recorder mid-run for 2 s, below the scenario's 3 s step timeout: sim_clock may run at
    most ACK_LAG_STEPS ahead of it, so it waits (the run takes longer than the stop) and, once the
    recorder continues, the bag is complete. What its SHM port dropped meanwhile comes back with the
    writers' next heartbeat, every 100 ms (config/dds/fastdds_profiles.xml): with Fast DDS's 3 s the
    repair alone could outlast the timeout (lockstep/README.md, "A stopped process")."""
    from eps_sim.recorder.node import ACK_LAG_STEPS
    scenario = load_scenario(DATA / "short_step.yaml")
    assert scenario.lockstep.timeout == 3.0
    steps = scenario.timing.steps
    assert steps > 3 * ACK_LAG_STEPS

    def stop_for_2_s(procs):
        procs["recorder"].send_signal(signal.SIGSTOP)
        time.sleep(2.0)
        procs["recorder"].send_signal(signal.SIGCONT)
    on_started, stopped = when_bag_reaches(tmp_path, 50_000, stop_for_2_s)   # a first chunk is on disk
    result = run_scenario(scenario, tmp_path, env=isolated_env(), wall_timeout_s=120, on_started=on_started,
                          composition="processes")
    assert stopped.is_set() and result.returncode == 0, result.message
    stepping_wall_s = result.stats["us_per_step"] * result.stats["step"] * 1e-6
    assert stepping_wall_s > 1.9            # sim_clock was held by the stopped recorder
    stamps = steps_per_topic(tmp_path / "bag")
    assert len(stamps) == 13
    for topic, ts in stamps.items():
        assert ts == [k * 1_000_000 for k in range(steps + 1)], topic
