"""FMVSS 126 (49 CFR 571.126) as the whole procedure with one verdict: S7.6 slowly increasing steer
(SIS) finds A, the S7.9 sine-with-dwell (SWD) series runs from 1.5 A, S5.2 judges every run.

* SIS at 80 km/h, 13.5 deg/s, to the left and to the right (the standard's three of each are one
  here: a simulation repeats itself exactly). A of a direction is the steering-wheel angle at
  0.3 g of the linear regression of the angle on the lateral acceleration over 0.1 g to 0.375 g
  (S7.6.3, NHTSA TP-126); A is the mean of the two magnitudes, rounded to 0.1 deg (S7.6.4).
* SWD (0.7 Hz, 500 ms dwell; eps_sim.driver.manoeuvres.SineWithDwellParams) at 1.5 A, 2 A, ... in
  steps of 0.5 A up to 6.5 A or 270 deg, whichever is greater, and at most 300 deg (S7.9.4); each
  amplitude in both initial directions.
* Every SWD run: yaw-rate ratios YRR(1.0 s) <= 35 % and YRR(1.75 s) <= 20 % (S5.2.1, S5.2.2); at
  amplitudes of 5 A and more, the lateral displacement 1.07 s after BOS >= 1.83 m (S5.2.3, a
  GVWR of 3 500 kg or less). The vehicle passes when every run does.

The runs are batch-engine runs of the given scenario's car, controller, model and step (its driver
replaced); the ROS nodes give the same bits (test_run.py). ``eps-sim fmvss126 SCENARIO --out DIR``.

Speed: the SIS holds 80 km/h (S7.6: a constant speed). The SWD runs keep a ``driver.longitudinal``
command of the scenario, so that one of ``{input: force, type: constant, value: 0}`` (or a negative
force: engine braking) coasts from 80 km/h as the standard's runs do once the throttle is released
(S7.9), the speed decaying with the tyres' drag through the manoeuvre (the longitudinal DOF,
docs/MODEL.md §3.5); without one the speed stays 80 km/h. Each run reports its speed at the end.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from ..params.errors import ParameterError
from .errors import AnalysisError
from .swd import DISPLACEMENT_LIMIT_M, YRR_TIMES, sine_with_dwell_metrics

#: S7.6: the SIS test speed [m/s] (80 km/h) and steering rate [rad/s] (13.5 deg/s)
SPEED = 80.0 / 3.6
SIS_RATE = math.radians(13.5)
#: S7.6.3: the lateral-acceleration band of the regression and the level A is read at [g]
REGRESSION_BAND_G = (0.1, 0.375)
A_LEVEL_G = 0.3
#: S7.9.4: the series' first amplitude, step, last multiple (in A) and the angles [deg]
FIRST_MULTIPLE, MULTIPLE_STEP, LAST_MULTIPLE = 1.5, 0.5, 6.5
AT_LEAST_DEG, AT_MOST_DEG = 270.0, 300.0
#: S5.2.3: the displacement criterion applies from this multiple of A on
RESPONSIVENESS_FROM = 5.0
SIS_START_S, SIS_DURATION_S = 0.5, 12.0          # to 162 deg: past 0.375 g for a passenger car
SWD_START_S, SWD_DURATION_S = 1.0, 5.5           # COS at 2.93 s, YRR(1.75 s) at 4.68 s


def series_multiples(a_deg: float) -> list[float]:
    """The SWD amplitudes as multiples of A (S7.9.4): 1.5, 2.0, ... up to 6.5, or on to 270 deg if
    6.5 A is less, and never beyond 300 deg (the last one then exactly 300 deg)."""
    last = max(LAST_MULTIPLE, AT_LEAST_DEG / a_deg)
    multiples, m = [], FIRST_MULTIPLE
    while m <= last + 1e-9 and m * a_deg <= AT_MOST_DEG + 1e-9:
        multiples.append(m)
        m += MULTIPLE_STEP
    if multiples[-1] * a_deg < min(last * a_deg, AT_MOST_DEG) - 1e-9:
        multiples.append(min(last * a_deg, AT_MOST_DEG) / a_deg)      # 270 deg, or the 300 deg cap
    return multiples


def a_from_sis(angle: np.ndarray, a_y: np.ndarray, gravity: float) -> float:
    """|A| of one SIS run [rad]: the angle at 0.3 g of the regression of angle on |a_y| over the band."""
    g_level = np.abs(a_y) / gravity
    band = (g_level >= REGRESSION_BAND_G[0]) & (g_level <= REGRESSION_BAND_G[1])
    if np.count_nonzero(band) < 10 or np.max(g_level) < REGRESSION_BAND_G[1]:
        raise AnalysisError(f"FMVSS 126 SIS: the lateral acceleration never reached {REGRESSION_BAND_G[1]} g "
                            f"(peak {np.max(g_level):.3f} g): no A")
    slope, intercept = np.polyfit(g_level[band], np.abs(angle[band]), 1)
    return float(intercept + slope * A_LEVEL_G)


def _run(base: Path, directory: Path, name: str, manoeuvre: dict, duration: float, hold_speed: bool = False):
    """The batch run of ``base`` with this manoeuvre from 80 km/h (angle mode): its RunSignals. ``hold_speed``:
    without the scenario's longitudinal command (the speed stays 80 km/h)."""
    from ..batch.engine import BatchEngine
    from ..scenario import load_scenario, write_variant
    from .signals import from_trajectory
    driver = {"mode": "angle", "input": "handwheel", "speed": {"type": "constant", "value": SPEED},
              "manoeuvre": manoeuvre, **({"longitudinal": None} if hold_speed else {})}
    path = write_variant(base, directory, file_name=f"{name}.yaml", timing={"duration": duration}, driver=driver)
    scenario = load_scenario(path)
    return scenario, from_trajectory(BatchEngine(scenario).run(), scenario=scenario)


