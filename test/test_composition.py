"""`lockstep.composition: single`: the built-in nodes in ONE process (eps_sim.nodes.composed) record the
same bag, byte for byte, as the same nodes as separate processes, with and without an external
controller; a foreign publisher, a lockstep timeout and a stop signal end a single run as they end a
run of processes: the node named, exit 4 / 3 / 128+N, every node's statistics written, the bag closed,
no process left."""
from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from eps_sim.bag import read_messages
from eps_sim.nodes import topics
from eps_sim.procs import spawn_child
from eps_sim.runner import run_scenario
from eps_sim.scenario import load_scenario, write_variant
from helpers import (DATA, EPS_SIM, assert_bag_closed_and_readable, bag_bytes, by_topic, cmdline, descendants,
                     isolated_env, long_scenario, start_foreign, stopped_on_exit, wait_gone, wait_until)

pytestmark = [pytest.mark.ros, pytest.mark.slow]

SHORT = DATA / "short_step.yaml"
CONTROLLER = Path(__file__).resolve().parents[1] / "scripts" / "external_eps_controller.py"
BUILTIN = ("driver_input", "eps_controller", "steering_plant", "vehicle_body", "recorder", "sim_clock")
WITHOUT_CONTROLLER = ("driver_input", "steering_plant", "vehicle_body")


def run(out: Path, composition: str, scenario=None, **kwargs):
    return run_scenario(scenario or load_scenario(SHORT), out, env=isolated_env(), wall_timeout_s=120,
                        composition=composition, **kwargs)


def external_controller() -> dict:
    """run_scenario's arguments for scripts/external_eps_controller.py in place of eps_controller."""
    cmd = [sys.executable, str(CONTROLLER), "--ros-args", "-p", "assist_gain:=3.0"]
    recorded = [t for t, _, publisher in topics.ALL_TOPICS if publisher != "eps_controller"] + [topics.MOTOR_COMMAND]
    return dict(participants=WITHOUT_CONTROLLER, extra_nodes=[("external_eps_controller", cmd)],
                extra_required=[topics.MOTOR_COMMAND], record_topics=recorded)


def assert_same_bags(a: Path, b: Path, steps: int) -> None:
    got, expected = by_topic(a), by_topic(b)
    assert got.keys() == expected.keys()
    for topic in expected:
        assert len(expected[topic]) == steps + 1, topic
        assert got[topic] == expected[topic], f"{topic} differs between the compositions"


def assert_one_process_ran(out: Path, members=BUILTIN, external=()) -> None:
    """One log for the built-in nodes (the composed process's), every member's statistics, the
    composition in run.json."""
    run_json = json.loads((out / "run.json").read_text())
    assert run_json["composition"] == "single"
    assert sorted(p.name for p in (out / "logs").iterdir()) == sorted(["composed.log", *(f"{e}.log" for e in external)])
    assert set(run_json["nodes"]) == set(members) - {"sim_clock"}
    assert {"step", "placement", "integrity"} <= set(run_json["sim_clock"])


@pytest.fixture(scope="module")
def processes_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("processes")
    result = run(out, "processes")
    assert result.returncode == 0, result.message
    assert json.loads((out / "run.json").read_text())["composition"] == "processes"
    return out


def test_a_single_process_records_the_bag_of_separate_processes(processes_run, tmp_path):
    result = run(tmp_path, "single")
    assert result.returncode == 0, result.message
    assert_one_process_ran(tmp_path)
    assert_same_bags(tmp_path / "bag", processes_run / "bag", load_scenario(SHORT).timing.steps)
    nodes = json.loads((tmp_path / "run.json").read_text())["nodes"]
    for name, stats in nodes.items():
        assert stats["rejected"] == {} and stats["integrity"] == [], name
    # every topic taken from its publisher in the process; the cumulative ack every 20th step, the first, the last
    steps = load_scenario(SHORT).timing.steps
    assert nodes["recorder"]["in_process"] == sorted(t for t, _, _ in topics.ALL_TOPICS)
    assert nodes["recorder"]["acked"] == steps and nodes["recorder"]["acks_published"] == steps // 20 + 1 + (steps % 20 > 0)


def test_an_external_controller_joins_a_single_process_over_dds(tmp_path):
    """The same bag as with processes, the external node's /eps/motor_command included."""
    reference = run(tmp_path / "processes", "processes", **external_controller())
    assert reference.returncode == 0, reference.message
    result = run(tmp_path / "single", "single", **external_controller())
    assert result.returncode == 0, result.message
    assert_one_process_ran(tmp_path / "single", set(WITHOUT_CONTROLLER) | {"recorder", "sim_clock"},
                           ["external_eps_controller"])
    assert_same_bags(tmp_path / "single" / "bag", tmp_path / "processes" / "bag", load_scenario(SHORT).timing.steps)


