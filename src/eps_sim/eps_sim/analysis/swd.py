"""FMVSS 126 (49 CFR 571.126) sine with dwell: yaw-rate ratios and lateral displacement.

From the measured steering-wheel angle δ_H (initial direction = the sign of its first lobe):

* beginning of steer (BOS, S7.11.6 / TP-126): the first instant |δ_H| reaches 5 deg;
* completion of steer (COS): the first instant after the dwell (the opposite-sign second
  lobe) at which δ_H returns to zero;
* ψ̇_peak: the first local peak of the yaw rate after the steering reverses (the sign of the
  second lobe), S5.2.1;
* yaw-rate ratios YRR(T) = ψ̇(COS + T) / ψ̇_peak at T = 1.000 s (limit 35 %, S5.2.1) and
  T = 1.750 s (limit 20 %, S5.2.2);
* lateral displacement 1.07 s after BOS (S5.2.3; ≥ 1.83 m for GVWR ≤ 3 500 kg at steering
  amplitudes ≥ 5A): the earth-frame lateral motion from BOS, positive towards the initial steer
  direction. From the position y if recorded; else the integral of the earth-frame lateral
  velocity u sin ψ + v cos ψ; else the double integral of a_y (FMVSS's own method).
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from ._numeric import crossing_time, value_at
from .errors import AnalysisError
if TYPE_CHECKING:   # (the CLI's parser imports this module, and need not import the signal layer)
    from .signals import RunSignals

BOS_ANGLE = math.radians(5.0)
#: time after COS [s] -> (key suffix, FMVSS 126 limit of the ratio)
YRR_TIMES = {1.0: ("1_00s", 0.35), 1.75: ("1_75s", 0.20)}
DISPLACEMENT_TIME = 1.07
DISPLACEMENT_LIMIT_M = 1.83


def steer_events(t: np.ndarray, angle: np.ndarray) -> tuple[float, float, float, float]:
    """(direction, BOS, reversal time, COS) of a sine-with-dwell steering-wheel angle."""
    big = np.flatnonzero(np.abs(angle) >= BOS_ANGLE)
    if big.size == 0:
        raise AnalysisError("sine with dwell: the steering-wheel angle never reaches 5 deg")
    direction = 1.0 if angle[big[0]] > 0 else -1.0
    s = direction * angle
    i_bos = int(big[0])
    bos = crossing_time(t, s, BOS_ANGLE)
    reversal = crossing_time(t, s, 0.0, rising=False, start=i_bos)
    if bos is None or reversal is None:
        raise AnalysisError("sine with dwell: the steering never reverses")
    i_rev = int(np.searchsorted(t, reversal))
    i_min = i_rev + int(np.argmin(s[i_rev:]))
    if s[i_min] >= 0.0:
        raise AnalysisError("sine with dwell: no second (opposite) steering lobe")
    back = np.flatnonzero(s[i_min:] >= 0.0)
    if back.size == 0:
        raise AnalysisError("sine with dwell: the steering never returns to zero after the dwell (no COS)")
    return direction, float(bos), float(reversal), _return_to_zero(t, s, i_min + int(back[0]))


def _return_to_zero(t: np.ndarray, s: np.ndarray, i: int) -> float:
    """When s (< 0 before sample i, >= 0 at i) reaches 0. A signal that lands on exactly 0 and stays
    there (the command ends between samples) is extrapolated from its last two negative samples."""
    if s[i] == 0.0 and i >= 2 and s[i - 2] < s[i - 1] < 0.0:
        slope = (s[i - 1] - s[i - 2]) / (t[i - 1] - t[i - 2])
        return float(min(t[i], t[i - 1] - s[i - 1] / slope))
    return float(t[i - 1] + (0.0 - s[i - 1]) / (s[i] - s[i - 1]) * (t[i] - t[i - 1]))


def first_peak(t: np.ndarray, z: np.ndarray, start: float) -> tuple[float, float]:
    """(time, value) of the first local maximum of ``z`` (> half its max) after ``start``."""
    i0 = int(np.searchsorted(t, start))
    seg = z[i0:]
    if seg.size < 3 or float(np.max(seg)) <= 0.0:
        raise AnalysisError("sine with dwell: no yaw-rate peak after the steering reversal")
    level = 0.5 * float(np.max(seg))
    for i in range(1, seg.size - 1):
        if seg[i] >= level and seg[i] >= seg[i - 1] and seg[i] > seg[i + 1]:
            return float(t[i0 + i]), float(seg[i])
    k = int(np.argmax(seg))
    return float(t[i0 + k]), float(seg[k])


def lateral_displacement(run: RunSignals, bos: float, direction: float) -> tuple[float, str]:
    """(displacement [m] from BOS to BOS + 1.07 s towards the initial direction, method)."""
    from scipy.integrate import cumulative_trapezoid   # here: scipy.integrate costs ~0.4 s to import
    t = run.time
    t1 = bos + DISPLACEMENT_TIME
    if "vehicle.y" in run:
        y = run.signals["vehicle.y"]
        method = "earth-frame position y"
    elif all(n in run for n in ("vehicle.speed", "vehicle.v", "vehicle.psi")):
        u, v, psi = run.signals["vehicle.speed"], run.signals["vehicle.v"], run.signals["vehicle.psi"]
        y = cumulative_trapezoid(u * np.sin(psi) + v * np.cos(psi), t, initial=0.0)
        method = "integral of the earth-frame lateral velocity u sin(psi) + v cos(psi)"
    else:
        a_y = run.require("vehicle.a_y", purpose="the FMVSS 126 lateral displacement")[0]
        y = cumulative_trapezoid(cumulative_trapezoid(a_y, t, initial=0.0), t, initial=0.0)
        method = "double integral of a_y"
    return direction * (value_at(t, y, t1) - value_at(t, y, bos)), method


def sine_with_dwell_metrics(run: RunSignals) -> dict[str, Any]:
    """FMVSS 126 values of the run; ratios as fractions and percent, displacement in m."""
    t = run.time
    angle, r = run.require("plant.theta_h", "vehicle.r", purpose="the FMVSS 126 sine-with-dwell metrics")
    direction, bos, reversal, cos = steer_events(t, angle)
    t_peak, peak = first_peak(t, -direction * r, reversal)
    out: dict[str, Any] = {
        "initial_direction": "left" if direction > 0 else "right",
        "bos_s": bos, "cos_s": cos, "steering_reversal_s": reversal,
        "steering_amplitude_rad": float(np.max(np.abs(angle))),
        "yaw_rate_peak_rad_s": -direction * peak, "yaw_rate_peak_time_s": t_peak,
    }
    passes = True
    for dt, (key, limit) in YRR_TIMES.items():
        r_t = value_at(t, r, cos + dt)
        ratio = (-direction * r_t) / peak
        out[f"yaw_rate_at_cos_plus_{key}_rad_s"] = r_t
        out[f"yaw_rate_ratio_{key}"] = ratio
        out[f"yaw_rate_ratio_{key}_percent"] = 100.0 * ratio
        passes = passes and ratio <= limit
    disp, method = lateral_displacement(run, bos, direction)
    out["lateral_displacement_1_07s_m"] = disp
    out["lateral_displacement_method"] = method
    out["fmvss126_yaw_stability_pass"] = bool(passes)
    out["fmvss126_responsiveness_1_83m_pass"] = bool(disp >= DISPLACEMENT_LIMIT_M)
    out["note"] = ("FMVSS 126 limits: YRR(1.0 s) <= 35 %, YRR(1.75 s) <= 20 %; displacement >= 1.83 m applies "
                   "to GVWR <= 3500 kg at steering amplitudes >= 5A")
    return out