def run_procedure(scenario_file: str | Path) -> dict[str, Any]:
    """The whole FMVSS 126 procedure on the car, controller and model of ``scenario_file`` (module doc)."""
    base = Path(scenario_file)
    with tempfile.TemporaryDirectory(prefix="fmvss126_") as tmp:
        directory = Path(tmp)
        sis = {}
        gravity = None
        for direction in ("left", "right"):
            scenario, run = _run(base, directory, f"sis_{direction}", {
                "type": "slowly_increasing", "rate": SIS_RATE, "direction": direction,
                "max_amplitude": SIS_RATE * (SIS_DURATION_S - SIS_START_S), "start_time": SIS_START_S}, SIS_DURATION_S,
                hold_speed=True)
            gravity = scenario.vehicle.body.gravity
            angle, a_y = run.require("plant.theta_h", "vehicle.a_y", purpose="the FMVSS 126 SIS")
            sis[direction] = a_from_sis(angle, a_y, gravity)
        a_deg = round(math.degrees(0.5 * (sis["left"] + sis["right"])), 1)
        runs = []
        for multiple in series_multiples(a_deg):
            amplitude = math.radians(multiple * a_deg)
            for direction in ("left", "right"):
                _, run = _run(base, directory, f"swd_{multiple:g}A_{direction}", {
                    "type": "sine_with_dwell", "amplitude": amplitude, "direction": direction,
                    "start_time": SWD_START_S}, SWD_DURATION_S)
                m = sine_with_dwell_metrics(run)
                stable = all(m[f"yaw_rate_ratio_{key}"] <= limit for key, limit in YRR_TIMES.values())
                responsive = (m["lateral_displacement_1_07s_m"] >= DISPLACEMENT_LIMIT_M
                              if multiple >= RESPONSIVENESS_FROM - 1e-9 else None)
                runs.append({"amplitude_deg": multiple * a_deg, "multiple_of_A": multiple, "direction": direction,
                             "yaw_rate_ratio_1_00s": m["yaw_rate_ratio_1_00s"],
                             "yaw_rate_ratio_1_75s": m["yaw_rate_ratio_1_75s"],
                             "lateral_displacement_1_07s_m": m["lateral_displacement_1_07s_m"],
                             "speed_at_end_m_s": float(run.require("vehicle.speed", purpose="the run's speed")[0][-1]),
                             "lateral_stability_pass": stable, "responsiveness_pass": responsive,
                             "pass": stable and responsive is not False})
    failed = [f"{r['multiple_of_A']:g} A ({r['amplitude_deg']:.1f} deg) {r['direction']}" for r in runs if not r["pass"]]
    return {"standard": "FMVSS 126 (49 CFR 571.126), S5.2 / S7.6 / S7.9", "scenario_file": str(base),
            "sis_A_deg": {d: math.degrees(v) for d, v in sis.items()}, "A_deg": a_deg,
            "runs": runs, "pass": not failed, "failed_runs": failed,
            "note": "SIS and SWD once per direction (a simulation repeats exactly); displacement criterion "
                    "for GVWR <= 3500 kg, at amplitudes >= 5 A"}


