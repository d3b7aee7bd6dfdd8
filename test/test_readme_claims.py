"""README claims checked at the interface the README names them at.

* sim_clock started by hand stops with exit status 3 when a required topic stays missing for
  ``lockstep.timeout`` (the contract, "A required topic missing for lockstep.timeout ..."), and the
  line it prints names the topic and the step; with ``on_timeout: wait`` it keeps waiting and says
  so on /diagnostics (level WARN, ``timeouts``);
* /diagnostics during a run (the Topics table's row): one status ``<node>: lockstep`` a node,
  hardware_id ``eps_sim``, its message and values;
* sim_clock's services ``~/pause``, ``~/resume``, ``~/step`` (``step_n`` steps, the one parameter a
  running sim_clock takes) and ``~/set_paused``, called over ROS while it drives driver_input;
* the bad vehicle file of "Parameter files": the CLI prints the README's line;
* ``lockstep.composition: single``: driver_input and sim_clock in ONE ``composed`` process, each its
  own node with its own name, topics, services and ``-p`` arguments.

Each sim_clock here is a process of its own started as a user starts it (``sim_clock --ros-args
--params-file config/ros/sim_clock.yaml ...``: eps_sim.runner.node_command), on the test's ROS domain.
"""
from __future__ import annotations

import re
import signal
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path
from typing import Any, Callable

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import TwistStamped, Vector3Stamped
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock

from eps_sim.lockstep import protocol
from eps_sim.nodes import topics
from eps_sim.procs import spawn_child, stop_children
from eps_sim.runner import PARTICIPANTS, composed_arguments, executable, node_command, yaml_list
from eps_sim.scenario import write_variant
from eps_sim.testing.domains import domain_env
from helpers import DATA, REPO, isolated_env, run_python_m

SHORT = DATA / "short_step.yaml"          # 1 ms steps; driver_input: open loop, no inputs
DT_NS = 1_000_000
README = (REPO / "README.md").read_text(encoding="utf-8")
STALLED = "/stalled"


