"""``eps-sim sweep SPEC --out DIR``: run a sweep; ``--export ID --out FILE``: one variant's scenario."""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path


def cmd_sweep(args: argparse.Namespace) -> int:
    from ..params.errors import ParameterError
    from .run import SweepError
    from .spec import check_spec, load_spec
    try:
        spec = load_spec(args.spec)
        check_spec(spec)
        if args.export is not None:
            from .export import export_variant
            written = export_variant(spec, args.export, Path(args.out))
            print(f"variant {args.export} of {spec.name} -> {', '.join(str(p) for p in written)}")
            return 0
        from ..procs import interrupt_on_sigterm
        from .run import RESULTS, run_sweep
        interrupt_on_sigterm()      # SIGTERM (timeout, a job scheduler) as Ctrl-C: the rows kept, how to resume
        out = Path(args.out)
        try:
            summary = run_sweep(spec, out, jobs=args.jobs, resume=args.resume, progress=True,
                                scheduler=args.scheduler, scheduler_timeout_s=args.scheduler_timeout)
        except KeyboardInterrupt:
            print(f"eps-sim sweep: interrupted; the finished variants are kept in {out}; go on with: "
                  f"eps-sim sweep {args.spec} --out {out} --resume", file=sys.stderr)
            return 130
    except (ParameterError, SweepError) as exc:
        print(f"eps-sim sweep: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    print(f"{spec.name}: {summary['variants']} variants ({summary['ok']} ok, {summary['invalid']} invalid, "
          f"{summary['failed']} failed) in {summary['wall_s']:.1f} s on {summary['jobs']} worker(s), "
          f"{summary['how_run'].get('as arrays', 0)} run as arrays (sweep.json: how_run) -> {out / RESULTS}")
    return 0


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1 (got {text!r})") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1 (got {value})")
    return value


def positive_seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number of seconds > 0 (got {text!r})") from None
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"must be a number of seconds > 0 (got {text})")
    return value


def add_sweep_parser(sub) -> None:
    from .run import SCHEDULER_TIMEOUT_S
    p = sub.add_parser("sweep", help="run a parameter sweep in the batch engine (a metrics table), or export a variant",
                       description="Run every variant of a sweep spec (config/sweeps/) through the batch engine and "
                                   "the analysis: one row per variant in DIR/results.csv. Exit status: 0 done, "
                                   "2 bad spec or option, 130 interrupted (the finished variants are kept: --resume).")
    p.add_argument("spec", help="sweep spec YAML (format eps_sim/sweep/1)")
    p.add_argument("--out", required=True, help="output directory; with --export, the scenario file to write")
    p.add_argument("--jobs", type=positive_int, default=None, help="worker processes (default: every CPU this process may use)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on the Dask distributed cluster of this scheduler (default: $DASK_SCHEDULER_ADDRESS; "
                        "unset: worker processes here)")
    p.add_argument("--scheduler-timeout", type=positive_seconds, default=SCHEDULER_TIMEOUT_S, metavar="SECONDS",
                   help=f"how long to wait for the scheduler to answer (default {SCHEDULER_TIMEOUT_S:g} s)")
    p.add_argument("--resume", action="store_true", help="run only the variants an interrupted sweep in --out lacks")
    p.add_argument("--export", type=int, default=None, metavar="VARIANT",
                   help="write this variant's scenario to --out (eps-sim batch / run reproduce its row)")
    p.set_defaults(func=cmd_sweep)
