"""`eps-sim stability`: the linear stability analysis from the command line.

    eps-sim stability --vehicle vehicles/seed001_ning2013.yaml --controller none --speeds 1:60:60 \
        --map damping --out out/stability

Register it with :func:`add_stability_parser` (eps_sim/cli.py calls it with its sub-parsers).
Writes ``stability.json`` (every number), ``summary.txt`` and the PNG plots to ``--out`` and prints
the summary. Bad input (a missing file, a speed <= 0, a singular parameter set) prints one line
``eps-sim stability: error: ...`` and returns 2, without a traceback.

``--delay``: ``none`` is the continuous model; ``pade`` delays the motor command by
``--delay-steps`` controller periods (1.5: one period of transport plus half a period of
zero-order hold) through a Padé approximant of order ``--pade-order``; ``discrete`` analyses the
exact sampled lockstep (step ``--dt``) that the batch engine runs (docs/STABILITY.md).
"""
from __future__ import annotations

import argparse
import math
import sys
import warnings
from pathlib import Path
from typing import Sequence

import numpy as np

from .. import paths
from ..control import AssistParams, load_assist_params
from ..outdir import OutputDirError, check_out_dir
from ..params.errors import ParameterError
from ..params.vehicle import VehicleParams, load_vehicle
from .errors import StabilityError
from .options import DELAYS, DOFS, HANDWHEEL, MAP_PARAMETERS, METHODS, SUBSYSTEMS, TYRE_MODELS, StabilityOptions


def parse_range(text: str, what: str) -> list[float]:
    """'start:stop:n' -> n evenly spaced values (n >= 1; n = 1 gives [start]); a bare number -> [it]."""
    parts = text.split(":")
    try:
        if len(parts) == 1:
            return [float(parts[0])]
        if len(parts) != 3:
            raise ValueError
        start, stop, count = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise StabilityError(f"{what} must be start:stop:n or a number (got {text!r})") from None
    if count < 1:
        raise StabilityError(f"{what}: n must be >= 1 (got {count})")
    values = list(np.linspace(start, stop, count)) if count > 1 else [start]
    if not all(np.isfinite(values)):
        raise StabilityError(f"{what} must be finite (got {text!r})")
    return [float(v) for v in values]


def _input_path(name: str) -> Path:
    path = Path(name)
    if path.exists():
        return path
    resolved = paths.resolve(name)
    if resolved.exists():
        return resolved
    raise StabilityError(f"file not found: {name}")


def _inputs(args: argparse.Namespace) -> tuple[VehicleParams, AssistParams | None, str, float]:
    """(vehicle, controller, dof, dt) from --vehicle/--scenario, --controller, --dof, --dt."""
    dof, dt = "bicycle", 0.001
    controller_path: Path | None = None
    if args.scenario:
        from ..scenario import load_scenario
        scenario = load_scenario(_input_path(args.scenario))
        vehicle = scenario.vehicle
        controller_path = scenario.controller_path
        dof, dt = scenario.model.dof, scenario.timing.dt
    elif args.vehicle:
        vehicle = load_vehicle(_input_path(args.vehicle))
    else:
        raise StabilityError("give --vehicle FILE or --scenario FILE")
    if args.controller is not None:
        controller_path = None if args.controller == "none" else _input_path(args.controller)
    controller = load_assist_params(controller_path) if controller_path is not None else None
    if controller is not None and controller.mode == "none":
        controller = None
    return vehicle, controller, args.dof or dof, args.dt if args.dt is not None else dt


def run(args: argparse.Namespace) -> int:
    """The `stability` sub-command (see the module docstring)."""
    try:
        vehicle, controller, dof, dt = _inputs(args)
        check_out_dir(Path(args.out))    # a file where the directory must be: said before the analysis runs
        options = StabilityOptions(dof=dof, handwheel=args.handwheel, delay=args.delay, controller_dt=dt,
                                   delay_steps=args.delay_steps, pade_order=args.pade_order,
                                   operating_torque=args.operating_torque, boost_gain=args.boost_gain,
                                   method=args.method, tyre_model=args.tyre_model, subsystem=args.subsystem)
        speeds = parse_range(args.speeds, "--speeds")
        if any(b <= a for a, b in zip(speeds, speeds[1:])):   # the intervals and crossings read the grid upwards
            raise StabilityError(f"--speeds must rise: start < stop (got {args.speeds!r})")
        if not (math.isfinite(args.summary_speed) and args.summary_speed > 0.0):
            raise StabilityError(f"--summary-speed must be a speed > 0 m/s (got {args.summary_speed!r})")
        map_values: dict[str, list[float]] = {}
        for item in args.map_range or []:
            name, _, spec = item.partition("=")
            if name not in MAP_PARAMETERS or not spec:
                raise StabilityError(f"--map-range must be PARAMETER=start:stop:n with PARAMETER one of "
                                     f"{', '.join(MAP_PARAMETERS)} (got {item!r})")
            map_values[name] = parse_range(spec, f"--map-range {name}")
        from .analysis import analyse_stability    # here: scipy, which the argument parser need not import
        from .seed001 import PAPER_CRITICAL_SPEED
        reference = PAPER_CRITICAL_SPEED if vehicle.name.startswith("seed001") else None
        with warnings.catch_warnings():   # scipy on a singular A (a free steering without road load): the
            warnings.simplefilter("ignore", RuntimeWarning)      # summary says what the eigenvalues say
            report = analyse_stability(vehicle, controller, speeds, options, maps=tuple(dict.fromkeys(args.map or [])),
                                       map_values=map_values, reference_critical_speed=reference)
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        files = [report.write_json(out / "stability.json")]
        (out / "summary.txt").write_text(report.summary(args.summary_speed) + "\n", encoding="utf-8")
        files.append(out / "summary.txt")
        if not args.no_plots:
            files += report.write_plots(out)
    except OutputDirError as exc:
        print(f"eps-sim stability: error: --out {exc}", file=sys.stderr)
        return 2
    except (StabilityError, ParameterError, OSError) as exc:
        print(f"eps-sim stability: error: {exc}", file=sys.stderr)
        return 2
    print(report.summary(args.summary_speed))
    print(f"  wrote {', '.join(f.name for f in files)} to {out}")
    return 0


