"""Helpers the test modules share (the test directory is on sys.path: ``from helpers import ...``)."""
from __future__ import annotations

import contextlib
import json
import math
import os
import subprocess
import sys
import threading
import time
from collections import defaultdict
from pathlib import Path
from typing import Callable, Iterator, Optional

import numpy as np
import pytest
from geometry_msgs.msg import TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState

from eps_sim.bag import BagWriter, read_bag, read_messages
from eps_sim.bag.reader import deserialize, typestore_for
from eps_sim.nodes import topics
from eps_sim.runner import PARTICIPANTS, node_command, required_topics, yaml_list
from eps_sim.scenario import write_variant
from eps_sim.testing.domains import DomainLease, domain_env, reserve_domain

DATA = Path(__file__).parent / "data"
REPO = Path(__file__).resolve().parents[1]
#: The shipped assist-loss turn: the base of the fault and supervision tests.
ASSIST_LOSS = REPO / "config" / "scenarios" / "faults" / "assist_loss.yaml"
#: The two shipped vehicles: seed 000 (Luo 2020) and seed 001 (Ning 2013); conftest.py loads them once.
SEED000 = REPO / "config" / "vehicles" / "seed000_luo2020.yaml"
SEED001 = REPO / "config" / "vehicles" / "seed001_ning2013.yaml"
#: The CPUs the suite was started on (conftest pins each pytest-xdist worker to one of them).
SUITE_CPUS: tuple[int, ...] = tuple(sorted(os.sched_getaffinity(0)))


def pin_to_one_cpu(worker: str, workers: int) -> None:
    """Pin this pytest-xdist worker (``gw<i>`` of ``workers``) and what it starts to CPU i of
    :data:`SUITE_CPUS`, when there is one CPU per worker: each worker then has a CPU of its own, like a
    one-CPU machine (the lockstep of a run keeps its wake-ups on one CPU, see runner.placement),
    instead of two workers' runs crowding the same "last" CPU."""
    if workers > 1 and len(SUITE_CPUS) >= workers:
        os.sched_setaffinity(0, {SUITE_CPUS[int(worker.removeprefix("gw")) % len(SUITE_CPUS)]})


@contextlib.contextmanager
def on_all_cpus() -> Iterator[None]:
    """Run the block (and what it starts) on every CPU of :data:`SUITE_CPUS`, as without pytest-xdist."""
    pinned = os.sched_getaffinity(0)
    os.sched_setaffinity(0, SUITE_CPUS)
    try:
        yield
    finally:
        os.sched_setaffinity(0, pinned)


def fault_scenario(tmp_path: Path, faults, name: str = "faulted.yaml", controller: Optional[Path] = None,
                   **changes) -> Path:
    """The shipped assist-loss turn with ``faults`` instead of its own (None: none), its vehicle and
    ``controller`` (default: its own) as absolute paths, and the top-level ``changes``, as a file."""
    import yaml
    data = yaml.safe_load(ASSIST_LOSS.read_text(encoding="utf-8"))
    data["vehicle"] = str(SEED000)
    data["controller"] = str(controller or REPO / "config" / "controllers" / "column_eps_default.yaml")
    if faults is None:
        data.pop("faults")
    else:
        data["faults"] = faults
    data.update(changes)
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path

def doc_golden(name: str, doc: Path = REPO / "docs" / "STABILITY.md"):
    """The numbers a document states for ``name`` (written ``0.0496 / 0.0566<!-- golden NAME -->``), as a
    pytest.approx to the document's own rounding (half a unit of each number's last digit): the document
    is the one source of its numbers, a test reads them instead of restating them."""
    import re

    number = r"[-+]?\d[\d.]*(?:[eE][-+]?\d+)?"
    found = re.findall(rf"((?:{number}\s*/\s*)*{number})<!-- golden {re.escape(name)} -->",
                       doc.read_text(encoding="utf-8"))
    if len(found) != 1:
        raise LookupError(f"{doc}: {len(found)} goldens named {name!r} (need one)")
    texts = [t.strip() for t in found[0].split("/")]
    values = [float(t) for t in texts]
    half_units = [0.5 * 10.0 ** -len(t.split(".")[1]) if "." in t else 0.5 for t in texts]
    approx = [pytest.approx(v, abs=h * (1 + 1e-9)) for v, h in zip(values, half_units)]
    return approx[0] if len(approx) == 1 else approx


