"""The `eps-sim` command line.

    eps-sim quickstart [--out DIR]          default step steer: key results + plot
    eps-sim batch SCENARIO.yaml --out DIR   run a scenario in one process without ROS
    eps-sim run SCENARIO.yaml --out DIR     run it as ROS 2 nodes, each its own process (or all in one)
    eps-sim bag info|recover DIR            inspect a bag / rebuild one after a crash
    eps-sim replay BAG [--lockstep] ...     publish a bag's messages (and /clock) again
    eps-sim analyze BAG --out DIR           ISO 7401/4138/13674-1, FMVSS 126 and EPS metrics + plots
    eps-sim report --out DIR                seed 000's Figs. 1-8 from recorded bags, claims checked
    eps-sim stability --vehicle FILE ...    eigenvalues, critical speed, Lyapunov, stability maps
    eps-sim fit SPEC.yaml --out DIR         fit vehicle/controller values to recorded bags, with a report
    eps-sim validate BAG... --out DIR       replay recorded bags with a parameter set and score the match
"""
from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
import time
from pathlib import Path
from typing import Callable

from . import progress
from .bag import CHUNK_COMPRESSIONS
from .batch.errors import Diverged
from .outdir import OutputDirError
from .params.errors import ParameterError
from .runner import COMPOSITIONS, EXIT_STATUSES, RunError

DEFAULT_SCENARIO = "scenarios/step_steer.yaml"


class CliError(RuntimeError):
    """A user-facing error: printed without a traceback, exit status 2."""


def _scenario_path(name: str) -> Path:
    from . import paths
    path = Path(name)
    if path.exists():
        return path
    resolved = paths.config_dir() / name
    if resolved.exists():
        return resolved
    raise CliError(f"scenario file not found: {name}")


