"""What every eps_sim node shares: parameters from the scenario, start-up errors, diagnostics, main().

Parameters: a node declares ``scenario_file`` (the one file a run is made of) and then every
physical quantity its models use as a ROS parameter named after its parameter set
(``vehicle.body.mass``, ``vehicle.steering.torsion_bar_stiffness``, ``controller.current_limit``,
``driver.manoeuvre.amplitude`` ...), whose value is the one in the file the scenario names and
whose descriptor carries the schema's unit, description and range. Overrides
(``--params-file`` or ``-p``) of names under ``vehicle.``, ``controller.`` and ``driver.`` are
applied to the files' data and the scenario is loaded again through the same loader, cross-field
checks included (:func:`eps_sim.scenario.load_scenario`); so a bad value or an unknown name stops
the node at start with one line naming the parameter, the key and the reason (exit status 2).
Every parameter is read-only: nothing here can be applied to a running lockstep.
"""
from __future__ import annotations

import contextlib
import faulthandler
import math
import os
import re
import signal
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, MutableMapping, Optional

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException, ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter

from .. import paths
from ..lockstep.loop import LeanLoop
from ..params.errors import ParameterError
from ..params.schema import iter_quantities
from ..params.yamlfile import read_yaml
from ..scenario import OVERRIDE_PREFIXES, Scenario, load_scenario

_BIG = sys.float_info.max
#: What a hand-started node discovers when ROS_AUTOMATIC_DISCOVERY_RANGE is unset.
DEFAULT_DISCOVERY_RANGE = "LOCALHOST"
#: the variable naming Fast DDS's XML profiles file, read once, when a process creates its first participant
FASTDDS_PROFILES_VARIABLE = "FASTRTPS_DEFAULT_PROFILES_FILE"
#: longest a node may take to shut down after its run (close, destroy, rclpy shutdown) [s]:
#: a shutdown stuck prints every thread's stack to stderr (the node's log) and ends the process, so
#: a hand-started or launched run never hangs at its end (see :func:`_run_node`)
SHUTDOWN_GRACE_S = 10.0
#: s after SHUTDOWN_GRACE_S: when a shutdown stuck holding the interpreter's lock is ended (ShutdownWatchdog)
SHUTDOWN_BACKSTOP_S = 5.0


class StartupError(RuntimeError):
    """A node cannot start: bad or missing parameter, unreadable file. Printed, exit status 2.

    ``node``: the node it is about, when the process holds several (eps_sim.nodes.composed)."""

    def __init__(self, message: str, node: str = "") -> None:
        super().__init__(message)
        self.node = node


def lean_loop(node: Node, loop: Optional[LeanLoop]) -> LeanLoop:
    """The loop that serves ``node``: ``loop``, shared by the nodes of one process
    (eps_sim.nodes.composed), or else one of its own."""
    if loop is None:
        return LeanLoop(node)
    loop.add_node(node)
    return loop


def read_only(description: str, **fields: Any) -> ParameterDescriptor:
    """A parameter descriptor that refuses runtime changes (the value is used at start only)."""
    return ParameterDescriptor(description=description, read_only=True, **fields)


def declare_checked(node: Node, name: str, default: Any, descriptor: ParameterDescriptor,
                    allowed: str = "") -> Any:
    """Declare a parameter; a wrong type or a value outside the descriptor's range (``allowed``,
    for the message) is a StartupError.

    An integer given for a float parameter is taken as that float (as the YAML loader does).
    """
    override = node._parameter_overrides.get(name)  # rclpy keeps the overrides here (no public API)
    if isinstance(default, float) and override is not None and type(override.value) is int:
        node._parameter_overrides[name] = override = Parameter(name, value=float(override.value))
    try:
        node.declare_parameter(name, default, descriptor)
        return node.get_parameter(name).value
    except InvalidParameterTypeException:
        why = f"must be of type {Parameter.Type.from_parameter_value(default).name.lower()}"
    except InvalidParameterValueException:
        why = f"outside the allowed range {allowed}".rstrip()
    raise StartupError(f"parameter '{name}' = {override.value!r}: {why}" if override is not None
                       else f"parameter '{name}': {why}")


