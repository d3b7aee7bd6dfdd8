"""ISO 4138:2021 steady-state circular driving: understeer gradient and the other gradients.

Quasi-steady (steer-angle ramp, ``slowly_increasing``/``ramp``): every gradient is the slope of
a least-squares line against lateral acceleration a_y over the ramp, in the linear range
``ay_range`` (default 0.5–4 m/s², ISO 4138's linear region of a passenger car). For a linear
model this slope is exact: once the ramp's start transient has decayed every output is its
steady-state gain times the input plus a constant lag offset, so slope ratios are steady-state
gain ratios.

* understeer gradient (vehicle, road wheel): d(δ − l·r/u)/d a_y, δ the road-wheel angle
  ('vehicle.understeer_angle' is δ − l r/u);
* understeer gradient (ISO 4138, steering wheel): d(δ_H/i_s − l·r/u)/d a_y, i_s the overall
  steering ratio G_b; it includes the steering system's compliance;
* steering-wheel angle gradient dδ_H/d a_y, sideslip gradient dβ/d a_y, roll gradient dφ/d a_y.

Constant radius (``driver.path.type: constant_radius``, ISO 4138's constant-radius method): the
path-following driver holds the circle while the speed rises slowly; the same gradients over the
linear range (:func:`constant_radius_metrics`).

Units: rad/(m/s²) and deg/g (g from the vehicle file). Constant steer angle with a stepped
speed table (ISO 4138 constant steer-angle method) gives one steady point per plateau; the
same gradients are then fitted across the plateaus (:func:`speed_sweep_metrics`).
"""
from __future__ import annotations

import math
from typing import Any, Optional

import numpy as np

from ._numeric import line_fit, tail_mean, window
from .errors import AnalysisError
from .manoeuvre import ManoeuvreInfo
from .signals import RunSignals
from .step import linear_sideslip

DEFAULT_AY_RANGE = (0.5, 4.0)
STANDARD_GRAVITY = 9.80665


def _gravity(run: RunSignals) -> float:
    try:
        return run.vehicle_value("body", "gravity", "deg/g")
    except AnalysisError:
        return STANDARD_GRAVITY


def _gradient(x: np.ndarray, y: np.ndarray, g: float, what: str, degrees_per_g: bool = True) -> dict[str, Any]:
    fit = line_fit(x, y, what)
    out = {"rad_per_mps2": fit.slope, "intercept_rad": fit.intercept, "r2": fit.r2, "points": fit.n}
    if degrees_per_g:
        out["deg_per_g"] = math.degrees(fit.slope) * g
    out["deg_per_mps2"] = math.degrees(fit.slope)
    return out


def gradients(run: RunSignals, mask: np.ndarray, sign: float = 1.0) -> dict[str, Any]:
    """The ISO 4138 gradients over the samples in ``mask`` (``sign`` flips a right turn to positive)."""
    g = _gravity(run)
    a_y, r, u = run.require("vehicle.a_y", "vehicle.r", "vehicle.speed", purpose="the ISO 4138 gradients")
    l = run.wheelbase
    ay = sign * a_y[mask]
    kin = sign * l * r[mask] / u[mask]
    out: dict[str, Any] = {"gravity_mps2": g, "wheelbase_m": l}
    if "vehicle.understeer_angle" in run:
        us = sign * run.signals["vehicle.understeer_angle"][mask]
    else:
        delta = run.require("plant.road_wheel_angle", purpose="the understeer gradient")[0]
        us = sign * delta[mask] - kin
    out["understeer_gradient"] = _gradient(ay, us, g, "understeer gradient")
    if "plant.theta_h" in run:
        ratio = run.vehicle_value("steering", "steering_ratio", "the ISO 4138 understeer gradient")
        th = sign * run.signals["plant.theta_h"][mask]
        out["understeer_gradient_steering_wheel"] = _gradient(ay, th / ratio - kin, g, "understeer gradient (H)")
        out["steering_wheel_angle_gradient"] = _gradient(ay, th, g, "steering-wheel angle gradient")
        out["steering_ratio"] = ratio
    for name, key in (("vehicle.beta", "sideslip_gradient"), ("vehicle.phi", "roll_gradient")):
        if name in run:
            out[key] = _gradient(ay, sign * run.signals[name][mask], g, key)
    linear = linear_sideslip(run)            # v/u, the linear references' sideslip (beta: atan2(v, u))
    if linear is not None:
        out["sideslip_gradient_linear"] = _gradient(ay, sign * linear[mask], g, "sideslip_gradient_linear")
    return out