def wall_seconds(text: str) -> float:
    """argparse type of --wall-timeout: a finite number of seconds > 0."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number of seconds > 0 (got {text!r})")
    return value


def run_epilog() -> str:
    lines = [f"  {code:>5}  {what}" for code, what in EXIT_STATUSES]
    return ("SIGINT, SIGTERM and SIGHUP stop every node and close the bag; the nodes of a\n"
            "killed eps-sim run (SIGKILL) get SIGTERM from the kernel and stop too.\n\n"
            "exit status:\n" + "\n".join(lines))


def cmd_quickstart(args: argparse.Namespace) -> int:
    from .quickstart import run_quickstart
    try:
        run_quickstart(_scenario_path(args.scenario), Path(args.out))
    except OutputDirError as exc:
        raise CliError(f"--out {exc}") from None
    return 0


def cmd_batch(args: argparse.Namespace) -> int:
    from .batch.engine import run_batch
    from .outdir import check_out_dir
    from .scenario import load_scenario
    scenario = load_scenario(_scenario_path(args.scenario))
    try:
        check_out_dir(Path(args.out))
    except OutputDirError as exc:
        raise CliError(f"--out {exc}") from None
    try:
        traj = run_batch(scenario, Path(args.out))
    except ParameterError:
        raise                                      # bad input found building the run (e.g. initial.steady_state)
    except Diverged as exc:                        # written whole (run.json says where), then one line
        raise CliError(f"{scenario.path}: {exc} (the run is in {Path(args.out) / 'trajectory.npz'})") from None
    except (ValueError, ArithmeticError) as exc:   # a model refusing a value the run reached (e.g. a speed)
        raise CliError(f"{scenario.path}: the run stopped: {' '.join(str(exc).split())}") from None
    print(f"{scenario.name}: {len(traj.time) - 1} steps of {scenario.timing.dt * 1e3:g} ms "
          f"in {traj.wall_time_s:.2f} s wall ({traj.real_time_factor:.0f}x real time) -> {args.out}")
    return 0


def cmd_layout(args: argparse.Namespace) -> int:
    from .layouts import WRITERS, LayoutError
    try:
        text = WRITERS[args.format](args.add)
    except LayoutError as exc:
        raise CliError(f"--add {exc}") from None
    out = Path(args.out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise CliError(f"--out {out}: cannot be written ({exc.strerror})") from None
    print(f"{args.format} layout -> {out}")
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    from .runner import check_namespace, run_scenario
    from .scenario import load_scenario
    namespace = check_namespace(args.namespace, what="--namespace")
    scenario = load_scenario(_scenario_path(args.scenario))
    out = Path(args.out)
    composition = args.composition or scenario.lockstep.composition
    try:
        with progress.bar(total=scenario.timing.steps, desc=scenario.name, unit="step") as shown:
            result = run_scenario(scenario, out, wall_timeout_s=args.wall_timeout, overwrite=args.overwrite,
                                  composition=composition, compression=args.compression,
                                  namespace=namespace, began_unix=process_start_unix(),
                                  on_progress=progress.follow_lockstep(shown, "eps-sim run"))
            if result.returncode == 0:
                shown.update(shown.total - shown.n)
    except OutputDirError as exc:
        raise CliError(f"--out {exc}") from None
    if result.returncode != 0:
        _report(f"eps-sim run: {result.message}", sys.stderr)
        return result.returncode
    for warning in result.warnings:
        _report(f"eps-sim run: warning: {warning}", sys.stderr)
    s = result.stats
    where = "every node its own process" if composition == "processes" else "every node in one process"
    t = result.timing
    _report(f"{scenario.name}: {s.get('step', 0)} lockstep steps of {scenario.timing.dt * 1e3:g} ms, {where}; "
            f"{s.get('us_per_step', float('nan')):.0f} us/step = {s.get('rtf', float('nan')):.2f}x "
            f"real time; whole run {t['wall_s']:.1f} s for {t['sim_s']:g} s simulated = "
            f"{t['real_time_factor']:.2f}x (start-up {t.get('startup_s', float('nan')):.1f} s) -> {out}", sys.stdout)
    return 0


def process_start_unix() -> float:
    """When this process started (Linux: /proc, to 10 ms; elsewhere now): the whole command's wall
    time, interpreter start and imports included, is what a user waits for."""
    try:
        ticks = int(Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()[19])   # starttime
        uptime = float(Path("/proc/uptime").read_text().split()[0])
        return time.time() - (uptime - ticks / os.sysconf("SC_CLK_TCK"))
    except (OSError, ValueError, IndexError):
        return time.time()


def _report(line: str, stream) -> None:
    """Print the run's outcome; a terminal already gone (SIGHUP) must not turn it into a traceback."""
    try:
        print(line, file=stream, flush=True)
    except OSError:
        pass


#: What a command's exit status means when its --help says nothing more particular.
GENERIC_EXIT_STATUSES = ("exit status: 0 done, 2 bad input (a file, key or option: one line names it) or a "
                         "run that stopped (a diverged state, a value a model refused: one line says where), "
                         "130 interrupted (Ctrl-C)")


