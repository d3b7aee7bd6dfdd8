"""`eps-sim run`: every node of a scenario as its own OS process, run to the end, stopped cleanly.

Each node is started with its ROS parameter file from config/ros/ and the scenario as
``scenario_file``; sim_clock ends the run after the scenario's duration and exits 0. Then the
participants get SIGINT (then SIGTERM, then SIGKILL if they hang). A node that exits non-zero
or dies early fails the run, and the error names it. With ``lockstep.composition: single`` the
built-in nodes, with the same arguments each, are ONE process instead (eps_sim.nodes.composed,
log ``OUT/logs/composed.log``); a failure still names the node, from the line the process logs. SIGINT, SIGTERM and SIGHUP to the runner
stop everything the same way (exit status 128 + the signal); the nodes are tied to the runner
(eps_sim.procs), so even a SIGKILLed runner leaves no node behind. Logs go to
``OUT/logs/<node>.log``; sim_clock's statistics, the nodes' (``OUT/stats/<node>.json``,
eps_sim.nodestats) and the outcome to ``OUT/run.json``. Exit statuses: :data:`EXIT_STATUSES`.
"""
from __future__ import annotations

import json
import math
import os
import re
import shlex
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import Callable, Mapping, Optional, Sequence

from . import paths
from .bag import CHUNK_COMPRESSIONS
from .bag.metadata import FILENAME as BAG_METADATA
from .lockstep.protocol import AWAY_S, END_OF_RUN_ACK_S
from .nodestats import read_node_stats, summarise
from .outdir import prepare_run_dir
from .procs import spawn_child, stop_children
from .scenario import Scenario

PARTICIPANTS = ("driver_input", "eps_controller", "steering_plant", "vehicle_body")
#: modules of the executables that do not live in eps_sim.nodes (for running without the console scripts)
NODE_MODULES = {"recorder": "eps_sim.recorder.node", "bag_player": "eps_sim.player.node"}
#: the executable that runs several built-in nodes in one process (lockstep.composition: single)
COMPOSED = "composed"
COMPOSITIONS = ("processes", "single")

EXIT_OK = 0
EXIT_NODE_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_LOCKSTEP_TIMEOUT = 3
EXIT_INTEGRITY = 4
EXIT_WALL_TIMEOUT = 124
#: a node exiting with one of these means the same for the run (sim_clock's 3, a refused parameter's 2)
PASSED_THROUGH = (EXIT_BAD_INPUT, EXIT_LOCKSTEP_TIMEOUT, EXIT_INTEGRITY)
#: (status, meaning) for `eps-sim run --help` and the README
EXIT_STATUSES = (
    (str(EXIT_OK), "the scenario ran to its end"),
    (str(EXIT_NODE_FAILED), "a node failed (named, with its log)"),
    (str(EXIT_BAD_INPUT), "bad input: arguments, scenario or parameter files, output directory"),
    (str(EXIT_LOCKSTEP_TIMEOUT),
     "lockstep timeout: a required topic missing for lockstep.timeout (sim_clock; with its publisher's log), "
     "or sim_clock hung (its loop not run for longer: named, with its stacks)"),
    (str(EXIT_INTEGRITY), "lockstep integrity violation: a foreign publisher, or rejected samples"),
    (str(EXIT_WALL_TIMEOUT), "--wall-timeout reached (the nodes still running named; their stacks in their logs)"),
    ("128+N", "stopped by signal N: 130 SIGINT, 143 SIGTERM, 129 SIGHUP"),
)
#: s beyond lockstep.timeout that sim_clock's progress file (written every second by its loop) may stay
#: unchanged, the process not stopped by a signal, before the run counts sim_clock as hung: stuck in a
#: call (of the middleware, holding the interpreter's lock) where nothing of its own can time out
HANG_MARGIN_S = 5.0
#: signals that stop a run cleanly (every node stopped, the bag closed)
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
#: what a run writes into OUT (all of it is replaced by an overwrite)
OUTPUTS = ("bag", "logs", "stats", "run.json", "sim_clock_stats.json", "sim_clock_progress.json")
#: start of the log line a node exiting with EXIT_INTEGRITY writes
INTEGRITY_MARK = "lockstep integrity:"


