"""ISO 7401:2011 step steer (transient response): response times, overshoot, steady-state gains.

Definitions (ISO 7401:2011 §5.2 / §10.2.1, and ISO 8855 for the quantities):

* t = 0 (reference time) is the instant the steering-wheel angle reaches 50 % of its final value;
* response time: from t = 0 to the instant the response first reaches 90 % of its
  steady-state value (measured from its initial value);
* peak response time: from t = 0 to the (first, largest) peak of the response; it is None when
  the response does not exceed its steady-state value (an aperiodic response has no peak);
* overshoot: (peak − steady state) / (steady state − initial), 0 without a peak;
* steady-state gain: (steady state − initial) / (final − initial steering-wheel angle).

Steady-state values are the mean over the last ``steady_window_s`` of the record; the run must
have settled by then. The peak is refined by a parabola through the three samples around it.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Optional

import numpy as np

from ._numeric import crossing_time, refined_peak, tail_mean
from .errors import AnalysisError
from .signals import RunSignals

#: a peak counts as overshoot when it exceeds the steady state by more than this fraction
OVERSHOOT_TOLERANCE = 1e-4


@dataclass(frozen=True)
class StepInput:
    """The steering-wheel step: initial and final values and the t = 0 reference (s, absolute)."""

    initial: float
    final: float
    t0: float
    start_index: int


@dataclass(frozen=True)
class StepResponse:
    """One response channel of a step (values in the channel's unit, times in s from t0)."""

    initial: float
    steady_state: float
    gain: float                           # (steady - initial) / input step
    response_time_s: Optional[float]      # to 90 %
    rise_time_s: Optional[float]          # 10 % -> 90 %
    peak_response_time_s: Optional[float]
    peak_value: Optional[float]
    overshoot: float                      # fraction of the steady-state change

    def as_dict(self, unit: str, gain_unit: str) -> dict[str, Any]:
        d = asdict(self)
        return {f"initial_{unit}": d["initial"], f"steady_state_{unit}": d["steady_state"],
                f"gain_{gain_unit}": d["gain"], "response_time_s": d["response_time_s"],
                "rise_time_10_90_s": d["rise_time_s"], "peak_response_time_s": d["peak_response_time_s"],
                f"peak_{unit}": d["peak_value"], "overshoot_ratio": d["overshoot"],
                "overshoot_percent": 100.0 * d["overshoot"]}


def step_input(t: np.ndarray, u: np.ndarray, steady_window_s: float = 0.5) -> StepInput:
    """Initial/final steering-wheel angle and the 50 % reference time t0 (ISO 7401 t = 0)."""
    initial = float(u[0])
    final = tail_mean(t, u, steady_window_s)
    step = final - initial
    if not abs(step) > 1e-12:
        raise AnalysisError("step steer: the steering-wheel angle does not change (no step input)")
    rising = step > 0
    t0 = crossing_time(t, u, initial + 0.5 * step, rising=rising)
    dev = np.abs(u - initial)
    moved = np.flatnonzero(dev > 0.01 * abs(step))
    if t0 is None or moved.size == 0:
        raise AnalysisError("step steer: the steering-wheel angle never reaches 50 % of its final value")
    start = max(int(moved[0]) - 1, 0)
    return StepInput(initial=initial, final=final, t0=t0, start_index=start)


def step_response(t: np.ndarray, y: np.ndarray, inp: StepInput, steady_window_s: float = 0.5) -> StepResponse:
    """ISO 7401 step-response characteristics of ``y`` for the step ``inp``."""
    initial = float(y[inp.start_index])
    steady = tail_mean(t, y, steady_window_s)
    change = steady - initial
    if not abs(change) > 1e-15:
        raise AnalysisError("step steer: the response does not change")
    z = (y - initial) / change                        # normalised: 0 -> 1
    i0 = inp.start_index
    t90 = crossing_time(t, z, 0.9, start=i0)
    t10 = crossing_time(t, z, 0.1, start=i0)
    k = i0 + int(np.argmax(z[i0:]))
    t_pk, z_pk = refined_peak(t, z, k)
    has_peak = z_pk > 1.0 + OVERSHOOT_TOLERANCE and k < len(z) - 1
    return StepResponse(
        initial=initial, steady_state=steady, gain=change / (inp.final - inp.initial),
        response_time_s=None if t90 is None else t90 - inp.t0,
        rise_time_s=None if (t90 is None or t10 is None) else t90 - t10,
        peak_response_time_s=(t_pk - inp.t0) if has_peak else None,
        peak_value=(initial + z_pk * change) if has_peak else None,
        overshoot=max(0.0, z_pk - 1.0) if has_peak else 0.0)


def linear_sideslip(run: RunSignals) -> Optional[np.ndarray]:
    """v/u, the sideslip of the linear textbook models (beta = atan2(v, u) is the body's angle; the
    two differ by under 0.1 % below 3 degrees); None without both signals."""
    if "vehicle.v" not in run or "vehicle.speed" not in run:
        return None
    speed = run.signals["vehicle.speed"]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(speed > 0.0, run.signals["vehicle.v"] / speed, np.nan)


def step_steer_metrics(run: RunSignals, steady_window_s: float = 0.5) -> dict[str, Any]:
    """ISO 7401 step metrics of yaw rate and lateral acceleration (plus sideslip/roll/road wheel).

    Input: steering-wheel angle 'plant.theta_h'. Keys (units in the names): ``t0_s``,
    ``handwheel_angle_initial_rad``/``_final_rad``, ``yaw_rate`` and ``lateral_acceleration``
    (see :meth:`StepResponse.as_dict`; yaw-rate gain in 1/s per rad of steering-wheel angle,
    lateral-acceleration gain in (m/s²)/rad), ``yaw_rate_gain_road_wheel_1_s`` (r/δ, the
    quantity of seed 000 eq. 20), and steady sideslip, roll and road-wheel angle. Sideslip twice:
    ``sideslip_steady_rad`` of ``vehicle.beta`` = atan2(v, u), the body's angle, and
    ``sideslip_steady_linear_rad`` = v/u, the small-angle sideslip of the linear references.
    """
    t = run.time
    theta_h, r, a_y = run.require("plant.theta_h", "vehicle.r", "vehicle.a_y", purpose="the ISO 7401 step metrics")
    inp = step_input(t, theta_h, steady_window_s)
    out: dict[str, Any] = {
        "t0_s": inp.t0,
        "handwheel_angle_initial_rad": inp.initial,
        "handwheel_angle_final_rad": inp.final,
        "steady_window_s": steady_window_s,
        "yaw_rate": step_response(t, r, inp, steady_window_s).as_dict("rad_s", "1_s"),
        "lateral_acceleration": step_response(t, a_y, inp, steady_window_s).as_dict("mps2", "mps2_per_rad"),
    }
    delta_name = run.first("plant.road_wheel_angle", "vehicle.road_wheel_angle")
    if delta_name is not None:
        delta = tail_mean(t, run.signals[delta_name], steady_window_s)
        out["road_wheel_angle_steady_rad"] = delta
        out["yaw_rate_gain_road_wheel_1_s"] = out["yaw_rate"]["steady_state_rad_s"] / delta if delta else None
        out["lateral_acceleration_gain_road_wheel_mps2_per_rad"] = (
            out["lateral_acceleration"]["steady_state_mps2"] / delta if delta else None)
    for name, key in (("vehicle.beta", "sideslip_steady_rad"), ("vehicle.phi", "roll_steady_rad"),
                      ("vehicle.speed", "speed_mps")):
        if name in run:
            out[key] = tail_mean(t, run.signals[name], steady_window_s)
    linear = linear_sideslip(run)
    if linear is not None:
        out["sideslip_steady_linear_rad"] = tail_mean(t, linear, steady_window_s)
    if "vehicle.beta" in run and out["yaw_rate"]["peak_response_time_s"] is not None:
        # TB factor (peak yaw-rate response time x steady sideslip, deg s): a common ISO 7401 summary
        out["tb_factor_deg_s"] = out["yaw_rate"]["peak_response_time_s"] * abs(np.degrees(out["sideslip_steady_rad"]))
    return out
