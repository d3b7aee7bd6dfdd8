"""``eps-sim report --out DIR [--quick]``: hook into eps_sim/cli.py with :func:`add_report_parser`.

    from eps_sim.report.cli import add_report_parser
    add_report_parser(sub)

Exit status 0, or 2 with a one-line message when a run or its analysis fails.
Standalone: ``python -m eps_sim.report.cli --out DIR``.
"""
from __future__ import annotations

import argparse
import sys

from ..analysis.errors import AnalysisError
from ..bag.errors import BagError
from ..params.errors import ParameterError


def cmd_report(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ..outdir import OutputDirError, check_out_dir
    from .build import run_report
    from .runs import ReportError, user_domain    # here: they import rclpy
    try:
        check_out_dir(Path(args.out))   # a file where the directory must be: one line before any run
        if args.engine == "ros":
            user_domain()  # a bad ROS_DOMAIN_ID stops the report before it writes anything
        doc = run_report(args.out, quick=args.quick, engine=args.engine, jobs=args.jobs,
                         sensitivity=not args.no_sensitivity)
    except (ReportError, AnalysisError, BagError, ParameterError) as exc:
        print(f"eps-sim report: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except OutputDirError as exc:
        print(f"eps-sim report: error: --out {exc}", file=sys.stderr)
        return 2
    print(f"Fig. 1: {doc['fig1']['verdict']}")
    for c in doc["claims"]:
        print(f"Fig. {c['figure']} ({c['quantity']}): {c['verdict']} "
              f"(steady {(c['ratio_steady_3dof_to_2dof'] - 1) * 100:+.1f} %, peak {(c['ratio_peak_3dof_to_2dof'] - 1) * 100:+.1f} %)")
    print(f"-> {args.out}/report.html ({doc['wall_time_s']:.0f} s)")
    return 0


def add_report_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``report``; returns its parser."""
    from ..sweep.cli import positive_int
    p = subparsers.add_parser("report", help="reproduce seed 000's Figs. 1-8 from recorded runs (HTML)",
                              description="Run the seed-000 scenarios through the ROS nodes with the recorder, "
                                          "analyse the bags and write report.html with Fig. 1 (yaw-rate gain vs "
                                          "speed) and Figs. 2-8 (2-DOF vs 3-DOF), each with a verdict on the "
                                          "paper's claim.")
    p.add_argument("--out", required=True, help="output directory (report.html, PNGs, report.json, runs/)")
    p.add_argument("--quick", action="store_true", help="shorter runs, 4 speeds for Fig. 1, no 3-DOF sweep")
    p.add_argument("--engine", choices=("ros", "batch"), default="ros",
                   help="ros: every node its own process, recorded bags (default); batch: no ROS")
    p.add_argument("--jobs", type=positive_int, default=None,
                   help="runs at once, each on a reserved ROS domain (default: the number of CPUs); with "
                        "ROS_DOMAIN_ID set, every run uses that domain, one at a time")
    p.add_argument("--no-sensitivity", action="store_true", help="skip the roll-kinematics sensitivity table")
    p.set_defaults(func=cmd_report)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="eps-sim")
    add_report_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["report", *(sys.argv[1:] if argv is None else argv)])
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