class RunError(RuntimeError):
    """A run could not be done; the message says why."""


@dataclass
class NodeProcess:
    name: str
    popen: subprocess.Popen
    log_path: Path
    #: the nodes a composed process runs (none: the process is the node ``name``)
    members: tuple[str, ...] = ()

    def tail(self, lines: int = 8) -> str:
        return "\n".join(self.log_lines()[-lines:])

    def log_lines(self) -> list[str]:
        try:
            return self.log_path.read_text(errors="replace").strip().splitlines()
        except OSError:
            return []

    def integrity_line(self) -> str:
        """The first log line from :data:`INTEGRITY_MARK` on ("" if none): the violation that stopped
        the node (later lines, e.g. sim_clock's final statistics, may quote it)."""
        for line in self.log_lines():
            if INTEGRITY_MARK in line:
                return line[line.index(INTEGRITY_MARK):].strip()
        return ""

    def failed_node(self) -> str:
        """The node that failed: the process's own, or, for a composed process, the member its log
        names first in an error or integrity line ("[node] error: ..." / "lockstep integrity: node: ...")."""
        for line in self.log_lines() if self.members else ():
            found = re.match(r"\[(\w+)\] (?:error: |" + re.escape(INTEGRITY_MARK) + ")", line)
            if found and found.group(1) in self.members:
                return found.group(1)
        return self.name


@dataclass
class RunResult:
    returncode: int
    stats: dict = field(default_factory=dict)
    failed: list[str] = field(default_factory=list)
    message: str = ""
    nodes: dict = field(default_factory=dict)       # OUT/stats/<node>.json by node name
    stopped_by: Optional[int] = None                 # the signal that stopped the run
    timing: dict = field(default_factory=dict)       # the whole run's wall/sim seconds (whole_run_timing)
    warnings: list[str] = field(default_factory=list)   # of a run that ended well (the CLI prints them)


def executable(name: str) -> list[str]:
    """How to start executable ``name``: the console script in this Python's bin, else ``-m``."""
    exe = Path(sys.executable).parent / name
    module = NODE_MODULES.get(name, f"eps_sim.nodes.{name}")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", module]


def node_arguments(name: str, scenario_path: Path, extra_params: Sequence[str] = (), namespace: str = "/") -> list[str]:
    """The ROS arguments of one node: its parameter file from config/ros/, the scenario, ``extra_params``,
    and the node's namespace (``-r __ns:=``) unless it is the root (see :func:`check_namespace`)."""
    params_file = paths.config_dir() / "ros" / f"{name}.yaml"
    args = ["--ros-args"]
    if params_file.exists():
        args += ["--params-file", str(params_file)]
    args += ["-p", f"scenario_file:={paths.resolve(scenario_path).resolve()}"]
    for p in extra_params:
        args += ["-p", p]
    if namespace != "/":
        args += ["-r", f"__ns:={namespace}"]
    return args


def check_namespace(namespace: str, what: str = "namespace") -> str:
    """``namespace`` as a node namespace (a leading ``/`` added), or :class:`RunError` naming it (as
    ``what``) and what is wrong with it. Every topic of the run is relative (eps_sim.lockstep.protocol.ros_name): a namespace
    moves the whole simulator, so two of them run side by side in one ROS domain."""
    from rclpy.exceptions import InvalidNamespaceException
    from rclpy.validate_namespace import validate_namespace
    full = namespace if namespace.startswith("/") else "/" + namespace
    try:
        validate_namespace(full)
    except InvalidNamespaceException as exc:
        reason = str(exc).splitlines()[0].split(": ", 1)[-1].rstrip(":")
        raise RunError(f"{what} {namespace!r}: not a valid ROS namespace: {reason}") from None
    return full


def node_command(name: str, scenario_path: Path, extra_params: Sequence[str] = ()) -> list[str]:
    """The command line of one node as its own process."""
    return executable(name) + node_arguments(name, scenario_path, extra_params)


