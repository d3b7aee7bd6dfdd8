"""Estimate a mode from a simulated free response: zero crossings + log decrement, then least squares.

Used to check the linearisation against the simulator: release the handwheel from a small offset,
record e.g. the torsion-bar twist theta_h - theta_c, and estimate the dominant oscillatory mode
without using the model.

* :func:`zero_crossing_estimate`: the damped period from the mean spacing of the zero crossings
  of the (baseline-removed) signal and the decay rate from the logarithmic decrement of the
  successive peak magnitudes, ln|y_i| ~ sigma t_i.
* :func:`fit_damped_sinusoid`: nonlinear least squares of
  ``y(t) = e^{sigma t} (A cos w t + B sin w t) + C e^{rho t} + D`` (the last two terms absorb
  one slow real mode and an offset; |rho| T <= 20 over the window T), started from the
  zero-crossing estimate.

Both return the eigenvalue s = sigma + j w with its damping ratio -sigma/|s|.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from .errors import StabilityError


@dataclass(frozen=True)
class FittedMode:
    """A damped oscillation estimated from a time series."""

    sigma: float          #: decay rate Re s (1/s, negative when decaying)
    omega: float          #: damped angular frequency Im s (rad/s)
    rms_residual: float   #: of the fit, relative to the signal's RMS (0 for the zero-crossing estimate)

    @property
    def eigenvalue(self) -> complex:
        return complex(self.sigma, self.omega)

    @property
    def damping_ratio(self) -> float:
        return -self.sigma / abs(self.eigenvalue)

    @property
    def frequency_hz(self) -> float:
        return self.omega / (2.0 * math.pi)


def zero_crossing_estimate(t: np.ndarray, y: np.ndarray) -> FittedMode:
    """Damped frequency from zero crossings and decay from the log decrement of the peaks."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    centred = y - np.polyval(np.polyfit(t, y, 1), t)   # remove a slow drift
    sign = np.signbit(centred)
    idx = np.nonzero(sign[1:] != sign[:-1])[0]
    if idx.size < 4:
        raise StabilityError("too few zero crossings to estimate an oscillation")
    # linear interpolation of the crossing instants
    crossings = t[idx] - centred[idx] * (t[idx + 1] - t[idx]) / (centred[idx + 1] - centred[idx])
    half_period = float(np.mean(np.diff(crossings)))
    omega = math.pi / half_period
    peaks_t, peaks_y = [], []
    for a, b in zip(idx[:-1], idx[1:]):
        k = a + 1 + int(np.argmax(np.abs(centred[a + 1:b + 1])))
        peaks_t.append(t[k])
        peaks_y.append(abs(centred[k]))
    sigma = float(np.polyfit(peaks_t, np.log(peaks_y), 1)[0])
    return FittedMode(sigma, omega, 0.0)


def fit_damped_sinusoid(t: np.ndarray, y: np.ndarray, guess: FittedMode | None = None) -> FittedMode:
    """Least-squares damped sinusoid + slow exponential + offset (module docstring)."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    t0 = t - t[0]
    start = guess or zero_crossing_estimate(t0, y)
    scale = float(np.max(np.abs(y))) or 1.0

    def model(p: np.ndarray) -> np.ndarray:
        sigma, omega, a, b, c, rho, d = p
        return (np.exp(sigma * t0) * (a * np.cos(omega * t0) + b * np.sin(omega * t0))
                + c * np.exp(rho * t0) + d)

    def residual(p: np.ndarray) -> np.ndarray:
        return (model(p) - y) / scale

    p0 = np.array([start.sigma, start.omega, y[0] - y[-1], 0.0, 0.0, -0.1, y[-1]])
    duration = float(t0[-1]) or 1.0
    # the slow exponential stays slow: |rho| T <= 20 keeps exp() finite while the optimiser searches
    lower = [-np.inf, 0.0, -np.inf, -np.inf, -np.inf, -20.0 / duration, -np.inf]
    upper = [np.inf, np.inf, np.inf, np.inf, np.inf, 20.0 / duration, np.inf]
    p0[5] = min(max(p0[5], lower[5] * 0.5), upper[5] * 0.5)
    p0[1] = max(p0[1], 1e-9)
    result = least_squares(residual, p0, bounds=(lower, upper), x_scale="jac", xtol=1e-14, ftol=1e-14, gtol=1e-14,
                           max_nfev=20000)
    rms = float(np.sqrt(np.mean(result.fun ** 2)) * scale / (np.sqrt(np.mean(y ** 2)) or 1.0))
    return FittedMode(float(result.x[0]), abs(float(result.x[1])), rms)


__all__ = ["FittedMode", "fit_damped_sinusoid", "zero_crossing_estimate"]
