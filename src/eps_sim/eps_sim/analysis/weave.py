"""ISO 13674-1:2010 on-centre handling, weave test: steering-wheel torque vs lateral acceleration.

Over the steady cycles (the first period after the start is skipped) the torque–a_y curve is a
hysteresis loop. Branches are told apart by the sign of d a_y/dt (a_y increasing = steering
towards the left). ISO 13674-1 characteristic values computed here:

* torque gradient at 0 a_y: slope dT/da_y of a line fitted to each branch over
  |a_y| <= ``band`` (default a quarter of the peak a_y), the mean of the two branches;
* torque at 0 a_y: half the torque difference between the branches where a_y crosses zero
  (half the loop's width along the torque axis); ``torque_hysteresis_Nm`` is the full width;
* a_y at 0 torque: half the loop's width along the a_y axis where the torque crosses zero;
* steering sensitivity at 0 a_y (a_y per steering-wheel angle, g/100 deg, same branch fits) and
  steering-wheel angle hysteresis at 0 a_y (full width, deg).

Torque is the steering-wheel (handwheel) torque 'plant.handwheel_torque' unless ``torque``
names another signal (e.g. 'plant.torsion_bar_torque').
"""
from __future__ import annotations

import math
from typing import Any, Optional

import numpy as np

from ._numeric import all_crossings, line_fit, window
from .errors import AnalysisError
from .manoeuvre import ManoeuvreInfo
from .signals import RunSignals
from .steady_state import _gravity


def branch_slope(x: np.ndarray, y: np.ndarray, rising: np.ndarray, band: float, what: str) -> float:
    """Mean slope dy/dx of the two branches (``rising`` True/False) over |x| <= band."""
    slopes = []
    for branch in (rising, ~rising):
        m = branch & (np.abs(x) <= band)
        slopes.append(line_fit(x[m], y[m], f"{what} ({'rising' if branch is rising else 'falling'} branch)").slope)
    return float(np.mean(slopes))


def loop_width(t: np.ndarray, crossing_of: np.ndarray, value: np.ndarray) -> tuple[float, float, int]:
    """(mean ``value`` at rising crossings of ``crossing_of`` through 0, same at falling, count)."""
    times, dirs = all_crossings(t, crossing_of, 0.0)
    if np.count_nonzero(dirs > 0) == 0 or np.count_nonzero(dirs < 0) == 0:
        raise AnalysisError("weave: the loop is not closed (no rising and falling zero crossings)")
    at = np.interp(times, t, value)
    return float(np.mean(at[dirs > 0])), float(np.mean(at[dirs < 0])), int(times.size)


def weave_loop_metrics(t: np.ndarray, a_y: np.ndarray, torque: np.ndarray, angle: Optional[np.ndarray] = None,
                       *, band: Optional[float] = None, gravity: float = 9.80665) -> dict[str, Any]:
    """ISO 13674-1 loop values of arrays already cut to the steady cycles (see module docstring)."""
    a_max = float(np.max(np.abs(a_y)))
    if a_max <= 0.0:
        raise AnalysisError("weave: no lateral acceleration")
    band = 0.25 * a_max if band is None else band
    rising = np.gradient(a_y, t) >= 0.0
    grad = branch_slope(a_y, torque, rising, band, "torque gradient")
    t_up, t_down, n_ay = loop_width(t, a_y, torque)
    ay_up, ay_down, n_t = loop_width(t, torque, a_y)
    out: dict[str, Any] = {
        "peak_lateral_acceleration_mps2": a_max, "gradient_band_mps2": band,
        "torque_gradient_at_zero_ay_Nm_per_mps2": grad, "torque_gradient_at_zero_ay_Nm_per_g": grad * gravity,
        "torque_at_zero_ay_Nm": 0.5 * (t_up - t_down), "torque_hysteresis_Nm": t_up - t_down,
        "torque_offset_at_zero_ay_Nm": 0.5 * (t_up + t_down),
        "ay_at_zero_torque_mps2": 0.5 * abs(ay_down - ay_up), "ay_at_zero_torque_g": 0.5 * abs(ay_down - ay_up) / gravity,
        "ay_hysteresis_at_zero_torque_mps2": abs(ay_down - ay_up),
        "peak_torque_Nm": float(np.max(np.abs(torque))), "zero_crossings": {"a_y": n_ay, "torque": n_t},
    }
    if angle is not None:
        sens = branch_slope(angle, a_y, np.gradient(angle, t) >= 0.0, 0.25 * float(np.max(np.abs(angle))),
                            "steering sensitivity")
        th_up, th_down, _ = loop_width(t, a_y, angle)
        out["steering_sensitivity_g_per_100deg"] = sens / gravity * math.radians(100.0)
        out["steering_sensitivity_mps2_per_rad"] = sens
        out["steering_wheel_angle_hysteresis_deg"] = math.degrees(abs(th_up - th_down))
    return out


def weave_metrics(run: RunSignals, info: ManoeuvreInfo, *, torque: str = "plant.handwheel_torque",
                  band: Optional[float] = None) -> dict[str, Any]:
    """ISO 13674-1 weave values of the run (steady cycles: one period after the start to the end)."""
    t = run.time
    a_y, tq = run.require("vehicle.a_y", torque, purpose="the ISO 13674-1 weave metrics")
    f = info.param("frequency", 0.2)
    begin = (info.start_time or 0.0) + 1.0 / f
    end = info.completion_time if info.completion_time is not None else t[-1]
    m = window(t, begin, min(end, t[-1]))
    if np.count_nonzero(m) < 10 or (t[m][-1] - t[m][0]) * f < 1.0:
        raise AnalysisError(f"{run.source}: the weave needs at least one full period after the first "
                            f"({1.0 / f:.1f} s each); the record has {t[-1] - begin:.1f} s")
    angle = run.signals["plant.theta_h"][m] if "plant.theta_h" in run else None
    out = {"frequency_hz": f, "torque_signal": torque, "window_s": [float(t[m][0]), float(t[m][-1])]}
    out.update(weave_loop_metrics(t[m], a_y[m], tq[m], angle, band=band, gravity=_gravity(run)))
    return out