def add_stability_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register the `stability` sub-command on ``subparsers`` (of the `eps-sim` parser)."""
    p = subparsers.add_parser("stability", help="eigenvalues, critical speed, Lyapunov tests and stability maps",
                              description=__doc__.split("\n\n")[0],
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    source = p.add_mutually_exclusive_group()
    source.add_argument("--vehicle", metavar="FILE", help="vehicle file (relative to . or config/)")
    source.add_argument("--scenario", metavar="FILE", help="scenario file: its vehicle, controller, dof and dt")
    p.add_argument("--controller", metavar="FILE|none", default=None,
                   help="controller file, or none for manual steering (default: the scenario's, else none)")
    p.add_argument("--dof", choices=DOFS, default=None, help="vehicle model (default: the scenario's, else bicycle)")
    p.add_argument("--speeds", default="1:60:60", metavar="START:STOP:N", help="rising speeds in m/s (default %(default)s)")
    p.add_argument("--subsystem", choices=SUBSYSTEMS, default="coupled",
                   help="coupled: steering and vehicle together; vehicle: the car with its steering locked "
                        "(road-wheel angle 0); steering: the column and EPS without road load, which hands-free "
                        "turns freely (a zero eigenvalue: use --handwheel held) (default %(default)s)")
    p.add_argument("--handwheel", choices=HANDWHEEL, default="free",
                   help="free: hands off, T_h = 0; held: theta_h = 0 (default %(default)s)")
    p.add_argument("--delay", choices=DELAYS, default="none",
                   help="controller sampling delay: none, pade (Padé of --delay-steps periods) or discrete "
                        "(the exact sampled lockstep) (default %(default)s)")
    p.add_argument("--delay-steps", type=float, default=1.5, help="Padé delay in controller periods (default 1.5)")
    p.add_argument("--pade-order", type=int, default=2, help="Padé order 1..6 (default 2)")
    p.add_argument("--dt", type=float, default=None, help="controller period / lockstep step in s "
                                                          "(default: the scenario's, else 0.001)")
    p.add_argument("--method", choices=METHODS, default="analytic",
                   help="analytic assembly or numerical Jacobian of the model functions (default %(default)s)")
    p.add_argument("--tyre-model", choices=TYRE_MODELS, default="linear", help="tyres of --method numerical")
    p.add_argument("--boost-gain", type=float, default=None, help="replace the boost-curve slope (1)")
    p.add_argument("--operating-torque", type=float, default=0.0,
                   help="torsion-bar torque (N*m) at which the boost curve is linearised (default 0)")
    p.add_argument("--map", action="append", choices=tuple(MAP_PARAMETERS),
                   help="stability map over speed x assist gain | B_h | K_s (repeatable)")
    p.add_argument("--map-range", action="append", metavar="PARAM=START:STOP:N",
                   help="grid of a map parameter, e.g. damping=0:0.5:26")
    p.add_argument("--summary-speed", type=float, default=30.0, help="speed whose modes the summary lists")
    p.add_argument("--no-plots", action="store_true", help="write no PNG files")
    p.add_argument("--out", default="out/stability", help="output directory (default %(default)s)")
    p.set_defaults(func=run)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Stand-alone entry (python -m eps_sim.stability.cli ...): the `stability` arguments only."""
    parser = argparse.ArgumentParser(prog="eps-sim")
    sub = parser.add_subparsers(dest="command", required=True)
    add_stability_parser(sub)
    args = parser.parse_args(["stability", *(argv if argv is not None else sys.argv[1:])])
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