def composed_arguments(scenario_path: Path, nodes: Sequence[tuple[str, Sequence[str]]], namespace: str = "/") -> list[str]:
    """The arguments of ONE process running ``nodes`` (name, extra parameters), each with the
    arguments :func:`node_command` gives it (eps_sim.nodes.composed: one shell-quoted argument a node)."""
    return [shlex.join([name, *node_arguments(name, scenario_path, params, namespace)]) for name, params in nodes]



@dataclass(frozen=True)
class PlannedProcess:
    """One process of a run: its name (a node's, or :data:`COMPOSED`), the eps_sim executable it
    runs, that executable's arguments, and the built-in nodes it holds (a composed process)."""
    name: str
    executable: str
    arguments: list[str]
    members: tuple[str, ...] = ()


@dataclass(frozen=True)
class RunPlan:
    """The built-in processes of a run in start order, sim_clock's (or the composed process that
    holds it) last; other processes (an external controller) start before ``processes[extras_at]``."""
    processes: list[PlannedProcess]
    extras_at: int


def run_plan(scenario: Scenario, out: Path, *, participants: Sequence[str] = PARTICIPANTS,
             extra_required: Sequence[str] = (), record: bool = True, record_topics: Optional[Sequence[str]] = None,
             compression: str = "none", sim_clock_params: Sequence[str] = (), composition: str = "single",
             namespace: str = "/") -> RunPlan:
    """What a run of ``scenario`` writing into ``out`` starts: the participants, the recorder (``record``:
    ``out/bag``), sim_clock, with their statistics in ``out/stats`` and ``out/sim_clock_*.json``, every
    node in ``namespace`` (a valid one: :func:`check_namespace`).
    ``eps-sim run`` (:func:`run_scenario`) and ``launch/sim.launch.py`` both start this plan."""
    out = Path(out).resolve()

    def own_stats(name: str) -> str:
        return f"stats_file:={out / 'stats' / f'{name}.json'}"

    builtin = [(name, [own_stats(name)]) for name in participants]
    if record:
        from .recorder.node import ACK_STRIDE    # (its ack is required with a lag: see required_topics)
        rec = [f"out:={out / 'bag'}", "overwrite:=false", own_stats("recorder"), f"ack_stride:={ACK_STRIDE}",
               f"compression:={compression}"]
        replaced = [name for name in PARTICIPANTS if name not in participants]    # e.g. an external controller
        if replaced:
            from .nodes.topics import optional_topics, run_topics
            from .lockstep.protocol import parse_required
            required = set(parse_required(extra_required)[0])
            if record_topics is None:
                record_topics = run_topics(scenario, replaced, required)
            # what the stand-ins publish beyond what is required of them (an external controller's own
            # assist torque and status) is recorded as it comes: not acked, the recorder cannot know it will
            optional = optional_topics(replaced, required)
            if optional:
                rec.append(f"topic_regex:=^({'|'.join(map(re.escape, optional))})$")
        if record_topics is not None:
            rec.append(f"topics:={yaml_list(record_topics)}")
        builtin.append(("recorder", rec))
    required = required_topics(participants, extra_required, record)
    builtin.append(("sim_clock", [f"stats_file:={out / 'sim_clock_stats.json'}",
                                  f"required_topics:={yaml_list(required)}",
                                  f"progress_file:={out / 'sim_clock_progress.json'}", *sim_clock_params]))
    if composition == "single":
        return RunPlan([PlannedProcess(COMPOSED, COMPOSED, composed_arguments(scenario.path, builtin, namespace),
                                       tuple(name for name, _ in builtin))], 0)
    return RunPlan([PlannedProcess(name, name, node_arguments(name, scenario.path, params, namespace))
                    for name, params in builtin], len(participants))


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
    environment (``EPS_SIM_CPUS``, ``EPS_SIM_SCHED_BATCH``) are the user's choice and win. The
    :data:`COMPOSED` process of ``lockstep.composition: single`` is a lockstep process like sim_clock:
    the recorder runs inside it, so nothing goes to the other CPUs."""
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


class StopSignals:
    """While active (``with``), SIGINT/SIGTERM/SIGHUP only record themselves (``received``, the
    first one) for the run loop to stop every node; the previous handlers come back at the end.
    Handlers can only be set from the main thread: elsewhere the caller owns the signals."""

    def __init__(self) -> None:
        self.received: Optional[int] = None
        self._previous: dict[int, object] = {}

    def _on_signal(self, signum: int, frame: Optional[FrameType]) -> None:  # noqa: ARG002 - handler signature
        if self.received is None:
            self.received = signum

    def __enter__(self) -> "StopSignals":
        if threading.current_thread() is threading.main_thread():
            for sig in STOP_SIGNALS:
                self._previous[sig] = signal.signal(sig, self._on_signal)
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


def describe_exit(code: int) -> str:
    return f"killed by {signal.Signals(-code).name}" if code < 0 else f"exit {code}"


def held_up_by(clock: NodeProcess, procs: Sequence[NodeProcess], missing: Sequence[str]) -> str:
    """For sim_clock stalled on the required topics ``missing``: the last log lines of each process that
    publishes one (the recorder for /recorder/ack: its "held at step" report names the topics it lacks),
    unless they are in sim_clock's own log (one process)."""
    from .nodes.topics import EVERY_TOPIC
    from .recorder.node import ACK_TOPIC
    publisher_of = dict({t: node for t, _, node in EVERY_TOPIC}, **{ACK_TOPIC: "recorder"})
    quoted = []
    for node in dict.fromkeys(publisher_of[t] for t in missing if t in publisher_of):
        p = next((p for p in procs if p is not clock and (p.name == node or node in p.members)), None)
        if p is not None:
            quoted.append(f"\n{node} log {p.log_path}:\n{p.tail()}")
    return "".join(quoted)


