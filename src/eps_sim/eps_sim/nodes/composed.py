"""composed: several of the simulator's nodes in ONE process (scenario ``lockstep.composition: single``).

    composed "NAME [--ros-args ARGS...]" ... [--ros-args ARGS FOR EVERY NODE...]

Each quoted argument is one node: its name (driver_input, eps_controller, steering_plant,
vehicle_body, recorder, sim_clock) and the ROS arguments it would get as a process of its own
(``--params-file``, ``-p``, remaps), shell-quoted; ``eps-sim run --composition single`` gives each
node exactly those of ``processes`` mode. Every node stays its own ``rclpy.node.Node`` -- own name,
parameters, topics, services, ``stats_file`` -- but all share one rclpy context (samples between
them go intra-process) and ONE :class:`~eps_sim.lockstep.loop.LeanLoop`: one thread, one wait set,
no wake-up from process to process. The loop hands each sample of a node here to its readers here
itself (:meth:`~eps_sim.lockstep.loop.LeanLoop.connect_local`: the same bytes, without a DDS delivery,
wake-up and take; ticks included) and publishes it over DDS for everyone else. External participants
join over DDS as with separate processes.

The recorder takes the samples of the nodes in the process straight from their publishers (the same
bytes, without a DDS delivery: :meth:`RecorderNode.take_in_process`), those of external nodes over DDS.

Ends, each like the same end of the separate nodes, naming the node: the scenario's end (sim_clock
done: its last step waits for the recorder to hold every step) exit 0; a
lockstep timeout ``[sim_clock] error: ...`` exit 3; an integrity violation ``[<node>] lockstep
integrity: <node>: ...`` exit 4; a start-up error or a failed bag write ``[<node>] error: ...`` exit 2;
SIGINT or SIGTERM (also the parent's death, eps_sim.procs) exit 0. Whatever the end, every node
writes its statistics and the recorder closes its bag.
"""
from __future__ import annotations

import os
import shlex
import sys
from typing import Any, Callable, Optional, Sequence

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.utilities import remove_ros_args

from ..lockstep.coordinator import DiscoveryTimeout, LockstepTimeout
from ..lockstep.loop import LeanLoop
from ..lockstep.protocol import EXIT_INTEGRITY, LockstepIntegrityError
from ..params.errors import ParameterError
from ..recorder.node import RecorderNode, stop_on_sigint
from .common import StartupError, bad_ros_arguments, check_params_files, run_node
from .participant_node import ParticipantNode
from .driver_input import DriverInputNode
from .eps_controller import EpsControllerNode
from .sim_clock import EXIT_TIMEOUT, SimClockNode
from .steering_plant import SteeringPlantNode
from .vehicle_body import VehicleBodyNode

NODES: dict[str, Callable[..., Node]] = {
    "driver_input": DriverInputNode,
    "eps_controller": EpsControllerNode,
    "steering_plant": SteeringPlantNode,
    "vehicle_body": VehicleBodyNode,
    "recorder": RecorderNode,
    "sim_clock": SimClockNode,
}
USAGE = 'composed "NAME [--ros-args ARGS...]" ...'
#: EPS_SIM_LOCAL_DELIVERY=0: samples between the nodes go over DDS as between processes (A/B runs of
#: scripts/bench_lockstep.py); results never depend on it
LOCAL_DELIVERY = os.environ.get("EPS_SIM_LOCAL_DELIVERY", "1") not in ("0", "false", "no")


def parse_nodes(argv: Sequence[str]) -> list[tuple[str, list[str]]]:
    """(name, ROS arguments) of each node argument of ``argv`` (the process's own ROS arguments left out)."""
    nodes: list[tuple[str, list[str]]] = []
    for text in remove_ros_args(list(argv))[1:]:
        try:
            words = shlex.split(text)
        except ValueError as exc:
            raise StartupError(f"node argument {text!r}: {exc}") from None
        if not words or words[0] not in NODES:
            raise StartupError(f"node argument {text!r}: must start with one of {', '.join(NODES)}")
        if any(words[0] == name for name, _ in nodes):
            raise StartupError(f"node argument {text!r}: {words[0]} given twice")
        nodes.append((words[0], words[1:]))
    if not nodes:
        raise StartupError(f"no node given; usage: {USAGE}")
    return nodes


