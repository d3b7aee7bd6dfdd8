"""The bag player: selection/offset/remap/QoS, pacing, errors, and the three modes end to end --
free replay, lockstep participant of a live sim_clock (re-simulation, record -> replay -> record),
lockstep clock owner feeding an external controller."""
from __future__ import annotations

import argparse
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import TwistStamped
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from eps_sim.bag import BagWriter, QosProfile, read_bag, read_messages
from eps_sim.lockstep import protocol
from eps_sim.lockstep.loop import LeanLoop
from eps_sim.nodes import topics
from eps_sim.player import (PlayerError, ReplayOptions, add_replay_parser, build_plan, coerce_options,
                            shift_stamp)
from eps_sim.wire import peek_stamp_ns, restamp
from eps_sim.player.core import BagPlayer
from eps_sim.runner import NodeProcess, node_command, run_scenario, stop_all
from eps_sim.scenario import load_scenario
from eps_sim.testing.harness import isolated_context

from helpers import DATA, by_topic, isolated_env

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "external_eps_controller.py"
PLAYER = [sys.executable, "-m", "eps_sim.player.node"]
DT = 1_000_000
LOCKSTEP_QOS = QosProfile(reliability="reliable", durability="transient_local")
VOLATILE_QOS = QosProfile(reliability="reliable", durability="volatile")
DRIVER = [topics.HANDWHEEL_COMMAND, topics.SPEED_COMMAND]


# ---------------------------------------------------------------------------------------------
# bags
# ---------------------------------------------------------------------------------------------
def write_synthetic_bag(path: Path, steps: int = 1000, dt_ns: int = DT) -> Path:
    """/a/joints (JointState, position [k]) and /b/twist (TwistStamped, linear.x = k) at every step,
    /c/volatile (JointState) every 10th step with volatile QoS; stamps = log times = k*dt."""
    with BagWriter(path, custom_data={"dt_ns": str(dt_ns)}) as w:
        w.add_topic("/a/joints", "sensor_msgs/msg/JointState", qos=LOCKSTEP_QOS)
        w.add_topic("/b/twist", "geometry_msgs/msg/TwistStamped", qos=LOCKSTEP_QOS)
        w.add_topic("/c/volatile", "sensor_msgs/msg/JointState", qos=VOLATILE_QOS)
        for k in range(steps + 1):
            t = k * dt_ns
            js = JointState(name=["j"], position=[float(k)])
            js.header.stamp.sec, js.header.stamp.nanosec = divmod(t, 10**9)
            tw = TwistStamped()
            tw.header.stamp = js.header.stamp
            tw.twist.linear.x = float(k)
            w.write("/b/twist", t, serialize_message(tw))     # written before /a: order comes from the plan
            w.write("/a/joints", t, serialize_message(js))
            if k % 10 == 0:
                w.write("/c/volatile", t, serialize_message(js))
    return path


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory) -> Path:
    return write_synthetic_bag(tmp_path_factory.mktemp("syn") / "bag")


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """The short step steer run by the live simulator and recorded (OUT/bag)."""
    scenario = load_scenario(DATA / "short_step.yaml")
    out = tmp_path_factory.mktemp("orig")
    result = run_scenario(scenario, out, env=isolated_env(), wall_timeout_s=120)
    assert result.returncode == 0, result.message
    return scenario, out / "bag"


def values(bag: Path, topic: str, field) -> np.ndarray:
    return np.array([field(msg) for _topic, _t, msg in read_messages(bag, [topic])])