def missing_topics(stats_file: Path) -> list[str]:
    """The required topics sim_clock's lockstep timeout waited for (its statistics' ``missing``)."""
    try:
        return list(json.loads(stats_file.read_text(encoding="utf-8")).get("missing", []))
    except (OSError, ValueError, AttributeError):
        return []


def node_failure(p: NodeProcess, code: int, when: str) -> tuple[int, str]:
    """(run exit status, message) for node ``p`` that ended with ``code``; ``when`` says when."""
    name = p.failed_node()
    if code == EXIT_INTEGRITY:
        line = p.integrity_line() or f"{INTEGRITY_MARK} node {name} exited with status {code}, no reason in its log"
        return EXIT_INTEGRITY, f"{line} (node {name}; log {p.log_path})"
    status = code if code in PASSED_THROUGH else EXIT_NODE_FAILED
    return status, f"node {name} {when} ({describe_exit(code)}); log {p.log_path}:\n{p.tail()}"


def bag_state(bag: Path) -> str:
    if (bag / "metadata.yaml").exists():
        return f"bag closed: {bag}"
    if bag.exists():
        return f"the bag is incomplete, `eps-sim bag recover {bag}` rebuilds it"
    return "no bag written yet"


def check_wall_timeout(seconds: Optional[float]) -> None:
    if seconds is not None and not (math.isfinite(seconds) and seconds > 0):
        raise RunError(f"wall timeout must be a finite number of seconds > 0 (got {seconds!r})")


def write_json_atomically(path: Path, data: dict) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(data, indent=2), encoding="utf-8")
    os.replace(tmp, path)