def summary(result: dict[str, Any]) -> str:
    lines = [f"FMVSS 126: A = {result['A_deg']:.1f} deg (SIS left {result['sis_A_deg']['left']:.2f}, "
             f"right {result['sis_A_deg']['right']:.2f}); {len(result['runs'])} sine-with-dwell runs"]
    worst = max(result["runs"], key=lambda r: r["yaw_rate_ratio_1_00s"])
    lines.append(f"  largest YRR(1.0 s) {100 * worst['yaw_rate_ratio_1_00s']:.1f} % at {worst['amplitude_deg']:.1f} deg "
                 f"{worst['direction']}; smallest displacement at >= 5 A: "
                 + (f"{min(r['lateral_displacement_1_07s_m'] for r in result['runs'] if r['responsiveness_pass'] is not None):.2f} m"
                    if any(r["responsiveness_pass"] is not None for r in result["runs"]) else "none"))
    failed = result["failed_runs"]
    lines.append("  verdict: PASS" if not failed else
                 f"  verdict: FAIL ({len(failed)} of {len(result['runs'])} runs, the first {failed[0]})")
    return "\n".join(lines)


def cmd_fmvss126(args: argparse.Namespace) -> int:
    from .. import paths
    path = paths.resolve(args.scenario)
    if not Path(path).is_file():
        print(f"eps-sim fmvss126: error: {args.scenario}: no such file", file=sys.stderr)
        return 2
    from ..outdir import OutputDirError, check_out_dir
    out = Path(args.out)
    try:
        check_out_dir(out)                         # before the runs, not after them
        result = run_procedure(path)
        out.mkdir(parents=True, exist_ok=True)
        (out / "fmvss126.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    except (ParameterError, AnalysisError, OutputDirError, OSError) as exc:
        print(f"eps-sim fmvss126: error: {exc}", file=sys.stderr)
        return 2
    print(summary(result))
    print(f"  wrote {out / 'fmvss126.json'}")
    return 0 if result["pass"] else 1


def add_fmvss126_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("fmvss126", help="the whole FMVSS 126 procedure (SIS, A, sine-with-dwell series) "
                                               "with one verdict",
                              description=__doc__.split("\n\n")[0],
                              epilog="exit status: 0 pass, 1 fail (the failing runs are listed), 2 bad input "
                                     "(one line names it)")
    p.add_argument("scenario", metavar="SCENARIO",
                   help="scenario whose car, controller, model and step to test (its driver is replaced)")
    p.add_argument("--out", required=True, help="output directory for fmvss126.json")
    p.set_defaults(func=cmd_fmvss126)
    return p


__all__ = ["a_from_sis", "add_fmvss126_parser", "run_procedure", "series_multiples", "summary"]