def steady_state_metrics(run: RunSignals, info: ManoeuvreInfo, *, ay_range: tuple[float, float] = DEFAULT_AY_RANGE,
                         settle_s: float = 2.0) -> dict[str, Any]:
    """Understeer and other gradients from a quasi-steady steer ramp (``slowly_increasing``/``ramp``)."""
    t = run.time
    a_y = run.require("vehicle.a_y", purpose="the ISO 4138 ramp analysis")[0]
    begin = (info.start_time or 0.0) + settle_s
    end = info.completion_time if info.completion_time is not None else t[-1]
    direction = 1.0 if info.param("direction", "left") == "left" else -1.0
    rate = info.param("rate")
    if rate is not None and info.type == "ramp":
        direction = math.copysign(1.0, rate)
    lo, hi = ay_range
    mask = window(t, begin, end) & (direction * a_y >= lo) & (direction * a_y <= hi)
    if np.count_nonzero(mask) < 3:
        raise AnalysisError(f"{run.source}: the steer ramp never has {lo:g} <= |a_y| <= {hi:g} m/s^2 between "
                            f"{begin:.2f} s and {end:.2f} s (max |a_y| {float(np.max(np.abs(a_y))):.2f} m/s^2)")
    out = {"method": "steer-angle ramp (quasi-steady), linear fit against a_y", "ay_range_mps2": [lo, hi],
           "window_s": [float(t[mask][0]), float(t[mask][-1])], "direction": "left" if direction > 0 else "right"}
    out.update(gradients(run, mask, direction))
    return out


def constant_radius_metrics(run: RunSignals, info: ManoeuvreInfo, *,
                            ay_range: tuple[float, float] = DEFAULT_AY_RANGE, settle_s: float = 5.0) -> dict[str, Any]:
    """ISO 4138 constant radius: the path driver holds the circle (``info.path``) while the speed rises
    slowly; the gradients against a_y over its linear range, after ``settle_s`` of turn-in, and the radius
    the car actually drove (u / r) over the same samples."""
    t = run.time
    a_y, r, u = run.require("vehicle.a_y", "vehicle.r", "vehicle.speed", purpose="the ISO 4138 constant-radius analysis")
    direction = 1.0 if info.path.direction == "left" else -1.0
    lo, hi = ay_range
    mask = (t >= settle_s) & (direction * a_y >= lo) & (direction * a_y <= hi)
    if np.count_nonzero(mask) < 3:
        raise AnalysisError(f"{run.source}: the constant-radius run never has {lo:g} <= |a_y| <= {hi:g} m/s^2 after "
                            f"{settle_s:g} s (max |a_y| {float(np.max(np.abs(a_y))):.2f} m/s^2): raise the speed")
    driven = np.abs(u[mask] / r[mask])
    out = {"method": "constant radius, slowly increasing speed (quasi-steady), path-following driver; linear fit "
                     "against a_y", "radius_m": info.path.radius, "ay_range_mps2": [lo, hi],
           "window_s": [float(t[mask][0]), float(t[mask][-1])], "direction": "left" if direction > 0 else "right",
           "speed_range_mps": [float(np.min(u[mask])), float(np.max(u[mask]))],
           "radius_driven_m": {"mean": float(np.mean(driven)), "min": float(np.min(driven)),
                               "max": float(np.max(driven))}}
    out.update(gradients(run, mask, direction))
    return out


