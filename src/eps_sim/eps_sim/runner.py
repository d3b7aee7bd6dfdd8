"""`eps-sim run`: every node of a scenario as its own OS process, run to the end, stopped cleanly.

Each node is started with its ROS parameter file from config/ros/ and the scenario as
``scenario_file``; sim_clock ends the run after the scenario's duration and exits 0. Then the
participants get SIGINT (then SIGTERM, then SIGKILL if they hang). A node that exits non-zero
or dies early fails the run, and the error names it. Ctrl-C stops everything the same way.
Logs go to ``OUT/logs/<node>.log``; sim_clock's statistics to ``OUT/run.json``.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping, Optional, Sequence

from . import paths
from .scenario import Scenario

PARTICIPANTS = ("driver_input", "eps_controller", "steering_plant", "vehicle_body")
#: modules of the executables that do not live in eps_sim.nodes (for running without the console scripts)
NODE_MODULES = {"recorder": "eps_sim.recorder.node", "bag_player": "eps_sim.player.node"}
STOP_GRACE_S = 5.0


class RunError(RuntimeError):
    """A node failed; the message names it and points at its log."""


@dataclass
class NodeProcess:
    name: str
    popen: subprocess.Popen
    log_path: Path
    expected_exit: bool = False

    def tail(self, lines: int = 8) -> str:
        try:
            text = self.log_path.read_text(errors="replace").strip().splitlines()
        except OSError:
            return ""
        return "\n".join(text[-lines:])


@dataclass
class RunResult:
    returncode: int
    stats: dict = field(default_factory=dict)
    failed: list[str] = field(default_factory=list)
    message: str = ""


def node_command(name: str, scenario_path: Path, extra_params: Sequence[str] = ()) -> list[str]:
    """The command line of one node: the console script in this Python's bin, else ``-m``."""
    exe = Path(sys.executable).parent / name
    module = NODE_MODULES.get(name, f"eps_sim.nodes.{name}")
    base = [str(exe)] if exe.exists() else [sys.executable, "-m", module]
    params_file = paths.config_dir() / "ros" / f"{name}.yaml"
    cmd = base + ["--ros-args"]
    if params_file.exists():
        cmd += ["--params-file", str(params_file)]
    cmd += ["-p", f"scenario_file:={paths.resolve(scenario_path).resolve()}"]
    for p in extra_params:
        cmd += ["-p", p]
    return cmd


def required_topics(participants: Sequence[str], extra: Sequence[str] = (), record: bool = True) -> list[str]:
    """sim_clock's required list: each built-in participant's last topic, the extras, the recorder's
    ack (allowed to lag, see eps_sim.recorder.node.ACK_LAG_STEPS)."""
    from .nodes.topics import PARTICIPANT_TOPICS
    from .recorder.node import ACK_REQUIREMENT
    req = [PARTICIPANT_TOPICS[p] for p in participants if p in PARTICIPANT_TOPICS] + list(extra)
    return req + ([ACK_REQUIREMENT] if record else [])


#: nodes that are not on the lockstep's critical path (the recorder acks with a lag)
OFF_CRITICAL_PATH = ("recorder",)


def placement(name: str, scenario: Scenario, cpus: Sequence[int], environment: Mapping[str, str]) -> dict[str, str]:
    """Environment additions that place node ``name`` (read by eps_sim.lockstep.loop.LeanLoop).

    Measured on the 2-vCPU VM this was developed on: a wake-up of a thread on the *other* CPU costs
    ~50 us (inter-processor interrupt, halted vCPU), one on the same CPU ~3 us; a lockstep step is a
    chain of such wake-ups. So with ``lockstep.cpu: auto`` and at least two CPUs, sim_clock and every
    participant (external ones included) share ONE CPU -- the last the launcher may use -- and the
    recorder, which acks with a lag and is off the critical path, gets the others. ``lockstep.
    sched_batch`` puts the lockstep processes under SCHED_BATCH. Variables already set in the
    environment (``EPS_SIM_CPUS``, ``EPS_SIM_SCHED_BATCH``) are the user's choice and win."""
    options = scenario.lockstep
    lockstep_node = name not in OFF_CRITICAL_PATH
    out: dict[str, str] = {}
    if options.cpu == "auto" and len(cpus) >= 2 and "EPS_SIM_CPUS" not in environment:
        chosen = cpus[-1:] if lockstep_node else cpus[:-1]
        out["EPS_SIM_CPUS"] = ",".join(str(c) for c in chosen)
    if options.sched_batch and lockstep_node and "EPS_SIM_SCHED_BATCH" not in environment:
        out["EPS_SIM_SCHED_BATCH"] = "1"
    return out


def yaml_list(items: Sequence[str]) -> str:
    return "[" + ", ".join(f"'{i}'" for i in items) + "]"


