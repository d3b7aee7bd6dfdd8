"""What a fit and a validation write: the fitted files, the report (JSON and Markdown) and the plots.

Fitted files: a copy of the vehicle (and controller) file with every determined fitted value as
``{value, unit, source: "fitted from <bags> on <date>", standard_error, note: "start ..."}``; a value
the data did not determine keeps the file's entry. The copy names the files it refers to
(``tyres.magic_formula_file``, ``extends``) by absolute path, so it loads from anywhere; it is loaded
once written (a refused value is an error, not a file).
"""
from __future__ import annotations

import datetime
import json
import math
from pathlib import Path
from typing import Any, Optional, Sequence

import numpy as np
import yaml

from .. import paths
from ..params import overrides
from ..params.yamlfile import read_yaml
from .problem import FitProblem
from .solve import FitResult


def _refer_absolutely(data: dict, original: Path) -> dict:
    tyres = data.get("tyres")
    if isinstance(tyres, dict) and isinstance(tyres.get("magic_formula_file"), str):
        data = dict(data, tyres=dict(tyres, magic_formula_file=str(paths.resolve(tyres["magic_formula_file"],
                                                                                  original).resolve())))
    if isinstance(data.get("extends"), str):
        data = dict(data, extends=str(paths.resolve(data["extends"], original).resolve()))
    return data


def write_fitted_files(problem: FitProblem, result: FitResult, out: Path) -> list[Path]:
    """The fitted files in ``out``, each only with a determined fitted value: the Magic Formula file
    (``tyre.*``), then the vehicle file (which refers to the fitted Magic Formula file when there is one)
    and the controller file."""
    from ..control.assist import load_assist_params
    from ..models.tyres import load_magic_formula
    from ..params.vehicle import load_vehicle
    from .spec import TYRE_PREFIX
    spec = problem.spec
    bags = ", ".join(sorted({Path(r.source).name for r in problem.recordings}))
    today = datetime.date.today().isoformat()
    written: list[Path] = []
    fitted_tyre: Optional[Path] = None
    tyre_file = problem.tyre_file() if any(p.name.startswith(TYRE_PREFIX) for p in problem.parameters) else None
    for prefix, original, loader in ((TYRE_PREFIX, tyre_file, load_magic_formula),
                                     ("vehicle.", spec.vehicle, load_vehicle),
                                     ("controller.", spec.controller, load_assist_params)):
        updates = {}
        for p, value, se, determined in zip(problem.parameters, result.x, result.standard_errors, result.determined):
            if p.offset_of is None and p.name.startswith(prefix) and determined:
                updates[p.name[len(prefix):]] = {
                    "value": float(value), "unit": p.unit, "source": f"fitted from {bags} on {today}",
                    "standard_error": float(se), "note": f"eps-sim fit {spec.name}: start {p.start:g} {p.unit}"}
        if prefix == "vehicle." and fitted_tyre is not None:
            updates["tyres.magic_formula_file"] = fitted_tyre.name       # next to the fitted vehicle file
        if not updates or original is None:
            continue
        data = _refer_absolutely(overrides.apply(read_yaml(original), updates), original)
        if prefix == "vehicle." and fitted_tyre is not None:
            data["tyres"]["magic_formula_file"] = fitted_tyre.name
        if isinstance(data.get("name"), str):
            data["name"] = f"{data['name']}_fitted"
        target = out / f"{original.stem}_fitted.yaml"
        header = (f"# {original.name} with the values eps-sim fit {spec.name} determined ({today}; "
                  f"report: report.md)\n")
        target.write_text(header + yaml.safe_dump(data, sort_keys=False, width=110), encoding="utf-8")
        loader(target)
        written.append(target)
        if prefix == TYRE_PREFIX:
            fitted_tyre = target
    return written


def _finite(value: float) -> Optional[float]:
    return float(value) if math.isfinite(value) else None


def fit_report(problem: FitProblem, result: FitResult, scores: dict[str, Any], files: Sequence[Path],
               command: str) -> dict[str, Any]:
    spec = problem.spec
    parameters = []
    for i, p in enumerate(problem.parameters):
        se = float(result.standard_errors[i])
        parameters.append({
            "name": p.name, "unit": p.unit, "start": p.start, "fitted": float(result.x[i]),
            "written": float(result.x[i]) if result.determined[i] and result.converged else p.start,
            "standard_error": _finite(se),
            "relative_standard_error": _finite(se / abs(result.x[i])) if result.x[i] else None,
            "low": p.low, "high": p.high, "determined": bool(result.determined[i]),
            "at_bound": bool(np.isclose(result.x[i], p.low) or np.isclose(result.x[i], p.high))})
    names = [p.name for p in problem.parameters]
    return {
        "format": "eps_sim/fit_report/1", "spec": str(spec.path), "name": spec.name, "command": command,
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "converged": result.converged, "message": result.message, "evaluations": result.evaluations,
        "wall_time_s": result.wall_time_s, "cost_start": result.cost_start, "cost": result.cost,
        "parameters": parameters,
        "correlation": {"names": names, "matrix": [[_finite(v) for v in row] for row in result.correlation]},
        "covariance": {"names": names, "matrix": [[_finite(v) for v in row] for row in
                                                  result.correlation * np.outer(result.standard_errors,
                                                                                result.standard_errors)]},
        "warnings": result.warnings, "starts": result.starts, "scores": scores,
        "segments": [{"label": s.label, "recording": s.recording, "role": s.role, "start_s": s.start,
                      "duration_s": s.steps * s.dt} for s in problem.segments],
        "fitted_files": [str(f) for f in files],
    }