# ---------------------------------------------------------------------------------------------
# the plan (no ROS)
# ---------------------------------------------------------------------------------------------
def test_selection_order_remap_and_last_topic(synthetic):
    plan = build_plan(ReplayOptions(bag=str(synthetic)))
    assert [t.name for t in plan.topics] == ["/a/joints", "/b/twist", "/c/volatile"]   # by name
    assert plan.dt_ns == DT and plan.last_step == 1000
    plan = build_plan(ReplayOptions(bag=str(synthetic), topics=["/b/twist", "/a/joints"]))
    assert [t.name for t in plan.topics] == ["/b/twist", "/a/joints"]                 # include-list order
    assert plan.last_topic == "/a/joints"
    t0, msgs = next(plan.groups())
    assert t0 == 0 and [t.name for t, _ in msgs] == ["/b/twist", "/a/joints"]
    plan = build_plan(ReplayOptions(bag=str(synthetic), regex="^/(a|c)/"))
    assert [t.name for t in plan.topics] == ["/a/joints", "/c/volatile"]
    plan = build_plan(ReplayOptions(bag=str(synthetic), exclude_regex="volatile", exclude_topics=["/b/twist"]))
    assert [t.name for t in plan.topics] == ["/a/joints"]
    assert {t for _, msgs in plan.groups() for t in {x.name for x, _ in msgs}} == {"/a/joints"}
    plan = build_plan(ReplayOptions(bag=str(synthetic), remap=["/a/joints:=/x/joints", "b/twist:=/y"]))
    assert {t.name: t.out for t in plan.topics} == {"/a/joints": "/x/joints", "/b/twist": "/y",
                                                   "/c/volatile": "/c/volatile"}
    assert plan.last_topic == "/c/volatile"


def test_start_offset_and_duration_skip_messages(synthetic):
    plan = build_plan(ReplayOptions(bag=str(synthetic), start_offset=0.25, duration=0.1))
    groups = list(plan.groups())
    assert [t for t, _ in groups] == [k * DT for k in range(250, 351)]
    for t, msgs in groups:                                          # free replay: bytes as recorded
        assert all(peek_stamp_ns(data) == t for _, data in msgs)
    # lockstep: step 0 = bag 0.25 s, restamped to k*dt; the content is the bag's
    plan = build_plan(ReplayOptions(bag=str(synthetic), start_offset=0.25, lockstep=True, topics=["/a/joints"]))
    steps = list(plan.steps())
    assert [k for k, _ in steps] == list(range(0, 751)) and plan.last_step == 750
    for k, [(topic, data)] in steps[:5] + steps[-5:]:
        msg = deserialize_message(data, JointState)
        assert protocol.stamp_to_ns(msg.header.stamp) == k * DT and msg.position[0] == 250 + k
    # an offset between two steps: step 0 is the next grid point
    plan = build_plan(ReplayOptions(bag=str(synthetic), start_offset=0.0105, lockstep=True))
    assert plan.base_ns == 11 * DT
    assert deserialize_message(next(plan.steps())[1][0][1], JointState).position[0] == 11


@pytest.mark.parametrize("options, message", [
    (dict(topics=["/nope"]), "no topic(s) /nope"),
    (dict(remap=["/a/joints:=/b/twist"]), "both be published on /b/twist"),
    (dict(remap=["/a/joints"]), "expected old:=new"),
    (dict(remap=["/nope:=/x"]), "no topic /nope"),
    (dict(regex="("), "not a valid regular expression"),
    (dict(exclude_regex="."), "leaves no topic"),
    (dict(start_offset=5.0), "beyond the bag's end"),
    (dict(lockstep=True, loop=True), "loop is for free replay only"),
    (dict(lockstep=True, rate=2.0), "rate paces free replay only"),
    (dict(own_clock=True), "own_clock needs lockstep"),
    (dict(lockstep=True, own_clock=True), "needs required topics"),
    (dict(required=["/x"]), "own-clock mode only"),
    (dict(remap=["/a/joints:=/clock"]), "cannot be published on /clock"),
])
def test_bad_options_are_rejected_with_the_reason(synthetic, options, message):
    with pytest.raises(PlayerError, match=message.replace("(", r"\(").replace(")", r"\)")):
        build_plan(ReplayOptions(bag=str(synthetic), **options))


def test_option_coercion_cli_and_ros_parameter_values():
    o = coerce_options({"bag": "b", "rate": "max", "topics": "/a", "qos_depth": "5", "loop": "true",
                        "start_offset": 1})
    assert (o.rate, o.topics, o.qos_depth, o.loop, o.start_offset) == (0.0, ("/a",), 5, True, 1.0)
    with pytest.raises(PlayerError, match="rate: expected a number"):
        coerce_options({"rate": "fast"})
    with pytest.raises(PlayerError, match="start_offset: must be"):
        coerce_options({"start_offset": -1})