def test_a_foreign_publisher_fails_a_single_run_naming_the_node_that_saw_it(tmp_path):
    env = isolated_env()
    foreign = start_foreign(env, "motor", "same")     # a leftover controller on the same domain
    try:
        # 30 s of sim time, ~8 s of stepping in one process: time enough for the foreign node to discover
        # the run and answer its ticks (in a 4 s run, and once in a 10 s run of ~3 s, it had not before the
        # end: a clean run, exit 0)
        result = run_scenario(load_scenario(write_variant(SHORT, tmp_path, timing={"duration": 30.0})), tmp_path / "out",
                              env=env, wall_timeout_s=120, composition="single")
    finally:
        foreign.kill()          # (not stop_children: it shares pytest's process group)
        foreign.wait()
    assert result.returncode == 4, result.message
    line = result.message.splitlines()[0]
    assert line.startswith(f"lockstep integrity: {result.failed[0]}: duplicate sample on {topics.MOTOR_COMMAND}")
    assert result.failed[0] in BUILTIN and f"(node {result.failed[0]}; log" in line, line
    assert "/foreign_motor" in line, line
    out = tmp_path / "out"
    run_json = json.loads((out / "run.json").read_text())
    assert run_json["returncode"] == 4
    assert_one_process_ran(out)
    seen = run_json["nodes"].get(result.failed[0], run_json["sim_clock"])["integrity"]
    assert seen and seen[0] in line
    assert (out / "bag" / "metadata.yaml").exists()


def run_with_a_foreign_slip_publisher(tmp_path: Path, composition: str, duration_s: float):
    """The run, and whether the foreign node answered a /clock of it (it had joined the run)."""
    env = isolated_env()
    foreign = start_foreign(env, "slip", "same")
    try:
        result = run_scenario(load_scenario(write_variant(SHORT, tmp_path, timing={"duration": duration_s})),
                              tmp_path / "out", env=env, wall_timeout_s=120, composition=composition)
    finally:
        foreign.kill()
        said, _ = foreign.communicate()
    return result, "foreign publisher answered /clock" in said


def test_a_foreign_publisher_of_a_topic_only_the_recorder_reads_fails_a_single_run(tmp_path):
    """/vehicle/slip has no consumer but the recorder; in `single` the recorder takes its samples from
    the in-process publisher, and still sees a second publisher's (it then subscribes over DDS too)."""
    # 30 s of sim time: ~8 s of stepping in `single`, time for the foreign node to join (see above)
    result, _ = run_with_a_foreign_slip_publisher(tmp_path, "single", 30.0)
    assert result.returncode == 4, result.message
    line = result.message.splitlines()[0]
    assert result.failed[0] == "recorder", line
    # (the foreign sample of step k may come before the simulator's own: "future" then)
    assert any(line.startswith(f"lockstep integrity: recorder: {kind} sample on {topics.SLIP}")
               for kind in ("duplicate", "future")), line
    assert "/foreign_slip" in line, line
    run_json = json.loads((tmp_path / "out" / "run.json").read_text())
    assert run_json["nodes"]["recorder"]["integrity"][0] in line
    assert (tmp_path / "out" / "bag" / "metadata.yaml").exists()


def test_a_volatile_foreign_publisher_of_a_topic_only_the_recorder_reads_changes_nothing_in_processes(tmp_path):
    """In `processes` the recorder's readers are transient-local (see lockstep/README.md, QoS), which a
    volatile writer does not match: its samples are neither recorded nor used, the run is the clean one."""
    # 10 s of sim time (~1x real time in `processes`): the foreign node joins and answers within it, and
    # must have (else the run was clean because nothing foreign was there: the check would be vacuous)
    result, answered = run_with_a_foreign_slip_publisher(tmp_path, "processes", 10.0)
    assert result.returncode == 0, result.message
    assert answered, "the foreign node never answered a /clock of the run"
    slips = [(t, m.position[0]) for _, t, m in read_messages(tmp_path / "out" / "bag", [topics.SLIP])]
    assert [t for t, _ in slips] == [k * 1_000_000 for k in range(10_001)]
    assert 0.5 not in [x for _, x in slips]


#: a node with a publisher of /stalled (a stamped type) that never publishes
STALLED_PUBLISHER = """
import rclpy
from geometry_msgs.msg import Vector3Stamped
rclpy.init()
node = rclpy.create_node("stalled_publisher")
pub = node.create_publisher(Vector3Stamped, "/stalled", 10)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
    pass
"""