_test_leases: list[DomainLease] = []


def isolated_env() -> dict:
    """The environment for a child process on a ROS domain reserved until the current test ends.

    conftest.py releases the reservation after the test's teardown (a module-scoped fixture's
    reservation: after the first test that used it; its runs are over by then).
    """
    lease = reserve_domain()
    _test_leases.append(lease)
    return domain_env(lease.domain_id)


def release_test_domains() -> None:
    """Give back every domain :func:`isolated_env` reserved."""
    while _test_leases:
        _test_leases.pop().release()


def by_topic(bag: Path, canonical: bool = False) -> dict[str, list[tuple[int, bytes]]]:
    """Messages per topic; ``canonical`` re-serializes them with zeroed CDR padding.

    Fast CDR (the RMW's serializer) leaves the alignment padding bytes of a message
    uninitialised, so two runs with identical field values can differ in those bytes only.
    """
    store = typestore_for(bag) if canonical else None
    out: dict[str, list[tuple[int, bytes]]] = defaultdict(list)
    for topic, t, msgtype, data in read_bag(bag):
        data = bytes(data)
        if store is not None:
            data = bytes(store.serialize_cdr(deserialize(store, data, msgtype), msgtype))
        out[topic].append((t, data))
    return out


def signals_from_bag(bag: Path) -> dict[str, np.ndarray]:
    s: dict[str, list[float]] = defaultdict(list)
    for topic, _t, msg in read_messages(bag, [topics.ODOM, topics.STEERING_JOINTS, topics.MOTOR_COMMAND,
                                              topics.STEERING_AXIS_MOMENT, topics.HANDWHEEL_COMMAND]):
        if topic == topics.ODOM:
            s["vehicle.r"].append(msg.twist.twist.angular.z)
            s["vehicle.v"].append(msg.twist.twist.linear.y)
            s["vehicle.y"].append(msg.pose.pose.position.y)
        elif topic == topics.STEERING_JOINTS:
            s["plant.theta_h"].append(msg.position[0])
            s["plant.theta_c"].append(msg.position[1])
            s["plant.road_wheel_angle"].append(msg.position[3])
            s["plant.torsion_bar_torque"].append(msg.effort[1])
        elif topic == topics.MOTOR_COMMAND:
            s["controller.motor_command"].append(msg.effort[0])
        elif topic == topics.STEERING_AXIS_MOMENT:
            s["vehicle.steering_axis_moment"].append(msg.wrench.torque.z)
    return {k: np.asarray(v) for k, v in s.items()}


def start_by_hand(scenario_path: Path, out: Path, env: dict) -> dict[str, subprocess.Popen]:
    """The nodes as a user starts them (`ros2 run eps_sim NODE --ros-args ...`): no runner to stop them."""
    logs = out / "logs"
    logs.mkdir(parents=True)
    nodes = [(name, []) for name in PARTICIPANTS]
    nodes.append(("recorder", [f"out:={out / 'bag'}"]))
    nodes.append(("sim_clock", [f"required_topics:={yaml_list(required_topics(PARTICIPANTS))}"]))
    return {name: subprocess.Popen(node_command(name, scenario_path, params), env=env,
                                   stdout=open(logs / f"{name}.log", "w"), stderr=subprocess.STDOUT)
            for name, params in nodes}


def log_tails(out: Path, lines: int = 15) -> str:
    """The last lines of every node's log under out/logs (start_by_hand), for a failure message."""
    return "\n".join(f"== {log.name}\n" + "\n".join(log.read_text().splitlines()[-lines:])
                     for log in sorted((out / "logs").glob("*.log")))


def wait_all(procs: dict[str, subprocess.Popen], timeout_s: float) -> dict[str, Optional[int]]:
    """Each process's exit status, None for one still running after timeout_s (then killed)."""
    deadline = time.monotonic() + timeout_s
    codes: dict[str, Optional[int]] = {}
    try:
        for name, p in procs.items():
            try:
                codes[name] = p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                codes[name] = None
        return codes
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait()


# ---------------------------------------------------------------------------------------------
# Processes, by pid (a pid counts as the same process only with the same start time), and runs
# signalled or faulted midway (test_run_faults, test_composition, test_integrity)
# ---------------------------------------------------------------------------------------------

EPS_SIM = Path(sys.executable).parent / "eps-sim"
#: how long the nodes of a killed parent may take to exit [s]
PROMPTLY_S = 15.0
FOREIGN = DATA / "foreign_publisher.py"