@pytest.mark.ros
def test_missing_or_empty_bag_is_one_line_exit_2(tmp_path, capsys):
    empty = tmp_path / "empty"
    with BagWriter(empty) as w:
        w.add_topic("/a", "sensor_msgs/msg/JointState")
    for bag, why in ((tmp_path / "missing", "no such bag directory"), (empty, "holds no messages")):
        proc = subprocess.run(PLAYER + [str(bag)], capture_output=True, text=True, timeout=60,
                              env=isolated_env())
        assert proc.returncode == 2, proc.stderr
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and why in lines[0] and str(bag) in lines[0], proc.stderr
    # `eps-sim replay` (the subparser eps_sim/cli.py registers) says the same
    parser = argparse.ArgumentParser(prog="eps-sim")
    add_replay_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["replay", str(tmp_path / "missing"), "--rate", "2"])
    capsys.readouterr()
    assert args.func(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("eps-sim replay: error: ") and "no such bag" in err[0], err


@pytest.mark.ros
def test_options_as_ros_parameters_and_command_line_wins(synthetic, tmp_path):
    params = tmp_path / "player.yaml"
    params.write_text(f"""bag_player:
  ros__parameters:
    bag: {synthetic}
    rate: max
    topics: ["/a/joints", "/c/volatile"]
    duration: 0.05
""")
    proc = subprocess.run(PLAYER + ["--topics", "/b/twist", "--ros-args", "--params-file", str(params)],
                          capture_output=True, text=True, timeout=60, env=isolated_env())
    assert proc.returncode == 0, proc.stderr
    assert "as fast as possible" in proc.stderr and "topics: /b/twist [" in proc.stderr, proc.stderr
    assert "done: 51 messages in 51 time groups" in proc.stderr, proc.stderr


# ---------------------------------------------------------------------------------------------
# free replay, in-process
# ---------------------------------------------------------------------------------------------
def make_player(ctx, **options):
    node = Node("bag_player_test", context=ctx)
    loop = LeanLoop(node, gc_freeze=False)
    return node, loop, BagPlayer(node, loop, build_plan(ReplayOptions(**options)))


@pytest.mark.ros
def test_rate_factor_paces_on_the_wall_clock(synthetic):
    with isolated_context() as ctx:
        node, loop, player = make_player(ctx, bag=str(synthetic), rate=2.0, topics=["/a/joints"])
        t0 = time.perf_counter()
        player.run(timeout_s=10)
        assert player.done
        wall = time.perf_counter() - t0
        assert 0.45 < player.t_last - player.t_first < 0.9, player.t_last - player.t_first   # 1 s bag at 2x
        assert wall < 3.0
        assert player.published == {"/a/joints": 1001} and player.clock_published == 1001
        loop.close()
        node, loop, player = make_player(ctx, bag=str(synthetic), rate=0.0)
        player.run(timeout_s=10)
        assert player.done
        assert player.t_last - player.t_first < 0.4            # max: much faster than real time
        assert sum(player.published.values()) == 2 * 1001 + 101
        loop.close()
        node, loop, player = make_player(ctx, bag=str(synthetic), rate=0.0, loop=True, duration=0.01)
        player.start()
        loop.spin(until=lambda: player.loops >= 3, timeout_s=10)
        assert player.loops >= 3 and not player.done
        loop.close()


@pytest.mark.ros
def test_free_replay_publishes_selection_remapped_with_recorded_qos(synthetic):
    """What arrives is the bag's bytes, on the new name, with the recorded QoS; /clock from bag time."""
    expected = [bytes(d) for _tp, t, _ty, d in read_bag(synthetic, ["/a/joints"]) if 100 * DT <= t <= 300 * DT]
    with isolated_context() as ctx:
        sub_node = Node("listener", context=ctx)
        node, loop, player = make_player(ctx, bag=str(synthetic), rate=0.0, start_offset=0.1, duration=0.2,
                                         topics=["/a/joints", "/c/volatile"], remap=["/a/joints:=/x/joints"])
        loop.add_node(sub_node)
        got = {"/x/joints": [], "/a/joints": [], "/b/twist": [], "/clock": []}
        for topic, cls in (("/x/joints", JointState), ("/a/joints", JointState), ("/b/twist", TwistStamped),
                           ("/clock", Clock)):
            loop.add_subscription(sub_node, cls, topic, got[topic].append, protocol.qos_lockstep_reader(2000),
                                  raw=True)
        infos = {t: sub_node.get_publishers_info_by_topic(t) for t in ("/x/joints", "/c/volatile")}
        assert infos["/x/joints"][0].qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
        assert infos["/x/joints"][0].qos_profile.reliability == ReliabilityPolicy.RELIABLE
        assert infos["/c/volatile"][0].qos_profile.durability == DurabilityPolicy.VOLATILE
        assert sub_node.count_publishers("/a/joints") == 0 and sub_node.count_publishers("/b/twist") == 0
        player.run(timeout_s=10)
        assert player.done
        loop.spin(until=lambda: len(got["/x/joints"]) >= 201 and len(got["/clock"]) >= 201, timeout_s=10)
        assert [bytes(b) for b in got["/x/joints"]] == expected
        assert [peek_stamp_ns(bytes(b)) for b in got["/clock"]] == [k * DT for k in range(100, 301)]
        assert got["/a/joints"] == [] and got["/b/twist"] == []
        loop.close()


# ---------------------------------------------------------------------------------------------
# lockstep participant of a live sim_clock
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("namespace", ["/", "/car1"])
def test_resimulation_from_recorded_driver_inputs_gives_the_original_run(recorded, tmp_path, namespace):
    """Also into a namespace: the player publishes the bag's (root) names relative to its own."""
    scenario, orig = recorded
    cmd = PLAYER + [str(orig), "--lockstep", "--topics", *DRIVER, "--ros-args", "-r", f"__ns:={namespace}"]
    result = run_scenario(scenario, tmp_path, participants=("eps_controller", "steering_plant", "vehicle_body"),
                          extra_nodes=[("bag_player", cmd)], extra_required=[topics.SPEED_COMMAND],
                          env=isolated_env(), wall_timeout_s=120, namespace=namespace)
    assert result.returncode == 0, result.message
    a, b = by_topic(orig, canonical=True), by_topic(tmp_path / "bag", canonical=True)
    assert sorted(a) == sorted(b)
    for topic in [topics.ODOM, topics.STEERING_JOINTS, topics.MOTOR_COMMAND] + sorted(a):
        assert len(b[topic]) == scenario.timing.steps + 1, topic
        assert a[topic] == b[topic], f"{topic}: the re-simulation differs from the original run"
    r = values(tmp_path / "bag", topics.ODOM, lambda m: m.twist.twist.angular.z)
    assert np.max(np.abs(r)) > 0.05                                # and the car did turn


def test_record_replay_record_gives_identical_payloads(recorded, tmp_path):
    scenario, orig = recorded
    last = build_plan(ReplayOptions(bag=str(orig), lockstep=True)).last_topic
    result = run_scenario(scenario, tmp_path, participants=(), extra_nodes=[("bag_player", PLAYER + [str(orig),
                          "--lockstep"])], extra_required=[last], env=isolated_env(), wall_timeout_s=120)
    assert result.returncode == 0, result.message
    a, b = by_topic(orig, canonical=True), by_topic(tmp_path / "bag", canonical=True)
    assert sorted(a) == sorted(b) == sorted(t for t, _, _ in topics.ALL_TOPICS)
    for topic in a:
        assert a[topic] == b[topic], f"{topic}: record -> replay -> record changed it"
    # and the replay offered the recorded QoS (the new bag recorded what the player offered)
    from eps_sim.bag import bag_summary
    qos = {t.name: t.offered_qos_profiles for t in bag_summary(tmp_path / "bag").topics}
    assert all(p[0].reliability == "reliable" and p[0].durability == "transient_local" for p in qos.values())


# ---------------------------------------------------------------------------------------------
# lockstep clock owner: recorded sensor topics into an external controller, no sim_clock
# ---------------------------------------------------------------------------------------------
def test_own_clock_feeds_recorded_joint_states_to_the_external_controller(recorded, tmp_path):
    scenario, orig = recorded
    env = isolated_env()
    env.setdefault("PYTHONUNBUFFERED", "1")
    logs = tmp_path / "logs"
    logs.mkdir()
    out = tmp_path / "bag"
    commands = {
        "external_eps_controller": [sys.executable, str(SCRIPT), "--ros-args", "-p", "assist_gain:=3.0"],
        "recorder": node_command("recorder", scenario.path, [
            f"out:={out}", f"topics:=['{topics.STEERING_JOINTS}', '{topics.MOTOR_COMMAND}']"]),
        "bag_player": PLAYER + [str(orig), "--lockstep", "--own-clock", "--topics", topics.STEERING_JOINTS,
                                "--required", topics.MOTOR_COMMAND, "/recorder/ack"],
    }
    procs = []
    try:
        for name, cmd in commands.items():
            with open(logs / f"{name}.log", "wb") as log:
                procs.append(NodeProcess(name, subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env,
                                                                start_new_session=True), logs / f"{name}.log"))
        player = procs[-1]
        try:
            code = player.popen.wait(timeout=120)
        except subprocess.TimeoutExpired:
            code = None
        assert code == 0, player.tail(20)
        assert all(p.popen.poll() is None for p in procs[:-1]), [p.tail() for p in procs]
    finally:
        stop_all(procs)
    assert procs[1].popen.returncode in (0, -signal.SIGINT), procs[1].tail()
    n = scenario.timing.steps + 1
    torsion = values(orig, topics.STEERING_JOINTS, lambda m: m.effort[1])
    replayed = values(out, topics.STEERING_JOINTS, lambda m: m.effort[1])
    command = values(out, topics.MOTOR_COMMAND, lambda m: m.effort[0])
    stamps = [t for _tp, t, _ty, _d in read_bag(out, [topics.MOTOR_COMMAND])]
    assert len(torsion) == len(replayed) == len(command) == n
    assert stamps == [k * DT for k in range(n)]
    assert np.array_equal(replayed, torsion)
    # the controller's rule, for every step: command k = clip(3 * torsion(k-1) / 0.6), command 0 = 0
    assert command[0] == 0.0
    assert np.array_equal(command[1:], np.clip(3.0 * torsion[:-1] / 0.6, -60.0, 60.0))
    assert np.max(np.abs(command)) > 1.0


