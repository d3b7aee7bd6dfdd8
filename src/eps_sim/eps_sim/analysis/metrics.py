"""``analyze``: a run (bag or trajectory.npz) -> metrics.json and PNG plots.

The manoeuvre (from the scenario the run carries, or ``manoeuvre=``) picks the metric family;
EPS metrics are added whenever the steering signals are there. Metric families and their
standards: :mod:`.step` (ISO 7401 step), :mod:`.frequency` (ISO 7401 frequency response),
:mod:`.steady_state` (ISO 4138), :mod:`.weave` (ISO 13674-1), :mod:`.swd` (FMVSS 126),
:mod:`.lane_change` (ISO 3888-1, ISO 3888-2: the cones), :mod:`.eps`; on request the limits on
automated steering, :mod:`.steering_limits` (ISO 11270, UN R79).
"""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Callable, Optional

import numpy as np

from .. import progress
from . import plots
from ._numeric import window
from .eps import eps_metrics
from .errors import AnalysisError
from .fault_reaction import fault_metrics, plot_faults
from .frequency import FrequencyResponse, frequency_response_metrics
from .lane_change import lane_change_metrics
from .manoeuvre import ManoeuvreInfo, manoeuvre_info
from .signals import RunSignals, load_signals
from .steering_limits import steering_limit_metrics
from .steady_state import constant_radius_metrics, speed_sweep_metrics, steady_point_metrics, steady_state_metrics
from .step import step_steer_metrics
from .swd import sine_with_dwell_metrics
from .weave import weave_metrics

STEADY_WINDOW_S = 0.5
SPEED_SWEEP_STANDARD = "ISO 4138:2021 constant steer angle, stepped speed"


def compute_metrics(run: RunSignals, info: ManoeuvreInfo) -> tuple[dict[str, Any], dict[str, FrequencyResponse]]:
    """{family: metrics} for the run's manoeuvre (+ 'eps', + 'speed_sweep' for a stepped speed table)."""
    metrics: dict[str, Any] = {}
    responses: dict[str, FrequencyResponse] = {}
    family = info.family
    if len(info.speed_plateaus) >= 2 and info.type in ("step", "constant"):
        # constant steer at stepped speeds (ISO 4138 constant steer angle): not an ISO 7401 step
        metrics["speed_sweep"] = speed_sweep_metrics(run, info)
        family = "speed_sweep"
    elif family == "step_steer":
        metrics[family] = step_steer_metrics(run, STEADY_WINDOW_S)
    elif family == "frequency_response":
        metrics[family], responses = frequency_response_metrics(run, info)
    elif family == "steady_state":
        metrics[family] = steady_state_metrics(run, info)
    elif family == "weave":
        metrics[family] = weave_metrics(run, info)
    elif family == "sine_with_dwell":
        metrics[family] = sine_with_dwell_metrics(run)
    elif family == "steady_state_point":
        metrics[family] = steady_point_metrics(run, STEADY_WINDOW_S)
    elif family == "lane_change":
        metrics[family] = lane_change_metrics(run, info.path)
    elif family == "constant_radius":
        metrics[family] = constant_radius_metrics(run, info)
    steady = STEADY_WINDOW_S if family in ("step_steer", "steady_state_point") else None
    if "plant.torsion_bar_torque" in run and "plant.motor_current" in run:
        metrics["eps"] = eps_metrics(run, steady, fit_gradient=family in ("steady_state", "weave"))
    if not metrics:
        raise AnalysisError(f"{run.source}: nothing to analyse for manoeuvre {info.type!r} (no metric family, "
                            f"no EPS signals)")
    return metrics, responses