def declare_scenario(node: Node) -> Scenario:
    """Declare ``scenario_file`` and load the scenario with the node's overrides of file values.

    Every override under :data:`~eps_sim.scenario.OVERRIDE_PREFIXES` is applied (and must name a
    quantity of the run), also those of quantities this node does not use: every node that is
    given the same ``-p`` loads the same scenario.
    """
    name = declare_checked(node, "scenario_file", "scenarios/step_steer.yaml", read_only(
        "scenario YAML (absolute, or relative to the working directory or to eps_sim's config/)"))
    if not isinstance(name, str) or not name:
        raise StartupError("parameter 'scenario_file': must be a non-empty string")
    given = {key: p.value for key, p in node._parameter_overrides.items() if key.startswith(OVERRIDE_PREFIXES)}
    try:
        plain = load_scenario(paths.resolve(name))  # first alone: an error of the files names scenario_file
    except ParameterError as exc:
        raise StartupError(f"parameter 'scenario_file' = {name!r}: {exc}") from None
    if not given:
        return plain
    try:
        return load_scenario(paths.resolve(name), given)
    except ParameterError as exc:
        raise StartupError(str(exc)) from None


def declare_parameter_sets(node: Node, scenario: Scenario, prefixes: Iterable[str]) -> None:
    """Declare, read-only, every quantity of the scenario's parameter sets under ``prefixes``
    (``vehicle.steering``, ``controller``, ``driver`` ...) with the value the scenario holds."""
    wanted = tuple(prefixes)
    for prefix, params in scenario.parameter_sets().items():
        if prefix in wanted or prefix.startswith(tuple(f"{w}." for w in wanted)):
            declare_quantities(node, prefix, params)


def declare_quantities(node: Node, prefix: str, params: Any) -> None:
    """Declare every set quantity of ``params`` as the read-only ``prefix.<name>`` with its value."""
    for info, value in iter_quantities(params):
        if value is None or math.isnan(value):
            continue  # an optional quantity left unset (e.g. the alternative of a derived value)
        b = info.bounds
        extra = {}
        if math.isfinite(value):
            extra["floating_point_range"] = [FloatingPointRange(from_value=max(b.low, -_BIG),
                                                                to_value=min(b.high, _BIG), step=0.0)]
        descriptor = read_only(f"{info.doc} [{info.unit}] range {b.describe()}", **extra)
        # the value is the validated one (overrides applied by load_scenario): the override itself
        # (perhaps an integer for this float) is not applied again
        node.declare_parameter(f"{prefix}.{info.name}", float(value), descriptor, ignore_override=True)


def declare_in_range(node: Node, name: str, default: float, low: float, high: float, doc: str) -> float:
    """Declare a read-only int (``default`` an int) or float parameter in [low, high]; a value
    outside stops the node naming the range."""
    if isinstance(default, int):
        bounds = {"integer_range": [IntegerRange(from_value=int(low), to_value=int(high), step=1)]}
    else:
        bounds = {"floating_point_range": [FloatingPointRange(from_value=float(low), to_value=float(high),
                                                              step=0.0)]}
    allowed = f"[{low:g}, {high:g}]"
    value = declare_checked(node, name, default, read_only(f"{doc} range {allowed}", **bounds), allowed)
    return type(default)(value)


def declare_int(node: Node, name: str, default: int, low: int, high: int, doc: str) -> int:
    """:func:`declare_in_range` for an integer."""
    return int(declare_in_range(node, name, default, low, high, doc))


#: how often every node publishes its status on /diagnostics [wall s] (diagnostic_updater's default, 1 Hz)
DIAGNOSTICS_PERIOD_S = 1.0


@dataclass
class Status:
    """One node's health for /diagnostics: level (``DiagnosticStatus.OK``/``WARN``/``ERROR``),
    a one-line message and named values (str)."""
    level: bytes
    message: str
    values: dict[str, str]