def build_parser() -> argparse.ArgumentParser:
    from . import __version__
    parser = argparse.ArgumentParser(prog="eps-sim", description="EPS + vehicle dynamics simulator (ROS 2 Jazzy)",
                                     epilog=GENERIC_EXIT_STATUSES)
    parser.add_argument("--version", action="version", version=f"eps-sim {__version__}")
    add_verbosity_options(parser, default=progress.NORMAL)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("quickstart", help="run the default scenario, print key results, write a plot")
    p.add_argument("--scenario", default=DEFAULT_SCENARIO, help="scenario file (default: %(default)s)")
    p.add_argument("--out", default="out/quickstart", help="output directory (default: %(default)s)")
    p.set_defaults(func=cmd_quickstart)

    p = sub.add_parser("batch", help="run a scenario in one process without ROS")
    p.add_argument("scenario", help="scenario YAML file")
    p.add_argument("--out", required=True, help="output directory")
    p.set_defaults(func=cmd_batch)

    p = sub.add_parser("run", help="run a scenario as ROS 2 nodes in lockstep (each its own process, or one)",
                       epilog=run_epilog(), formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenario", help="scenario YAML file")
    p.add_argument("--out", required=True, help="output directory (bag, logs, stats, run.json); created if missing")
    p.add_argument("--overwrite", action="store_true", help="replace a previous run's outputs in OUT")
    p.add_argument("--wall-timeout", type=wall_seconds, default=None, metavar="SECONDS",
                   help="give up after this many wall seconds (exit 124)")
    p.add_argument("--composition", choices=COMPOSITIONS, default=None,
                   help="every built-in node its own process, or all in a single one "
                        "(default: the scenario's lockstep.composition, single if unset)")
    p.add_argument("--compression", choices=list(CHUNK_COMPRESSIONS), default="none",
                   help="the bag's MCAP chunk compression (default: %(default)s; the recorder's "
                        "'compression' parameter)")
    p.add_argument("--namespace", default="/", metavar="NS",
                   help="run every node, and so every topic, in this ROS namespace (e.g. /car1: "
                        "/car1/clock, /car1/vehicle/odom), so that simulators run side by side in one "
                        "domain; the bag names the topics as at the root (default: %(default)s)")
    # the command only starts and watches the nodes (each limits its own BLAS): no scipy import to limit it
    p.set_defaults(func=cmd_run, limit_blas=False)

    from .layouts import FORMATS
    p = sub.add_parser("layout", help="write a PlotJuggler or Foxglove layout of the simulator's topics")
    p.add_argument("format", choices=FORMATS, help="the viewer")
    p.add_argument("--out", required=True, help="the layout file to write")
    p.add_argument("--add", nargs="+", default=[], metavar="SIGNAL",
                   help="also plot these: a part output (plant.omega_c) or /topic:field (/vehicle/odom:position_y)")
    p.set_defaults(func=cmd_layout)

    from .analysis.cli import add_analyze_parser
    from .analysis.fault_reaction import add_faults_parser
    from .analysis.fmvss126 import add_fmvss126_parser
    from .bag.cli import add_bag_parser
    from .fit.cli import add_fit_parsers
    from .player.cli import add_replay_parser
    from .report.cli import add_report_parser
    from .stability.cli import add_stability_parser
    from .sweep.cli import add_sweep_parser
    add_bag_parser(sub)
    add_replay_parser(sub)
    add_analyze_parser(sub)
    add_fmvss126_parser(sub)
    add_faults_parser(sub)
    add_report_parser(sub)
    add_stability_parser(sub)
    add_sweep_parser(sub)
    add_fit_parsers(sub)
    for command in sub.choices.values():      # every --help says what its exit status means
        if not command.epilog:
            command.epilog = GENERIC_EXIT_STATUSES
        add_verbosity_options(command, default=argparse.SUPPRESS)   # also after the command's name
    return parser


def add_verbosity_options(parser: argparse.ArgumentParser, default: object) -> None:
    """-q/--quiet and -v/--verbose (eps_sim.progress); a command's own take ``SUPPRESS`` so that
    ``eps-sim -q run ...`` and ``eps-sim run ... -q`` both work."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument("-q", "--quiet", dest="verbosity", action="store_const", const=progress.QUIET,
                       default=default, help="no progress bars and nothing on stdout (errors still on stderr)")
    group.add_argument("-v", "--verbose", dest="verbosity", action="store_const", const=progress.VERBOSE,
                       default=default, help="also report progress as lines on stderr (what a run waits for)")


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "limit_blas", True):
        from .models.integrators import one_blas_thread
        one_blas_thread()
    func: Callable[[argparse.Namespace], int] = args.func
    progress.set_verbosity(args.verbosity)
    try:
        if args.verbosity == progress.QUIET:
            with open(os.devnull, "w", encoding="utf-8") as nowhere, contextlib.redirect_stdout(nowhere):
                return func(args)
        return func(args)
    except (ParameterError, CliError, RunError) as exc:
        print(f"eps-sim: error: {exc}", file=sys.stderr)
        return 2
    except Diverged as exc:     # a run of any command (faults, fmvss126, report, ...) that went non-finite
        print(f"eps-sim: error: {exc.scenario_path}: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("eps-sim: interrupted", file=sys.stderr)
        return 130
    except MemoryError as exc:  # what was asked of this machine is too much (a run too long, a sweep too large)
        print(f"eps-sim: error: out of memory: {exc or 'an allocation failed'}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
