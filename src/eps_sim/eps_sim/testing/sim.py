"""The simulator's nodes for a user's test: in-process (threads) or as processes, test-owned clock.

Neither starts sim_clock: the test drives time with :class:`eps_sim.testing.clock.SteppedClock`.
Both clean up completely (loops stopped, threads joined, nodes destroyed, processes stopped and
reaped), also when the test fails; the processes are tied to the test process (eps_sim.procs), so a
killed pytest leaves none behind.
"""
from __future__ import annotations

import os
import subprocess
import threading
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

from rclpy.parameter import Parameter

from ..procs import spawn_child, stop_children
from ..runner import node_command

PARTICIPANTS = ("driver_input", "eps_controller", "steering_plant", "vehicle_body")


def node_class(name: str) -> Any:
    """The Node class of a simulator executable."""
    if name == "driver_input":
        from ..nodes.driver_input import DriverInputNode
        return DriverInputNode
    if name == "eps_controller":
        from ..nodes.eps_controller import EpsControllerNode
        return EpsControllerNode
    if name == "steering_plant":
        from ..nodes.steering_plant import SteeringPlantNode
        return SteeringPlantNode
    if name == "vehicle_body":
        from ..nodes.vehicle_body import VehicleBodyNode
        return VehicleBodyNode
    raise ValueError(f"unknown simulator node {name!r}; known: {', '.join(PARTICIPANTS)}")


class InProcessNodes:
    """Simulator nodes in this process, each spinning its own lean loop in a daemon thread."""

    def __init__(self, context: Any, scenario_file: str | Path, names: Sequence[str] = PARTICIPANTS,
                 parameters: Optional[Dict[str, Any]] = None) -> None:
        self.nodes: Dict[str, Any] = {}
        self._threads: List[threading.Thread] = []
        self.errors: Dict[str, BaseException] = {}
        overrides = [Parameter("scenario_file", value=str(scenario_file))]
        overrides += [Parameter(k, value=v) for k, v in (parameters or {}).items()]
        try:
            for name in names:
                self.nodes[name] = node_class(name)(context=context, parameter_overrides=list(overrides))
        except BaseException:
            self.close()
            raise
        for name, node in self.nodes.items():
            t = threading.Thread(target=self._spin, args=(name, node), name=f"eps_sim:{name}", daemon=True)
            t.start()
            self._threads.append(t)

    def _spin(self, name: str, node: Any) -> None:
        try:
            node.loop.spin()
        except BaseException as exc:  # noqa: BLE001 - reported to the test by check()
            self.errors[name] = exc

    def check(self) -> None:
        """Raise the first exception a node's loop died of."""
        for name, exc in self.errors.items():
            raise AssertionError(f"simulator node {name} failed: {exc!r}") from exc

    def close(self) -> None:
        for node in self.nodes.values():
            node.loop.stop()
        for t in self._threads:
            t.join(timeout=5.0)
        for node in self.nodes.values():
            try:
                node.close()
            except Exception:  # noqa: BLE001 - best effort: the context may be shutting down
                pass
        self.nodes.clear()
        self._threads.clear()


class NodeProcesses:
    """Simulator nodes as OS processes on the test's domain id (no sim_clock)."""

    def __init__(self, scenario_file: str | Path, domain_id: int, names: Sequence[str] = PARTICIPANTS,
                 log_dir: Optional[Path] = None) -> None:
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                   PYTHONUNBUFFERED="1")
        self.procs: Dict[str, subprocess.Popen] = {}
        self.log_dir = log_dir
        for name in names:
            self.procs[name] = spawn_child(node_command(name, Path(scenario_file)), env=env,
                                           log_path=log_dir / f"{name}.log" if log_dir else None,
                                           stdout=subprocess.DEVNULL)

    def check(self) -> None:
        for name, p in self.procs.items():
            if p.poll() is not None:
                raise AssertionError(f"simulator node {name} exited with status {p.returncode}")

    def close(self) -> None:
        stop_children(list(self.procs.values()))
        self.procs.clear()