def rejection_values(counts: dict[str, dict[str, int]]) -> dict[str, str]:
    """``{"rejected/<topic>/<kind>": n}`` and the total under ``rejected``."""
    values = {f"rejected{topic}/{kind}": str(n) for topic, kinds in sorted(counts.items())
              for kind, n in sorted(kinds.items())}
    return {"rejected": str(sum(sum(v.values()) for v in counts.values())), **values}


class NodeDiagnostics:
    """A node's status on /diagnostics once a second, in the diagnostic_updater style (one
    ``DiagnosticArray`` a period with one ``DiagnosticStatus`` named ``<node>: lockstep``,
    hardware_id ``eps_sim``, stamped with the node's (sim) time), and a throttled warning in the
    log when its rejection counts change. ``status()`` gives the node's :class:`Status`,
    ``rejections()`` its counts by topic and kind. Off the hot path: a wall-clock periodic hook of
    the loop (:meth:`tick`), so a step costs nothing for it; not recorded (bags stay deterministic).
    """

    def __init__(self, node: Node, loop: LeanLoop, status: Callable[[], Status],
                 rejections: Callable[[], dict[str, dict[str, int]]], period_s: float = DIAGNOSTICS_PERIOD_S):
        from diagnostic_msgs.msg import DiagnosticArray
        from ..lockstep import protocol
        from . import topics
        self._node = node
        self._status = status
        self._rejections = rejections
        self._last: dict[str, dict[str, int]] = {}
        self._pub = node.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, protocol.qos_lockstep_writer(depth=10))
        loop.add_periodic(period_s, self.tick)

    def tick(self) -> None:
        counts = self._rejections()
        if counts != self._last:
            self._last = {k: dict(v) for k, v in counts.items()}
            self._node.get_logger().warning(f"rejected input messages: {counts}")
        self.publish()

    def publish(self) -> None:
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
        status = self._status()
        array = DiagnosticArray()
        array.header.stamp = self._node.get_clock().now().to_msg()
        array.status = [DiagnosticStatus(level=status.level, name=f"{self._node.get_fully_qualified_name().lstrip('/')}: lockstep",
                                         message=status.message, hardware_id="eps_sim",
                                         values=[KeyValue(key=k, value=v) for k, v in status.values.items()])]
        self._pub.publish(array)


class StepRate:
    """The real-time factor of a lockstep over the last period: sim seconds / wall seconds."""

    def __init__(self, dt_s: float) -> None:
        self._dt_s = dt_s
        self._then = (time.monotonic(), 0)

    def __call__(self, step: int) -> float:
        now, step = time.monotonic(), max(step, 0)
        then, step_then = self._then
        self._then = (now, step)
        return (step - step_then) * self._dt_s / (now - then) if now > then else 0.0


def node_label(factory: Callable[[], Any]) -> str:
    """``VehicleBodyNode`` -> ``vehicle_body`` (the prefix of a node's one-line start-up error)."""
    name = getattr(factory, "__name__", "node").removesuffix("Node")
    return re.sub(r"(?<!^)(?=[A-Z])", "_", name).lower()


def check_params_files(args: list[str]) -> None:
    """Every ``--params-file`` of the ROS arguments must be a readable YAML file (rcl's own error
    is a C trace over several lines)."""
    ros = False
    for i, arg in enumerate(args):
        if arg == "--ros-args":
            ros = True
        elif arg == "--":
            ros = False
        elif ros and arg == "--params-file" and i + 1 < len(args):
            try:
                read_yaml(args[i + 1])
            except ParameterError as exc:
                raise StartupError(f"--params-file {exc}") from None


def bad_ros_arguments(exc: Exception) -> StartupError:
    """rcl's error about malformed ROS arguments, without its C source locations."""
    return StartupError(f"bad ROS arguments: {str(exc).split(', at /')[0]}")


