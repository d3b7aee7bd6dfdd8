"""Assertions on signals for node tests, with the same metric code as `eps-sim analyze`.

Each helper takes time ``t`` [s] and values ``y`` (sequences or arrays) and fails with a message
that states the measured value next to the requirement.
"""
from __future__ import annotations

from typing import Optional, Sequence

import numpy as np

from ..analysis._numeric import crossing_time, tail_mean
from ..analysis.errors import AnalysisError
from ..analysis.step import StepInput, StepResponse, step_response


def _arrays(t: Sequence[float], y: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    if t.shape != y.shape or t.size < 2:
        raise ValueError(f"t and y must be equal-length sequences of >= 2 samples (got {t.shape}, {y.shape})")
    return t, y


def settle_value(t: Sequence[float], y: Sequence[float], window_s: float = 0.5) -> float:
    """Mean over the last ``window_s`` seconds (the steady state of ``eps-sim analyze``)."""
    t, y = _arrays(t, y)
    return tail_mean(t, y, window_s)


def step_metrics(t: Sequence[float], y: Sequence[float], step_time: float, window_s: float = 0.5):
    """ISO 7401 response of ``y`` to a step at ``step_time`` (analysis.step.step_response)."""
    t, y = _arrays(t, y)
    i = int(np.searchsorted(t, step_time))
    return step_response(t, y, StepInput(initial=0.0, final=1.0, t0=step_time, start_index=max(i - 1, 0)),
                         window_s)


def rise_time(t: Sequence[float], y: Sequence[float], step_time: float = 0.0, window_s: float = 0.5) -> Optional[float]:
    """Time from ``step_time`` to 90 % of the steady-state change (ISO 7401 response time)."""
    return step_metrics(t, y, step_time, window_s).response_time_s


def overshoot(t: Sequence[float], y: Sequence[float], step_time: float = 0.0, window_s: float = 0.5) -> float:
    """(peak − steady) / (steady − initial), 0 without a peak."""
    return step_metrics(t, y, step_time, window_s).overshoot


def assert_settles(t, y, value: float, *, tol: float, window_s: float = 0.5) -> None:
    got = settle_value(t, y, window_s)
    end = float(np.asarray(t, dtype=float)[-1])
    assert abs(got - value) <= tol, (f"settles at {got:.6g} (mean of t = {end - window_s:.4g} to {end:.4g} s), "
                                     f"expected {value:.6g} ± {tol:g}")


def _response(t, y, step_time: float, window_s: float) -> StepResponse:
    """step_metrics, with a response that does not move failing the test (not an AnalysisError)."""
    try:
        return step_metrics(t, y, step_time, window_s)
    except AnalysisError:
        raise AssertionError(f"no response to the step at t = {step_time:g} s: stays at "
                             f"{settle_value(t, y, window_s):.6g}") from None


def assert_rise_time(t, y, *, below: float, step_time: float = 0.0, window_s: float = 0.5) -> None:
    m = _response(t, y, step_time, window_s)
    change = f"{m.initial:.6g} -> {m.steady_state:.6g}, from the step at t = {step_time:g} s"
    got = m.response_time_s
    assert got is not None, f"never reaches 90 % of its steady-state change ({change})"
    assert got <= below, f"rise time {got:.4g} s (to 90 % of {change}), required <= {below:g} s"


def assert_overshoot(t, y, *, below: float, step_time: float = 0.0, window_s: float = 0.5) -> None:
    m = _response(t, y, step_time, window_s)
    peak = "" if m.peak_value is None else (f" (peak {m.peak_value:.6g} at t = {step_time + m.peak_response_time_s:.4f}"
                                            f" s, steady {m.steady_state:.6g})")
    assert m.overshoot <= below, f"overshoot {100 * m.overshoot:.3g} %{peak}, required <= {100 * below:g} %"


def assert_within_band(t, y, low: float, high: float, *, after: float = -np.inf) -> None:
    """Every sample from ``after`` on lies in [low, high]; reports the first one outside."""
    t, y = _arrays(t, y)
    sel = t >= after
    bad = np.flatnonzero(sel & ((y < low) | (y > high)))
    assert bad.size == 0, (f"leaves [{low:g}, {high:g}] at t = {t[bad[0]]:.4f} s with {y[bad[0]]:.6g} "
                           f"({bad.size} samples outside)")


_ = crossing_time