# ---------------------------------------------------------------------------------------- helpers
def spin_until(executor, predicate: Callable[[], bool], timeout_s: float, what: Callable[[], str],
               procs=()) -> None:
    """Spin the test's executor until ``predicate()``; fail naming ``what()`` after ``timeout_s``, or
    at once if one of ``procs`` (name, Popen, log path) exited."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        for name, proc, log in procs:
            if proc.poll() is not None:
                pytest.fail(f"{name} exited with {proc.returncode} while waiting for {what()}:\n"
                            f"{log.read_text(errors='replace')[-3000:]}", pytrace=False)
        if time.monotonic() > deadline:
            pytest.fail(f"not within {timeout_s:g} s: {what()}", pytrace=False)
        executor.spin_once(timeout_sec=0.05)


def call(executor, client, request, timeout_s: float = 20.0):
    """A service call over ROS: wait for the service, call it, spin until the response."""
    assert client.wait_for_service(timeout_sec=timeout_s), f"no service {client.srv_name}"
    future = client.call_async(request)
    spin_until(executor, future.done, timeout_s, lambda: f"a response of {client.srv_name}")
    return future.result()


class Latest:
    """The newest /clock tick (transient-local: a late subscriber gets the current time)."""

    def __init__(self, node) -> None:
        self.step = -1
        node.create_subscription(Clock, protocol.CLOCK_TOPIC, self._on_clock, protocol.qos_lockstep_writer(depth=1))

    def _on_clock(self, msg: Clock) -> None:
        self.step = max(self.step, (msg.clock.sec * protocol.NS_PER_S + msg.clock.nanosec) // DT_NS)


class Steps:
    """The steps (header stamps / dt) of every sample of a lockstep topic, each step once (a
    handshake or repair re-send is not kept); transient-local, so it holds the run from step 0."""

    def __init__(self, node, msg_type, topic: str) -> None:
        self.steps: list[int] = []
        node.create_subscription(msg_type, topic, self._on_msg, protocol.qos_recorder_reader())

    def _on_msg(self, msg) -> None:
        k = (msg.header.stamp.sec * protocol.NS_PER_S + msg.header.stamp.nanosec) // DT_NS
        if not self.steps or k > self.steps[-1]:
            self.steps.append(k)


def diagnostics(node) -> dict[str, list[tuple[Any, str, str, dict[str, str]]]]:
    """Every status on /diagnostics by its full name: (level, message, hardware_id, values)."""
    seen: dict[str, list] = defaultdict(list)

    def on_array(array: DiagnosticArray) -> None:
        for s in array.status:
            seen[s.name].append((s.level, s.message, s.hardware_id, {kv.key: kv.value for kv in s.values}))
    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_array, QoSProfile(depth=100))
    return seen


def start_sim_clock(scenario: Path, env: dict, log: Path, *params: str) -> subprocess.Popen:
    """sim_clock as a user starts it by hand (its console script, config/ros/sim_clock.yaml, the scenario)."""
    return spawn_child(node_command("sim_clock", scenario, list(params)), env=env, log_path=log)


def required(*names: str) -> str:
    return f"required_topics:={yaml_list(list(names))}"


def answer_step_0_only(ros_node) -> None:
    """A participant of ``/stalled`` that answers ``/clock 0`` (every repeat with the same sample) and
    never a later tick: the lockstep completes step 0 and then waits at step 1."""
    pub = ros_node.create_publisher(Vector3Stamped, STALLED, protocol.qos_lockstep_writer())
    sample = Vector3Stamped()                                   # stamped 0

    def on_clock(msg: Clock) -> None:
        if msg.clock.sec == 0 and msg.clock.nanosec == 0:
            pub.publish(sample)
    ros_node.create_subscription(Clock, protocol.CLOCK_TOPIC, on_clock, QoSProfile(depth=10))


def start_stalled_lockstep(ros_context, ros_node, ros_executor, tmp_path: Path, timeout_s: float,
                           on_timeout: str) -> tuple[subprocess.Popen, Path]:
    """sim_clock by hand requiring only ``/stalled``, which the test answers at step 0 only (the
    lockstep then waits at step 1), with ``lockstep.timeout`` and ``on_timeout`` as given."""
    scenario = write_variant(SHORT, tmp_path, lockstep={"timeout": timeout_s, "startup_timeout": 10.0,
                                                        "on_timeout": on_timeout})
    answer_step_0_only(ros_node)
    ros_executor.add_node(ros_node)
    log = tmp_path / "sim_clock.log"
    return start_sim_clock(scenario, domain_env(ros_context.get_domain_id()), log, required(STALLED)), log


# ------------------------------------------------------------------- 1. lockstep timeout: exit 3
@pytest.mark.ros
def test_sim_clock_stops_with_exit_status_3_naming_the_topic_and_step_missing_for_the_timeout(
        ros_context, ros_node, ros_executor, tmp_path):
    clock = Latest(ros_node)
    proc, log = start_stalled_lockstep(ros_context, ros_node, ros_executor, tmp_path, 1.0, "error")
    try:
        spin_until(ros_executor, lambda: proc.poll() is not None, 60, lambda: "sim_clock to stop")
    finally:
        stop_children([proc])
    output = log.read_text()
    assert clock.step == 1, output                              # step 0 completed: the wait was at step 1
    assert proc.returncode == 3, output
    line = re.search(r"^\[sim_clock\] error: lockstep stalled at step 1 \(t=0\.001000 s\): no sample stamped 1 "
                     rf"after (\d+\.\d+) s from {STALLED} \(1 publisher\(s\)\)$", output, re.M)
    assert line, output
    assert float(line.group(1)) >= 1.0                           # missing for (at least) lockstep.timeout


@pytest.mark.ros
def test_with_on_timeout_wait_sim_clock_keeps_waiting_and_reports_the_timeouts_on_diagnostics(
        ros_context, ros_node, ros_executor, tmp_path):
    status = diagnostics(ros_node)["sim_clock: lockstep"]
    proc, log = start_stalled_lockstep(ros_context, ros_node, ros_executor, tmp_path, 0.5, "wait")
    try:
        # a status with two timed-out steps: it went on waiting after the first timeout
        spin_until(ros_executor, lambda: status and int(status[-1][3]["timeouts"]) >= 2, 30,
                   lambda: f"sim_clock's status with 2 timeouts: {status[-1:]}", [("sim_clock", proc, log)])
        assert proc.poll() is None
    finally:
        stop_children([proc])
    level, message, hardware_id, values = status[-1]
    assert level == DiagnosticStatus.WARN and hardware_id == "eps_sim", status[-1]
    assert re.fullmatch(rf"step 0/1000 \(0 %\), \d+\.\d\dx real time, waiting for {STALLED}; \d+ step\(s\) timed out",
                        message), message
    assert values["state"] == "running" and values["step"] == "0" and values["waiting_for"] == STALLED, values
    assert f"lockstep stalled at step 1 (t=0.001000 s): no sample stamped 1 after" in log.read_text()


# ----------------------------------------------------------------------------- 2. /diagnostics
STEPPING = {
    "participant": r"step (\d+)/60000, \d+\.\d\dx real time",
    "sim_clock": r"step (\d+)/60000 \(\d+ %\), \d+\.\d\dx real time(, waiting for .*)?",
    "recorder": r"\d+ messages recorded, step (\d+) acked",
}
COMMON = {"waiting_for", "rejected"}
VALUES = {
    "participant": COMMON | {"step", "steps", "real_time_factor"},
    "sim_clock": COMMON | {"step", "steps", "real_time_factor", "state", "paused", "timeouts", "repairs"},
    "recorder": COMMON | {"messages", "acked", "bag"},
}


def kind(node: str) -> str:
    return node if node in ("sim_clock", "recorder") else "participant"


@pytest.mark.ros
def test_every_node_of_a_run_publishes_its_lockstep_status_as_the_readme_lists_it(
        ros_context, ros_node, ros_executor, tmp_path):
    """`eps-sim run` (all six nodes in one process, the recorder on): each node's status while it steps."""
    seen = diagnostics(ros_node)
    ros_executor.add_node(ros_node)
    scenario = write_variant(SHORT, tmp_path, timing={"duration": 60.0},
                             lockstep={"cpu": "none", "sched_batch": False})   # a shared machine
    out = tmp_path / "out"
    log = tmp_path / "run.log"
    run = spawn_child([sys.executable, "-m", "eps_sim.cli", "run", str(scenario), "--out", str(out), "-q"],
                      env=domain_env(ros_context.get_domain_id()), log_path=log)
    nodes = (*PARTICIPANTS, "recorder", "sim_clock")

    def stepping(name: str) -> list:
        return [s for s in seen[f"{name}: lockstep"] if (m := re.fullmatch(STEPPING[kind(name)], s[1])) and int(m[1]) > 0]
    try:
        spin_until(ros_executor, lambda: all(stepping(n) for n in nodes), 90,
                   lambda: f"a status of every node while stepping: {dict(seen)}", [("eps-sim run", run, log)])
    finally:
        run.send_signal(signal.SIGINT)               # the run is 60 s: stop it once every node reported
        try:
            run.wait(timeout=30)
        finally:
            stop_children([run])
    assert run.returncode == 130, log.read_text()
    assert set(seen) == {f"{n}: lockstep" for n in nodes}, sorted(seen)     # one status name a node
    for name in nodes:
        for level, message, hardware_id, values in seen[f"{name}: lockstep"]:
            assert level == DiagnosticStatus.OK and hardware_id == "eps_sim", (name, message)   # a clean run
            assert VALUES[kind(name)] <= values.keys(), (name, sorted(values))
            assert values["rejected"] == "0" and not any(k.startswith("rejected/") for k in values), (name, values)
        _, message, _, values = stepping(name)[-1]
        shown = re.fullmatch(STEPPING[kind(name)], message)[1]
        if name == "recorder":
            assert values["acked"] == shown and values["bag"] == str(out / "bag"), values
            assert int(values["messages"]) > 0
        else:
            assert values["step"] == shown and values["steps"] == "60000", values
            assert float(values["real_time_factor"]) > 0, values
    clock = stepping("sim_clock")[-1][3]
    assert clock["state"] == "running" and clock["paused"] == "false", clock
    assert clock["timeouts"] == "0" and int(clock["repairs"]) >= 0, clock