def fastdds_profiles_file() -> Path:
    """The simulator's Fast DDS profiles (config/dds/fastdds_profiles.xml: why, in the file)."""
    return paths.config_dir() / "dds" / "fastdds_profiles.xml"


def process_defaults(environ: MutableMapping[str, str] = os.environ) -> MutableMapping[str, str]:
    """What every simulator process (node, player, `eps-sim run` child) sets before its first ROS
    participant, each only if the user has not: discovery on this host only (DEFAULT_DISCOVERY_RANGE)
    and the simulator's Fast DDS profiles (:func:`fastdds_profiles_file`). Returns ``environ``."""
    environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", DEFAULT_DISCOVERY_RANGE)
    if not environ.get(FASTDDS_PROFILES_VARIABLE):
        environ[FASTDDS_PROFILES_VARIABLE] = str(fastdds_profiles_file())
    return environ


def run_node(factory: Callable[[], Any], args: Optional[list[str]] = None, label: str = "") -> int:
    """The ros2/examples main(): init, build, spin, handle Ctrl-C / external shutdown.

    A node started by hand discovers on this host only unless ROS_AUTOMATIC_DISCOVERY_RANGE says
    otherwise, and uses the simulator's Fast DDS profiles unless given others (:func:`process_defaults`).
    Any start-up error is one line on stderr and exit status 2, prefixed with the node's name (the
    error's ``node``, else ``label``, else the factory's name).

    ``args`` None (the process's own command line: a console script, ``ros2 run``, ``python -m``):
    once the node is closed and ROS shut down, the process ends there with its status
    (:func:`exit_process`), unless something watches it that writes at the interpreter's exit (a
    coverage measurement, a tracer or a profiler); given ``args`` (a caller's), the status is returned.
    """
    code = _run_node(factory, args, label)
    if args is None and not _watched():
        exit_process(code)
    return code


def _watched() -> bool:
    """Whether a tool that writes its results at the interpreter's exit watches this process."""
    return sys.gettrace() is not None or sys.getprofile() is not None or "coverage" in sys.modules