class Composed:
    """The nodes of one process: built in the order given on one loop, spun together, closed together."""

    def __init__(self, nodes: Sequence[tuple[str, list[str]]]) -> None:
        self.nodes: dict[str, Any] = {}
        self.loop: Optional[LeanLoop] = None
        try:
            for name, args in nodes:
                try:
                    check_params_files(args)
                    node = NODES[name](loop=self.loop, cli_args=args)
                except (StartupError, ParameterError, ParameterException) as exc:
                    raise StartupError(str(exc), node=name) from None
                except _rclpy.RCLInvalidROSArgsError as exc:
                    raise StartupError(str(bad_ros_arguments(exc)), node=name) from None
                self.nodes[name] = node
                self.loop = node.loop
            recorder = self.nodes.get("recorder")
            if recorder is not None:        # the recorder takes this process's samples from their publishers
                recorder.take_in_process(pub for node in self.nodes.values()
                                         if isinstance(node, ParticipantNode) for pub in node.lockstep.publishers)
            if LOCAL_DELIVERY:              # and so does every other node (eps_sim.lockstep.loop: local delivery)
                self.loop.connect_local()
        except BaseException:
            self.close()
            raise

    def spin(self) -> None:
        """Run to the end; raise SystemExit with the status of a failure (see the module doc)."""
        recorder: Optional[RecorderNode] = self.nodes.get("recorder")
        if recorder is not None:
            stop_on_sigint(self.loop)       # a Ctrl-C must not land inside a bag write
        status = 0
        failure = ""
        reason = ""
        try:
            reason = self.loop.spin()  # sim_clock's last step waits for the recorder's ack of it: the bag is whole
        except LockstepIntegrityError as exc:
            node = self.nodes.get(exc.who)
            if node is not None:
                node.integrity.append(str(exc))
            print(f"[{exc.who}] {exc}", file=sys.stderr)
            status, failure = EXIT_INTEGRITY, f"lockstep integrity violation: {exc}"
        except (LockstepTimeout, DiscoveryTimeout) as exc:
            print(f"[sim_clock] error: {exc}", file=sys.stderr)
            status, failure = EXIT_TIMEOUT, f"lockstep timeout: {exc}"
        finally:
            for node in self.nodes.values():
                node.write_stats()
        clock: Optional[SimClockNode] = self.nodes.get("sim_clock")
        if clock is not None:        # the end-of-run signal, for the participants of other processes
            # (the recorder's bag is closed after this: a stuck signal is no finished run, status 1)
            if failure:
                clock.announce_end(DiagnosticStatus.ERROR, failure, status, work_done=False)
            else:
                clock.announce_completion(str(reason), work_done=False)
        if status:
            raise SystemExit(status)
        if recorder is not None and recorder.write_error:
            raise StartupError(f"bag write failed: {recorder.write_error}", node="recorder")

    def close(self) -> None:
        """Close every node: the recorder first (it closes its bag, the one work left at the close),
        then the others, the last built first; a node's SystemExit (the recorder's unfinalized bag: 2)
        is raised once all are closed. (Each close ends in destroying the node's ROS entities, after
        which run_node's watchdog counts a stuck shutdown as the middleware's, no result changed: the
        bag must be closed before the first of them.)"""
        failure: Optional[SystemExit] = None
        recorder = self.nodes.get("recorder")
        others = [node for node in reversed(list(self.nodes.values())) if node is not recorder]
        for node in ([recorder] if recorder is not None else []) + others:
            try:
                node.close()
            except SystemExit as exc:
                failure = failure or exc
            except Exception:  # noqa: BLE001 - best effort at shutdown, as run_node does
                pass
        if failure is not None:
            raise failure


def main(args: Optional[list[str]] = None) -> int:
    argv = sys.argv if args is None else args
    return run_node(lambda: Composed(parse_nodes(argv)), args, label="composed")


if __name__ == "__main__":
    raise SystemExit(main())
