"""Small numeric helpers shared by the metric modules: crossings, windows, fits, peaks.

All functions take plain float64 arrays on a common time base ``t`` (s) and return floats
(or None when a quantity does not exist, e.g. a level that is never crossed).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from .errors import AnalysisError


def crossing_time(t: np.ndarray, y: np.ndarray, level: float, *, rising: bool = True,
                  start: int = 0) -> Optional[float]:
    """First time at or after index ``start`` that ``y`` reaches ``level`` (linear interpolation).

    ``rising``: y goes from below to at-or-above ``level``; else from above to at-or-below.
    """
    z = (y[start:] - level) if rising else (level - y[start:])
    hit = np.flatnonzero(z >= 0.0)
    if hit.size == 0:
        return None
    i = int(hit[0]) + start
    if i == 0 or i == start:
        return float(t[i])
    y0, y1 = float(y[i - 1]), float(y[i])
    if y1 == y0:
        return float(t[i])
    frac = (level - y0) / (y1 - y0)
    return float(t[i - 1] + frac * (t[i] - t[i - 1]))


def all_crossings(t: np.ndarray, y: np.ndarray, level: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(times, directions) of every crossing of ``level``; direction +1 rising, -1 falling.

    A sample exactly on the level counts once (at that sample, for the side change it completes).
    """
    s = np.sign(y - level)
    nz = np.flatnonzero(s != 0)
    if nz.size < 2:
        return np.empty(0), np.empty(0)
    change = np.flatnonzero(s[nz[1:]] != s[nz[:-1]])
    times, dirs = [], []
    for c in change:
        i0, i1 = int(nz[c]), int(nz[c + 1])
        if i1 - i0 > 1:                      # samples exactly on the level in between
            times.append(float(t[i0 + 1]))
        else:
            y0, y1 = float(y[i0]), float(y[i1])
            times.append(float(t[i0] + (level - y0) / (y1 - y0) * (t[i1] - t[i0])))
        dirs.append(1.0 if s[i1] > 0 else -1.0)
    return np.asarray(times), np.asarray(dirs)


def value_at(t: np.ndarray, y: np.ndarray, when: float) -> float:
    """``y`` at time ``when`` by linear interpolation; AnalysisError outside the record."""
    if not (t[0] - 1e-12 <= when <= t[-1] + 1e-12):
        raise AnalysisError(f"the record ends at {t[-1]:.3f} s; a value at {when:.3f} s is needed")
    return float(np.interp(when, t, y))


def window(t: np.ndarray, start: Optional[float] = None, end: Optional[float] = None) -> np.ndarray:
    """Boolean mask of ``start <= t <= end`` (open ends when None)."""
    mask = np.ones(t.shape, dtype=bool)
    if start is not None:
        mask &= t >= start - 1e-12
    if end is not None:
        mask &= t <= end + 1e-12
    return mask


def tail_mean(t: np.ndarray, y: np.ndarray, seconds: float) -> float:
    """Mean of the last ``seconds`` of the record (at least one sample)."""
    # the samples with t >= t_end - seconds: a suffix of the rising time base, found by bisection
    start = min(int(np.searchsorted(t, t[-1] - seconds + 1e-12, side="left")), len(t) - 1)
    return float(np.mean(np.ascontiguousarray(y[start:])))


def refined_peak(t: np.ndarray, y: np.ndarray, i: int) -> tuple[float, float]:
    """(time, value) of the extremum at sample ``i``, refined by a parabola through i-1, i, i+1."""
    if i <= 0 or i >= len(y) - 1:
        return float(t[i]), float(y[i])
    y0, y1, y2 = float(y[i - 1]), float(y[i]), float(y[i + 1])
    denom = y0 - 2.0 * y1 + y2
    if denom == 0.0:
        return float(t[i]), y1
    p = 0.5 * (y0 - y2) / denom             # offset in samples, |p| <= 0.5 at a true extremum
    if abs(p) > 1.0:
        return float(t[i]), y1
    dt = 0.5 * (float(t[i + 1]) - float(t[i - 1]))
    return float(t[i] + p * dt), y1 - 0.25 * (y0 - y2) * p


@dataclass(frozen=True)
class LineFit:
    """y = slope x + intercept by least squares over ``n`` points; ``r2`` the coefficient of determination."""

    slope: float
    intercept: float
    n: int
    r2: float


def line_fit(x: np.ndarray, y: np.ndarray, what: str = "fit") -> LineFit:
    """Least-squares straight line; AnalysisError with fewer than 3 points or no spread in x."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.size < 3 or float(np.ptp(x)) == 0.0:
        raise AnalysisError(f"{what}: not enough points with distinct values to fit a line ({x.size})")
    slope, intercept = np.polyfit(x, y, 1)
    resid = y - (slope * x + intercept)
    ss = float(np.sum((y - np.mean(y)) ** 2))
    r2 = 1.0 - float(np.sum(resid ** 2)) / ss if ss > 0.0 else 1.0
    return LineFit(float(slope), float(intercept), int(x.size), r2)


def finite_or_none(value: Optional[float]) -> Optional[float]:
    """``value`` as a float, or None when it is None/NaN/inf (JSON has no NaN)."""
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None
