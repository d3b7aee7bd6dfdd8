"""``eps-sim bag recover DIR`` / ``eps-sim bag info DIR``: hook with :func:`add_bag_parser`.

In eps_sim/cli.py::

    from eps_sim.bag.cli import add_bag_parser
    ...
    add_bag_parser(sub)          # sub = parser.add_subparsers(...)

Each command returns an exit code, so ``main()`` needs no extra exception handling: ``info``
0 or 2 (a :class:`BagError`: one line on stderr); ``recover`` 0 (nothing lost), 1 (repaired,
messages lost: the report lists them) or 2 (nothing written).
"""
from __future__ import annotations

import argparse
import sys

from .errors import BagError

RECOVER_EPILOG = """\
By default the repaired bag is written as a new directory beside the original (DIR_recovered,
or --out NEW) and the original is not touched. --in-place replaces each damaged file instead,
keeping the original under a backup name (FILE.bak, FILE.bak.1, ...) that the report names.
Either way the new files are complete and fsynced before they appear; a full disk or any other
failure leaves everything as it was. An intact bag is left alone.

Every chunk whose records pass their CRC is kept, wherever it is in the file; the report lists
each lost chunk's log-time range and message count.

exit status: 0 repaired (or intact) and nothing lost, 1 repaired but messages were lost (listed),
2 nothing written (not a bag, not MCAP, output exists, disk full, ...)"""


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


def cmd_bag_info(args: argparse.Namespace) -> int:
    from .reader import bag_summary, format_info

    try:
        sys.stdout.write(format_info(bag_summary(args.dir)))
    except BagError as exc:
        print(f"eps-sim bag info: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    return 0


def cmd_bag_recover(args: argparse.Namespace) -> int:
    from .recover import default_out, recover_bag

    out = None if args.in_place else (args.out or default_out(args.dir))
    try:
        report = recover_bag(args.dir, out=out, force=args.force)
    except BagError as exc:
        print(f"eps-sim bag recover: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    print(report)
    return 0 if report.messages_lost == 0 else 1


def add_bag_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``bag`` with the ``recover`` and ``info`` subcommands; returns the ``bag`` parser."""
    p = subparsers.add_parser("bag", help="rosbag2 (MCAP) bag tools: info, recover")
    bag_sub = p.add_subparsers(dest="bag_command", required=True)

    r = bag_sub.add_parser("recover", help="rebuild a damaged or cut-off bag from everything intact in it",
                           description="Scan the MCAP file(s) past any damage, keep every intact chunk,\n"
                                       "regenerate indexes, summary, footer and metadata.yaml, and report\n"
                                       "exactly what was lost.",
                           epilog=RECOVER_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    r.add_argument("dir", metavar="DIR", help="bag directory")
    where = r.add_mutually_exclusive_group()
    where.add_argument("--out", metavar="NEW", help="write the repaired bag here (default: DIR_recovered)")
    where.add_argument("--in-place", action="store_true",
                       help="replace the damaged files in DIR, keeping the originals as named backups")
    r.add_argument("--force", action="store_true",
                   help="rebuild even if every check passes (in place: rewrite metadata.yaml only)")
    r.set_defaults(func=cmd_bag_recover)

    i = bag_sub.add_parser("info", help="print what `ros2 bag info` prints (after checking the whole bag)",
                           epilog="exit status: 0 printed, 2 not a bag it can read (one line names the file "
                                  "and why; `eps-sim bag recover` repairs a damaged one)")
    i.add_argument("dir", help="bag directory")
    i.set_defaults(func=cmd_bag_info)
    return p
