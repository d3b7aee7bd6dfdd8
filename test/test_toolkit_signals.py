"""Signal assertions (eps_sim.testing.signals) as a user calls them, on responses with a closed form.

Definitions (signals.py, analysis/step.py): ``rise_time`` is the time from the step to 90 % of the
steady-state change (the ISO 7401 response time), ``step_metrics(...).rise_time_s`` the 10 % -> 90 %
time; the steady state is the mean of the last ``window_s`` seconds. Expected values:

* first order, y = 1 - exp(-s/tau) (s: time since the step): 90 % at s = tau ln 10, 10 % -> 90 % in
  tau ln 9, no overshoot;
* second order, y = 1 - exp(-zeta wn s) (cos wd s + zeta / sqrt(1 - zeta^2) sin wd s),
  wd = wn sqrt(1 - zeta^2): first peak at s = pi / wd, overshoot exp(-zeta pi / sqrt(1 - zeta^2));
  the 90 % time has no closed form: a root of the formula (scipy brentq), not of the sampled record.

Each assertion passes on a good case and fails on a bad one with a message that states the measured
value, the time and the requirement (checked by reading the numbers back out of the message).
"""
from __future__ import annotations

import math
import re

import numpy as np
import pytest
from scipy.optimize import brentq

from eps_sim.testing.signals import (
    assert_overshoot, assert_rise_time, assert_settles, assert_within_band, overshoot, rise_time, settle_value,
    step_metrics,
)
from helpers import SIGNAL_DT as DT
from helpers import STEP_AT, TAU, WN, first_order, second_order_formula, time_axis


def second_order(t: np.ndarray, zeta: float, step_at: float = STEP_AT) -> np.ndarray:
    return second_order_formula(np.maximum(t - step_at, 0.0), zeta)


def peak_time(zeta: float) -> float:
    return math.pi / (WN * math.sqrt(1.0 - zeta * zeta))


def peak_overshoot(zeta: float) -> float:
    return math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta * zeta))


def ninety_percent_time(zeta: float) -> float:
    return brentq(lambda s: second_order_formula(s, zeta) - 0.9, 1e-9, peak_time(zeta))


def numbers(pattern: str, message: str) -> list[float]:
    """The groups of ``pattern`` in ``message`` as floats (the message must match)."""
    m = re.search(pattern, message)
    assert m is not None, f"{pattern!r} not in {message!r}"
    return [float(g) for g in m.groups()]


NUM = r"(-?[\d.]+(?:e[-+]?\d+)?)"
T1 = time_axis(STEP_AT + 30 * TAU)               # settled to exp(-30): the tail mean is 1 within 1e-12
T2 = time_axis(STEP_AT + 4.0)                    # zeta wn 4 s >= 16: settled within 1e-6 (zeta >= 0.2)

# (t, y, step time, tau, initial, final value) of first-order responses
SLOW = time_axis(STEP_AT + 30 * 0.2)
FIRST_ORDER = {
    "unit": (T1, first_order(T1), STEP_AT, TAU, 0.0, 1.0),
    "offset-and-gain": (T1, 2.0 + 3.0 * first_order(T1), STEP_AT, TAU, 2.0, 5.0),
    "falling": (T1, -0.5 * first_order(T1), STEP_AT, TAU, 0.0, -0.5),
    "at-t0": (T1, first_order(T1, step_at=0.0), 0.0, TAU, 0.0, 1.0),
    "slow": (SLOW, first_order(SLOW, tau=0.2), STEP_AT, 0.2, 0.0, 1.0),
}
ZETAS = [pytest.param(z, id=f"zeta={z}") for z in (0.2, 0.4, 0.7)]


# --------------------------------------------------------------------------------------------- values
@pytest.mark.parametrize("case", FIRST_ORDER)
def test_rise_time_of_a_first_order_step_is_tau_ln_10(case):
    t, y, step_at, tau, _, _ = FIRST_ORDER[case]
    assert rise_time(t, y, step_time=step_at) == pytest.approx(tau * math.log(10), abs=1e-5)


@pytest.mark.parametrize("case", FIRST_ORDER)
def test_step_metrics_of_a_first_order_step(case):
    t, y, step_at, tau, initial, final = FIRST_ORDER[case]
    m = step_metrics(t, y, step_at)
    assert (m.initial, m.steady_state) == pytest.approx((initial, final), abs=1e-9)
    assert m.gain == pytest.approx(final - initial, abs=1e-9)            # per unit of the (unit) input step
    assert m.rise_time_s == pytest.approx(tau * math.log(9), abs=1e-5)          # 10 % -> 90 %
    assert m.response_time_s == pytest.approx(tau * math.log(10), abs=1e-5)
    assert m.overshoot == 0.0 and m.peak_value is None and m.peak_response_time_s is None