def proc_table() -> dict[int, tuple[int, str, int]]:
    """pid -> (parent pid, state, start time) of every process."""
    table = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2:].split()
        table[int(entry)] = (int(fields[1]), fields[0], int(fields[19]))
    return table


def descendants(pid: int) -> dict[int, int]:
    """pid -> start time of every process below ``pid``."""
    table = proc_table()
    children: dict[int, list[int]] = {}
    for p, (ppid, _, _) in table.items():
        children.setdefault(ppid, []).append(p)
    found, todo = {}, list(children.get(pid, []))
    while todo:
        p = todo.pop()
        found[p] = table[p][2]
        todo += children.get(p, [])
    return found


def cmdline(pid: int) -> list[str]:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace").split("\0")
    except OSError:
        return []


def alive(procs: dict[int, int]) -> dict[int, int]:
    """Those of ``procs`` still running (not gone, not a zombie, not a reused pid)."""
    table = proc_table()
    return {p: t for p, t in procs.items() if p in table and table[p][2] == t and table[p][1] != "Z"}


def wait_gone(procs: dict[int, int], timeout_s: float = PROMPTLY_S) -> tuple[dict[int, int], float]:
    """(those still alive after at most ``timeout_s``, seconds it took)."""
    t0 = time.monotonic()
    while alive(procs) and time.monotonic() - t0 < timeout_s:
        time.sleep(0.05)
    return alive(procs), time.monotonic() - t0


def wait_until(predicate: Callable[[], bool], timeout_s: float, what: str, proc: subprocess.Popen) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if proc.poll() is not None:
            out = proc.stdout.read() if proc.stdout else ""
            pytest.fail(f"{what}: the process ended first (exit {proc.returncode}): {out}")
        if time.monotonic() > deadline:
            pytest.fail(f"{what}: not within {timeout_s} s")
        time.sleep(0.05)


def bag_bytes(bag: Path) -> int:
    return sum(f.stat().st_size for f in bag.glob("*.mcap")) if bag.is_dir() else 0


@contextlib.contextmanager
def stopped_on_exit(proc: subprocess.Popen) -> Iterator[subprocess.Popen]:
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def long_scenario(tmp_path: Path) -> Path:
    """The short step steer lasting a minute: the run is still going when it is signalled."""
    return write_variant(DATA / "short_step.yaml", tmp_path, timing={"duration": 60.0})


def assert_bag_closed_and_readable(bag: Path) -> int:
    assert (bag / "metadata.yaml").exists(), f"{bag}: not closed (no metadata.yaml)"
    n = sum(1 for _ in read_bag(bag))
    assert n > 1000
    return n


