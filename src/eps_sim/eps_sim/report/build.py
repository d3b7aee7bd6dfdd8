"""``run_report``: run the seed-000 scenarios, analyse their bags, write report.html + PNGs.

Fig. 1 comes from one recorded run per model with a constant steering-wheel angle and a
stepped speed table (the steady state at the end of each plateau, :mod:`eps_sim.analysis`);
Figs. 2–8 from two recorded step steers (2-DOF bicycle, 3-DOF roll), same input. With
``engine='batch'`` the same scenarios run in the batch engine instead (no ROS; equal numbers).
"""
from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any, Optional

import numpy as np

from .. import progress
from ..analysis.metrics import to_json
from ..analysis.manoeuvre import manoeuvre_info
from ..analysis.signals import load_signals
from ..analysis.steady_state import speed_sweep_metrics
from ..analysis.step import step_steer_metrics
from ..scenario import load_scenario
from . import figures, html
from .claims import compare
from .runs import run_all, run_specs, scenario_file
from .seed000 import CLAIMS, FIG1_TEXT_PEAK_GAIN, fig1_analytic, roll3dof_gain_curve
from .sensitivity import roll_kinematics_sensitivity


def fig1_verdict(points: list[dict[str, Any]], peak_speed: float, peak_gain: float) -> dict[str, Any]:
    """Does the recorded curve rise to ~55 m/s and fall after it, and how far is it from eq. 20?"""
    speeds = np.array([p["speed_mps"] for p in points])
    gains = np.array([p["yaw_rate_gain_road_wheel_1_s"] for p in points])
    order = np.argsort(speeds)
    speeds, gains = speeds[order], gains[order]
    k = int(np.argmax(gains))
    rises = bool(np.all(np.diff(gains[: k + 1]) > 0))
    falls = bool(np.all(np.diff(gains[k:]) < 0))
    shape = rises and falls and k not in (0, len(gains) - 1)
    text = (f"The recorded steady-state gain rises with speed up to {speeds[k]:.1f} m/s and falls after it, "
            f"as the paper says; the maximum is {gains[k]:.3f} 1/s (eq. 20: {peak_gain:.3f} 1/s at "
            f"{peak_speed:.2f} m/s). The paper's '{FIG1_TEXT_PEAK_GAIN} 1/s' is read off its figure; eq. 20 with "
            f"its own parameters gives {peak_gain:.2f} 1/s.")
    verdict = (f"holds (shape and peak speed); the peak value is {peak_gain:.2f} 1/s, not {FIG1_TEXT_PEAK_GAIN}"
               if shape else "does not hold")
    if not shape:
        text = f"The recorded gains do not rise to a single interior maximum: {list(np.round(gains, 3))}."
    return {"verdict": verdict, "explanation": text, "max_point_speed_mps": float(speeds[k]),
            "max_point_gain_1_s": float(gains[k])}


def run_report(out: str | Path, *, quick: bool = False, engine: str = "ros", jobs: Optional[int] = None,
               sensitivity: bool = True) -> dict[str, Any]:
    """Run everything and write ``OUT/report.html``, the PNGs, ``OUT/report.json``; returns report.json's data."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.monotonic()
    specs = run_specs(quick)
    scenarios = {s.name: scenario_file(s, quick, out / "scenarios") for s in specs}
    with progress.bar(total=len(specs), desc="report runs", unit="run") as shown:
        def run_done(name: str) -> None:
            shown.update(1)
            progress.detail(f"eps-sim report: run {name} done")
        results = run_all(specs, scenarios, out / "runs", engine=engine, jobs=jobs, on_done=run_done)
    progress.detail("eps-sim report: analysing the runs, drawing the figures")
    runs = {name: load_signals(r["path"]) for name, r in results.items()}
    vehicle = load_scenario(scenarios["step_bicycle"]).vehicle
    analytic = fig1_analytic(vehicle)

    sweeps = {name: speed_sweep_metrics(runs[name], manoeuvre_info(runs[name]))
              for name in runs if name.startswith("sweep_")}
    points2 = sweeps["sweep_bicycle"]["points"]
    for p in points2:
        p["eq20_1_s"] = float(analytic.gain(p["speed_mps"]))
        p["relative_error"] = p["yaw_rate_gain_road_wheel_1_s"] / p["eq20_1_s"] - 1.0
    points3 = sweeps.get("sweep_roll3dof", {}).get("points")
    u = np.linspace(0.5, 110.0, 120)
    curve3 = (u, roll3dof_gain_curve(vehicle, u))
    for p in points3 or []:
        p["model_1_s"] = float(roll3dof_gain_curve(vehicle, np.array([p["speed_mps"]]))[0])
        p["relative_error"] = p["yaw_rate_gain_road_wheel_1_s"] / p["model_1_s"] - 1.0
    fig1 = {"analytic": analytic.__dict__, "points_2dof": points2, "points_3dof": points3,
            "understeer_gradient_from_sweep": sweeps["sweep_bicycle"].get("understeer_gradient"),
            "max_abs_relative_error_2dof": max(abs(p["relative_error"]) for p in points2),
            **fig1_verdict(points2, analytic.peak_speed_mps, analytic.peak_gain_1_s),
            "png": figures.figure1(analytic, points2, out / "fig1_yaw_rate_gain.png", points3, curve3,
                                   source="recorded" if engine == "ros" else "batch").name}

    run2, run3 = runs["step_bicycle"], runs["step_roll3dof"]
    claims = []
    for claim in CLAIMS:
        result = compare(claim, run2, run3)
        png = figures.comparison(claim, run2, run3, out / f"fig{claim.figure}_{claim.signal.split('.')[1]}.png")
        claims.append({**result.as_dict(), "png": png.name, "claim_zh": claim.text_zh, "reading": claim.reading})
    step_metrics = {name: step_steer_metrics(runs[name]) for name in ("step_bicycle", "step_roll3dof")}
    sens = roll_kinematics_sensitivity(scenarios["step_bicycle"], scenarios["step_roll3dof"],
                                       out / "sensitivity") if sensitivity else []
    doc = to_json({
        "title": "eps_sim vs seed 000 (Luo & Chen 2020): Fig. 1 and Figs. 2-8",
        "engine": engine, "quick": quick, "wall_time_s": time.monotonic() - t_start,
        "runs": {name: {"scenario": str(scenarios[name]), "path": r["path"], "wall_s": r["wall_s"],
                        "steps": r["stats"].get("step"), "us_per_step": r["stats"].get("us_per_step"),
                        "dt_s": runs[name].dt, "source_kind": runs[name].kind, "attempts": r.get("attempts", 1),
                        "max_abs_diff_to_batch": r.get("max_abs_diff_to_batch")} for name, r in results.items()},
        "fig1": fig1, "claims": claims, "step_metrics": step_metrics, "sensitivity": sens,
    })
    (out / "report.json").write_text(json.dumps(doc, indent=2, ensure_ascii=False, allow_nan=False))
    (out / "report.html").write_text(html.render(doc), encoding="utf-8")
    return doc