@pytest.mark.parametrize("case", FIRST_ORDER)
def test_a_first_order_step_does_not_overshoot(case):
    t, y, step_at, *_ = FIRST_ORDER[case]
    assert overshoot(t, y, step_time=step_at) == 0.0


@pytest.mark.parametrize("zeta", ZETAS)
def test_overshoot_and_peak_of_a_second_order_step(zeta):
    y = second_order(T2, zeta)
    assert overshoot(T2, y, step_time=STEP_AT) == pytest.approx(peak_overshoot(zeta), abs=1e-5)
    m = step_metrics(T2, y, STEP_AT)
    assert m.peak_response_time_s == pytest.approx(peak_time(zeta), abs=1e-4)
    assert m.peak_value == pytest.approx(1.0 + peak_overshoot(zeta), abs=1e-5)
    assert rise_time(T2, y, step_time=STEP_AT) == pytest.approx(ninety_percent_time(zeta), abs=1e-5)


def test_settle_value_is_the_mean_of_the_last_window():
    t = time_axis(1.5)
    y = np.where(t > 1.0 + 1e-9, 2.0, 0.0)        # 0 up to 1.0 s, 2 from 1.001 s on
    assert settle_value(t, y, window_s=0.5) == pytest.approx(2.0)       # 1.001 .. 1.5: all 2
    assert settle_value(t, y, window_s=1.0) == pytest.approx(1.0)       # 0.501 .. 1.5: 500 x 0, 500 x 2
    assert settle_value(T2, 0.3 + 0.7 * second_order(T2, 0.4)) == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize("t, y", [
    pytest.param([0.0, 1.0], [1.0], id="lengths-differ"),
    pytest.param([0.0], [1.0], id="one-sample"),
])
def test_signals_need_equal_lengths(t, y):
    with pytest.raises(ValueError, match="equal-length"):
        settle_value(t, y)


# --------------------------------------------------------------------------------------------- assertions
def test_assert_settles_passes_within_tol():
    assert_settles(T1, first_order(T1), 1.0, tol=1e-6)
    assert_settles(T1, first_order(T1), 0.95, tol=0.06)
    assert_settles(T1.tolist(), first_order(T1).tolist(), 1.0, tol=1e-6)        # plain lists too


@pytest.mark.parametrize("expected, tol, window_s", [
    pytest.param(0.5, 0.1, 0.5, id="far"),
    pytest.param(1.001, 1e-4, 0.5, id="just-outside"),
    pytest.param(0.0, 0.2, 0.25, id="window"),
])
def test_assert_settles_fails_naming_value_window_and_requirement(expected, tol, window_s):
    end = T1[-1]
    with pytest.raises(AssertionError, match=r"settles at .* expected ") as excinfo:
        assert_settles(T1, first_order(T1), expected, tol=tol, window_s=window_s)
    got, start, stop, want, limit = numbers(rf"settles at {NUM} \(mean of t = {NUM} to {NUM} s\), "
                                            rf"expected {NUM} ± {NUM}", str(excinfo.value))
    assert (got, start, stop, want, limit) == pytest.approx((1.0, end - window_s, end, expected, tol), rel=1e-3)


@pytest.mark.parametrize("case", FIRST_ORDER)
def test_assert_rise_time_passes_above_the_rise_time(case):
    t, y, step_at, tau, _, _ = FIRST_ORDER[case]
    assert_rise_time(t, y, below=tau * math.log(10) + 1e-3, step_time=step_at)


@pytest.mark.parametrize("case", FIRST_ORDER)
def test_assert_rise_time_fails_below_it_naming_time_step_and_requirement(case):
    t, y, step_at, tau, initial, final = FIRST_ORDER[case]
    expected = tau * math.log(10)
    with pytest.raises(AssertionError, match=r"rise time .* required <= ") as excinfo:
        assert_rise_time(t, y, below=expected - 1e-3, step_time=step_at)
    got, start, steady, at, limit = numbers(rf"rise time {NUM} s \(to 90 % of {NUM} -> {NUM}, from the step "
                                              rf"at t = {NUM} s\), required <= {NUM} s", str(excinfo.value))
    assert got == pytest.approx(expected, rel=1e-3)
    assert (start, steady, at, limit) == pytest.approx((initial, final, step_at, expected - 1e-3), abs=1e-4)


def test_the_rise_time_is_measured_from_step_time():
    t, y, *_ = FIRST_ORDER["unit"]
    expected = TAU * math.log(10)
    assert rise_time(t, y, step_time=0.1) == pytest.approx(expected + 0.1, abs=1e-5)
    with pytest.raises(AssertionError, match=r"rise time 0\.2151 s"):
        assert_rise_time(t, y, below=expected + 1e-3, step_time=0.1)