def analyze(path: str | Path, out: Optional[str | Path] = None, *, manoeuvre: Optional[str] = None,
            scenario: Optional[str | Path] = None, make_plots: bool = True, steering_limits: bool = False,
            fault_free: Optional[str | Path] = None, controllability: Optional[str | Path] = None
            ) -> dict[str, Any]:
    """Analyse the run at ``path``; with ``out``, write ``metrics.json`` and the PNGs there.
    ``steering_limits``: also the verdicts of :mod:`.steering_limits` (ISO 11270, UN R79), family
    ``steering_limits``. A run with faults (eps_sim.faults: the bag's /eps/faults and /vehicle/faults,
    or the scenario's ``faults:``) gets the family ``faults`` (:func:`.fault_reaction.fault_metrics`):
    when each acted and what the driver felt; with ``fault_free`` (the same scenario's run without
    them) the figures of ``eps-sim faults`` too, deviations and controllability class (criterion file
    ``controllability``).

    Returns the metrics document: source, scenario, manoeuvre, standard, time base, and
    ``metrics`` = {family: {...}} (keys carry their units). Raises AnalysisError / BagError.
    """
    with progress.bar(total=3 if out is not None and make_plots else 2, desc="analyze", unit="stage") as shown:
        shown.set_postfix_str("reading", refresh=True)
        run = load_signals(path, scenario)
        shown.update(1)
        shown.set_postfix_str("metrics", refresh=True)
        info = manoeuvre_info(run, manoeuvre)
        metrics, responses = compute_metrics(run, info)
        if steering_limits:
            metrics["steering_limits"] = steering_limit_metrics(run)
        reference = None
        if fault_free is not None:
            reference = load_signals(fault_free)
        faults = fault_metrics(run, reference, Path(controllability) if controllability is not None else None)
        if faults["faults"]:
            metrics["faults"] = faults
        elif reference is not None:
            raise AnalysisError(f"{run.source}: --fault-free given, but the run has no faults (no /eps/faults "
                                f"or /vehicle/faults, no faults: in its scenario)")
        shown.update(1)
        if out is not None and make_plots:
            shown.set_postfix_str("plots", refresh=True)
        return _write(run, info, metrics, responses, out, make_plots, lambda: shown.update(1), reference)


def _write(run: RunSignals, info: ManoeuvreInfo, metrics: dict[str, Any], responses: dict[str, FrequencyResponse],
           out: Optional[str | Path], make_plots: bool, plotted: Callable[[], Any],
           reference: Optional[RunSignals] = None) -> dict[str, Any]:
    """analyze's document, and with ``out`` its files (``plotted`` is called when the plots are done)."""
    doc: dict[str, Any] = {
        "source": run.source, "source_kind": run.kind, "scenario": run.name, "scenario_file": run.scenario_path,
        "manoeuvre": info.type, "manoeuvre_source": info.source,
        "standard": SPEED_SWEEP_STANDARD if "speed_sweep" in metrics else info.standard,
        "mode": info.mode, "dt_s": run.dt, "steps": int(len(run.time) - 1), "duration_s": float(run.time[-1]),
        "interpolated_samples": run.interpolated, "metrics": metrics, "plots": [],
    }
    if out is not None:
        out = Path(out)
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise AnalysisError(f"{out}: cannot create the output directory ({exc.strerror or exc})") from None
        if make_plots:
            doc["plots"] = [p.name for p in write_plots(run, info, metrics, responses, out)]
            if "faults" in metrics:
                doc["plots"].append(plot_faults(run, metrics["faults"]["faults"], reference, out / "faults.png"))
            plotted()
        (out / "metrics.json").write_text(json.dumps(to_json(doc), indent=2, allow_nan=False))
    return to_json(doc)


