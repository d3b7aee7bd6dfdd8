"""What every eps_sim node shares: parameters from the scenario, start-up errors, diagnostics, main().

Parameters: a node declares ``scenario_file`` (the one file a run is made of) and then every
physical quantity its model uses as a ROS parameter named after the parameter set
(``vehicle.body.mass``, ``steering.torsion_bar_stiffness`` ...). The default of each is the
value in the vehicle/controller file the scenario names, and its descriptor carries the
schema's unit, description and range: one source of truth, overridable from a
``--params-file`` or ``-p``. An override outside the range stops the node at start with a
message naming the parameter and the range.
"""
from __future__ import annotations

import math
import sys
import time
from typing import Any, Callable, Optional, TypeVar

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterUninitializedException)
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from .. import paths
from ..params.errors import ParameterError
from ..params.schema import iter_quantities, replace_quantities
from ..scenario import Scenario, load_scenario

T = TypeVar("T")
_BIG = sys.float_info.max


class StartupError(RuntimeError):
    """A node cannot start: bad or missing parameter, unreadable file. Printed, exit status 2."""


def declare_scenario(node: Node) -> Scenario:
    """Declare ``scenario_file`` and load the scenario (vehicle file included)."""
    node.declare_parameter("scenario_file", "scenarios/step_steer.yaml", ParameterDescriptor(
        description="scenario YAML (absolute, or relative to the working directory or to eps_sim's config/)"))
    name = node.get_parameter("scenario_file").value
    if not isinstance(name, str) or not name:
        raise StartupError("parameter 'scenario_file': must be a non-empty string")
    try:
        return load_scenario(paths.resolve(name))
    except ParameterError as exc:
        raise StartupError(f"parameter 'scenario_file' = {name!r}: {exc}") from None


def declare_quantities(node: Node, prefix: str, params: T) -> T:
    """Declare every quantity of ``params`` as ``prefix.<name>`` and return the overridden copy."""
    updates: dict[str, float] = {}
    for info, value in iter_quantities(params):
        if value is None or math.isnan(value):
            continue  # an optional quantity left unset (e.g. the alternative of a derived value)
        name = f"{prefix}.{info.name}"
        b = info.bounds
        rng = FloatingPointRange(from_value=max(b.low, -_BIG), to_value=min(b.high, _BIG), step=0.0)
        descriptor = ParameterDescriptor(description=f"{info.doc} [{info.unit}] range {b.describe()}",
                                         floating_point_range=[rng])
        try:
            node.declare_parameter(name, float(value), descriptor)
            got = node.get_parameter(name).value
        except (InvalidParameterValueException, InvalidParameterTypeException,
                ParameterUninitializedException) as exc:
            raise StartupError(f"parameter '{name}': {exc}; allowed range {b.describe()} {info.unit}") from None
        if isinstance(got, int) and not isinstance(got, bool):
            got = float(got)
        if not isinstance(got, float):
            raise StartupError(f"parameter '{name}': must be a number [{info.unit}], got {got!r}")
        why = b.violation(got)
        if why:
            raise StartupError(f"parameter '{name}' = {got:g}: {why} {info.unit} (allowed range {b.describe()})")
        if got != value:
            updates[info.name] = got
    if not updates:
        return params
    try:
        return replace_quantities(params, updates)
    except (ValueError, ParameterError) as exc:
        raise StartupError(f"parameters '{prefix}.*': {exc}") from None


def declare_int(node: Node, name: str, default: int, low: int, high: int, doc: str) -> int:
    """Declare an integer parameter with a range; out of range stops the node with the range."""
    descriptor = ParameterDescriptor(description=f"{doc} range [{low}, {high}]",
                                     integer_range=[IntegerRange(from_value=low, to_value=high, step=1)])
    try:
        node.declare_parameter(name, default, descriptor)
    except (InvalidParameterValueException, InvalidParameterTypeException) as exc:
        raise StartupError(f"parameter '{name}': {exc}; allowed range [{low}, {high}]") from None
    return int(node.get_parameter(name).value)


class RejectionReporter:
    """Counts rejected input messages; warns (throttled) and publishes /diagnostics on change.

    Off the hot path: ``check()`` runs from a wall-clock periodic hook of the loop, so a step
    costs nothing when no message is rejected.
    """

    def __init__(self, node: Node, counters: Callable[[], dict[str, dict[str, int]]], period_s: float = 1.0):
        from diagnostic_msgs.msg import DiagnosticArray
        from ..lockstep import protocol
        self._node = node
        self._counters = counters
        self._last: dict[str, dict[str, int]] = {}
        self._pub = node.create_publisher(DiagnosticArray, "/diagnostics", protocol.qos_lockstep_writer())
        self._period_s = period_s
        self._t_warn = 0.0

    def check(self) -> None:
        counts = self._counters()
        if counts == self._last:
            return
        self._last = {k: dict(v) for k, v in counts.items()}
        now = time.monotonic()
        if now - self._t_warn >= self._period_s:
            self._t_warn = now
            self._node.get_logger().warning(f"rejected input messages: {counts}")
        self.publish(counts)

    def publish(self, counts: Optional[dict[str, dict[str, int]]] = None) -> None:
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
        counts = self._counters() if counts is None else counts
        array = DiagnosticArray()
        array.header.stamp = self._node.get_clock().now().to_msg()
        status = DiagnosticStatus()
        status.name = f"{self._node.get_name()}: input messages"
        status.hardware_id = "eps_sim"
        total = sum(sum(v.values()) for v in counts.values())
        status.level = DiagnosticStatus.WARN if total else DiagnosticStatus.OK
        status.message = f"{total} rejected" if total else "all accepted"
        status.values = [KeyValue(key=f"{topic}/{kind}", value=str(n))
                         for topic, kinds in sorted(counts.items()) for kind, n in sorted(kinds.items())]
        array.status = [status]
        self._pub.publish(array)


def run_node(factory: Callable[[], Any], args: Optional[list[str]] = None) -> int:
    """The ros2/examples main(): init, build, spin, handle Ctrl-C / external shutdown."""
    rclpy.init(args=args)
    node = None
    try:
        node = factory()
        reason = node.spin()
        return 0 if reason in (None, "stopped", "condition", "shutdown", "keyboard_interrupt", "interrupted") else 0
    except StartupError as exc:
        print(f"[{getattr(factory, '__name__', 'node')}] error: {exc}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    finally:
        if node is not None:
            try:
                node.close()
            except Exception:  # noqa: BLE001 - best effort at shutdown
                pass
        rclpy.try_shutdown()
