"""``eps-sim bag recover DIR`` / ``eps-sim bag info DIR``: hook with :func:`add_bag_parser`.

In eps_sim/cli.py::

    from eps_sim.bag.cli import add_bag_parser
    ...
    add_bag_parser(sub)          # sub = parser.add_subparsers(...)

Each command returns an exit code (0 ok, 2 on a :class:`BagError`, printed to stderr), so
``main()`` needs no extra exception handling.
"""
from __future__ import annotations

import argparse
import sys

from .errors import BagError


def cmd_bag_info(args: argparse.Namespace) -> int:
    from .reader import bag_summary, format_info

    try:
        sys.stdout.write(format_info(bag_summary(args.dir)))
    except BagError as exc:
        print(f"eps-sim bag info: error: {exc}", file=sys.stderr)
        return 2
    return 0


def cmd_bag_recover(args: argparse.Namespace) -> int:
    from .recover import recover_bag

    try:
        report = recover_bag(args.dir, force=args.force)
    except BagError as exc:
        print(f"eps-sim bag recover: error: {exc}", file=sys.stderr)
        return 2
    print(report)
    return 0


def add_bag_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``bag`` with the ``recover`` and ``info`` subcommands; returns the ``bag`` parser."""
    p = subparsers.add_parser("bag", help="rosbag2 (MCAP) bag tools: info, recover")
    bag_sub = p.add_subparsers(dest="bag_command", required=True)

    r = bag_sub.add_parser("recover", help="rebuild a bag left behind by a killed recorder (in place)",
                           description="Scan the MCAP file(s), keep every complete chunk, cut off the torn "
                                       "tail, write the summary/footer and metadata.yaml.")
    r.add_argument("dir", help="bag directory")
    r.add_argument("--force", action="store_true", help="rewrite metadata.yaml even if the bag is complete")
    r.set_defaults(func=cmd_bag_recover)

    i = bag_sub.add_parser("info", help="print what `ros2 bag info` prints")
    i.add_argument("dir", help="bag directory")
    i.set_defaults(func=cmd_bag_info)
    return p
