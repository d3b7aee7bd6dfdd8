"""Command-line options of the player, shared by ``bag_player`` and ``eps-sim replay``.

In eps_sim/cli.py::

    from .player.cli import add_replay_parser
    ...
    add_replay_parser(sub)          # sub = parser.add_subparsers(...)

``eps-sim replay BAG [options]`` then runs the player in-process and returns its exit status
(0 done, 2 bad bag/option -- one line on stderr --, 3 lockstep timeout in own-clock mode), so
``main()`` needs no extra exception handling.  ``bag_player`` takes the same options (plus
``--ros-args ...``; every option is also a ROS parameter of the node, see
config/ros/bag_player.yaml; an option given on the command line wins over the parameter).
"""
from __future__ import annotations

import argparse
import math
import sys
from typing import Any, Dict, Mapping

from .plan import OPTION_NAMES, PlayerError, ReplayOptions

S = argparse.SUPPRESS

EPILOG = """modes:
  (default)            free replay: wall-paced at --rate, /clock from bag time (the player owns the clock)
  --lockstep           lockstep participant: on /clock k from a live sim_clock publish the bag's step k;
                       list the printed last topic in sim_clock's required_topics
  --lockstep --own-clock --required /topic ...
                       the player is the lockstep clock of live nodes: bag step k, then /clock k, then wait
                       for every required topic stamped k
  --through CMD --outputs /topic ... [--compare REF_BAG]
                       regression of a node: own-clock through the node CMD, its outputs recorded and compared

exit status: 0 done, 2 bad bag or option, 3 lockstep timeout (own-clock; --through: the node did not
answer), 4 a required sample the live nodes did not send (a foreign publisher on the topic, named);
with --through: 0 the outputs match, 1 they differ (the first difference is printed)"""


def add_replay_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the player's options to ``p`` (defaults suppressed: only what is given appears)."""
    p.add_argument("bag", nargs="?", default=S, help="bag directory (rosbag2 MCAP)")
    p.add_argument("-r", "--rate", default=S, metavar="FACTOR",
                   help="free replay: wall pacing factor (default 1.0; 0 or 'max' = as fast as possible)")
    p.add_argument("--start-offset", dest="start_offset", type=float, default=S, metavar="S",
                   help="skip the first S seconds of the bag")
    p.add_argument("--duration", type=float, default=S, metavar="S",
                   help="replay at most S seconds of bag time (after the offset)")
    p.add_argument("-l", "--loop", action="store_true", default=S, help="free replay: start over at the end")
    p.add_argument("--topics", nargs="+", default=S, metavar="TOPIC",
                   help="replay only these topics (in this order within a step)")
    p.add_argument("-e", "--regex", default=S, metavar="RE", help="also replay topics matching RE")
    p.add_argument("--exclude-topics", dest="exclude_topics", nargs="+", default=S, metavar="TOPIC",
                   help="do not replay these topics")
    p.add_argument("-x", "--exclude-regex", dest="exclude_regex", default=S, metavar="RE",
                   help="do not replay topics matching RE")
    p.add_argument("-m", "--remap", nargs="+", default=S, metavar="OLD:=NEW",
                   help="publish bag topic OLD as NEW")
    p.add_argument("--no-clock", dest="clock", action="store_false", default=S,
                   help="free replay: do not publish /clock")
    p.add_argument("--lockstep", action="store_true", default=S,
                   help="advance one lockstep step at a time (participant of a live sim_clock)")
    p.add_argument("--own-clock", dest="own_clock", action="store_true", default=S,
                   help="with --lockstep: be the lockstep clock and wait for --required topics")
    p.add_argument("--required", nargs="+", default=S, metavar="TOPIC[:N]",
                   help="own-clock: topics whose step-k sample completes step k (one per live participant)")
    p.add_argument("--dt", type=float, default=S, metavar="S", help="lockstep step [s] (default: from the bag)")
    p.add_argument("-d", "--delay", type=float, default=S, metavar="S",
                   help="free replay: wait S wall seconds before the first message")
    p.add_argument("--qos-depth", dest="qos_depth", type=int, default=S, metavar="N",
                   help="keep-last depth of the publishers when the bag records none (default 1000)")
    p.add_argument("--timeout", type=float, default=S, metavar="S",
                   help="own-clock: stop (exit 3) when a required topic is missing this long (default 5)")
    p.add_argument("--discovery-timeout", dest="discovery_timeout", type=float, default=S, metavar="S",
                   help="own-clock: wall seconds to wait for the required publishers (default 30)")
    return p


def build_arg_parser(prog: str = "bag_player") -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=prog, description="Replay a rosbag2 (MCAP) bag with its recorded QoS.",
                                epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    return add_replay_arguments(p)


