"""``eps-sim fit SPEC --out DIR`` and ``eps-sim validate BAG... --vehicle V --controller C --out DIR``.

Exit status: 0 done, 2 bad input (one line names the spec key, bag or option and the reason),
3 the fit did not converge (the report says so with its last cost; no fitted file is written),
130 interrupted.
"""
from __future__ import annotations

import argparse
import shlex
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Any

FIT_EXIT = ("exit status: 0 fitted, 2 bad input (one line names the spec key, bag or option), "
            "3 did not converge (report written with the last cost, no fitted file), 130 interrupted")
NOT_CONVERGED = 3


class CliError(ValueError):
    """A bad option or bag of ``eps-sim fit`` / ``validate`` (one line, exit status 2)."""


def _refusing(command: str, run: Any, args: argparse.Namespace) -> int:
    """``run(args)``, a bad spec, bag or option printed as one line (exit status 2)."""
    from ..params.errors import ParameterError
    from ..procs import interrupt_on_sigterm
    from .recordings import RecordingError
    interrupt_on_sigterm()
    try:
        return run(args)
    except (ParameterError, RecordingError, CliError) as exc:
        print(f"eps-sim {command}: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2


def _out_dir(out: str) -> Path:
    """``--out``, checked (it is created only once there is something to write into it)."""
    from ..outdir import OutputDirError, check_out_dir
    path = Path(out)
    try:
        check_out_dir(path)
    except OutputDirError as exc:
        raise CliError(f"--out {exc}") from None
    return path


def _create(out: Path, work: Path) -> None:
    """Create ``out`` and put the replay's base scenario into it (from the work directory)."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(work / "replay_base.yaml", out / "replay_base.yaml")
    except OSError as exc:
        raise CliError(f"--out {out}: cannot be written ({exc.strerror or exc})") from None


class _Shown:
    """The progress of the replays: a bar (tqdm) and, with --verbose, a line per replay."""

    def __init__(self, shown: Any) -> None:
        self.shown = shown
        self.best = float("inf")

    def __call__(self, evaluations: int, cost: float) -> None:
        from .. import progress
        self.best = min(self.best, cost)
        self.shown.update(evaluations - self.shown.n)
        self.shown.set_postfix_str(f"cost {cost:.6g}, best {self.best:.6g}", refresh=False)
        progress.detail(f"eps-sim fit: replay {evaluations}: cost {cost:.6g}")


def cmd_fit(args: argparse.Namespace) -> int:
    return _refusing("fit", _fit, args)


def cmd_validate(args: argparse.Namespace) -> int:
    return _refusing("validate", _validate, args)


def _fit(args: argparse.Namespace) -> int:
    from .spec import load_spec
    out = _out_dir(args.out)
    spec = load_spec(args.spec, bag_dir=args.bag_dir)
    with tempfile.TemporaryDirectory(prefix="eps_sim_fit_") as work:   # bad input writes nothing into --out
        return _fit_in(args, spec, out, Path(work))


def _fit_in(args: argparse.Namespace, spec: Any, out: Path, work: Path) -> int:
    from .. import progress
    from .output import fit_markdown, fit_report, plot_segments, write_fitted_files, write_json
    from .problem import FitProblem
    from .solve import fit
    problem = FitProblem(spec, work)
    train_s = sum(problem.segments[i].steps * problem.dt for i in problem.train)
    print(f"{spec.name}: {len(problem.parameters)} parameter(s), {len(problem.train)} train / {len(problem.test)} "
          f"test segment(s), {train_s:g} s of train data at {problem.dt * 1e3:g} ms")
    with progress.bar(total=None, desc=f"fit {spec.name}", unit="replay") as shown:
        result = fit(problem, _Shown(shown), jobs=args.jobs)
    x_start = result.x_start
    runs = {"start": (problem.simulate(x_start, range(len(problem.segments)))),
            "fitted": problem.simulate(result.x, range(len(problem.segments)))}
    scores = {}
    for role, which in (("train", problem.train), ("test", problem.test)):
        if which:
            for label in runs:
                scores[f"{role}:{label}"] = problem.score([runs[label][i] for i in which], which)
    _create(out, work)
    files = write_fitted_files(problem, result, out) if result.converged else []
    command = shlex.join(["eps-sim", *sys.argv[1:]])
    report = fit_report(problem, result, scores, files, command)
    write_json(out / "report.json", report)
    (out / "report.md").write_text(fit_markdown(report), encoding="utf-8")
    plot_segments(problem, runs, out / "plots")
    for p, entry in zip(problem.parameters, report["parameters"]):
        se = entry["standard_error"]
        verdict = "" if entry["determined"] else "  NOT DETERMINED (kept at the start value)"
        print(f"  {p.name}: {entry['fitted']:.6g} {p.unit}" + (f" +- {se:.3g}" if se is not None else "")
              + f" (start {p.start:.6g}){verdict}")
    for warning in result.warnings:
        print(f"  warning: {warning}")
    print(f"cost {result.cost_start:.6g} -> {result.cost:.6g} in {result.evaluations} replays, "
          f"{result.wall_time_s:.1f} s -> {out}/report.md" + (f", {', '.join(f.name for f in files)}" if files else ""))
    if not result.converged:
        print(f"eps-sim fit: did not converge ({result.message}) after {result.evaluations} replays; last cost "
              f"{result.cost:.6g}; nothing written as fitted (raise solver.max_evaluations, or check the "
              f"parameters and bounds)", file=sys.stderr)
        return NOT_CONVERGED
    return 0


def _validation_spec(args: argparse.Namespace) -> Any:
    """The spec of ``eps-sim validate``: the --spec's, or one made for the simulator's own bags."""
    import dataclasses

    from .. import paths
    from ..analysis.errors import AnalysisError
    from ..analysis.signals import load_signals
    from ..bag import BagError
    from .signals import INPUTS, QUANTITIES
    from .spec import FitSpec, OutputSpec, RecordingSpec, load_spec

    def a_file(name: str | None, option: str) -> Path | None:
        if name in (None, "none"):
            return None
        path = paths.resolve(name)
        if not path.is_file():
            raise CliError(f"{option} {name}: no such file")
        return path

    vehicle = a_file(args.vehicle, "--vehicle")
    controller = a_file(args.controller, "--controller")
    if args.spec is not None:
        spec = load_spec(args.spec, bag_dir=args.bag_dir, fitting=False)
        if args.bags:
            raise CliError("give the bags in the spec (recordings:) or on the command line, not both")
        return dataclasses.replace(spec, vehicle=vehicle or spec.vehicle,
                                   controller=controller if args.controller is not None else spec.controller)
    if not args.bags:
        raise CliError("no bag: give BAG... (the simulator's own bags) or --spec SPEC")
    if vehicle is None:
        raise CliError("--vehicle is needed without --spec")
    recordings, mode, model, available = [], None, {}, None
    for bag in args.bags:
        try:
            run = load_signals(bag)
        except (AnalysisError, BagError) as exc:
            raise CliError(f"{bag}: {' '.join(str(exc).split())} (a foreign bag needs a spec with a map: --spec)") from None
        driver = (run.scenario or {}).get("driver") or {}
        bag_mode = driver.get("mode") if isinstance(driver, dict) else None
        if bag_mode not in ("angle", "torque"):
            raise CliError(f"{bag}: the bag does not say its driver's mode (no scenario in it); use --spec")
        if mode is not None and bag_mode != mode:
            raise CliError(f"{bag}: its driver's mode is {bag_mode}, the first bag's {mode}: validate them apart")
        mode = bag_mode
        model = model or dict((run.scenario or {}).get("model") or {})
        has = {name for name, q in QUANTITIES.items() if q.simulated in run.signals}
        available = has if available is None else available & has
        recordings.append(RecordingSpec(name=Path(bag).name, bag=Path(bag), map=None, train=None))
    handwheel = next(name for name, drives in INPUTS.items() if drives == mode)
    inputs = (handwheel, "speed")
    outputs = tuple(OutputSpec(name) for name in QUANTITIES if name in (available or set()) and name not in inputs)
    if not outputs:
        raise CliError("the bags have no quantity to compare besides the inputs")
    return FitSpec(path=Path("eps-sim validate"), name="validation", vehicle=vehicle, controller=controller,
                   model=model, dt=None, recordings=tuple(recordings), inputs=inputs, outputs=outputs, parameters=(),
                   initial=args.initial, transient=0.0)


def _validate(args: argparse.Namespace) -> int:
    out = _out_dir(args.out)
    spec = _validation_spec(args)
    with tempfile.TemporaryDirectory(prefix="eps_sim_validate_") as work:
        return _validate_in(spec, out, Path(work))


def _validate_in(spec: Any, out: Path, work: Path) -> int:
    import datetime

    from .output import plot_segments, validation_markdown, write_json
    from .problem import FitProblem
    from .signals import QUANTITIES
    problem = FitProblem(spec, work)
    every = list(range(len(problem.segments)))
    simulated = problem.simulate([], every)
    offsets = problem.estimate_offsets(simulated, every)      # the spec's ``offset: fit`` outputs
    scores = {"all:given": problem.score(simulated, every)}
    for role, which in (("train", problem.train), ("test", problem.test)):
        if which and len(which) < len(every):
            scores[f"{role}:given"] = problem.score([simulated[i] for i in which], which)
    for recording in dict.fromkeys(s.recording for s in problem.segments):
        which = [i for i in every if problem.segments[i].recording == recording]
        scores[f"{recording}:given"] = problem.score([simulated[i] for i in which], which)
    report = {"format": "eps_sim/validation/1", "name": spec.name,
              "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
              "vehicle": str(spec.vehicle), "controller": str(spec.controller or "none"),
              "segments": [s.label for s in problem.segments], "estimated_offsets": offsets, "scores": scores}
    _create(out, work)
    write_json(out / "validation.json", report)
    (out / "validation.md").write_text(validation_markdown(report), encoding="utf-8")
    plot_segments(problem, {"simulated": simulated}, out / "plots")
    for name, s in scores["all:given"].items():
        print(f"  {name}: NRMSE {s['nrmse']:.2%}, RMSE {s['rmse']:.4g} {s['unit']}, max error {s['max_error']:.4g} "
              f"{s['unit']}, fit {s['fit_percent']:.1f} %")
    for name, offset in offsets.items():
        print(f"  {name}: offset {offset:.4g} {QUANTITIES[name].unit} (offset: fit, estimated from the replay)")
    print(f"{len(problem.segments)} segment(s) replayed -> {out}/validation.md")
    return 0


def quantities_epilog() -> str:
    from .signals import INPUTS, QUANTITIES
    rows = [f"  {q.name:21s} {q.unit:6s} {q.meaning}{' (can be replayed)' if q.name in INPUTS else ''}"
            for q in QUANTITIES.values()]
    return "quantities (a map's keys, inputs and outputs):\n" + "\n".join(rows)


def add_fit_parsers(sub: Any) -> None:
    from ..sweep.cli import positive_int
    p = sub.add_parser("fit", help="fit vehicle/controller values to recorded bags (least squares), with a report",
                       epilog=quantities_epilog() + "\n\n" + FIT_EXIT,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("spec", help="fit spec YAML (format eps_sim/fit/1)")
    p.add_argument("--out", required=True, help="output directory: fitted files, report.md/json, plots/")
    p.add_argument("--bag-dir", default=None, metavar="DIR", help="where the spec's relative bag paths start "
                                                                  "(default: the spec's bag_dir)")
    p.add_argument("--jobs", type=positive_int, default=None, metavar="N",
                   help="worker processes for the Jacobian's replays (default: the CPUs; 1: none)")
    p.set_defaults(func=cmd_fit)

    from ..cli import GENERIC_EXIT_STATUSES
    p = sub.add_parser("validate", help="replay recorded bags with a vehicle/controller and score the match",
                       epilog=quantities_epilog() + "\n\n" + GENERIC_EXIT_STATUSES,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("bags", nargs="*", metavar="BAG", help="the simulator's own bags (foreign bags: --spec)")
    p.add_argument("--vehicle", default=None, help="vehicle file (default with --spec: the spec's)")
    p.add_argument("--controller", default=None, help="controller file, or none (default with --spec: the spec's)")
    p.add_argument("--spec", default=None, help="a fit spec: its recordings, maps, inputs, outputs and segments")
    p.add_argument("--bag-dir", default=None, metavar="DIR", help="with --spec: where its relative bag paths start")
    p.add_argument("--initial", choices=("steady_state", "rest"), default="steady_state",
                   help="without --spec: how each bag's replay starts (default: %(default)s)")
    p.add_argument("--out", required=True, help="output directory: validation.md/json, plots/")
    p.set_defaults(func=cmd_validate)


__all__ = ["add_fit_parsers", "cmd_fit", "cmd_validate"]