def write_plots(run: RunSignals, info: ManoeuvreInfo, metrics: dict[str, Any],
                responses: dict[str, FrequencyResponse], out: Path) -> list[Path]:
    """The overview plus one plot per metric family present."""
    files = [plots.plot_overview(run, out / "time_histories.png")]
    if "step_steer" in metrics:
        files.append(plots.plot_step(run, metrics["step_steer"], out / "step_response.png"))
    if responses:
        files.append(plots.plot_frequency(responses, out / "frequency_response.png"))
    for family in ("steady_state", "constant_radius"):
        if family not in metrics:
            continue
        m = metrics[family]
        mask = window(run.time, *m["window_s"])
        sign = 1.0 if m["direction"] == "left" else -1.0
        ay = sign * run.signals["vehicle.a_y"][mask]
        us = sign * (run.signals["vehicle.understeer_angle"][mask] if "vehicle.understeer_angle" in run
                     else run.signals["plant.road_wheel_angle"][mask] - run.wheelbase * run.signals["vehicle.r"][mask]
                     / run.signals["vehicle.speed"][mask])
        fit = m["understeer_gradient"]
        files.append(plots.plot_xy([(ay, np.degrees(us), "understeer angle δ − l r/u")],
                                   out / "understeer.png", "lateral acceleration [m/s²]", "understeer angle [deg]",
                                   f"ISO 4138: understeer gradient {fit['deg_per_g']:.3f} deg/g",
                                   [(ay, np.degrees(fit["rad_per_mps2"] * ay + fit["intercept_rad"]), "fit")]))
    if "weave" in metrics:
        m = metrics["weave"]
        mask = window(run.time, *m["window_s"])
        files.append(plots.plot_xy([(run.signals["vehicle.a_y"][mask], run.signals[m["torque_signal"]][mask],
                                     m["torque_signal"])], out / "weave.png", "lateral acceleration [m/s²]",
                                   "torque [N·m]", "ISO 13674-1 weave: torque vs a_y"))
    if "sine_with_dwell" in metrics:
        files.append(plots.plot_swd(run, metrics["sine_with_dwell"], out / "sine_with_dwell.png"))
    if "speed_sweep" in metrics:
        pts = metrics["speed_sweep"]["points"]
        files.append(plots.plot_xy([(np.array([p["speed_mps"] for p in pts]),
                                     np.array([p.get("yaw_rate_gain_road_wheel_1_s", math.nan) for p in pts]),
                                     "r/δ (steady plateaus)")], out / "yaw_rate_gain.png", "speed [m/s]",
                                   "yaw-rate gain r/δ [1/s]", "steady-state yaw-rate gain vs speed"))
    if "lane_change" in metrics:
        m = metrics["lane_change"]
        rows = {side: ([], []) for side in ("left", "right")}
        for gate in m["gates"]:        # each gate's cone rows, NaN between gates
            for side, y in (("left", gate["left_y_m"]), ("right", gate["right_y_m"])):
                rows[side][0].extend([gate["x_start_m"], gate["x_end_m"], math.nan])
                rows[side][1].extend([y, y, math.nan])
        verdict = "passed" if m["passed"] else (f"cone down in section {m['first_cone_down']['section']}"
                                                if m["first_cone_down"] else "not completed")
        files.append(plots.plot_xy([(run.signals["vehicle.x"], run.signals["vehicle.y"], "CG path")],
                                   out / "lane_change.png", "x [m]", "y [m]", f"{m['course']}: {verdict}",
                                   [(np.array(x), np.array(y), f"cone rows ({side})") for side, (x, y) in rows.items()]))
    if "eps" in metrics and "vehicle.a_y" in run:
        series = [(run.signals["vehicle.a_y"], run.signals["plant.torsion_bar_torque"], "torsion-bar torque")]
        name = metrics["eps"]["assist_signal"]
        series.append((run.signals["vehicle.a_y"], run.signals[name], f"assist ({name})"))
        files.append(plots.plot_xy(series, out / "eps.png", "lateral acceleration [m/s²]", "torque [N·m]",
                                   eps_plot_title(info.type)))
    return files


#: manoeuvres slow enough for the torque-vs-a_y path to be a steering-feel curve (quasi-static)
STEERING_FEEL_MANOEUVRES = ("weave", "slowly_increasing", "ramp", "constant")


def eps_plot_title(manoeuvre: str) -> str:
    """eps.png's title: a steering-feel curve only for a quasi-static manoeuvre; for any other the
    path through the transient, said as such."""
    if manoeuvre in STEERING_FEEL_MANOEUVRES:
        return f"EPS steering feel ({manoeuvre}): column torques vs lateral acceleration"
    return (f"EPS torques vs lateral acceleration along the {manoeuvre}: its transient path,\n"
            "not a steering-feel curve (that needs a quasi-static manoeuvre: analysis_weave.yaml)")


def to_json(value: Any) -> Any:
    """Plain JSON data: numpy scalars to floats, NaN/inf to None, tuples to lists."""
    if isinstance(value, dict):
        return {str(k): to_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_json(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, np.ndarray):
        return to_json(value.tolist())
    return value