# ---------------------------------------------------------------------- 3. sim_clock's services
@pytest.mark.ros
def test_sim_clock_services_pause_resume_step_and_set_paused_over_ros(
        ros_context, ros_node, ros_executor, sim_nodes, tmp_path):
    from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    from std_srvs.srv import SetBool, Trigger

    scenario = write_variant(SHORT, tmp_path, timing={"duration": 60.0})
    sim_nodes(scenario, names=("driver_input",), mode="inprocess")      # the participant sim_clock drives
    clock = Latest(ros_node)
    speed = Steps(ros_node, TwistStamped, topics.SPEED_COMMAND)
    status = diagnostics(ros_node)["sim_clock: lockstep"]
    ros_executor.add_node(ros_node)
    log = tmp_path / "sim_clock.log"
    proc = start_sim_clock(scenario, domain_env(ros_context.get_domain_id()), log,
                           required(topics.SPEED_COMMAND), "start_paused:=true", "step_n:=5")
    alive = [("sim_clock", proc, log)]
    services = {name: ros_node.create_client(Trigger, f"/sim_clock/{name}") for name in ("pause", "resume", "step")}
    set_paused = ros_node.create_client(SetBool, "/sim_clock/set_paused")
    set_parameters = ros_node.create_client(SetParameters, "/sim_clock/set_parameters")

    def held_at(k: int) -> None:
        """sim_clock holds step k: it says so on /diagnostics twice, a second apart (it is alive and
        stepping could have gone on meanwhile), and neither /clock nor driver_input went past k."""
        spin_until(ros_executor, lambda: clock.step == k and speed.steps[-1:] == [k], 20,
                   lambda: f"step {k} (clock {clock.step}, speed command {speed.steps[-1:]})", alive)
        # at step 0 the handshake may still be ending in sim_clock when the test sees the step-0 command
        # (it repeats /clock 0 until it has every required topic): count the statuses from its end
        spin_until(ros_executor, lambda: bool(status) and status[-1][3]["state"] == "running", 20,
                   lambda: f"a status of the running sim_clock (last: {status[-1:]})", alive)
        before = len(status)
        spin_until(ros_executor, lambda: len(status) >= before + 2, 20, lambda: "2 statuses of sim_clock", alive)
        for _, _, _, values in status[before:]:
            assert values["step"] == str(k) and values["paused"] == "true" and values["state"] == "running", values
        assert clock.step == k and speed.steps == list(range(k + 1)), (clock.step, speed.steps[-3:])

    def runs_past(k: int) -> None:
        spin_until(ros_executor, lambda: clock.step > k + 100, 30, lambda: f"steps past {k} (at {clock.step})", alive)

    try:
        held_at(0)                                                  # start_paused: the handshake, then held
        assert call(ros_executor, services["step"], Trigger.Request()).success
        held_at(5)                                                  # step_n = 5 (-p) steps, then held again
        param = ParameterMsg(name="step_n", value=ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=7))
        result = call(ros_executor, set_parameters, SetParameters.Request(parameters=[param])).results[0]
        assert result.successful, result.reason                     # step_n: changeable while it runs
        assert call(ros_executor, services["step"], Trigger.Request()).success
        held_at(12)                                                 # each ~/step reads step_n
        response = call(ros_executor, set_paused, SetBool.Request(data=False))
        assert response.success and response.message.startswith("paused=False at step "), response
        runs_past(12)
        response = call(ros_executor, set_paused, SetBool.Request(data=True))
        paused_at = int(re.fullmatch(r"paused=True at step (\d+)", response.message)[1])
        held_at(paused_at)
        assert call(ros_executor, services["resume"], Trigger.Request()).success
        runs_past(paused_at)
        response = call(ros_executor, services["pause"], Trigger.Request())
        held_at(int(re.fullmatch(r"pausing after step (\d+)", response.message)[1]))
        assert proc.poll() is None
    finally:
        stop_children([proc])