def run_scenario(scenario: Scenario, out: Path, *, participants: Sequence[str] = PARTICIPANTS,
                 extra_nodes: Sequence[tuple[str, list[str]]] = (), extra_required: Sequence[str] = (),
                 record: bool = True, record_topics: Optional[Sequence[str]] = None,
                 overwrite: bool = False, env: Optional[dict] = None,
                 wall_timeout_s: Optional[float] = None, sim_clock_params: Sequence[str] = (),
                 on_started: Optional[Callable[[dict[str, subprocess.Popen]], None]] = None,
                 composition: Optional[str] = None, began_unix: Optional[float] = None,
                 on_progress: Optional[Callable[[dict], None]] = None, compression: str = "none",
                 namespace: str = "/") -> RunResult:
    """Run the scenario's nodes as processes, with the recorder writing ``OUT/bag`` (``record``).

    ``OUT`` is checked before anything starts (eps_sim.outdir: :class:`~eps_sim.outdir.OutputDirError`);
    a previous run's outputs in it (:data:`OUTPUTS`) are refused unless ``overwrite``, which
    replaces them all. ``extra_nodes`` are (name, argv) of other processes (e.g. an external
    controller) and ``extra_required`` the topics sim_clock must wait for from them; ``on_started``
    receives the processes by node name once all are started (tests use it to kill one). Where the
    processes run is the scenario's ``lockstep.cpu`` / ``lockstep.sched_batch`` (see :func:`placement`).
    ``composition`` (default: the scenario's ``lockstep.composition``): ``"processes"``, or ``"single"``
    for the built-in nodes in one process (:data:`COMPOSED`; ``on_started`` then sees it by that name).
    Call it from the main thread: it handles SIGINT/SIGTERM/SIGHUP there (:class:`StopSignals`), and
    the nodes are tied to the thread that started them (eps_sim.procs). ``began_unix``: when the
    user's command began (default: now), the start of run.json's ``wall_s`` and ``startup_s``.
    ``on_progress`` receives sim_clock's progress (eps_sim.lockstep.coordinator.Coordinator.progress,
    with ``real_time_factor``) about once a second while the run goes on. ``compression``: the bag's
    MCAP chunk compression (eps_sim.bag.CHUNK_COMPRESSIONS; the recorder's parameter). ``namespace``:
    the namespace of every built-in node and so of every topic (:func:`check_namespace`; give the
    ``extra_nodes`` theirs, ``-r __ns:=``); the bag names the topics as at the root."""
    check_wall_timeout(wall_timeout_s)
    namespace = check_namespace(namespace)
    composition = scenario.lockstep.composition if composition is None else composition
    if composition not in COMPOSITIONS:
        raise RunError(f"composition must be one of {', '.join(COMPOSITIONS)} (got {composition!r})")
    if compression not in CHUNK_COMPRESSIONS:
        raise RunError(f"compression must be one of {', '.join(CHUNK_COMPRESSIONS)} (got {compression!r})")
    began_unix = time.time() if began_unix is None else began_unix
    if scenario.initial.steady_state:
        from .batch.engine import build_parts
        build_parts(scenario)       # a steady state that does not settle: one line, before any node starts
    with StopSignals() as stop:
        prepare_run_dir(out, OUTPUTS, overwrite)
        result = _run(scenario, out, stop, participants=participants, extra_nodes=extra_nodes,
                      extra_required=extra_required, record=record, record_topics=record_topics, env=env,
                      wall_timeout_s=wall_timeout_s, sim_clock_params=sim_clock_params, on_started=on_started,
                      composition=composition, began_unix=began_unix, on_progress=on_progress,
                      compression=compression, namespace=namespace)
    return result


