"""ISO 7401:2011 frequency response: gain and phase of yaw rate and lateral acceleration to the
steering-wheel angle from a swept-sine (chirp) run, or at one frequency from a continuous sine.

Estimator (H1 = S_xy / S_xx, cross- over auto-spectral density, scipy.signal.csd / welch):

* ``segment_s=None`` (default, for a deterministic sweep that starts and ends at rest): one
  rectangular segment over the whole sweep record, zero-padded to >= 2x its length. For an
  input and response that start and end at rest this is the ratio of their Fourier transforms,
  exact for a linear system (no leakage or windowing bias).
* ``segment_s=T``: Welch averaging over Hann segments of T seconds, 50 % overlap (random or
  noisy input).

The coherence (always Welch, Hann segments of a quarter of the record) shows where the estimate
is trustworthy; results are reported only inside the swept band. ISO 7401 characteristic values:
gain at the lowest frequency (≈ steady state), resonance frequency and peak gain of the yaw-rate
gain, their ratio, and phase (lag) at 1 Hz. Phase in degrees, negative = the response lags.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

from ._numeric import window
from .errors import AnalysisError
from .manoeuvre import ManoeuvreInfo
from .signals import RunSignals


GAIN_UNITS = {"1_s": "1/s per rad of steering-wheel angle", "mps2_per_rad": "(m/s^2) per rad of steering-wheel angle"}


@dataclass(frozen=True)
class FrequencyResponse:
    """H(f) = Y/X on ``frequency_hz``: ``gain`` (|H|), ``phase_deg`` (unwrapped), ``coherence``."""

    frequency_hz: np.ndarray
    gain: np.ndarray
    phase_deg: np.ndarray
    coherence: np.ndarray

    def at(self, f: float) -> tuple[Optional[float], Optional[float]]:
        """(gain, phase_deg) at ``f`` by linear interpolation; (None, None) outside the band."""
        fr = self.frequency_hz
        if fr.size == 0 or not fr[0] <= f <= fr[-1]:
            return None, None
        return float(np.interp(f, fr, self.gain)), float(np.interp(f, fr, self.phase_deg))


def frequency_response(t: np.ndarray, x: np.ndarray, y: np.ndarray, *, band: tuple[float, float],
                       segment_s: Optional[float] = None) -> FrequencyResponse:
    """H1 estimate of y/x over ``band`` (Hz); see the module docstring for the estimator."""
    from scipy import signal    # here: scipy.signal costs ~1 s to import (the CLI imports this module)
    dt = float(t[1] - t[0])
    fs = 1.0 / dt
    n = len(x)
    if n < 16:
        raise AnalysisError("frequency response: the record is too short")
    if segment_s is None:
        nfft = 1 << int(math.ceil(math.log2(2 * n)))
        kw: dict[str, Any] = dict(fs=fs, window="boxcar", nperseg=n, noverlap=0, nfft=nfft, detrend=False)
    else:
        nper = min(n, max(16, int(round(segment_s * fs))))
        kw = dict(fs=fs, window="hann", nperseg=nper, noverlap=nper // 2, detrend="constant")
    f, pxx = signal.welch(x, **kw)
    _, pxy = signal.csd(x, y, **kw)
    nc = min(n, max(16, n // 4))
    fc, coh = signal.coherence(x, y, fs=fs, window="hann", nperseg=nc, noverlap=nc // 2)
    lo, hi = band
    keep = (f >= lo) & (f <= hi) & (pxx > 0)
    if np.count_nonzero(keep) < 3:
        raise AnalysisError(f"frequency response: fewer than 3 frequency lines in {lo:g}-{hi:g} Hz "
                            f"(record {n * dt:.1f} s)")
    h = pxy[keep] / pxx[keep]
    fk = f[keep]
    phase = np.degrees(np.unwrap(np.angle(h)))
    if phase[0] > 180.0:                                   # start the unwrapped phase in (-180, 180]
        phase -= 360.0 * math.ceil((phase[0] - 180.0) / 360.0)
    elif phase[0] <= -180.0:
        phase += 360.0 * math.ceil((-180.0 - phase[0]) / 360.0)
    return FrequencyResponse(fk, np.abs(h), phase, np.interp(fk, fc, coh))


def sine_response(t: np.ndarray, x: np.ndarray, y: np.ndarray, frequency: float, start: float,
                  end: float) -> tuple[float, float]:
    """(gain, phase_deg) of y to x at one ``frequency`` by least-squares sine/cosine fits over [start, end]."""
    m = window(t, start, end)
    if np.count_nonzero(m) < 8:
        raise AnalysisError("sine response: the analysis window holds too few samples")
    w = 2.0 * math.pi * frequency
    basis = np.column_stack([np.sin(w * t[m]), np.cos(w * t[m]), np.ones(np.count_nonzero(m))])
    cx, *_ = np.linalg.lstsq(basis, x[m], rcond=None)
    cy, *_ = np.linalg.lstsq(basis, y[m], rcond=None)
    zx, zy = complex(cx[0], cx[1]), complex(cy[0], cy[1])   # a sin + b cos  <->  (a + j b)
    if abs(zx) == 0.0:
        raise AnalysisError("sine response: the input has no component at the sine frequency")
    h = zy / zx
    return abs(h), math.degrees(math.atan2(h.imag, h.real))


def characteristic_values(fr: FrequencyResponse, *, phase_frequency: float = 1.0) -> dict[str, Any]:
    """ISO 7401 characteristic values of one channel (gains in the channel's unit per rad)."""
    g = fr.gain
    k = int(np.argmax(g))
    interior = 0 < k < len(g) - 1 and g[k] > g[0] * (1.0 + 1e-3)
    g1, p1 = fr.at(phase_frequency)
    return {
        "low_frequency_hz": float(fr.frequency_hz[0]),
        "gain_low_frequency": float(g[0]),
        "resonance_frequency_hz": float(fr.frequency_hz[k]) if interior else None,
        "peak_gain": float(g[k]),
        "peak_gain_frequency_hz": float(fr.frequency_hz[k]),
        "peak_to_low_frequency_gain_ratio": float(g[k] / g[0]) if g[0] > 0 else None,
        f"gain_at_{phase_frequency:g}hz": g1,
        f"phase_at_{phase_frequency:g}hz_deg": p1,
        f"time_lag_at_{phase_frequency:g}hz_s": None if p1 is None else -p1 / (360.0 * phase_frequency),
        "min_coherence_in_band": float(np.min(fr.coherence)),
    }


def _sweep_band(info: ManoeuvreInfo, fs: float) -> tuple[float, float]:
    f0, f1 = info.param("start_frequency"), info.param("end_frequency")
    if f0 is None or f1 is None:
        return 0.05, min(5.0, 0.25 * fs)
    return min(f0, f1), max(f0, f1)


def frequency_response_metrics(run: RunSignals, info: ManoeuvreInfo, *, segment_s: Optional[float] = None,
                               settle_s: float = 4.0) -> tuple[dict[str, Any], dict[str, FrequencyResponse]]:
    """Yaw-rate and lateral-acceleration response to steering-wheel angle (chirp or sine run).

    Returns (metrics, {channel: FrequencyResponse}); gains per rad of steering-wheel angle:
    yaw rate 1/s, lateral acceleration (m/s²)/rad. A sine run gives the gain and phase at its
    frequency from the cycles after the first (fit), and no spectrum.
    """
    t = run.time
    x, r, a_y = run.require("plant.theta_h", "vehicle.r", "vehicle.a_y", purpose="the ISO 7401 frequency response")
    channels = {"yaw_rate": (r, "1_s"), "lateral_acceleration": (a_y, "mps2_per_rad")}
    if info.type == "sine":
        f = info.param("frequency")
        if f is None:
            raise AnalysisError(f"{run.source}: a sine analysis needs the sine frequency (from the scenario)")
        start = (info.start_time or 0.0) + 1.0 / f
        end = min(t[-1], info.completion_time if info.completion_time is not None else t[-1])
        out: dict[str, Any] = {"frequency_hz": f, "window_s": [start, end], "method": "sine fit"}
        for name, (y, unit) in channels.items():
            gain, phase = sine_response(t, x, y, f, start, end)
            out[name] = {"gain_unit": GAIN_UNITS[unit], "gain": gain, "phase_deg": phase,
                         "time_lag_s": -phase / (360.0 * f)}
        return out, {}
    begin = info.start_time if info.start_time is not None else 0.0
    end = (info.completion_time + settle_s) if info.completion_time is not None else t[-1]
    m = window(t, max(0.0, begin - 0.5), min(t[-1], end))
    band = _sweep_band(info, 1.0 / run.dt)
    out = {"band_hz": list(band), "window_s": [float(t[m][0]), float(t[m][-1])],
           "method": "H1, one rectangular segment (transient)" if segment_s is None else
           f"H1, Welch Hann {segment_s:g} s segments"}
    responses = {}
    for name, (y, unit) in channels.items():
        fr = frequency_response(t[m], x[m], y[m], band=band, segment_s=segment_s)
        out[name] = {"gain_unit": GAIN_UNITS[unit], **characteristic_values(fr)}
        responses[name] = fr
    return out, responses