def explicit_options(ns: argparse.Namespace) -> Dict[str, Any]:
    """The player options present in a parsed namespace (only those given)."""
    return {k: v for k, v in vars(ns).items() if k in OPTION_NAMES}


# ---------------------------------------------------------------------------------------------
# coercion (CLI strings and ROS parameter values alike)
# ---------------------------------------------------------------------------------------------
_FLOATS = ("rate", "start_offset", "duration", "dt", "delay", "timeout", "discovery_timeout")
_BOOLS = ("loop", "clock", "lockstep", "own_clock")
_LISTS = ("topics", "exclude_topics", "remap", "required")
_STRS = ("bag", "regex", "exclude_regex")


def coerce_options(values: Mapping[str, Any]) -> ReplayOptions:
    """ReplayOptions from loosely typed values (``None`` = default); PlayerError names the bad one."""
    defaults = ReplayOptions()
    out: Dict[str, Any] = {}
    for name, v in values.items():
        if name not in OPTION_NAMES:
            raise PlayerError(f"unknown option {name!r}")
        if v is None:
            continue
        if name == "rate" and isinstance(v, str) and v.strip().lower() == "max":
            v = 0.0
        if name in _FLOATS:
            try:
                if isinstance(v, bool):
                    raise ValueError
                f = float(v)
            except (TypeError, ValueError):
                raise PlayerError(f"{name}: expected a number, got {v!r}") from None
            if not math.isfinite(f) or f < 0:
                raise PlayerError(f"{name}: must be a finite number >= 0, got {v!r}")
            out[name] = f
        elif name in _BOOLS:
            if isinstance(v, str) and v.lower() in ("true", "false"):
                v = v.lower() == "true"
            if not isinstance(v, bool):
                raise PlayerError(f"{name}: expected true or false, got {v!r}")
            out[name] = v
        elif name in _LISTS:
            if isinstance(v, str):
                v = [v] if v else []
            if not all(isinstance(x, str) for x in v):
                raise PlayerError(f"{name}: expected a list of strings, got {v!r}")
            out[name] = tuple(x for x in v if x)
        elif name in _STRS:
            if not isinstance(v, str):
                raise PlayerError(f"{name}: expected a string, got {v!r}")
            out[name] = v
        elif name == "qos_depth":
            if isinstance(v, bool) or not isinstance(v, int) and not (isinstance(v, str) and v.isdigit()):
                raise PlayerError(f"qos_depth: expected an integer, got {v!r}")
            out[name] = int(v)
    options = ReplayOptions(**{**{f: getattr(defaults, f) for f in OPTION_NAMES}, **out})
    return options


# ---------------------------------------------------------------------------------------------
# eps-sim replay
# ---------------------------------------------------------------------------------------------
def cmd_replay(args: argparse.Namespace) -> int:
    if args.through is not None:
        from .through import cmd_through
        if not hasattr(args, "bag"):
            print("eps-sim replay: error: --through needs the BAG to replay", file=sys.stderr)
            return 2
        return cmd_through(args)
    given = [flag for flag, value in (("--outputs", args.outputs), ("--compare", args.compare), ("--out", args.out))
             if value is not None]
    if given:
        print(f"eps-sim replay: error: {given[0]} is for a replay --through a node", file=sys.stderr)
        return 2
    from .node import run_player
    return run_player(explicit_options(args), ros_argv=["eps-sim"], prog="eps-sim replay")


def tolerance(text: str) -> float:
    """argparse type of --rtol/--atol: a finite number >= 0."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value >= 0.0):
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0 (got {text!r})")
    return value


def add_replay_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``replay`` (``eps-sim replay BAG [options]``); returns its parser."""
    p = subparsers.add_parser("replay", help="replay a bag (free, or lockstep with live nodes)",
                              description="Replay a rosbag2 (MCAP) bag with its recorded QoS as raw CDR.",
                              epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_replay_arguments(p)
    through = p.add_argument_group("replay through a node (regression test of a node against a recorded drive)")
    through.add_argument("--through", default=None, metavar="CMD",
                         help="start CMD (a node, a lockstep participant) and play the bag's other topics "
                              "into it, the player as its clock")
    through.add_argument("--outputs", nargs="+", default=None, metavar="TOPIC",
                         help="the topics the node publishes (recorded, compared; not replayed)")
    through.add_argument("--compare", default=None, metavar="REF_BAG",
                         help="the bag the outputs must match (default: BAG itself)")
    through.add_argument("--out", default=None, metavar="DIR",
                         help="where the outputs' bag (DIR/bag) and the node's log go (default: out/replay_through)")
    through.add_argument("--rtol", type=tolerance, default=0.0, help="relative tolerance of the comparison (default 0)")
    through.add_argument("--atol", type=tolerance, default=0.0, help="absolute tolerance of the comparison (default 0)")
    p.set_defaults(func=cmd_replay)
    return p