def plateau_points(run: RunSignals, info: ManoeuvreInfo, tail_s: float = 0.5) -> list[dict[str, float]]:
    """Steady values at the end of each constant-speed plateau of a table speed profile."""
    t = run.time
    r, a_y, u = run.require("vehicle.r", "vehicle.a_y", "vehicle.speed", purpose="the steady-state points")
    delta_name = run.first("plant.road_wheel_angle", "vehicle.road_wheel_angle")
    points = []
    for t_begin, t_end, speed in info.speed_plateaus:
        end = min(t_end, t[-1])
        if end - t_begin < 2.0 * tail_s:
            continue
        m = window(t, end - tail_s, end)
        p = {"t_end_s": end, "speed_mps": float(np.mean(u[m])), "yaw_rate_rad_s": float(np.mean(r[m])),
             "lateral_acceleration_mps2": float(np.mean(a_y[m])),
             "yaw_rate_drift": float(np.ptp(r[m]) / max(abs(float(np.mean(r[m]))), 1e-12))}
        if delta_name is not None:
            delta = float(np.mean(run.signals[delta_name][m]))
            p["road_wheel_angle_rad"] = delta
            p["yaw_rate_gain_road_wheel_1_s"] = p["yaw_rate_rad_s"] / delta if delta else math.nan
        if "plant.theta_h" in run:
            p["handwheel_angle_rad"] = float(np.mean(run.signals["plant.theta_h"][m]))
        if "vehicle.understeer_angle" in run:
            p["understeer_angle_rad"] = float(np.mean(run.signals["vehicle.understeer_angle"][m]))
        points.append(p)
    return points


def speed_sweep_metrics(run: RunSignals, info: ManoeuvreInfo, tail_s: float = 0.5) -> dict[str, Any]:
    """Constant steer angle at stepped speeds: one steady point per plateau (yaw-rate gain vs speed,
    seed 000 Fig. 1) and the understeer gradient across them (ISO 4138 constant steer angle)."""
    points = plateau_points(run, info, tail_s)
    if not points:
        raise AnalysisError(f"{run.source}: the speed table has no constant-speed plateau of at least "
                            f"{2 * tail_s:g} s inside the record")
    out: dict[str, Any] = {"method": "constant steer angle, stepped speed; last "
                                     f"{tail_s:g} s of each plateau", "points": points}
    if len(points) >= 3 and all("understeer_angle_rad" in p for p in points):
        g = _gravity(run)
        ay = np.array([p["lateral_acceleration_mps2"] for p in points])
        us = np.array([p["understeer_angle_rad"] for p in points])
        sign = 1.0 if np.mean(ay) >= 0 else -1.0
        out["understeer_gradient"] = _gradient(sign * ay, sign * us, g, "understeer gradient (speed sweep)")
    return out


#: signal -> key (with unit) of a steady point
POINT_KEYS = {"vehicle.speed": "speed_mps", "vehicle.r": "yaw_rate_rad_s", "vehicle.a_y": "lateral_acceleration_mps2",
              "vehicle.beta": "sideslip_rad", "vehicle.phi": "roll_rad", "plant.theta_h": "handwheel_angle_rad",
              "plant.road_wheel_angle": "road_wheel_angle_rad", "vehicle.understeer_angle": "understeer_angle_rad"}


def steady_point_metrics(run: RunSignals, tail_s: float = 0.5) -> dict[str, Any]:
    """Steady values at the end of a constant-steer run (one ISO 4138 point), mean of the last ``tail_s``."""
    run.require("vehicle.r", purpose="the steady-state point")
    t = run.time
    out: dict[str, Any] = {"tail_s": tail_s}
    for name, key in POINT_KEYS.items():
        if name in run:
            out[key] = tail_mean(t, run.signals[name], tail_s)
    delta: Optional[float] = out.get("road_wheel_angle_rad")
    if delta:
        out["yaw_rate_gain_road_wheel_1_s"] = out["yaw_rate_rad_s"] / delta
    if "vehicle.speed" in run:       # 0 at a prescribed speed; a longitudinal command's run is no steady point
        speed, tail = run.signals["vehicle.speed"], t >= t[-1] - tail_s
        out["speed_change_over_tail_mps"] = float(speed[tail][-1] - speed[tail][0])
    return out