def exit_process(code: int) -> None:
    """End this process now with ``code``: stdout and stderr flushed, the interpreter's teardown
    skipped. Called once everything the process writes is written and closed (its bag, statistics and
    log; ROS shut down, its shared-memory segments removed): the teardown only freed memory, module by
    module, and a library's exit then slept -- a good part of a short run's shut-down, in each of its
    processes (README "Speed")."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):   # a closed or gone stream: nothing left to write to it
            pass
    os._exit(code)


#: Set once this process's node has done all its own work and only its ROS entities are left to
#: destroy (:func:`release_ros`): a shutdown stuck after that changes no result.
_ONLY_ROS_LEFT = threading.Event()


def release_ros(node: Node) -> None:
    """The end of a node's ``close()``, after its own work (its bag, statistics, last messages):
    destroy its ROS entities. Fast DDS's deletion of a participant can block for ever (seen here
    once in a few hundred runs, in ``destroy_node``); a node stuck there past SHUTDOWN_GRACE_S ends
    with its own status and a warning, since everything it had to write is written."""
    _ONLY_ROS_LEFT.set()
    node.destroy_node()


@contextlib.contextmanager
def bounded_in_middleware(label: str, status: int, what: str, work_done: bool) -> Iterator[None]:
    """Run the block (a last exchange in the middleware, e.g. sim_clock's end-of-run signal and its
    acknowledgements) under a :func:`shutdown_watchdog` of its own: stuck past SHUTDOWN_GRACE_S (a
    Fast DDS call that never returns), the process ends with every thread's stack and ``status``
    and a warning naming ``what`` if ``work_done`` (everything the process had to write is written),
    else with status 1."""
    watchdog = shutdown_watchdog(label, [status], what)
    if work_done:
        _ONLY_ROS_LEFT.set()
    watchdog.start()
    try:
        yield
    finally:
        watchdog.cancel()


class ShutdownWatchdog:
    """:func:`shutdown_watchdog`'s timer, and its backstop: a thread of Python cannot run while the
    stuck call holds the interpreter's lock (rclpy's ``destroy_node``, blocked in Fast DDS's
    participant deletion, does: seen in a run whose sim_clock then lived until its wall-clock
    timeout, its watchdog never firing). So faulthandler's own thread, which needs no Python, dumps
    every thread's stack and ends the process with status 1 SHUTDOWN_BACKSTOP_S after the timer's
    time, if the timer could not."""

    def __init__(self, timer: threading.Timer) -> None:
        self.timer = timer

    def start(self) -> None:
        faulthandler.dump_traceback_later(SHUTDOWN_GRACE_S + SHUTDOWN_BACKSTOP_S, exit=True)
        self.timer.start()

    def cancel(self) -> None:
        self.timer.cancel()
        faulthandler.cancel_dump_traceback_later()


def shutdown_watchdog(label: str, status: list[int], what: Optional[str] = None) -> ShutdownWatchdog:
    """A timer (start it as the shutdown begins, cancel it once ROS is shut down) that ends the process
    SHUTDOWN_GRACE_S later with every thread's stack on stderr: with the node's status (``status[0]``)
    and a warning if only ROS was left to shut down (:func:`release_ros`), else with status 1.
    ``what``: what the messages say did not end (default: the shutdown). (Stuck holding the interpreter's lock, where no
    timer of Python can run: status 1 and the stacks SHUTDOWN_BACKSTOP_S later, :class:`ShutdownWatchdog`.)"""
    _ONLY_ROS_LEFT.clear()

    def expire() -> None:
        only_ros_left = _ONLY_ROS_LEFT.is_set()
        try:
            faulthandler.dump_traceback(file=sys.stderr, all_threads=True)
            if only_ros_left:
                print(f"[{label}] warning: {what or 'its ROS shutdown'} (the middleware) did not end within "
                      f"{SHUTDOWN_GRACE_S:g} s after the node's work was done: ended there", file=sys.stderr)
            else:
                print(f"[{label}] error: {what or 'its shutdown'} did not end within {SHUTDOWN_GRACE_S:g} s",
                      file=sys.stderr)
        finally:
            exit_process(status[0] if only_ros_left else 1)
    timer = threading.Timer(SHUTDOWN_GRACE_S, expire)
    timer.daemon = True
    return ShutdownWatchdog(timer)


def _run_node(factory: Callable[[], Any], args: Optional[list[str]], label: str) -> int:
    process_defaults()
    if hasattr(signal, "SIGUSR1"):
        # SIGUSR1: every thread's stack on stderr (eps-sim run asks a node still running at its wall-clock timeout)
        faulthandler.register(signal.SIGUSR1, all_threads=True)
    label = label or node_label(factory)
    node = None
    status = [0]           # the node's outcome, for the shutdown watchdog
    try:
        check_params_files(sys.argv if args is None else args)
        try:
            rclpy.init(args=args)
        except RuntimeError as exc:  # rclpy's RCLError: a malformed -p, remap or log option
            raise bad_ros_arguments(exc) from None
        node = factory()
        node.spin()
        return 0
    except (StartupError, ParameterError) as exc:
        print(f"[{getattr(exc, 'node', '') or label}] error: {exc}", file=sys.stderr)
        status[0] = 2
        return 2
    except ParameterException as exc:   # rclpy's own check of a -p override (e.g. use_sim_time:=1)
        print(f"[{label}] error: {exc}", file=sys.stderr)
        status[0] = 2
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    except SystemExit as exc:          # a node's own failure status (e.g. a lockstep integrity violation)
        status[0] = exc.code if isinstance(exc.code, int) else 1
        raise
    finally:
        watchdog = shutdown_watchdog(label, status)
        watchdog.start()
        if node is not None:
            try:
                node.close()
            except Exception:  # noqa: BLE001 - best effort at shutdown
                pass
        rclpy.try_shutdown()
        watchdog.cancel()