@pytest.mark.ros
def test_own_clock_times_out_naming_the_missing_topic(synthetic):
    env = isolated_env()
    proc = subprocess.run(PLAYER + [str(synthetic), "--lockstep", "--own-clock", "--required", "/nobody",
                                    "--discovery-timeout", "1"], capture_output=True, text=True, timeout=60, env=env)
    assert proc.returncode == 3, proc.stderr
    assert "/nobody" in proc.stderr



def test_restamp_rewrites_only_the_header_stamp():
    msg = JointState(name=["j"], position=[1.5], effort=[-2.0])
    msg.header.stamp.sec, msg.header.stamp.nanosec = 3, 250_000_000
    msg.header.frame_id = "f"
    data = serialize_message(msg)
    assert peek_stamp_ns(data) == 3_250_000_000
    out = restamp(data, 1_000_001)
    back = deserialize_message(out, JointState)
    assert protocol.stamp_to_ns(back.header.stamp) == 1_000_001
    assert (back.name, list(back.position), list(back.effort), back.header.frame_id) == (["j"], [1.5], [-2.0], "f")
    assert shift_stamp(data, 3_250_000_000, 250_000_000) == restamp(data, 3_000_000_000)
    assert shift_stamp(data, 7, 5) == data                      # stamp != log time: left as recorded
    pl_cdr = b"\x00\x03" + data[2:]                             # parameter-list encapsulation: not touched
    assert peek_stamp_ns(pl_cdr) is None and restamp(pl_cdr, 0) == pl_cdr