def _score_rows(scores: dict[str, Any]) -> list[str]:
    rows = ["| segments | parameters | output | RMSE | NRMSE | max error | fit |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for key, per_output in scores.items():
        which, _, when = key.partition(":")
        for name, s in per_output.items():
            rows.append(f"| {which} | {when} | {name} | {s['rmse']:.4g} {s['unit']} | {s['nrmse']:.2%} | "
                        f"{s['max_error']:.4g} {s['unit']} | {s['fit_percent']:.1f} % |")
    return rows


def fit_markdown(report: dict[str, Any]) -> str:
    lines = [f"# Fit {report['name']}", "",
             f"Spec `{report['spec']}`, {report['date']}: "
             + ("**converged**" if report["converged"] else "**did not converge**: nothing is written as fitted")
             + f" ({report['message']}); {report['evaluations']} replays in {report['wall_time_s']:.1f} s.",
             f"Cost (0.5 sum of squared weighted residuals, train): {report['cost_start']:.6g} at the start, "
             f"{report['cost']:.6g} fitted.", "", "## Parameters", "",
             "| parameter | start | fitted | standard error | bounds | determined |", "| --- | --- | --- | --- | --- | --- |"]
    for p in report["parameters"]:
        se = "n/a" if p["standard_error"] is None else f"{p['standard_error']:.3g} ({p['relative_standard_error'] or 0:.2%})"
        lines.append(f"| {p['name']} | {p['start']:.6g} {p['unit']} | {p['fitted']:.6g} | {se} | "
                     f"[{p['low']:g}, {p['high']:g}]{' at a bound' if p['at_bound'] else ''} | "
                     f"{'yes' if p['determined'] else '**no**'} |")
    lines += ["", "## Warnings", ""] + ([f"- {w}" for w in report["warnings"]] or ["none"])
    names = report["correlation"]["names"]
    lines += ["", "## Correlation", "", "| | " + " | ".join(f"p{i}" for i in range(len(names))) + " |",
              "| --- |" + " --- |" * len(names)]
    for i, (name, row) in enumerate(zip(names, report["correlation"]["matrix"])):
        lines.append(f"| p{i} {name} | " + " | ".join("" if v is None else f"{v:+.3f}" for v in row) + " |")
    lines += ["", "## Scores", "", "NRMSE = RMSE / (max - min of the measured signal); fit = 100 (1 - |e| / "
              "|y - mean y|).", ""] + _score_rows(report["scores"])
    lines += ["", "## Segments", ""] + [f"- {s['label']}" for s in report["segments"]]
    if report["fitted_files"]:
        lines += ["", "## Fitted files", ""] + [f"- `{f}`" for f in report["fitted_files"]]
    lines += ["", f"Plots: `plots/` (measured and simulated, every output of every segment). Command: `{report['command']}`", ""]
    return "\n".join(lines)


def validation_markdown(report: dict[str, Any]) -> str:
    lines = [f"# Validation {report['name']}", "", f"{report['date']}: the replay of {len(report['segments'])} "
             f"segment(s) with `{report['vehicle']}` and `{report['controller']}`.", "",
             "NRMSE = RMSE / (max - min of the measured signal); fit = 100 (1 - |e| / |y - mean y|).", ""]
    lines += _score_rows(report["scores"])
    if report.get("estimated_offsets"):
        lines += ["", "Offsets (`offset: fit`), estimated from the replay: "
                  + ", ".join(f"{k} {v:.4g}" for k, v in report["estimated_offsets"].items()) + "."]
    lines += ["", "Plots: `plots/`.", ""]
    return "\n".join(lines)


def plot_segments(problem: FitProblem, runs: dict[str, Sequence[dict[str, np.ndarray]]], out: Path) -> list[Path]:
    """One PNG per segment: each output measured and as simulated by each of ``runs`` (label -> the
    simulated outputs of every segment, in order)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from .signals import QUANTITIES
    out.mkdir(parents=True, exist_ok=True)
    written = []
    outputs = problem.spec.outputs
    for index, segment in enumerate(problem.segments):
        t = segment.start + np.arange(segment.steps + 1) * segment.dt
        fig, axes = plt.subplots(len(outputs), 1, figsize=(9, 2.2 * len(outputs) + 0.6), sharex=True, squeeze=False)
        for ax, o in zip(axes[:, 0], outputs):
            ax.plot(t, segment.values[o.name], color="0.55", lw=0.8, label="measured")
            for (label, simulated), style in zip(runs.items(), ("--", "-")):
                ax.plot(t, simulated[index][o.name], style, lw=1.0, label=label)
            ax.set_ylabel(f"{o.name}\n[{QUANTITIES[o.name].unit}]", fontsize=8)
            ax.grid(alpha=0.3)
        axes[0, 0].legend(fontsize=7, loc="upper right")
        axes[0, 0].set_title(segment.label, fontsize=9)
        axes[-1, 0].set_xlabel("time from the recording's start [s]")
        fig.tight_layout()
        target = out / f"{index:02d}_{segment.recording}_{segment.role}.png"
        fig.savefig(target, dpi=90)
        plt.close(fig)
        written.append(target)
    return written


def write_json(path: Path, data: dict[str, Any]) -> None:
    from ..stability.report import json_safe
    path.write_text(json.dumps(json_safe(data), indent=2, allow_nan=False), encoding="utf-8")


__all__ = ["fit_markdown", "fit_report", "plot_segments", "validation_markdown", "write_fitted_files", "write_json"]