def stalled_at_step_0(tmp_path: Path) -> dict:
    """A required topic that has a publisher, which never sends step 0."""
    scenario = load_scenario(write_variant(SHORT, tmp_path, lockstep={"timeout": 2.0, "startup_timeout": 2.0}))
    return dict(scenario=scenario, extra_required=["/stalled"],
                extra_nodes=[("stalled_publisher", [sys.executable, "-c", STALLED_PUBLISHER])])


@pytest.mark.parametrize("case, expected", [
    ("unpublished", "required topics without a matched publisher after 3.0 s: /nobody"),
    ("stalled", "lockstep stalled at step 0 (t=0.000000 s): no sample stamped 0 after"),
])
def test_a_lockstep_timeout_ends_a_single_run_with_exit_3_naming_sim_clock(tmp_path, case, expected):
    if case == "unpublished":
        kwargs = dict(extra_required=["/nobody"], sim_clock_params=["discovery_timeout:=3.0"])
    else:
        kwargs = stalled_at_step_0(tmp_path)
    result = run(tmp_path / "out", "single", **kwargs)
    assert result.returncode == 3, result.message
    assert result.failed == ["sim_clock"]
    assert result.message.startswith("node sim_clock failed (exit 3)"), result.message
    assert expected in result.message
    assert case == "unpublished" or "/stalled (" in result.message
    out = tmp_path / "out"
    assert_one_process_ran(out, external=[name for name, _ in kwargs.get("extra_nodes", ())])
    assert (out / "bag" / "metadata.yaml").exists()
    assert json.loads((out / "sim_clock_stats.json").read_text())["state"] != "done"


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=lambda s: s.name)
def test_a_signal_to_a_single_run_leaves_no_process_and_a_closed_bag(sig, tmp_path):
    """SIGTERM: eps-sim run stops the composed process; SIGKILL: the kernel's parent-death signal does."""
    out = tmp_path / "out"
    cmd = [str(EPS_SIM), "run", str(long_scenario(tmp_path)), "--out", str(out), "--composition", "single"]
    with stopped_on_exit(spawn_child(cmd, env=isolated_env(), stdout=subprocess.PIPE)) as runner:
        def composed_recording() -> bool:
            return any("composed" in " ".join(cmdline(p)) for p in descendants(runner.pid)) \
                and bag_bytes(out / "bag") > 100_000
        wait_until(composed_recording, 90.0, "the composed process recording", runner)
        procs = descendants(runner.pid)
        assert len(procs) == 1, [cmdline(p) for p in procs]         # ONE process runs every node
        runner.send_signal(sig)
        output = runner.communicate(timeout=60)[0].decode()
    left, _ = wait_gone(procs)
    assert left == {}, f"left running: {[cmdline(p) for p in left]}"
    if sig == signal.SIGTERM:
        assert runner.returncode == 128 + sig, output
        assert output.strip() == f"eps-sim run: stopped by SIGTERM: every node stopped; bag closed: {out / 'bag'}"
        run_json = json.loads((out / "run.json").read_text())
        assert run_json["composition"] == "single" and set(run_json["nodes"]) == set(BUILTIN) - {"sim_clock"}
    assert_bag_closed_and_readable(out / "bag")


@pytest.mark.parametrize("args, line", [
    ([], "[composed] error: no node given; usage: composed"),
    (["sim_clock", "foo"], "[composed] error: node argument 'foo': must start with one of driver_input,"),
    (["driver_input '"], "[composed] error: node argument \"driver_input '\": No closing quotation"),
    (["sim_clock", "sim_clock"], "[composed] error: node argument 'sim_clock': sim_clock given twice"),
    (["vehicle_body --ros-args -p vehicle.body.mass:=-1.0"], "[vehicle_body] error: ROS parameters over "),
    (["driver_input --ros-args -p bad"], "[driver_input] error: bad ROS arguments: "),
    (["steering_plant --ros-args --params-file /nonexistent.yaml"],
     "[steering_plant] error: --params-file /nonexistent.yaml: "),
    (["recorder --ros-args -p out:={bag}", "vehicle_body --ros-args -p vehicle.body.mass:=-1.0"],
     "[vehicle_body] error: ROS parameters over "),
])
def test_a_bad_node_argument_of_composed_is_one_line_naming_the_node(args, line, tmp_path):
    """Exit 2, one line, no traceback; a node built before the bad one is closed (the recorder's bag too)."""
    bag = tmp_path / "bag"
    proc = subprocess.run([sys.executable, "-m", "eps_sim.nodes.composed", *(a.format(bag=bag) for a in args)],
                          env=isolated_env(), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    lines = [entry for entry in proc.stderr.splitlines() if not entry.startswith("[recorder] wrote ")]
    assert len(lines) == 1 and lines[0].startswith(line), proc.stderr
    assert (bag / "metadata.yaml").exists() == any(a.startswith("recorder") for a in args), proc.stderr
