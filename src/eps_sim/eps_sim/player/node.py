"""bag_player: replay a bag into live nodes (free, lockstep participant, or lockstep clock owner).

    bag_player BAG [options] [--ros-args ...]          (ros2 run eps_sim bag_player BAG ...)
    eps-sim replay BAG [options]

Every option is also a ROS parameter of the node ``bag_player`` (``bag``, ``rate``,
``start_offset``, ``topics``, ``lockstep``, ``own_clock``, ``required``, ... -- see
config/ros/bag_player.yaml); an option given on the command line wins.  Errors in the bag or
the options are one line on stderr and exit status 2; a lockstep timeout in own-clock mode
exits 3, a required sample the live nodes did not send (a foreign publisher's) 4, as sim_clock.
See :mod:`eps_sim.player` for the modes.
"""
from __future__ import annotations

import os
import sys
from typing import Any, Dict, Optional, Sequence

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from ..lockstep import protocol
from ..lockstep.coordinator import DiscoveryTimeout, LockstepTimeout
from ..lockstep.loop import LeanLoop, StopReason
from ..nodes.common import process_defaults, release_ros, shutdown_watchdog
from .cli import build_arg_parser, coerce_options
from .core import BagPlayer
from .plan import OPTION_NAMES, PlayerError, ReplayOptions, build_plan, open_bag

NODE_NAME = "bag_player"
EXIT_OK = 0
EXIT_USAGE = 2
EXIT_TIMEOUT = 3
EXIT_INTEGRITY = protocol.EXIT_INTEGRITY


def declare_options(node: Node, explicit: Dict[str, Any]) -> ReplayOptions:
    """Declare every option as a ROS parameter (dynamically typed, default = the option's
    default) and return the options: command line > ROS parameter > default."""
    defaults = ReplayOptions()
    values: Dict[str, Any] = {}
    for name in OPTION_NAMES:
        default = getattr(defaults, name)
        if isinstance(default, (tuple, list)):
            default = None                 # string arrays: unset unless given
        node.declare_parameter(name, default, ParameterDescriptor(
            dynamic_typing=True, read_only=True,   # read at start only: a runtime change is refused
            description=f"replay option '{name}' (see `bag_player --help`)"))
        v = node.get_parameter(name).value
        if v is not None:
            values[name] = list(v) if isinstance(v, (list, tuple)) else v
    values.update(explicit)
    return coerce_options(values)


class BagPlayerNode(Node):
    def __init__(self, explicit: Optional[Dict[str, Any]] = None, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.options = declare_options(self, dict(explicit or {}))
        self.plan = build_plan(self.options)
        self.loop = LeanLoop(self)
        self.player = BagPlayer(self, self.loop, self.plan)

    def spin(self) -> int:
        """Replay; returns the exit status."""
        try:
            reason = self.player.run()
        except (LockstepTimeout, DiscoveryTimeout) as exc:
            print(f"[{NODE_NAME}] error: {exc}", file=sys.stderr)
            return EXIT_TIMEOUT
        except protocol.LockstepIntegrityError as exc:
            print(f"[{NODE_NAME}] error: {exc}", file=sys.stderr)
            return EXIT_INTEGRITY
        stats = self.player.stats()
        if reason not in (StopReason.INTERRUPT, StopReason.SHUTDOWN):
            self.get_logger().info(f"done: {stats['messages']} messages in {stats['groups']} "
                                   f"{'time groups' if self.player.mode == 'free' else 'steps'}")
        return EXIT_OK

    def close(self) -> None:
        self.loop.close()
        release_ros(self)


def _precheck(explicit: Dict[str, Any]) -> None:
    """Fail fast (before DDS starts) on a missing, damaged or empty bag given on the command line
    (the other options are checked once the ROS parameters are known)."""
    if explicit.get("bag"):
        open_bag(str(explicit["bag"]))


def run_player(explicit: Dict[str, Any], ros_argv: Optional[Sequence[str]] = None,
               prog: str = NODE_NAME) -> int:
    """Run the player with the given explicit options (name -> value) and ROS arguments."""
    try:
        _precheck(explicit)
    except PlayerError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    process_defaults()    # as every eps_sim node
    rclpy.init(args=list(ros_argv) if ros_argv is not None else None)
    node = None
    status = [EXIT_OK]     # the player's outcome, for the shutdown watchdog (as run_node's)
    try:
        node = BagPlayerNode(explicit)
        status[0] = node.spin()
        return status[0]
    except PlayerError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        status[0] = EXIT_USAGE
        return EXIT_USAGE
    except (KeyboardInterrupt, ExternalShutdownException):
        return EXIT_OK
    finally:
        watchdog = shutdown_watchdog(prog, status)   # a shutdown stuck in the middleware ends, not hangs
        watchdog.start()
        if node is not None:
            try:
                node.close()
            except Exception:  # noqa: BLE001 - best effort at shutdown
                pass
        rclpy.try_shutdown()
        watchdog.cancel()


def main(args: Optional[Sequence[str]] = None) -> int:
    """Console script ``bag_player``: ``args`` is a full argv (program name first), default sys.argv."""
    from rclpy.utilities import remove_ros_args
    argv = list(sys.argv if args is None else args)
    ns = build_arg_parser(NODE_NAME).parse_args(remove_ros_args(argv)[1:])
    return run_player(vars(ns), ros_argv=argv)


if __name__ == "__main__":
    raise SystemExit(main())