def start_foreign(env: dict, *args: str) -> subprocess.Popen:
    """test/data/foreign_publisher.py with ``args`` on ``env``'s domain, once it says it is up."""
    proc = subprocess.Popen([sys.executable, str(FOREIGN), *args], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    said = []
    # lines before it may be the middleware's log (e.g. Fast DDS's "RTPS_TRANSPORT_SHM Error ... open_and_lock_file
    # failed" on a loaded machine, after which it goes on over UDP); what comes after is not read
    for line in proc.stdout:
        if line.strip() == "foreign publisher up":
            return proc
        said.append(line)
    raise AssertionError(f"the foreign publisher ended before it was up: {''.join(said)}")


# ---------------------------------------------------------------------------------------------
# Bags of the five standard message types (test_bag, test_bag_faults)
# ---------------------------------------------------------------------------------------------

NS = 1_000_000_000
DT = 1_000_000                      # 1 kHz

TOPICS = {
    "/joint_states": ("sensor_msgs/msg/JointState", JointState),
    "/odom": ("nav_msgs/msg/Odometry", Odometry),
    "/tyre_fl/wrench": ("geometry_msgs/msg/WrenchStamped", WrenchStamped),
    "/clock": ("rosgraph_msgs/msg/Clock", Clock),
    "/imu": ("sensor_msgs/msg/Imu", Imu),
}


def _stamp(st, t_ns):
    st.sec, st.nanosec = divmod(t_ns, NS)


def make_msg(topic: str, k: int):
    """Message k of ``topic`` (distinct values everywhere, non-empty arrays)."""
    t = k * DT
    x = 0.001 * k
    if topic == "/joint_states":
        m = JointState()
        _stamp(m.header.stamp, t)
        m.header.frame_id = "base_link"
        m.name = ["steering_column", "pinion", "motor"]
        m.position = [x, 2 * x, -x]
        m.velocity = [1.0 + x, 2.0, 3.0]
        m.effort = [0.5, -0.25 * k, 1e-3]
    elif topic == "/odom":
        m = Odometry()
        _stamp(m.header.stamp, t)
        m.header.frame_id = "odom"
        m.child_frame_id = "base_link"
        m.pose.pose.position.x = 20.0 * x
        m.pose.pose.position.y = math.sin(x)
        m.pose.pose.orientation.z = math.sin(x / 2)
        m.pose.pose.orientation.w = math.cos(x / 2)
        m.pose.covariance = [float(i) + x for i in range(36)]
        m.twist.twist.linear.x = 20.0
        m.twist.twist.angular.z = 0.1 * x
        m.twist.covariance = [float(-i) for i in range(36)]
    elif topic == "/tyre_fl/wrench":
        m = WrenchStamped()
        _stamp(m.header.stamp, t)
        m.header.frame_id = "tyre_fl"
        m.wrench.force.x, m.wrench.force.y, m.wrench.force.z = 100.0 + k, -2500.0 * x, 4000.0
        m.wrench.torque.z = 12.5 - x
    elif topic == "/clock":
        m = Clock()
        _stamp(m.clock, t)
    else:
        m = Imu()
        _stamp(m.header.stamp, t)
        m.header.frame_id = "imu_link"
        m.orientation.w = 1.0
        m.angular_velocity.z = 0.1 * x
        m.linear_acceleration.y = 3.0 * x
        m.orientation_covariance = [0.01 * i for i in range(9)]
        m.linear_acceleration_covariance = [-1.0] + [0.0] * 8
    return m


def write_standard_bag(path: Path, n: int = 400, **kw):
    """A bag with the five standard types at 1 kHz; returns {topic: [(t, msg, cdr), ...]}."""
    kw.setdefault("flush_interval_messages", 300)
    kw.setdefault("custom_data", {"scenario": "step_steer", "seed": "3", "flag": "true"})
    sent = {topic: [] for topic in TOPICS}
    with BagWriter(path, **kw) as w:
        for topic, (typ, _cls) in TOPICS.items():
            w.add_topic(topic, typ)
        for k in range(n):
            for topic in TOPICS:
                msg = make_msg(topic, k)
                data = serialize_message(msg)
                w.write(topic, k * DT, data)
                sent[topic].append((k * DT, msg, data))
    return sent


# ---------------------------------------------------------------------------------------------
# Oracle bags: two topics, five steps, one message changed (test_toolkit_oracle, test_toolkit_readme)
# ---------------------------------------------------------------------------------------------

JOINTS, SPEED = "/steering/joint_states", "/driver/speed_command"
ORACLE_TYPES = {JOINTS: "sensor_msgs/msg/JointState", SPEED: "geometry_msgs/msg/TwistStamped"}
DT_NS = DT                   # 1 kHz
STEPS = 5


def joint_state(k: int) -> JointState:
    m = JointState(name=["handwheel", "column"], position=[k / 10, k / 5], velocity=[1.0, 2.0],
                   effort=[0.5 * k, -1.0])
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * DT_NS, 1_000_000_000)
    m.header.frame_id = "steering"
    return m


def speed(k: int) -> TwistStamped:
    m = TwistStamped()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * DT_NS, 1_000_000_000)
    m.twist.linear.x = 22.222
    return m


Edit = Callable[[str, int, object], Optional[object]]


def write_bag(path: Path, edit: Optional[Edit] = None, steps: int = STEPS) -> Path:
    """Steps 0..steps-1 of both topics, log time = header stamp; ``edit(topic, k, msg)`` may change a
    message in place or return None to leave it out."""
    with BagWriter(path) as writer:
        for topic, type_name in ORACLE_TYPES.items():
            writer.add_topic(topic, type_name)
        for k in range(steps):
            for topic, make in ((JOINTS, joint_state), (SPEED, speed)):
                msg = make(k)
                if edit is not None and edit(topic, k, msg) is None:
                    continue
                writer.write(topic, k * DT_NS, serialize_message(msg))
    return path


def at(topic: str, k: int, change: Callable[[object], None]) -> Edit:
    """An edit that applies ``change`` to the message of ``topic`` at step ``k``."""
    def edit(t: str, i: int, msg: object) -> object:
        if (t, i) == (topic, k):
            change(msg)
        return msg
    return edit


