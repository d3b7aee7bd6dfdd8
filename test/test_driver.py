"""The driver: manoeuvre shapes, units, speed profiles, ISO 3888-1 geometry, path following.

Expected values are computed here independently of eps_sim.driver (closed forms of the
standards' shapes, hand-worked geometry, vehicle models written in this file), so a wrong
shape, timing, sign or gain makes a test fail.
"""
from __future__ import annotations

import math
import random
import re

import numpy as np
import pytest

from eps_sim.driver import (Driver, DriverCommand, DriverObservation, make_driver_config, make_manoeuvre,
                            make_speed_profile)
from eps_sim.driver.lane_change import DoubleLaneChangeCourse
from eps_sim.params.errors import ParameterError

FILE = "scenario.yaml"
KMH_80 = 80.0 / 3.6


def angle(mapping: dict):
    return make_manoeuvre(mapping, FILE, "angle")


def sample(shape, t0: float, t1: float, dt: float = 1e-4) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(t0, t1, dt)
    return t, np.array([shape.value(ti) for ti in t])


def zero_crossings(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Interpolated times where y changes sign (exact zeros of the sampled data excluded)."""
    idx = np.nonzero(np.sign(y[:-1]) * np.sign(y[1:]) < 0)[0]
    return t[idx] - y[idx] * (t[idx + 1] - t[idx]) / (y[idx + 1] - y[idx])


# --------------------------------------------------------------------------- step (ISO 7401)
@pytest.mark.parametrize("profile", ["cosine", "linear"])
def test_step_is_zero_before_start_and_reaches_amplitude_after_rise_time(profile):
    step = angle({"type": "step", "amplitude": 0.5, "start_time": 1.0, "rise_time": 0.2, "profile": profile})
    assert step.value(0.0) == 0.0
    assert step.value(0.999) == 0.0
    assert step.value(1.2) == 0.5
    assert step.value(5.0) == 0.5
    assert step.value(1.1) == pytest.approx(0.25, abs=1e-12)  # both profiles are half-way at mid-rise
    assert step.completion_time == pytest.approx(1.2)
    assert step.rate(0.5) == 0.0 and step.rate(1.3) == 0.0


def test_step_cosine_rise_shape_and_10_90_time():
    step = angle({"type": "step", "amplitude": -1.0, "start_time": 0.0, "rise_time": 0.15})
    tau = 0.03
    assert step.value(tau) == pytest.approx(-0.5 * (1 - math.cos(math.pi * tau / 0.15)), abs=1e-12)
    assert step.rate(0.075) == pytest.approx(-math.pi / (2 * 0.15), rel=1e-12)  # peak rate A*pi/(2T)
    t, y = sample(step, 0.0, 0.2, 1e-6)
    t10 = t[np.argmax(y <= -0.1)]
    t90 = t[np.argmax(y <= -0.9)]
    # (acos(-0.8) - acos(0.8)) / pi of the rise time; within ISO 7401's 0.15 s
    assert t90 - t10 == pytest.approx(0.15 * (math.acos(-0.8) - math.acos(0.8)) / math.pi, abs=2e-6)
    assert t90 - t10 <= 0.15


# --------------------------------------------------------------------------- ramps
def test_ramp_rises_holds_and_returns():
    ramp = angle({"type": "ramp", "rate": -0.2, "max_amplitude": 0.5, "start_time": 1.0, "hold_time": 2.0})
    assert ramp.value(1.0) == 0.0
    assert ramp.value(2.0) == pytest.approx(-0.2)
    assert ramp.completion_time == pytest.approx(3.5)
    assert ramp.value(4.0) == -0.5 and ramp.rate(4.0) == 0.0
    assert ramp.value(6.0) == pytest.approx(-0.5 + 0.2 * 0.5)  # 0.5 s into the return
    assert ramp.rate(6.0) == pytest.approx(0.2)
    assert ramp.value(8.1) == 0.0


def test_slowly_increasing_steer_defaults_to_13_5_deg_per_s_in_angle_mode():
    sis = angle({"type": "slowly_increasing", "max_amplitude": 4.71, "start_time": 0.5})
    assert sis.rate(1.0) == pytest.approx(13.5 * math.pi / 180)
    assert sis.value(2.5) == pytest.approx(2.0 * 13.5 * math.pi / 180)
    assert sis.completion_time == pytest.approx(0.5 + 4.71 / (13.5 * math.pi / 180))
    assert sis.value(100.0) == pytest.approx(4.71)  # holds
    right = angle({"type": "slowly_increasing", "max_amplitude": 1.0, "direction": "right"})
    assert right.value(1.0) == pytest.approx(-13.5 * math.pi / 180)


def test_slowly_increasing_steer_needs_a_rate_in_torque_mode():
    with pytest.raises(ParameterError, match=re.escape(": rate: missing")) as err:
        make_manoeuvre({"type": "slowly_increasing", "max_amplitude": 3.0}, FILE, "torque")
    assert err.value.key == "rate" and "missing" in err.value.reason
    sis = make_manoeuvre({"type": "slowly_increasing", "max_amplitude": {"value": 3.0, "unit": "N*m"},
                          "rate": {"value": 1.5, "unit": "N*m/s"}}, FILE, "torque")
    assert sis.value(1.0) == pytest.approx(1.5)


# --------------------------------------------------------------------------- sine, weave
def test_sine_value_and_rate_at_known_phase_and_finite_cycles():
    sine = angle({"type": "sine", "amplitude": 0.3, "frequency": 0.5, "start_time": 2.0, "cycles": 2})
    assert sine.value(2.5) == pytest.approx(0.3)                   # quarter period: peak
    assert sine.value(2.0 + 1.0 / 6.0) == pytest.approx(0.3 * math.sin(math.pi / 6))
    assert sine.rate(2.0) == pytest.approx(2 * math.pi * 0.5 * 0.3)  # zero phase: peak rate
    assert sine.rate(3.0) == pytest.approx(-2 * math.pi * 0.5 * 0.3)
    assert sine.value(1.9) == 0.0 and sine.value(6.01) == 0.0
    assert sine.completion_time == pytest.approx(6.0)
    continuous = angle({"type": "sine", "amplitude": 0.3, "frequency": 0.5})
    assert continuous.completion_time is None
    assert continuous.value(1000.5) == pytest.approx(0.3, abs=1e-9)


def test_weave_defaults_to_0_2_hz():
    weave = angle({"type": "weave", "amplitude": 0.05})
    t, y = sample(weave, 0.0, 30.0, 1e-3)
    crossings = zero_crossings(t, y)
    assert np.diff(crossings) == pytest.approx(np.full(len(crossings) - 1, 2.5), abs=1e-6)  # half period of 0.2 Hz
    assert weave.value(1.25) == pytest.approx(0.05)


# --------------------------------------------------------------------------- chirp
@pytest.mark.parametrize("sweep", ["linear", "logarithmic"])
def test_chirp_instantaneous_frequency_at_start_and_end_from_zero_crossings(sweep):
    f0, f1, duration = 0.5, 4.0, 20.0
    chirp = angle({"type": "chirp", "amplitude": 0.1, "start_frequency": f0, "end_frequency": f1,
                   "sweep_duration": duration, "start_time": 1.0, "sweep": sweep})
    t, y = sample(chirp, 0.5, 1.0 + duration + 1.0, 2e-5)
    crossings = zero_crossings(t, y)
    # frequency from successive zero crossings (half periods), at the middle of each pair
    f_est = 0.5 / np.diff(crossings)
    t_mid = 0.5 * (crossings[1:] + crossings[:-1]) - 1.0
    if sweep == "linear":
        law = f0 + (f1 - f0) * t_mid / duration
    else:
        law = f0 * (f1 / f0) ** (t_mid / duration)
    assert np.max(np.abs(f_est / law - 1.0)[t_mid < duration]) < 0.01
    # fit the sweep law to the crossings and read it at the sweep's start and end
    in_sweep = (t_mid > 0.0) & (t_mid < duration)
    if sweep == "linear":
        slope, intercept = np.polyfit(t_mid[in_sweep], f_est[in_sweep], 1)
        f_start, f_end = intercept, intercept + slope * duration
    else:
        slope, intercept = np.polyfit(t_mid[in_sweep], np.log(f_est[in_sweep]), 1)
        f_start, f_end = math.exp(intercept), math.exp(intercept + slope * duration)
    assert f_start == pytest.approx(f0, rel=0.01)
    assert f_end == pytest.approx(f1, rel=0.01)
    # after the sweep: constant f1 until the command is back at zero
    after = t_mid > duration
    assert f_est[after] == pytest.approx(np.full(after.sum(), f1), rel=1e-3)
    # ends at a zero of the command, at f1, within half a period after the sweep
    end = chirp.completion_time
    assert 1.0 + duration <= end <= 1.0 + duration + 0.5 / f1 + 1e-9
    assert abs(chirp.value(end - 1e-9)) < 1e-6
    assert chirp.value(end + 1e-3) == 0.0
    assert chirp.instantaneous_frequency(1.0) == pytest.approx(f0)
    assert chirp.instantaneous_frequency(1.0 + duration) == pytest.approx(f1)


# --------------------------------------------------------------------------- FMVSS 126 sine with dwell
def test_sine_with_dwell_timing_follows_fmvss_126():
    a = 1.5
    swd = angle({"type": "sine_with_dwell", "amplitude": a, "start_time": 1.0})
    f = 0.7
    # first peak at a quarter period, second (negative) peak at three quarters: 1.0714 s
    assert swd.value(1.0 + 0.25 / f) == pytest.approx(a)
    assert swd.second_peak_time == pytest.approx(1.0 + 0.75 / f)
    assert 0.75 / f == pytest.approx(1.0714, abs=1e-4)
    # dwell of 0.5 s at -amplitude
    t, y = sample(swd, 0.0, 4.0, 1e-4)
    at_minus_peak = t[np.isclose(y, -a, rtol=0, atol=1e-12)]
    assert at_minus_peak[-1] - at_minus_peak[0] == pytest.approx(0.5, abs=2e-4)
    assert at_minus_peak[0] == pytest.approx(1.0 + 0.75 / f, abs=2e-4)
    # completion of steer: 1/f + 0.5 = 1.9286 s after the start, then zero
    assert swd.completion_time == pytest.approx(1.0 + 1.0 / f + 0.5)
    assert swd.completion_time - 1.0 == pytest.approx(1.9286, abs=1e-4)
    assert abs(swd.value(swd.completion_time - 1e-6)) < 1e-4
    assert np.all(y[t > swd.completion_time] == 0.0)
    assert np.all(y[t < 1.0] == 0.0)
    # last quarter-cycle returns from -A at 0.7 Hz
    tau = swd.completion_time - 0.1
    assert swd.value(tau) == pytest.approx(-a * math.sin(2 * math.pi * f * 0.1))
    right = angle({"type": "sine_with_dwell", "amplitude": a, "direction": "right"})
    assert right.value(0.25 / f) == pytest.approx(-a)
    assert right.value(0.75 / f + 0.25) == pytest.approx(a)


def test_sine_with_dwell_yaw_rate_evaluation_times():
    swd = angle({"type": "sine_with_dwell", "amplitude": 1.0, "start_time": 2.0})
    # FMVSS 126 S5.2.1/S5.2.2: yaw-rate ratios at COS + 1.000 s and COS + 1.750 s
    assert swd.completion_time + 1.0 == pytest.approx(2.0 + 2.9286, abs=1e-4)
    assert swd.completion_time + 1.75 == pytest.approx(2.0 + 3.6786, abs=1e-4)


def test_constant_and_none():
    const = angle({"type": "constant", "value": -0.2})
    assert const.value(0.0) == -0.2 and const.value(50.0) == -0.2 and const.rate(3.0) == 0.0
    assert const.completion_time is None
    none = angle({"type": "none"})
    assert none.value(1.0) == 0.0 and none.rate(1.0) == 0.0


# --------------------------------------------------------------------------- rate == d value / dt
RATE_CASES = [
    ({"type": "step", "amplitude": 0.4, "start_time": 0.5, "rise_time": 0.2}, (0.5, 0.7), (0.0, 2.0)),
    ({"type": "step", "amplitude": 0.4, "start_time": 0.5, "rise_time": 0.2, "profile": "linear"},
     (0.5, 0.7), (0.0, 2.0)),
    ({"type": "ramp", "rate": 0.3, "max_amplitude": 0.6, "start_time": 1.0, "hold_time": 1.0},
     (1.0, 3.0, 4.0, 6.0), (0.0, 7.0)),
    ({"type": "slowly_increasing", "max_amplitude": 1.0, "direction": "right"},
     (0.0, 1.0 / math.radians(13.5)), (0.0, 6.0)),
    ({"type": "sine", "amplitude": 0.2, "frequency": 1.3, "start_time": 0.2, "cycles": 3},
     (0.2, 0.2 + 3 / 1.3), (0.0, 3.0)),
    ({"type": "weave", "amplitude": 0.05}, (0.0,), (0.0, 10.0)),
    ({"type": "chirp", "amplitude": 0.1, "start_frequency": 0.2, "end_frequency": 3.0, "sweep_duration": 8.0},
     (0.0,), (0.0, 8.0)),
    ({"type": "chirp", "amplitude": 0.1, "start_frequency": 3.0, "end_frequency": 0.2, "sweep_duration": 8.0,
      "sweep": "logarithmic"}, (0.0,), (0.0, 8.0)),
    ({"type": "sine_with_dwell", "amplitude": 2.0, "start_time": 0.5},
     (0.5, 0.5 + 0.75 / 0.7, 0.5 + 0.75 / 0.7 + 0.5, 0.5 + 1 / 0.7 + 0.5), (0.0, 3.0)),
    ({"type": "constant", "value": 0.1}, (), (0.0, 5.0)),
]


@pytest.mark.parametrize("mapping, kinks, window", RATE_CASES, ids=[c[0]["type"] for c in RATE_CASES])
def test_rate_is_the_derivative_of_value(mapping, kinks, window):
    shape = angle(mapping)
    rng = random.Random(7)
    h = 1e-6
    checked = 0
    while checked < 200:
        t = rng.uniform(*window)
        if any(abs(t - kink) < 1e-4 for kink in kinks):
            continue
        numeric = (shape.value(t + h) - shape.value(t - h)) / (2 * h)
        assert shape.rate(t) == pytest.approx(numeric, rel=1e-5, abs=1e-6), t
        checked += 1


# --------------------------------------------------------------------------- units and errors
def test_amplitude_unit_must_match_the_mode():
    step_nm = {"type": "step", "amplitude": {"value": 2.0, "unit": "N*m"}}
    with pytest.raises(ParameterError,
                       match=re.escape("driver.manoeuvre.amplitude: unit is 'N*m', expected 'rad'")) as err:
        make_manoeuvre(step_nm, FILE, "angle", prefix="driver.manoeuvre.")
    assert err.value.key == "driver.manoeuvre.amplitude"
    assert "'N*m'" in err.value.reason and "'rad'" in err.value.reason and "angle mode" in err.value.reason
    assert make_manoeuvre(step_nm, FILE, "torque").value(10.0) == 2.0
    with pytest.raises(ParameterError, match=re.escape(": amplitude: unit is 'rad', expected 'N*m'")) as err:
        make_manoeuvre({"type": "sine", "amplitude": {"value": 0.1, "unit": "rad"}, "frequency": 1.0}, FILE,
                       "torque")
    assert err.value.key == "amplitude"
    with pytest.raises(ParameterError, match=re.escape(": rate: unit is 'rad', expected 'rad/s'")) as err:
        make_manoeuvre({"type": "ramp", "rate": {"value": 0.1, "unit": "rad"}, "max_amplitude": 1.0}, FILE, "angle")
    assert err.value.key == "rate" and "'rad/s'" in err.value.reason
    with pytest.raises(ParameterError, match=re.escape(": frequency: unit is 'rad/s', expected 'Hz'")) as err:
        angle({"type": "sine", "amplitude": 0.1, "frequency": {"value": 1.0, "unit": "rad/s"}})
    assert err.value.key == "frequency"


def test_unknown_type_lists_the_known_ones():
    with pytest.raises(ParameterError,
                       match=re.escape("driver.manoeuvre.type: unknown manoeuvre type 'fishhook'")) as err:
        make_manoeuvre({"type": "fishhook"}, FILE, "angle", prefix="driver.manoeuvre.")
    assert err.value.key == "driver.manoeuvre.type"
    for known in ("step", "ramp", "sine", "chirp", "sine_with_dwell", "slowly_increasing", "weave", "constant",
                  "none"):
        assert known in err.value.reason
    with pytest.raises(ParameterError, match=re.escape(": type: missing; known manoeuvre types")) as err:
        angle({"amplitude": 1.0})
    assert err.value.key == "type" and "missing" in err.value.reason


def test_missing_unknown_and_out_of_range_keys_are_named():
    with pytest.raises(ParameterError, match=re.escape("driver.manoeuvre.amplitude: missing")) as err:
        make_manoeuvre({"type": "sine_with_dwell", "direction": "left"}, FILE, "angle", prefix="driver.manoeuvre.")
    assert err.value.key == "driver.manoeuvre.amplitude" and "missing" in err.value.reason
    with pytest.raises(ParameterError, match=re.escape(": rise: unknown key")) as err:
        angle({"type": "step", "amplitude": 0.1, "rise": 0.1})
    assert err.value.key == "rise" and "unknown" in err.value.reason
    with pytest.raises(ParameterError, match=re.escape(": rise_time: must be > 0 s (got 0)")) as err:
        angle({"type": "step", "amplitude": 0.1, "rise_time": 0.0})
    assert err.value.key == "rise_time"
    with pytest.raises(ParameterError, match=re.escape(": amplitude: must be > 0 rad (got -1)")) as err:
        angle({"type": "sine_with_dwell", "amplitude": -1.0})
    assert err.value.key == "amplitude"
    with pytest.raises(ParameterError, match=re.escape("rate must be non-zero")):
        angle({"type": "ramp", "rate": 0.0, "max_amplitude": 1.0})
    with pytest.raises(ParameterError, match=re.escape(": amplitude: not a number: 'big'")) as err:
        angle({"type": "step", "amplitude": "big"})
    assert err.value.key == "amplitude"


# --------------------------------------------------------------------------- speed profiles
def test_speed_table_interpolates_and_holds():
    profile = make_speed_profile({"type": "table", "time": {"value": [1.0, 3.0, 7.0], "unit": "s"},
                                  "speed": [10.0, 20.0, 12.0]}, FILE)
    assert profile.speed(0.0) == 10.0 and profile.acceleration(0.0) == 0.0
    assert profile.speed(2.0) == pytest.approx(15.0)
    assert profile.acceleration(2.0) == pytest.approx(5.0)
    assert profile.speed(5.0) == pytest.approx(16.0)
    assert profile.acceleration(5.0) == pytest.approx(-2.0)
    assert profile.speed(3.0) == pytest.approx(20.0)
    assert profile.speed(7.0) == 12.0 and profile.speed(100.0) == 12.0 and profile.acceleration(8.0) == 0.0
    constant = make_speed_profile({"type": "constant", "value": {"value": 22.0, "unit": "m/s"}}, FILE)
    assert constant.speed(3.0) == 22.0 and constant.acceleration(3.0) == 0.0


def test_speed_must_be_positive_and_times_increasing():
    with pytest.raises(ParameterError, match=re.escape("driver.speed.value: must be >= 0.1 m/s (got 0)")) as err:
        make_speed_profile({"type": "constant", "value": 0.0}, FILE, prefix="driver.speed.")
    assert err.value.key == "driver.speed.value"
    with pytest.raises(ParameterError, match=re.escape("driver.speed.speed[1]: must be >= 0.1 m/s (got -1)")) as err:
        make_speed_profile({"type": "table", "time": [0, 1, 2], "speed": [10, -1, 5]}, FILE, prefix="driver.speed.")
    assert err.value.key == "driver.speed.speed[1]"
    with pytest.raises(ParameterError, match=re.escape(": time[2]: must be > the previous breakpoint")) as err:
        make_speed_profile({"type": "table", "time": [0, 2, 2], "speed": [10, 11, 12]}, FILE)
    assert err.value.key == "time[2]"
    with pytest.raises(ParameterError, match=re.escape(": speed: has 3 entries, time has 2")) as err:
        make_speed_profile({"type": "table", "time": [0, 1], "speed": [10, 11, 12]}, FILE)
    assert err.value.key == "speed"
    with pytest.raises(ParameterError, match=re.escape(": time: unit is 'ms', expected 's'")) as err:
        make_speed_profile({"type": "table", "time": {"value": [0, 1], "unit": "ms"}, "speed": [10, 11]}, FILE)
    assert err.value.key == "time" and "'ms'" in err.value.reason
    with pytest.raises(ParameterError, match=re.escape(": type: unknown speed profile type 'cruise'")) as err:
        make_speed_profile({"type": "cruise", "value": 10.0}, FILE)
    assert err.value.key == "type" and "constant" in err.value.reason and "table" in err.value.reason


@pytest.mark.parametrize("bad, reason", [
    (True, "not a finite number: True"), ("7", "not a finite number: '7'"), (math.nan, "not a finite number: nan"),
    (math.inf, "not a finite number: inf"), (0.05, "must be >= 0.1 m/s (got 0.05)")],
    ids=["bool", "string", "nan", "inf", "below-bound"])
def test_a_bad_entry_of_a_long_table_is_named_by_its_index(bad, reason):
    """A recorded table (one breakpoint a step) is checked as an array; a bad entry still gets its index."""
    speeds = [20.0] * 5000
    speeds[3217] = bad
    with pytest.raises(ParameterError, match=re.escape(f"driver.speed.speed[3217]: {reason}")):
        make_speed_profile({"type": "table", "time": [0.001 * k for k in range(5000)], "speed": speeds}, FILE,
                           prefix="driver.speed.")
    times = [0.001 * k for k in range(5000)]
    times[4000] = times[3999]
    with pytest.raises(ParameterError, match=re.escape("driver.speed.time[4000]: must be > the previous breakpoint")):
        make_speed_profile({"type": "table", "time": times, "speed": [20.0] * 5000}, FILE, prefix="driver.speed.")


def test_a_long_table_interpolates_as_its_breakpoints_say():
    times = [0.001 * k for k in range(3001)]
    profile = make_speed_profile({"type": "table", "time": times, "speed": [10.0 + 0.5 * t for t in times]}, FILE)
    assert profile.speed(times[1234]) == 10.0 + 0.5 * times[1234]      # at a breakpoint: its value exactly
    assert profile.acceleration(1.2345) == pytest.approx(0.5, rel=1e-9)
    assert profile.speed(10.0) == 10.0 + 0.5 * times[-1] and profile.acceleration(10.0) == 0.0


# --------------------------------------------------------------------------- ISO 3888-1 geometry
def test_iso_3888_1_gate_geometry_for_a_1_8_m_wide_car():
    course = DoubleLaneChangeCourse(vehicle_width=1.8, start_x=30.0)
    # Table 1 by hand for b = 1.8 m: 1.1 b + 0.25 = 2.23, 1.2 b + 0.25 = 2.41, 1.3 b + 0.25 = 2.59
    expected = [(1, 30.0, 45.0, 2.23), (2, 45.0, 75.0, None), (3, 75.0, 100.0, 2.41), (4, 100.0, 125.0, None),
                (5, 125.0, 140.0, 2.59), (6, 140.0, 155.0, 2.59)]
    for section, (number, x0, x1, width) in zip(course.sections, expected):
        assert section.number == number
        assert section.x_start == pytest.approx(x0) and section.x_end == pytest.approx(x1)
        if width is None:
            assert not section.gated
        else:
            assert section.width == pytest.approx(width)
    assert course.length == pytest.approx(125.0)
    entry, side, exit_, _ = course.gates
    # entry lane centred on y = 0; right rows of sections 1 and 3 are 3.5 m apart; exit shares the entry's right row
    assert entry.right_y == pytest.approx(-1.115) and entry.left_y == pytest.approx(1.115)
    assert side.right_y == pytest.approx(-1.115 + 3.5)
    assert side.centre_y == pytest.approx(-1.115 + 3.5 + 1.205)
    assert exit_.right_y == pytest.approx(-1.115) and exit_.left_y == pytest.approx(-1.115 + 2.59)
    assert len(course.cone_positions()) == 4 * 3 * 2 - 2  # start/middle/end, both rows; 5 and 6 share 2 cones


def test_reference_path_follows_the_gate_centres_smoothly():
    course = DoubleLaneChangeCourse(vehicle_width=1.8, start_x=30.0)
    centres = [g.centre_y for g in course.gates]
    for x in np.linspace(0.0, 45.0, 50):
        assert course.y_ref(x) == centres[0]
    for x in np.linspace(75.0, 100.0, 50):
        assert course.y_ref(x) == pytest.approx(centres[1])
    for x in np.linspace(125.0, 200.0, 50):
        assert course.y_ref(x) == pytest.approx(centres[2])
    assert course.y_ref(60.0) == pytest.approx(0.5 * (centres[0] + centres[1]))  # quintic: half-way mid-section
    x = np.linspace(30.0, 160.0, 130001)
    y = np.array([course.y_ref(xi) for xi in x])
    slope = np.gradient(y, x)
    curvature = np.gradient(slope, x)
    assert np.max(np.abs(np.diff(y))) < 1e-3  # continuous
    assert np.max(np.abs(np.diff(curvature))) < 1e-3  # curvature continuous: no jump at a gate
    assert np.max(np.abs(slope - [course.y_ref_slope(xi) for xi in x])) < 1e-4
    # the peak slope of a quintic of height h over L is 15 h / (8 L)
    h = centres[1] - centres[0]
    assert np.max(slope) == pytest.approx(15 * h / (8 * 30.0), rel=1e-4)
    mirrored = DoubleLaneChangeCourse(vehicle_width=1.8, start_x=30.0, direction="right")
    for xi in (50.0, 80.0, 110.0, 150.0):
        assert mirrored.y_ref(xi) == pytest.approx(-course.y_ref(xi))


# --------------------------------------------------------------------------- path driver
def dlc_config(mode: str = "angle", **path) -> dict:
    return {"mode": mode, "speed": {"type": "constant", "value": KMH_80},
            "path": {"type": "double_lane_change", "vehicle_width": 1.8, "wheelbase": 2.6, "start_x": 30.0,
                     **path}}


def lane_margins(course: DoubleLaneChangeCourse, xs, ys, vehicle_width: float) -> tuple[float, float]:
    """Worst |y - gate centre| relative to the lane half-width, and to the half-width less half the car."""
    worst_cg = worst_body = 0.0
    gates = [(1.1 * vehicle_width + 0.25, 30.0, 45.0), (1.2 * vehicle_width + 0.25, 75.0, 100.0),
             (1.3 * vehicle_width + 0.25, 125.0, 155.0)]
    checked = 0
    for x, y in zip(xs, ys):
        for width, x0, x1 in gates:
            if x0 <= x <= x1:
                centre = course.y_ref(0.5 * (x0 + x1))
                worst_cg = max(worst_cg, abs(y - centre) / (0.5 * width))
                worst_body = max(worst_body, abs(y - centre) / (0.5 * (width - vehicle_width)))
                checked += 1
    assert checked > 1000
    return worst_cg, worst_body


def run_kinematic_bicycle(driver: Driver, wheelbase: float, steering_ratio: float, speed: float, dt: float,
                          distance: float = 200.0):
    """x' = u cos psi, y' = u sin psi, psi' = u tan(delta) / l, delta = handwheel / G_b (RK4, delta held)."""
    def f(state, delta):
        _, _, psi = state
        return np.array([speed * math.cos(psi), speed * math.sin(psi), speed * math.tan(delta) / wheelbase])

    state = np.zeros(3)
    obs = DriverObservation(speed=speed)
    xs, ys, rates = [], [], []
    for k in range(int(distance / speed / dt)):
        obs.x, obs.y, obs.psi = state
        command = driver.step(k, obs)
        obs.handwheel_angle, obs.handwheel_rate = command.handwheel_angle, command.handwheel_rate
        delta = command.handwheel_angle / steering_ratio
        k1 = f(state, delta)
        k2 = f(state + 0.5 * dt * k1, delta)
        k3 = f(state + 0.5 * dt * k2, delta)
        k4 = f(state + dt * k3, delta)
        state = state + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        xs.append(state[0])
        ys.append(state[1])
        rates.append(command.handwheel_rate)
    return np.array(xs), np.array(ys), np.array(rates)


@pytest.mark.parametrize("direction", ["left", "right"])
def test_path_driver_keeps_a_kinematic_car_inside_the_lanes_at_80_kmh(direction):
    config = make_driver_config(dlc_config(direction=direction))  # default gains
    driver = Driver(config, steering_ratio=15.0, dt=1e-3)
    xs, ys, rates = run_kinematic_bicycle(driver, wheelbase=2.6, steering_ratio=15.0, speed=KMH_80, dt=1e-3)
    assert xs[-1] > 190.0
    worst_cg, _ = lane_margins(driver.course, xs, ys, 1.8)
    assert worst_cg < 0.6  # CG inside every lane, with margin
    assert np.max(np.abs(rates)) <= math.radians(1000.0) + 1e-9
    assert abs(ys[-1] - driver.course.gates[-1].centre_y) < 0.05  # settled in the exit lane


def test_path_driver_tuned_for_a_kinematic_car_keeps_the_whole_car_between_the_cones():
    config = make_driver_config(dlc_config(preview_time=0.5, response_lag=0.0))
    driver = Driver(config, steering_ratio=15.0, dt=1e-3)
    xs, ys, _ = run_kinematic_bicycle(driver, wheelbase=2.6, steering_ratio=15.0, speed=KMH_80, dt=1e-3)
    _, worst_body = lane_margins(driver.course, xs, ys, 1.8)
    assert worst_body < 1.0  # |y - centre| < (lane width - car width) / 2 all through the gates


def run_linear_single_track(driver: Driver, steering_ratio: float, speed: float, dt: float):
    """Linear bicycle (lateral velocity v, yaw rate r) with understeer; CG pose in earth axes."""
    m, iz, a, b, cf, cr = 1500.0, 2500.0, 1.1, 1.5, 1.0e5, 1.0e5
    obs = DriverObservation(speed=speed)
    x = y = psi = v = r = 0.0
    xs, ys = [], []
    for k in range(int(200.0 / speed / dt)):
        obs.x, obs.y, obs.psi, obs.v, obs.r = x, y, psi, v, r
        command = driver.step(k, obs)
        obs.handwheel_angle, obs.handwheel_rate = command.handwheel_angle, command.handwheel_rate
        delta = command.handwheel_angle / steering_ratio
        fy_front = cf * (delta - (v + a * r) / speed)
        fy_rear = cr * (-(v - b * r) / speed)
        v_dot = (fy_front + fy_rear) / m - speed * r
        r_dot = (a * fy_front - b * fy_rear) / iz
        x += dt * (speed * math.cos(psi) - v * math.sin(psi))
        y += dt * (speed * math.sin(psi) + v * math.cos(psi))
        psi += dt * r
        v += dt * v_dot
        r += dt * r_dot
        xs.append(x)
        ys.append(y)
    understeer_gradient = m / (a + b) * (b / cf - a / cr)
    return np.array(xs), np.array(ys), understeer_gradient


def test_path_driver_keeps_a_dynamic_understeering_car_in_the_lanes():
    config = make_driver_config(dlc_config(wheelbase=2.6))
    driver = Driver(config, steering_ratio=15.0, dt=1e-3)
    xs, ys, gradient = run_linear_single_track(driver, 15.0, KMH_80, 1e-3)
    worst_cg, _ = lane_margins(driver.course, xs, ys, 1.8)
    assert worst_cg < 0.6  # CG inside the lanes, with margin, without an understeer model
    tuned = Driver(make_driver_config(dlc_config(understeer_gradient=gradient)), 15.0, 1e-3)
    xs, ys, _ = run_linear_single_track(tuned, 15.0, KMH_80, 1e-3)
    worst_cg_tuned, _ = lane_margins(tuned.course, xs, ys, 1.8)
    assert worst_cg_tuned < worst_cg  # the car's understeer gradient removes part of the running wide


def test_path_driver_in_torque_mode_steers_a_handwheel_through_the_course():
    """Torque mode on a handwheel J theta'' = T_h - B theta' - K_c theta driving a kinematic car."""
    dt, ratio, wheelbase, speed = 1e-3, 15.0, 2.6, KMH_80
    j, damping, centring = 0.05, 0.3, 3.0
    driver = Driver(make_driver_config(dlc_config("torque")), ratio, dt)
    obs = DriverObservation(speed=speed)
    x = y = psi = theta = omega = 0.0
    xs, ys, torques = [], [], []
    for k in range(int(200.0 / speed / dt)):
        obs.x, obs.y, obs.psi, obs.handwheel_angle, obs.handwheel_rate = x, y, psi, theta, omega
        command = driver.step(k, obs)
        assert math.isfinite(command.handwheel_torque)
        omega += dt * (command.handwheel_torque - damping * omega - centring * theta) / j
        theta += dt * omega
        delta = theta / ratio
        x += dt * speed * math.cos(psi)
        y += dt * speed * math.sin(psi)
        psi += dt * speed * math.tan(delta) / wheelbase
        xs.append(x)
        ys.append(y)
        torques.append(command.handwheel_torque)
    worst_cg, _ = lane_margins(driver.course, xs, ys, 1.8)
    assert worst_cg < 1.0
    assert max(abs(t) for t in torques) <= 20.0


def test_pure_pursuit_angle_and_torque_law_by_hand():
    config = make_driver_config(dlc_config(preview_time=0.5, min_preview_distance=1.0, response_lag=0.0))
    driver = Driver(config, steering_ratio=15.0, dt=1e-3)
    side = driver.course.gates[1]
    # 0.1 m right of the side-lane centre, heading along x, 10 m/s: target 5 m ahead, 0.1 m left
    obs = DriverObservation(x=side.x_start + 5.0, y=side.centre_y - 0.1, psi=0.0, speed=10.0)
    expected_delta = math.atan(2.6 * 2 * 0.1 / (5.0 ** 2 + 0.1 ** 2))
    theta = driver.path_driver.desired_handwheel_angle(obs.x, obs.y, obs.psi, obs.speed)
    assert theta == pytest.approx(15.0 * expected_delta, rel=1e-12)
    # torque mode: T_h = K_p (theta_des - theta_h) - K_d omega_h, theta_des rate-limited from theta_h
    torque_driver = Driver(make_driver_config(dlc_config(
        "torque", preview_time=0.5, min_preview_distance=1.0, response_lag=0.0, max_handwheel_rate=1e6,
        handwheel_angle_gain=40.0, handwheel_rate_gain=2.0)), 15.0, 1e-3)
    obs.handwheel_angle, obs.handwheel_rate = 0.2, -0.5
    command = torque_driver.step(0, obs)
    assert command.handwheel_angle == pytest.approx(15.0 * expected_delta, rel=1e-12)
    assert command.handwheel_torque == pytest.approx(40.0 * (15.0 * expected_delta - 0.2) - 2.0 * (-0.5))
    obs.handwheel_angle = -3.0
    assert torque_driver.step(1, obs).handwheel_torque == 20.0  # saturated at the driver's strength


def test_response_lag_extrapolates_the_pose_along_the_velocity():
    lag, u, v, psi = 0.2, 10.0, 0.5, 0.1
    driver = Driver(make_driver_config(dlc_config(preview_time=0.5, min_preview_distance=1.0, response_lag=lag,
                                                  understeer_gradient=0.001)), 15.0, 1e-3)
    course = driver.course
    x0, y0 = 50.0, 0.7  # in section 2, where y_ref changes with x (y_ref itself is tested above)
    # pose after 0.2 s along the CG velocity (u, v) rotated by psi; target 5 m ahead along psi
    xp = x0 + lag * (u * math.cos(psi) - v * math.sin(psi))
    yp = y0 + lag * (u * math.sin(psi) + v * math.cos(psi))
    target_x = xp + 5.0 * math.cos(psi)
    to_target = np.array([target_x - xp, course.y_ref(target_x) - yp])
    e_x = to_target @ [math.cos(psi), math.sin(psi)]
    e_y = to_target @ [-math.sin(psi), math.cos(psi)]
    expected = math.atan((2.6 + 0.001 * u ** 2) * 2 * e_y / (e_x ** 2 + e_y ** 2))
    got = driver.path_driver.controller.road_wheel_angle(x0, y0, psi, u, v)
    assert got == pytest.approx(expected, rel=1e-12)


def test_path_driver_rate_limit_and_saturation():
    config = make_driver_config(dlc_config(max_handwheel_rate=1.0, max_handwheel_angle=0.5))
    driver = Driver(config, 15.0, 0.01)
    side = driver.course.gates[1]
    obs = DriverObservation(x=side.x_start + 5.0, y=side.centre_y - 3.0, speed=10.0)  # far right: big demand
    angles = [driver.step(k, obs).handwheel_angle for k in range(100)]
    assert angles[0] == pytest.approx(0.01) and angles[9] == pytest.approx(0.10)  # 1 rad/s * 0.01 s per step
    assert angles[-1] == 0.5  # saturated
    assert driver.step(100, obs).handwheel_rate == 0.0


# --------------------------------------------------------------------------- the Driver object
def swd_config(mode: str = "angle") -> dict:
    unit = "rad" if mode == "angle" else "N*m"
    return {"mode": mode, "speed": {"type": "table", "time": [0.0, 10.0], "speed": [20.0, 25.0]},
            "manoeuvre": {"type": "sine_with_dwell", "amplitude": {"value": 1.2, "unit": unit}, "start_time": 1.0}}


def test_open_loop_driver_uses_t_equal_k_dt_and_ignores_obs():
    config = make_driver_config(swd_config())
    dt = 1e-3
    driver = Driver(config, 15.0, dt)
    swd = config.manoeuvre
    for k in (0, 1000, 1357, 2500, 1_000_003):
        a = driver.step(k, DriverObservation())
        b = driver.step(k, DriverObservation(x=5.0, y=-2.0, psi=1.0, speed=30.0, handwheel_angle=0.3))
        assert a.as_tuple()[:2] == b.as_tuple()[:2]
        assert a.handwheel_angle == swd.value(k * dt) and a.handwheel_rate == swd.rate(k * dt)
        assert math.isnan(a.handwheel_torque)
        assert a.speed == config.speed.speed(k * dt) and a.speed_rate == config.speed.acceleration(k * dt)
    assert driver.step(5000, DriverObservation()).speed == pytest.approx(22.5)
    assert driver.completion_time == pytest.approx(1.0 + 1 / 0.7 + 0.5)


def test_open_loop_torque_mode_commands_only_the_torque():
    driver = Driver(make_driver_config(swd_config("torque")), 15.0, 1e-3)
    command = driver.step(1357, DriverObservation())
    assert command.handwheel_torque == pytest.approx(1.2 * math.sin(2 * math.pi * 0.7 * 0.357))
    assert math.isnan(command.handwheel_angle) and math.isnan(command.handwheel_rate)
    assert isinstance(command, DriverCommand)


def test_closed_loop_driver_is_reproducible_bit_for_bit_and_idempotent_per_step():
    runs = []
    for _ in range(2):
        driver = Driver(make_driver_config(dlc_config()), 15.0, 1e-3)
        xs, ys, _ = run_kinematic_bicycle(driver, 2.6, 15.0, KMH_80, 1e-3, distance=120.0)
        runs.append(np.concatenate([xs, ys]))
    assert np.array_equal(runs[0], runs[1])
    driver = Driver(make_driver_config(dlc_config()), 15.0, 1e-3)
    obs = DriverObservation(x=40.0, y=-0.5, speed=KMH_80)
    first = driver.step(0, obs).as_tuple()
    again = driver.step(0, obs).as_tuple()  # the same step twice: same command
    assert first[:2] == again[:2]
    driver.step(1, obs)
    with pytest.raises(ValueError, match=re.escape("step 0 after step 1: steps must not go back")):
        driver.step(0, obs)
    driver.reset()
    assert driver.step(0, obs).as_tuple()[:2] == first[:2]


def _with_path_type(config: dict, path_type: str) -> dict:
    config["path"] = {**config["path"], "type": path_type}
    return config


def _without_vehicle_width(config: dict) -> dict:
    del config["path"]["vehicle_width"]
    return config


@pytest.mark.parametrize("config, message, key", [
    pytest.param(lambda: {**swd_config(), "path": dlc_config()["path"]},
                 ": driver: give exactly one of 'manoeuvre' (open loop) and 'path'", "driver", id="manoeuvre-and-path"),
    pytest.param(lambda: {k: v for k, v in swd_config().items() if k != "mode"},
                 "driver.mode: missing", "driver.mode", id="no-mode"),
    pytest.param(lambda: {**swd_config(), "mode": "throttle"},
                 "driver.mode: must be one of ['angle', 'torque'] (got 'throttle')", "driver.mode", id="unknown-mode"),
    pytest.param(lambda: {**swd_config(), "brake": 1.0}, "driver.brake: unknown key", "driver.brake", id="unknown-key"),
    pytest.param(lambda: {**swd_config(), "manoeuvre": {"type": "step", "amplitude": {"value": 1, "unit": "N*m"}}},
                 "driver.manoeuvre.amplitude: unit is 'N*m', expected 'rad'", "driver.manoeuvre.amplitude",
                 id="amplitude-unit"),
    pytest.param(lambda: _with_path_type(dlc_config(), "moose_test"),
                 "driver.path.type: unknown path type 'moose_test'", "driver.path.type", id="unknown-path-type"),
    pytest.param(lambda: _without_vehicle_width(dlc_config()),
                 "driver.path.vehicle_width: missing", "driver.path.vehicle_width", id="no-vehicle-width"),
    pytest.param(lambda: {**swd_config(), "speed": {"type": "constant", "value": -3.0}},
                 "driver.speed.value: must be >= 0.1 m/s (got -3)", "driver.speed.value", id="negative-speed"),
])
def test_driver_config_errors_name_the_key(config, message: str, key: str):
    with pytest.raises(ParameterError, match=re.escape(message)) as err:
        make_driver_config(config(), FILE)
    assert err.value.key == key


def test_an_unknown_path_type_error_lists_the_known_ones():
    with pytest.raises(ParameterError, match=re.escape("driver.path.type: unknown path type 'moose_test'")) as err:
        make_driver_config(_with_path_type(dlc_config(), "moose_test"), FILE)
    assert "double_lane_change" in err.value.reason