# ---------------------------------------------------------------------- 4. a bad vehicle file
def readme_bad_vehicle_line() -> str:
    lines = re.findall(r"`(config/vehicles/bad\.yaml: [^`]+)`", README)
    assert len(lines) == 1, lines
    return lines[0]


@pytest.mark.parametrize("verb", ["batch", pytest.param("run", marks=pytest.mark.ros)])
def test_the_readmes_bad_vehicle_file_gives_the_readmes_line(tmp_path, verb):
    """"Parameter files": a vehicle file config/vehicles/bad.yaml whose body.mass is -5 (a bare number in
    the field's SI unit) is refused with the README's line, exit status 2 (bad input), nothing else printed."""
    line = readme_bad_vehicle_line()
    file, key, _reason = line.split(": ", 2)
    section, name = key.split(".")
    value = float(re.search(r"\(got (\S+)\)$", line)[1])
    vehicle = yaml.safe_load((REPO / "config" / "vehicles" / "seed000_luo2020.yaml").read_text(encoding="utf-8"))
    vehicle[section][name] = value
    (tmp_path / file).parent.mkdir(parents=True)
    (tmp_path / file).write_text(yaml.safe_dump(vehicle, sort_keys=False), encoding="utf-8")
    scenario = yaml.safe_load(SHORT.read_text(encoding="utf-8"))
    scenario["vehicle"] = file                    # found next to the scenario: the README's relative name
    (tmp_path / "scenario.yaml").write_text(yaml.safe_dump(scenario, sort_keys=False), encoding="utf-8")
    env = isolated_env() if verb == "run" else None
    proc = run_python_m("eps_sim.cli", verb, "scenario.yaml", "--out", "out", cwd=tmp_path, env=env,
                        timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr == f"eps-sim: error: {line}\n"
    assert proc.stdout == ""


# ------------------------------------------- 5. driver_input and sim_clock in one composed process
@pytest.mark.ros
def test_driver_input_and_sim_clock_in_one_composed_process_are_nodes_of_their_own(
        ros_context, ros_node, ros_executor, tmp_path):
    """README, `lockstep.composition: single`: in `composed` the nodes are "still separate ROS 2 nodes,
    each with its own name, topics, services, parameter file and the same -p arguments"."""
    from std_srvs.srv import Trigger

    steps = 500
    scenario = write_variant(SHORT, tmp_path, timing={"duration": steps * 1e-3})
    speed = Steps(ros_node, TwistStamped, topics.SPEED_COMMAND)
    values = []
    ros_node.create_subscription(TwistStamped, topics.SPEED_COMMAND, lambda m: values.append(m.twist.linear.x),
                                 protocol.qos_recorder_reader())
    end = []
    ros_node.create_subscription(DiagnosticStatus, protocol.END_OF_RUN_TOPIC, end.append, protocol.qos_end_of_run())
    status = diagnostics(ros_node)["sim_clock: lockstep"]
    ros_executor.add_node(ros_node)
    nodes = [("driver_input", []),
             ("sim_clock", [required(topics.SPEED_COMMAND), "start_paused:=true", "step_n:=3"])]
    log = tmp_path / "composed.log"
    proc = spawn_child(executable("composed") + composed_arguments(scenario, nodes),
                       env=domain_env(ros_context.get_domain_id()), log_path=log)
    alive = [("composed", proc, log)]
    try:
        def graph(what: str, node: str) -> set[str]:
            if node not in {n for n, ns in ros_node.get_node_names_and_namespaces() if ns == "/"}:
                return set()
            get = getattr(ros_node, f"get_{what}_names_and_types_by_node")
            return {name for name, _ in get(node, "/")}
        controls = {f"/sim_clock/{s}" for s in ("pause", "resume", "step", "set_paused")}
        spin_until(ros_executor, lambda: controls <= graph("service", "sim_clock")
                   and topics.SPEED_COMMAND in graph("publisher", "driver_input"), 30,
                   lambda: f"both nodes in the graph: {ros_node.get_node_names_and_namespaces()}, "
                           f"{graph('service', 'sim_clock')}, {graph('publisher', 'driver_input')}", alive)
        assert not controls & graph("service", "driver_input")            # each node its own services
        assert topics.SPEED_COMMAND not in graph("publisher", "sim_clock")    # and its own topics
        # held after the handshake (a ~/step during it would count step 0 as one of its steps)
        spin_until(ros_executor, lambda: any(v["state"] == "running" and v["paused"] == "true" for *_, v in status), 20,
                   lambda: f"sim_clock held at step 0: {status[-1:]}", alive)
        step = ros_node.create_client(Trigger, "/sim_clock/step")
        assert call(ros_executor, step, Trigger.Request()).success         # step_n:=3 reached sim_clock
        spin_until(ros_executor, lambda: speed.steps[-1:] == [3], 20, lambda: f"step 3 ({speed.steps[-1:]})", alive)
        assert call(ros_executor, ros_node.create_client(Trigger, "/sim_clock/resume"), Trigger.Request()).success
        spin_until(ros_executor, lambda: proc.poll() is not None and end and speed.steps[-1:] == [steps], 60,
                   lambda: f"the end of the run ({end}, exit {proc.poll()}, speed command {speed.steps[-1:]})")
    finally:
        stop_children([proc])
    assert proc.returncode == 0, log.read_text()
    assert end[0].level == DiagnosticStatus.OK and end[0].message == "done", end[0]
    assert {kv.key: kv.value for kv in end[0].values}["step"] == str(steps)
    assert speed.steps == list(range(steps + 1))                # driver_input answered every tick, once each
    assert set(values) == {22.222}                               # the scenario's constant speed



# ------------------------------------------------------------------- a node by hand: EPS_SIM_CPUS, _SCHED_BATCH
def thread_placement(pid: int) -> set[tuple[frozenset, bool]]:
    """(the CPUs it may run on, under SCHED_BATCH) of every thread of process ``pid``."""
    import os
    out = set()
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            out.add((frozenset(os.sched_getaffinity(int(task.name))),
                     os.sched_getscheduler(int(task.name)) == os.SCHED_BATCH))
        except OSError:
            continue                      # a thread that ended meanwhile
    return out


@pytest.mark.ros
def test_a_node_started_by_hand_takes_its_cpus_and_sched_batch_from_the_environment(ros_context, tmp_path):
    """README: "a node started by hand reads the same two variables" (EPS_SIM_CPUS, EPS_SIM_SCHED_BATCH):
    every thread of a hand-started sim_clock on the CPU named and under SCHED_BATCH; without them it keeps
    the placement it was started with."""
    from helpers import SUITE_CPUS, on_all_cpus
    chosen = SUITE_CPUS[-1]
    scenario = write_variant(SHORT, tmp_path, lockstep={"startup_timeout": 60.0})
    env = domain_env(ros_context.get_domain_id())
    with on_all_cpus():                   # (started on every CPU: the variable, not the suite's pin, places it)
        placed = start_sim_clock(scenario, dict(env, EPS_SIM_CPUS=str(chosen), EPS_SIM_SCHED_BATCH="1"),
                                 tmp_path / "placed.log", required("/nobody"))
        free = start_sim_clock(scenario, env, tmp_path / "free.log", required("/nobody"))
    try:
        want = {(frozenset({chosen}), True)}
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and thread_placement(placed.pid) != want:
            time.sleep(0.2)
        assert thread_placement(placed.pid) == want, (tmp_path / "placed.log").read_text()
        assert thread_placement(free.pid) == {(frozenset(SUITE_CPUS), False)}
    finally:
        stop_children([placed, free])


def _collected_without_ros() -> tuple[int, int]:
    """(tests, of which not marked ros) that pytest collects in test/: one collection with ``-m "not ros"``,
    whose last line says both ("1437/1654 tests collected (217 deselected)")."""
    proc = subprocess.run([sys.executable, "-m", "pytest", "test", "--collect-only", "-q", "-p", "no:cacheprovider",
                           "-p", "no:xdist", "-m", "not ros"], cwd=REPO, capture_output=True, text=True, timeout=120)
    last = proc.stdout.strip().splitlines()[-1]
    found = re.match(r"(\d+)/(\d+) tests collected", last)
    assert found, proc.stdout[-2000:] + proc.stderr[-2000:]
    return int(found.group(2)), int(found.group(1))


def test_the_readmes_test_counts_are_the_suites():
    """README's quick start and its `-m "not ros"` / `-m ros` sentence name the suite's sizes: the counts pytest collects."""
    whole = int(re.search(r"the whole test suite \((\d+) tests,", README).group(1))
    not_ros = int(re.search(r"toolkit: (\d+) tests in about", README).group(1))
    ros = int(re.search(r"simulator runs, (\d+)\); `-m \"not slow\"`", README).group(1))
    collected, collected_not_ros = _collected_without_ros()
    assert (whole, not_ros, ros) == (collected, collected_not_ros, collected - collected_not_ros)