def run_scenario(scenario: Scenario, out: Path, *, participants: Sequence[str] = PARTICIPANTS,
                 extra_nodes: Sequence[tuple[str, list[str]]] = (), extra_required: Sequence[str] = (),
                 record: bool = True, record_topics: Optional[Sequence[str]] = None,
                 overwrite: bool = False, env: Optional[dict] = None,
                 wall_timeout_s: Optional[float] = None, sim_clock_params: Sequence[str] = (),
                 on_started: Optional[Callable[[dict[str, subprocess.Popen]], None]] = None) -> RunResult:
    """Run the scenario's nodes as processes, with the recorder writing ``OUT/bag`` (``record``).

    ``extra_nodes`` are (name, argv) of other processes (e.g. an external controller) and
    ``extra_required`` the topics sim_clock must wait for from them; ``on_started`` receives the
    processes by node name once all are started (tests use it to kill one). Where the processes
    run is the scenario's ``lockstep.cpu`` / ``lockstep.sched_batch`` (see :func:`placement`)."""
    out.mkdir(parents=True, exist_ok=True)
    logs = out / "logs"
    logs.mkdir(exist_ok=True)
    stats_file = out / "sim_clock_stats.json"
    if stats_file.exists():
        stats_file.unlink()
    environment = dict(os.environ if env is None else env)
    environment.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    environment.setdefault("PYTHONUNBUFFERED", "1")
    procs: list[NodeProcess] = []

    cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []

    def start(name: str, cmd: list[str]) -> NodeProcess:
        log_path = logs / f"{name}.log"
        log = open(log_path, "wb")
        env_node = dict(environment, **placement(name, scenario, cpus, environment))
        popen = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env_node,
                                 start_new_session=True)
        log.close()
        proc = NodeProcess(name, popen, log_path)
        procs.append(proc)
        return proc

    interrupted = False
    previous = signal.getsignal(signal.SIGINT)

    def on_sigint(signum, frame):  # noqa: ARG001 - signal handler signature
        nonlocal interrupted
        interrupted = True

    signal.signal(signal.SIGINT, on_sigint)
    result = RunResult(returncode=0)
    try:
        for name in participants:
            start(name, node_command(name, scenario.path))
        for name, cmd in extra_nodes:
            start(name, cmd)
        if record:
            rec = [f"out:={(out / 'bag').resolve()}", f"overwrite:={'true' if overwrite else 'false'}"]
            if record_topics is not None:
                rec.append(f"topics:={yaml_list(record_topics)}")
            start("recorder", node_command("recorder", scenario.path, rec))
        required = required_topics(participants, extra_required, record)
        clock = start("sim_clock", node_command("sim_clock", scenario.path,
                                                [f"stats_file:={stats_file}", f"required_topics:={yaml_list(required)}",
                                                 *sim_clock_params]))
        clock.expected_exit = True
        if on_started is not None:
            on_started({p.name: p.popen for p in procs})
        deadline = None if wall_timeout_s is None else time.monotonic() + wall_timeout_s
        while True:
            if interrupted:
                result.returncode, result.message = 130, "interrupted (Ctrl-C): stopped every node"
                break
            code = clock.popen.poll()
            if code is not None:
                if code != 0:
                    result.failed.append("sim_clock")
                    result.returncode = code
                    result.message = f"node sim_clock failed (exit {code}); log {clock.log_path}:\n{clock.tail()}"
                break
            dead = [p for p in procs if p is not clock and p.popen.poll() is not None]
            if dead:
                p = dead[0]
                result.failed.append(p.name)
                result.returncode = 1
                result.message = (f"node {p.name} exited early (exit {p.popen.returncode}); "
                                  f"log {p.log_path}:\n{p.tail()}")
                break
            if deadline is not None and time.monotonic() > deadline:
                result.returncode, result.message = 124, f"wall-clock timeout after {wall_timeout_s} s"
                break
            time.sleep(0.05)
    finally:
        stop_all(procs)
        signal.signal(signal.SIGINT, previous)
    for p in procs:
        if p.name in result.failed or p is procs[-1]:
            continue
        code = p.popen.returncode
        if result.returncode == 0 and code not in (0, -signal.SIGINT, -signal.SIGTERM):
            result.failed.append(p.name)
            result.returncode = 1
            result.message = f"node {p.name} failed at shutdown (exit {code}); log {p.log_path}:\n{p.tail()}"
    if stats_file.exists():
        result.stats = json.loads(stats_file.read_text())
    (out / "run.json").write_text(json.dumps({
        "scenario": scenario.name, "scenario_file": str(scenario.path), "returncode": result.returncode,
        "failed": result.failed, "message": result.message, "sim_clock": result.stats}, indent=2))
    return result


def stop_all(procs: Sequence[NodeProcess]) -> None:
    """SIGINT every live process, then SIGTERM, then SIGKILL, each after a grace period."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        alive = [p for p in procs if p.popen.poll() is None]
        if not alive:
            return
        for p in alive:
            try:
                os.killpg(p.popen.pid, sig)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + STOP_GRACE_S
        for p in alive:
            try:
                p.popen.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