def _run(scenario: Scenario, out: Path, stop: StopSignals, *, participants: Sequence[str],
         extra_nodes: Sequence[tuple[str, list[str]]], extra_required: Sequence[str], record: bool,
         record_topics: Optional[Sequence[str]], env: Optional[dict], wall_timeout_s: Optional[float],
         sim_clock_params: Sequence[str],
         on_started: Optional[Callable[[dict[str, subprocess.Popen]], None]], composition: str,
         began_unix: float, on_progress: Optional[Callable[[dict], None]], compression: str,
         namespace: str) -> RunResult:
    logs = out / "logs"
    stats_dir = out / "stats"
    logs.mkdir()
    stats_dir.mkdir()
    stats_file = out / "sim_clock_stats.json"
    progress_file = out / "sim_clock_progress.json"
    bag = out / "bag"
    from .nodes import common
    # how long sim_clock may take to exit once its run is done and every other node has ended well:
    # past its own shutdown watchdog's time, before that watchdog's backstop (eps_sim.nodes.common)
    clock_exit_grace_s = common.SHUTDOWN_GRACE_S + common.SHUTDOWN_BACKSTOP_S / 2
    environment = common.process_defaults(dict(os.environ if env is None else env))   # also for a user's node
    cache_bytecode_in_venv(environment)
    environment.setdefault("PYTHONUNBUFFERED", "1")
    procs: list[NodeProcess] = []

    cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []

    def start(name: str, cmd: list[str], members: tuple[str, ...] = ()) -> Optional[NodeProcess]:
        if stop.received is not None:
            return None
        log_path = logs / f"{name}.log"
        env_node = dict(environment, **placement(name, scenario, cpus, environment))
        proc = NodeProcess(name, spawn_child(cmd, env=env_node, log_path=log_path), log_path, members)
        procs.append(proc)
        return proc

    result = RunResult(returncode=EXIT_OK)
    clock: Optional[NodeProcess] = None
    plan = run_plan(scenario, out, participants=participants, extra_required=extra_required, record=record,
                    record_topics=record_topics, compression=compression, sim_clock_params=sim_clock_params,
                    composition=composition, namespace=namespace)
    try:
        for i, process in enumerate(plan.processes):
            if i == plan.extras_at:
                for name, cmd in extra_nodes:
                    start(name, cmd)
            clock = start(process.name, executable(process.executable) + process.arguments, process.members)
        if clock is not None and on_started is not None:
            on_started({p.name: p.popen for p in procs})
        # (lockstep.on_timeout: wait asks to wait for ever, a debugger's breakpoint in sim_clock among it)
        watch = LoopWatch(clock, progress_file) if clock is not None and scenario.lockstep.on_timeout == "error" else None
        hang_limit_s = scenario.lockstep.timeout + HANG_MARGIN_S
        deadline = None if wall_timeout_s is None else time.monotonic() + wall_timeout_s
        progress_seen: Optional[int] = None
        done_at: Optional[float] = None
        while stop.received is None:
            exited = [(p, code) for p in procs if (code := p.popen.poll()) is not None]
            integrity = [(p, code) for p, code in exited if code == EXIT_INTEGRITY]
            clock_code = clock.popen.returncode if clock is not None else None
            if integrity or (clock_code is not None and clock_code != 0):
                p, code = integrity[0] if integrity else (clock, clock_code)
                result.failed.append(p.failed_node())
                result.returncode, result.message = node_failure(p, code, "failed" if p is clock else "exited early")
                if p is clock and code == EXIT_LOCKSTEP_TIMEOUT:
                    result.message += held_up_by(clock, procs, missing_topics(stats_file))
                break
            if clock_code == 0:
                break
            # a node that stopped on sim_clock's end-of-run signal (sim_clock writes its statistics first)
            # while sim_clock still waits for the signal's acknowledgements has not exited early
            exited = [(p, code) for p, code in exited if not (code == 0 and stats_file.exists())]
            if exited:
                p, code = exited[0]
                result.failed.append(p.failed_node())
                result.returncode, result.message = node_failure(p, code, "exited early")
                break
            if clock is not None and clock_code is None \
                    and all(p.popen.returncode == 0 for p in procs if p is not clock) \
                    and (clock.name != COMPOSED or not record or (bag / BAG_METADATA).exists()) \
                    and run_done(stats_file):
                # the run is done and its results whole: every other process has ended well (in
                # `processes` the recorder with its bag closed; in `single` the bag is closed by the
                # process itself, before its nodes release ROS). Left to the process: to exit. Stuck in
                # the middleware (Fast DDS's participant deletion, holding the interpreter's lock where
                # its own watchdog cannot run), it is stopped below
                done_at = done_at if done_at is not None else time.monotonic()
                if time.monotonic() - done_at > clock_exit_grace_s:
                    result.warnings.append(
                        f"{clock.name} had not exited {clock_exit_grace_s:g} s after the run's end (every other "
                        f"node had, the bag closed: the results are whole): stopped"
                        + still_running([clock], own={clock.name}))
                    break
            if watch is not None and clock_code is None and not stats_file.exists():
                # (its statistics written, its run has ended: its shutdown watchdog bounds the rest)
                idle_s = watch.idle_s()
                if idle_s is not None and idle_s > hang_limit_s:
                    result.failed.append(clock.failed_node())
                    result.returncode = EXIT_LOCKSTEP_TIMEOUT
                    result.message = (f"{clock.name} hung: its loop has not run for {idle_s:.0f} s (its progress file "
                                      f"unchanged, the process not stopped by a signal; lockstep.timeout "
                                      f"{scenario.lockstep.timeout:g} s): stuck in a call"
                                      + still_running([clock], own={clock.name}))
                    break
            if deadline is not None and time.monotonic() > deadline:
                result.returncode = EXIT_WALL_TIMEOUT
                result.message = f"wall-clock timeout after {wall_timeout_s} s" + still_running(
                    procs, own={process.name for process in plan.processes})
                break
            if on_progress is not None:
                progress_seen = report_progress(progress_file, on_progress, progress_seen)
            time.sleep(0.05)
        # a signal stopped the run (not one after its end, nor one during the stop below)
        ended = result.returncode != EXIT_OK or (clock is not None and clock.popen.returncode == 0)
        stopped_by = None if ended else stop.received
        if result.returncode == EXIT_OK and stopped_by is None:
            await_own_exit(procs, END_OF_RUN_ACK_S)     # they stop on sim_clock's end-of-run signal
    finally:
        stop_all(procs)
    if stopped_by is not None:
        result.stopped_by = stopped_by
        result.returncode = 128 + stopped_by
        name = signal.Signals(stopped_by).name
        result.message = (f"stopped by {name}: every node stopped{'; ' + bag_state(bag) if record else ''}" if procs
                          else f"stopped by {name} before any node started")
    for p in procs:
        code = p.popen.returncode
        if result.returncode == EXIT_OK and p is not clock and code not in (0, -signal.SIGINT, -signal.SIGTERM):
            result.failed.append(p.failed_node())
            result.returncode, result.message = node_failure(p, code, "failed at shutdown")
    node_stats = read_node_stats(stats_dir)
    if stats_file.exists():
        try:
            result.stats = json.loads(stats_file.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            node_stats.errors.append(f"{stats_file}: unreadable sim_clock statistics ({exc})")
    result.nodes = node_stats.nodes
    summary = summarise(node_stats.nodes)
    if result.returncode == EXIT_OK and node_stats.errors:
        result.returncode, result.message = EXIT_NODE_FAILED, node_stats.errors[0]
    if result.returncode == EXIT_OK and not summary.clean:
        result.returncode, result.message = EXIT_INTEGRITY, f"{INTEGRITY_MARK} {summary.message}"
    result.timing = whole_run_timing(result.stats, scenario.timing.dt_ns, began_unix, time.time())
    write_json_atomically(out / "run.json", {
        "scenario": scenario.name, "scenario_file": str(scenario.path), "composition": composition,
        "namespace": namespace,
        **result.timing, "returncode": result.returncode,
        "failed": result.failed, "message": result.message, "warnings": result.warnings,
        "sim_clock": result.stats, "nodes": result.nodes,
        "rejections": summary.rejections, "integrity": summary.integrity,
        "stats_errors": node_stats.errors})
    return result


def cache_bytecode_in_venv(environ: dict) -> None:
    """For a run's processes: when the environment says not to write compiled modules beside the
    sources (PYTHONDONTWRITEBYTECODE) and names no cache for them, and eps_sim runs from a virtual
    environment it may write to, they are cached in that environment (``<venv>/pycache``, as
    scripts/test does) -- else every process compiles eps_sim's modules again at its start (README
    "Speed")."""
    if not environ.get("PYTHONDONTWRITEBYTECODE") or environ.get("PYTHONPYCACHEPREFIX"):
        return
    if sys.prefix == sys.base_prefix or not os.access(sys.prefix, os.W_OK):
        return
    del environ["PYTHONDONTWRITEBYTECODE"]
    environ["PYTHONPYCACHEPREFIX"] = str(Path(sys.prefix) / "pycache")


def run_done(stats_file: Path) -> bool:
    """Whether sim_clock's statistics say its run is done, without an integrity violation."""
    try:
        stats = json.loads(stats_file.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(stats, dict) and stats.get("state") == "done" and not stats.get("integrity")


def await_own_exit(procs: Sequence[NodeProcess], timeout_s: float) -> None:
    """Wait up to ``timeout_s`` for every process to exit by itself (those left are stopped after)."""
    deadline = time.monotonic() + timeout_s
    for p in procs:
        try:
            p.popen.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            return


def report_progress(progress_file: Path, on_progress: Callable[[dict], None], seen: Optional[int]) -> Optional[int]:
    """Pass sim_clock's newest progress to ``on_progress`` if its file changed since ``seen`` (its
    modification time, returned): sim_clock replaces it atomically once a second; a file not
    there yet or unreadable is skipped."""
    try:
        stamp = progress_file.stat().st_mtime_ns
        if stamp == seen:
            return seen
        progress = json.loads(progress_file.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return seen
    on_progress(progress)
    return stamp


def whole_run_timing(clock_stats: dict, dt_ns: int, began_unix: float, ended_unix: float) -> dict:
    """The run as a user waits for it: ``wall_s`` from the call to the end (start-up, stepping,
    shut-down), ``sim_s`` simulated, ``real_time_factor`` = sim_s / wall_s, ``startup_s`` from the
    call to the first step (processes, imports, DDS discovery, the handshake)."""
    wall_s = ended_unix - began_unix
    sim_s = max(clock_stats.get("step", 0), 0) * dt_ns / 1e9
    timing = {"wall_s": round(wall_s, 3), "sim_s": sim_s, "real_time_factor": round(sim_s / wall_s, 4)}
    if "stepping_began_unix" in clock_stats:
        timing["startup_s"] = round(clock_stats["stepping_began_unix"] - began_unix, 3)
    return timing


#: how long the nodes still running at a wall-clock timeout get to write their stacks [s]
STACKS_GRACE_S = 0.5


class LoopWatch:
    """How long sim_clock's loop has not run, on this process's monotonic clock: seconds since its
    progress file (written every PROGRESS_PERIOD_S while the loop runs) was last seen to change, or
    the process last seen stopped by a signal or a debugger (state T or t in /proc: a pause, which the
    lockstep survives, not a hang), or this process itself last came back from not running (a gap
    of over AWAY_S between its polls: it cannot tell what happened meanwhile). No wall-clock reading
    is compared, so a suspended machine or a clock step counts as nothing."""

    def __init__(self, clock: NodeProcess, progress_file: Path) -> None:
        self.pid, self.progress_file = clock.popen.pid, progress_file
        self.written: Optional[int] = None
        self.since = self.polled = time.monotonic()

    def idle_s(self) -> Optional[float]:
        """None while the progress file is not written yet (start-up) or the process is stopped."""
        now = time.monotonic()
        if now - self.polled > AWAY_S:
            self.since = now
        self.polled = now
        try:
            written = self.progress_file.stat().st_mtime_ns
            with open(f"/proc/{self.pid}/stat", "rb") as f:
                state = f.read().rsplit(b")", 1)[1].split()[0]
        except (OSError, IndexError):
            return None
        if written != self.written or state in (b"T", b"t"):
            self.written, self.since = written, now
        return None if state in (b"T", b"t") else now - self.since


def still_running(procs: Sequence[NodeProcess], own: set[str]) -> str:
    """``"; still running: a, b (...)"`` for the processes alive at a wall-clock timeout ("" if none).
    The simulator's own (``own``) are first asked for every thread's stack (SIGUSR1: run_node has
    faulthandler write it to the node's log), so the log shows where each one is stuck."""
    alive = [p for p in procs if p.popen.poll() is None]
    if not alive:
        return ""
    asked = [p for p in alive if p.name in own and hasattr(signal, "SIGUSR1")]
    for p in asked:
        try:
            os.kill(p.popen.pid, signal.SIGUSR1)
        except OSError:
            pass                  # gone meanwhile
    if asked:
        time.sleep(STACKS_GRACE_S)
    stacks = f" (their stacks in {asked[0].log_path.parent}/<name>.log)" if asked else ""
    return f"; still running: {', '.join(p.name for p in alive)}{stacks}"


def stop_all(procs: Sequence[NodeProcess]) -> None:
    """SIGINT every live process, then SIGTERM, then SIGKILL, each after a grace period."""
    stop_children([p.popen for p in procs])
