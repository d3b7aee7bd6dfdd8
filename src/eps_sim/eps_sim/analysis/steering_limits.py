"""The limits on automated and corrective steering (lane keeping, ISO 11270; ACSF, UN R79) as verdicts on
any run: ``eps-sim analyze RUN --steering-limits``.

* **lateral acceleration**: a_y filtered by a fourth-order Butterworth low-pass at 0.5 Hz (UN R79's
  measurement rule for ACSF of Category B1 and C: the raw lateral acceleration at the centre of gravity,
  at least 100 Hz), largest |.| <= 3 m/s^2;
* **lateral jerk**: the 0.5 s moving average of the time derivative of that filtered a_y (the same
  rule), largest |.| <= 5 m/s^3;
* **override effort**: the largest handwheel torque over the steering wheel's rim radius (the vehicle's
  ``steering.handwheel_radius``) <= 50 N: the effort the driver needed to override the function, so
  the verdict means something only on a run in which the driver overrides it.

The limits are the issue's statement of the standards (ISO 11270: a_y <= 3 m/s^2, jerk <= 5 m/s^3 for
LKA; UN R79: the same for ACSF of Category B1 on M1/N1 vehicles and a 50 N override effort) and the
measurement rule is UN R79's test annex as published (consautoregs.com, R79 rev. 4): the clause numbers
are not checked here against the texts, which are not available to this project. The filter is applied
causally (the rule names a filter, not a zero-phase one). docs/MODEL.md §10c.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from .signals import RunSignals

#: The checks: (name, limit, unit, what, source).
CHECKS = (
    ("lateral_acceleration", 3.0, "m/s^2", "largest |a_y|, 0.5 Hz 4th-order Butterworth",
     "ISO 11270 (LKAS); UN R79 ACSF Category B1, M1/N1"),
    ("lateral_jerk", 5.0, "m/s^3", "largest |0.5 s moving average of d(filtered a_y)/dt|",
     "ISO 11270 (LKAS); UN R79 ACSF Category B1, M1/N1"),
    ("override_effort", 50.0, "N", "largest |handwheel torque| / rim radius (a run in which the driver overrides)",
     "UN R79 ACSF: steering control effort to override"),
)
#: UN R79's measurement rule for a_y: a 4th-order Butterworth low-pass at this corner [Hz], and the
#: moving average of its derivative over this window [s].
FILTER_ORDER = 4
FILTER_CUTOFF_HZ = 0.5
JERK_WINDOW_S = 0.5


def filtered_lateral_acceleration(a_y: np.ndarray, dt: float) -> np.ndarray:
    """a_y through the causal 4th-order Butterworth low-pass at 0.5 Hz, started at rest on its first value."""
    from scipy.signal import butter, sosfilt, sosfilt_zi
    sos = butter(FILTER_ORDER, FILTER_CUTOFF_HZ, fs=1.0 / dt, output="sos")
    filtered, _ = sosfilt(sos, a_y, zi=sosfilt_zi(sos) * a_y[0])
    return filtered


def lateral_jerk(filtered: np.ndarray, dt: float) -> np.ndarray:
    """The trailing 0.5 s moving average of the derivative (np.gradient) of the filtered a_y: sample i
    averages samples i - n + 1 .. i (n = 0.5 s / dt); NaN before the first whole window."""
    rate = np.gradient(filtered, dt)
    n = max(1, int(round(JERK_WINDOW_S / dt)))
    average = np.full_like(rate, np.nan)
    if rate.size >= n:
        sums = np.cumsum(np.concatenate([[0.0], rate]))
        average[n - 1:] = (sums[n:] - sums[:rate.size - n + 1]) / n
    return average


def steering_limit_metrics(run: RunSignals) -> dict[str, Any]:
    """:func:`limit_checks` of a recorded run (its a_y, handwheel torque and the vehicle's rim radius)."""
    (a_y,) = run.require("vehicle.a_y", purpose="the steering limits")
    torque = run["plant.handwheel_torque"] if "plant.handwheel_torque" in run else None
    return limit_checks(run.time, a_y, torque, _handwheel_radius(run))


def limit_checks(t: np.ndarray, a_y: np.ndarray, handwheel_torque: np.ndarray | None,
                 handwheel_radius: float | None) -> dict[str, Any]:
    """Each check of CHECKS: its value, when, limit, unit, source and ``passed``; ``passed``: all of them
    that can be made (the override effort needs the handwheel torque and the rim radius; without one it
    is left out, saying why)."""
    dt = float(t[1] - t[0])
    filtered = filtered_lateral_acceleration(a_y, dt)
    jerk = lateral_jerk(filtered, dt)
    values: dict[str, tuple[float, float]] = {
        "lateral_acceleration": _largest(t, filtered),
        "lateral_jerk": _largest(t, jerk),
    }
    skipped: dict[str, str] = {}
    if handwheel_torque is None:
        skipped["override_effort"] = "the run has no handwheel torque"
    elif handwheel_radius is None or not (math.isfinite(handwheel_radius) and handwheel_radius > 0.0):
        skipped["override_effort"] = "the vehicle gives no steering.handwheel_radius"
    else:
        values["override_effort"] = _largest(t, handwheel_torque / handwheel_radius)
    out: dict[str, Any] = {}
    for name, limit, unit, what, source in CHECKS:
        if name in skipped:
            out[name] = {"checked": False, "why": skipped[name], "limit": limit, "unit": unit, "source": source}
            continue
        value, at = values[name]
        out[name] = {"value": value, "at_s": at, "limit": limit, "unit": unit, "what": what, "source": source,
                     "passed": bool(value <= limit) if math.isfinite(value) else None}
    out["passed"] = all(entry["passed"] is not False for entry in out.values() if isinstance(entry, dict))
    return out


def _largest(t: np.ndarray, values: np.ndarray) -> tuple[float, float]:
    """(largest |value|, when); NaN samples (no whole jerk window yet) are left out."""
    magnitude = np.abs(values)
    if not np.isfinite(magnitude).any():
        return math.nan, math.nan
    i = int(np.nanargmax(magnitude))
    return float(magnitude[i]), float(t[i])


def _handwheel_radius(run: RunSignals) -> float | None:
    try:
        radius = float(((run.vehicle or {}).get("steering") or {})["handwheel_radius"])
    except (KeyError, TypeError, ValueError):
        return None
    return radius if math.isfinite(radius) and radius > 0.0 else None


__all__ = ["CHECKS", "filtered_lateral_acceleration", "lateral_jerk", "limit_checks", "steering_limit_metrics"]