@pytest.mark.parametrize("zeta", ZETAS)
def test_assert_overshoot_passes_above_the_overshoot(zeta):
    assert_overshoot(T2, second_order(T2, zeta), below=peak_overshoot(zeta) + 1e-3, step_time=STEP_AT)


@pytest.mark.parametrize("zeta", ZETAS)
def test_assert_overshoot_fails_naming_peak_time_and_requirement(zeta):
    limit = peak_overshoot(zeta) - 0.01
    with pytest.raises(AssertionError, match=r"overshoot .* required <= ") as excinfo:
        assert_overshoot(T2, second_order(T2, zeta), below=limit, step_time=STEP_AT)
    got, peak, when, steady, required = numbers(rf"overshoot {NUM} % \(peak {NUM} at t = {NUM} s, steady {NUM}\), "
                                                rf"required <= {NUM} %", str(excinfo.value))
    assert got == pytest.approx(100 * peak_overshoot(zeta), rel=2e-3)           # printed with 3 digits
    assert peak == pytest.approx(1.0 + peak_overshoot(zeta), abs=1e-5)
    assert when == pytest.approx(STEP_AT + peak_time(zeta), abs=1e-4)
    assert steady == pytest.approx(1.0, abs=1e-5)
    assert required == pytest.approx(100 * limit, rel=1e-5)


def test_assert_overshoot_of_a_first_order_step_passes_at_zero():
    t, y, step_at, *_ = FIRST_ORDER["unit"]
    assert_overshoot(t, y, below=0.0, step_time=step_at)


@pytest.mark.parametrize("check", [
    pytest.param(lambda t, y: assert_rise_time(t, y, below=1.0, step_time=STEP_AT), id="rise_time"),
    pytest.param(lambda t, y: assert_overshoot(t, y, below=1.0, step_time=STEP_AT), id="overshoot"),
])
def test_a_response_that_never_moves_fails_the_assertion(check):
    """A node whose output never answers the step: a failed assertion naming the step, not an analysis error."""
    with pytest.raises(AssertionError, match=r"no response to the step at t = 0\.2 s: stays at 0\.25"):
        check(T1, np.full_like(T1, 0.25))


def test_assert_within_band_passes_inside():
    assert_within_band(T1, first_order(T1), 0.0, 1.0)
    assert_within_band(T2, second_order(T2, 0.7), 0.0, 1.0 + peak_overshoot(0.7) + 1e-4)


@pytest.mark.parametrize("y, low, high, after, at, value, outside", [
    pytest.param(np.where(np.isclose(T1, 0.9), 5.0, first_order(T1)), 0.0, 1.0, -np.inf, 0.9, 5.0, 1, id="spike-above"),
    pytest.param(np.where((T1 > 1.0) & (T1 < 1.0105), -2.0, first_order(T1)), 0.0, 1.0, 0.5, 1.001, -2.0, 10,
                 id="dip-below-after"),
    pytest.param(first_order(T1), 0.5, 1.0, STEP_AT, STEP_AT, 0.0, math.floor(TAU * math.log(2) / DT) + 1,
                 id="not-yet-risen"),
])
def test_assert_within_band_fails_at_the_first_sample_outside(y, low, high, after, at, value, outside):
    with pytest.raises(AssertionError, match=r"leaves \[") as excinfo:
        assert_within_band(T1, y, low, high, after=after)
    lo, hi, when, got, n = numbers(rf"leaves \[{NUM}, {NUM}\] at t = {NUM} s with {NUM} \({NUM} samples outside\)",
                                   str(excinfo.value))
    assert (lo, hi, when, got, n) == pytest.approx((low, high, at, value, outside), abs=1e-9)


def test_assert_within_band_ignores_samples_before_after():
    y = np.where(np.isclose(T1, 0.1), 5.0, first_order(T1))
    assert_within_band(T1, y, 0.0, 1.0, after=0.15)
    with pytest.raises(AssertionError, match=r"at t = 0\.1000 s with 5"):
        assert_within_band(T1, y, 0.0, 1.0, after=0.05)


@pytest.mark.parametrize("zeta", ZETAS)
def test_an_overshooting_response_leaves_its_band_when_the_formula_crosses(zeta):
    """First sample above 1 + overshoot / 2: within one step after the formula's crossing of that level."""
    level = 1.0 + peak_overshoot(zeta) / 2
    crossing = STEP_AT + brentq(lambda s: second_order_formula(s, zeta) - level, 1e-9, peak_time(zeta))
    with pytest.raises(AssertionError) as excinfo:
        assert_within_band(T2, second_order(T2, zeta), 0.0, level)
    (when,) = numbers(rf"at t = {NUM} s", str(excinfo.value))
    assert crossing - 1e-4 <= when <= crossing + DT + 1e-4