def set_position_1(value: float) -> Callable[[JointState], None]:
    def change(m: JointState) -> None:
        m.position = [m.position[0], value]
    return change


# ---------------------------------------------------------------------------------------------
# Step responses with a closed form (test_toolkit_signals, test_toolkit_readme)
# ---------------------------------------------------------------------------------------------

SIGNAL_DT = 1e-3                    # [s]
STEP_AT = 0.2
TAU = 0.05
WN = 20.0


def time_axis(duration: float) -> np.ndarray:
    return np.arange(round(duration / SIGNAL_DT) + 1) * SIGNAL_DT


def first_order(t: np.ndarray, tau: float = TAU, step_at: float = STEP_AT) -> np.ndarray:
    s = np.maximum(t - step_at, 0.0)
    return 1.0 - np.exp(-s / tau)


def second_order_formula(s, zeta: float, wn: float = WN):
    wd = wn * math.sqrt(1.0 - zeta * zeta)
    return 1.0 - np.exp(-zeta * wn * s) * (np.cos(wd * s) + zeta / math.sqrt(1.0 - zeta * zeta) * np.sin(wd * s))


_cli_server: Optional[subprocess.Popen] = None


def _server() -> subprocess.Popen:
    global _cli_server
    if _cli_server is None or _cli_server.poll() is not None:
        _cli_server = subprocess.Popen([sys.executable, str(Path(__file__).with_name("cli_server.py"))],
                                       stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, bufsize=1)
    return _cli_server


def eps_sim(*args, timeout: float = 300, env: Optional[dict] = None) -> subprocess.CompletedProcess:
    """The ``eps-sim`` command with ``args`` (:func:`run_python_m` of eps_sim.cli): its streams and exit status."""
    return run_python_m("eps_sim.cli", *args, timeout=timeout, env=env)


def run_python_m(module: str, *args, timeout: float = 300, env: Optional[dict] = None,
                 cwd: Optional[Path] = None, input: Optional[str] = None) -> subprocess.CompletedProcess:
    """What ``subprocess.run([python, "-m", module, *args], capture_output=True, text=True, timeout=...)``
    returns, from a process that ``cli_server.py`` forks with eps_sim already imported: a command costs
    its own work, not the interpreter's start-up again. The child is a process of its own (streams, exit
    status, working directory, environment: ``os.environ`` at the call unless given). A test of what a
    process start itself does (start-up time, signals) uses ``subprocess``."""
    import select
    import signal
    import tempfile
    argv = [sys.executable, "-m", module, *map(str, args)]
    with tempfile.TemporaryDirectory(prefix="eps_sim_cli_") as tmp:
        files = {name: Path(tmp, name) for name in ("stdin", "stdout", "stderr")}
        for name, path in files.items():
            path.write_text(input or "" if name == "stdin" else "", encoding="utf-8")
        server = _server()
        server.stdin.write(json.dumps({"module": module, "args": argv[3:], "cwd": str(cwd or os.getcwd()),
                                       "env": dict(os.environ if env is None else env),
                                       **{name: str(path) for name, path in files.items()}}) + "\n")
        pid = int(server.stdout.readline())
        status = None
        try:
            if select.select([server.stdout], [], [], timeout)[0]:
                status = int(server.stdout.readline())
        finally:
            if status is None:                       # timed out, or the test was interrupted
                os.kill(pid, signal.SIGKILL)
                int(server.stdout.readline())
        out, err = (files[name].read_text(encoding="utf-8", errors="replace") for name in ("stdout", "stderr"))
        if status is None:
            raise subprocess.TimeoutExpired(argv, timeout, output=out, stderr=err)
        return subprocess.CompletedProcess(argv, os.waitstatus_to_exitcode(status), out, err)


def when_bag_grows(out: Path, action, min_bytes: int = 50_000):
    """``on_started`` hook: run ``action()`` in a thread once the bag's first chunks are on disk
    (the lockstep is then well under way)."""
    def hook(_procs):
        def wait_then_act():
            t0 = time.monotonic()
            while time.monotonic() - t0 < 60 and not any(
                    f.stat().st_size > min_bytes for f in (out / "bag").glob("*.mcap")):
                time.sleep(0.005)
            action()
        threading.Thread(target=wait_then_act, daemon=True).start()
    return hook
