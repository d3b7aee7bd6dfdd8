"""Assist law of the column EPS: boost-curve lookup, the assist terms, limits, outputs, file
validation, and closed-loop stability of the default gains with the seed-001 steering.

Hand-computed values use a small curve (torques 0, 1, 3 N*m; speeds 0, 20 m/s)::

    speed 0:  0, 4, 16 N*m        speed 20:  0, 1, 3 N*m
"""
from __future__ import annotations

import copy
import dataclasses
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from eps_sim.control import (AssistController, BoostCurve, SpeedSchedule, TableError, assist_params_from_mapping,
                             first_order_gain, load_assist_params)
from eps_sim.models.integrators import zoh_discretise
from eps_sim.params import ParameterError, SteeringParams

CONFIG = Path(__file__).resolve().parents[1] / "config"
DEFAULT_FILE = CONFIG / "controllers" / "column_eps_default.yaml"
MANUAL_FILE = CONFIG / "controllers" / "manual.yaml"
DT = 0.001


@pytest.fixture(scope="module")
def default_params():
    return load_assist_params(DEFAULT_FILE)


def small_curve(deadband: float = 0.0) -> BoostCurve:
    return BoostCurve((0.0, 1.0, 3.0), (0.0, 20.0), ((0.0, 4.0, 16.0), (0.0, 1.0, 3.0)), deadband)


def controller_mapping(**overrides: Any) -> dict[str, Any]:
    """A test controller: the small curve, fast filter, large limits, no optional terms."""
    data: dict[str, Any] = {
        "name": "test",
        "mode": "assist",
        "output": "current",
        "boost_curve": {"torque_breakpoints": [0.0, 1.0, 3.0], "speed_breakpoints": [0.0, 20.0],
                        "assist_torque": [[0.0, 4.0, 16.0], [0.0, 1.0, 3.0]]},
        "torque_sensor_cutoff_frequency": 1000.0,
        "assist_torque_limit": 100.0,
        "current_limit": 500.0,
    }
    data.update(overrides)
    return data


def settled(controller: AssistController, torque: float, speed: float, angle: float = 0.0,
            rate: float = 0.0, steps: int = 300) -> float:
    """Step with constant inputs until the filters have settled; the last command."""
    command = 0.0
    for _ in range(steps):
        command = controller.step(torque, speed, angle, rate, 0.0)
    return command


# --------------------------------------------------------------------------------------------
# Boost curve
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("torque, speed, expected", [
    (1.0, 0.0, 4.0), (3.0, 0.0, 16.0), (1.0, 20.0, 1.0), (3.0, 20.0, 3.0), (0.0, 0.0, 0.0),  # breakpoints
    (2.0, 0.0, 10.0), (0.5, 20.0, 0.5),                     # between torque breakpoints
    (1.0, 10.0, 2.5),                                        # between speeds: (4 + 1) / 2
    (2.0, 10.0, 6.0),                                        # bilinear: (10 + 2) / 2
    (0.5, 5.0, 1.625),                                       # 0.75 * 2 + 0.25 * 0.5
])
def test_boost_curve_bilinear_values(torque: float, speed: float, expected: float) -> None:
    assert small_curve().assist_torque(torque, speed) == pytest.approx(expected, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("torque", [0.3, 1.0, 2.2, 3.0, 7.0])
@pytest.mark.parametrize("speed", [0.0, 7.0, 20.0, 35.0])
def test_boost_curve_is_odd(torque: float, speed: float) -> None:
    curve = small_curve()
    assert curve.assist_torque(-torque, speed) == -curve.assist_torque(torque, speed)
    assert curve.assist_torque(torque, speed) > 0.0


def test_boost_curve_clamps_beyond_the_table() -> None:
    curve = small_curve()
    assert curve.assist_torque(10.0, 0.0) == 16.0           # torque beyond the last breakpoint
    assert curve.assist_torque(-10.0, 0.0) == -16.0
    assert curve.assist_torque(2.0, 50.0) == 2.0            # speed beyond the last breakpoint
    assert curve.assist_torque(2.0, -5.0) == 10.0           # speed below the first (clamped, not extrapolated)
    assert curve.assist_torque(10.0, 50.0) == 3.0


def test_boost_curve_deadband() -> None:
    """The deadband is an implicit breakpoint (deadband, 0): zero inside, then a ramp to the next point."""
    curve = small_curve(deadband=0.5)
    assert curve.assist_torque(0.49, 0.0) == 0.0
    assert curve.assist_torque(-0.5, 0.0) == 0.0
    assert curve.assist_torque(0.75, 0.0) == pytest.approx(2.0)          # half-way from (0.5, 0) to (1, 4)
    assert curve.assist_torque(-0.75, 10.0) == pytest.approx(-1.25)      # speeds: (2.0 + 0.5) / 2
    assert curve.assist_torque(0.5 + 1e-9, 0.0) == pytest.approx(8e-9, rel=1e-6)   # continuous at the edge
    assert curve.assist_torque(2.0, 0.0) == pytest.approx(10.0)          # beyond it: the table unchanged
    assert small_curve().assist_torque(0.75, 0.0) == pytest.approx(3.0)  # without a deadband
    with pytest.raises(TableError, match="deadband"):                    # table non-zero inside the deadband
        BoostCurve((0.0, 1.0, 2.0), (0.0,), ((0.0, 1.0, 2.0),), deadband=1.0)
    with pytest.raises(TableError, match="last torque breakpoint"):
        small_curve(deadband=3.0)


def test_boost_curve_without_zero_breakpoint_ramps_from_the_origin() -> None:
    curve = BoostCurve((0.5, 2.0), (0.0,), ((1.0, 4.0),))
    assert curve.assist_torque(0.25, 0.0) == pytest.approx(0.5)          # (0, 0) -> (0.5, 1): continuous at 0
    assert curve.assist_torque(-0.25, 0.0) == pytest.approx(-0.5)


def test_default_curve_is_speed_sensitive(default_params) -> None:
    curve = default_params.boost_curve
    speeds = curve.speed_breakpoints
    for torque in (1.0, 2.0, 3.0, 4.5, 6.0):
        assists = [curve.assist_torque(torque, v) for v in speeds]
        assert all(later < earlier for earlier, later in zip(assists, assists[1:])), (torque, assists)
    parking_gain = curve.assist_torque(6.0, 0.0) / 6.0
    highway_gain = curve.assist_torque(6.0, 30.0) / 6.0
    assert 6.0 <= parking_gain <= 10.0
    assert 1.0 <= highway_gain <= 2.0


def test_speed_schedule_interpolates_and_clamps() -> None:
    schedule = SpeedSchedule((0.0, 10.0, 30.0), (0.1, 0.3, 0.5))
    assert schedule.value(5.0) == pytest.approx(0.2)
    assert schedule.value(20.0) == pytest.approx(0.4)
    assert schedule.value(-1.0) == 0.1
    assert schedule.value(99.0) == 0.5


# --------------------------------------------------------------------------------------------
# Controller terms
# --------------------------------------------------------------------------------------------

def test_boost_through_the_controller_is_current_over_torque_per_amp(seed001_steering) -> None:
    controller = AssistController(assist_params_from_mapping(controller_mapping()), seed001_steering, DT)
    command = settled(controller, 2.0, 0.0)
    assert controller.boost_component == pytest.approx(10.0)
    assert command == pytest.approx(10.0 / (30.0 * 0.02))          # i = T / (G_a K_a)
    assert controller.current_command == command
    assert controller.assist_torque_column == pytest.approx(10.0)
    assert not controller.saturated
    # reversing (negative speed) schedules on |v|
    assert settled(controller, 2.0, -20.0) == pytest.approx(settled(controller, 2.0, 20.0))


def test_assist_torque_limit(seed001_steering) -> None:
    controller = AssistController(assist_params_from_mapping(controller_mapping(assist_torque_limit=9.0)),
                                  seed001_steering, DT)
    settled(controller, 2.0, 0.0)                                    # boost 10 N*m > 9
    assert controller.boost_component == pytest.approx(10.0)
    assert controller.assist_torque_column == pytest.approx(9.0)
    assert controller.current_command == pytest.approx(15.0)
    assert controller.saturated
    settled(controller, -2.0, 0.0)
    assert controller.assist_torque_column == pytest.approx(-9.0) and controller.saturated
    settled(controller, 1.0, 0.0)                                    # boost 4 N*m: inside the limit
    assert controller.assist_torque_column == pytest.approx(4.0) and not controller.saturated


def test_current_limit(seed001_steering) -> None:
    controller = AssistController(assist_params_from_mapping(controller_mapping(current_limit=5.0)),
                                  seed001_steering, DT)
    command = settled(controller, -2.0, 0.0)                         # wants -10 N*m = -16.7 A
    assert command == -5.0
    assert controller.assist_torque_column == pytest.approx(-3.0)    # 5 A x 0.6 N*m/A
    assert controller.saturated
    settled(controller, 0.5, 0.0)                                    # 2 N*m = 3.3 A
    assert not controller.saturated


def test_damping_opposes_column_rate(seed001_steering) -> None:
    mapping = controller_mapping(damping={"speed_breakpoints": [0.0, 20.0], "gain": [0.2, 0.6]})
    controller = AssistController(assist_params_from_mapping(mapping), seed001_steering, DT)
    settled(controller, 0.0, 10.0, rate=2.0)
    assert controller.damping_component == pytest.approx(-0.4 * 2.0)    # gain 0.4 at 10 m/s
    assert controller.assist_torque_column == pytest.approx(-0.8)
    settled(controller, 0.0, 30.0, rate=-1.5)
    assert controller.damping_component == pytest.approx(0.6 * 1.5)
    assert controller.damping_component * -1.5 < 0.0


def return_controller(steering) -> AssistController:
    mapping = controller_mapping(active_return={
        "gain": 2.0, "fade_in_start_speed": 1.0, "fade_in_full_speed": 5.0,
        "torque_threshold": 1.0, "torque_fade_width": 2.0, "torque_limit": 3.0})
    return AssistController(assist_params_from_mapping(mapping), steering, DT)


def test_return_pulls_toward_centre(seed001_steering) -> None:
    controller = return_controller(seed001_steering)
    settled(controller, 0.0, 10.0, angle=0.5)
    assert controller.return_component == pytest.approx(-1.0)             # -2 N*m/rad x 0.5 rad
    settled(controller, 0.0, 10.0, angle=-0.25)
    assert controller.return_component == pytest.approx(0.5)
    settled(controller, 0.0, 10.0, angle=4.0)
    assert controller.return_component == pytest.approx(-3.0)             # torque limit


def test_return_fades_in_with_speed(seed001_steering) -> None:
    controller = return_controller(seed001_steering)
    for speed, fade in ((0.0, 0.0), (1.0, 0.0), (2.0, 0.25), (3.0, 0.5), (5.0, 1.0), (30.0, 1.0)):
        settled(controller, 0.0, speed, angle=0.5)
        assert controller.return_component == pytest.approx(-1.0 * fade), speed


def test_return_fades_out_with_driver_torque(seed001_steering) -> None:
    controller = return_controller(seed001_steering)
    for torque, fade in ((0.5, 1.0), (1.0, 1.0), (2.0, 0.5), (-2.5, 0.25), (3.0, 0.0), (5.0, 0.0)):
        settled(controller, torque, 10.0, angle=0.5)
        assert controller.return_component == pytest.approx(-1.0 * fade, abs=1e-12), torque


def test_inertia_compensation_follows_column_acceleration(seed001_steering) -> None:
    mapping = controller_mapping(inertia_compensation={"gain": 0.01, "acceleration_filter_cutoff": 40.0})
    controller = AssistController(assist_params_from_mapping(mapping), seed001_steering, DT)
    acceleration = 20.0                                               # rad/s^2, constant
    controller.step(0.0, 0.0, 0.0, 0.0, 0.0)
    assert controller.inertia_component == 0.0                        # first step: no difference yet
    for k in range(1, 400):
        controller.step(0.0, 0.0, 0.0, acceleration * k * DT, 0.0)
    assert controller.column_acceleration == pytest.approx(acceleration, rel=1e-9)
    assert controller.inertia_component == pytest.approx(0.01 * acceleration, rel=1e-9)
    # n steps after the ramp starts the estimate is the exact first-order response
    controller.reset()
    controller.step(0.0, 0.0, 0.0, 0.0, 0.0)
    for k in range(1, 11):
        controller.step(0.0, 0.0, 0.0, acceleration * k * DT, 0.0)
    expected = acceleration * (1.0 - math.exp(-2.0 * math.pi * 40.0 * 10 * DT))
    assert controller.column_acceleration == pytest.approx(expected, rel=1e-12)


def test_inertia_gain_above_column_inertia_is_refused(seed001_steering) -> None:
    mapping = controller_mapping(inertia_compensation={"gain": 0.05, "acceleration_filter_cutoff": 40.0})
    with pytest.raises(ValueError, match="inertia"):                  # J_c + G_a^2 J_m = 0.0494
        AssistController(assist_params_from_mapping(mapping), seed001_steering, DT)


def test_torque_filter_step_response_is_exact(seed001_steering) -> None:
    cutoff = 50.0
    controller = AssistController(assist_params_from_mapping(controller_mapping(
        torque_sensor_cutoff_frequency=cutoff)), seed001_steering, DT)
    tau = 1.0 / (2.0 * math.pi * cutoff)
    for n in range(1, 61):
        controller.step(2.0, 0.0, 0.0, 0.0, 0.0)
        assert controller.filtered_torque == pytest.approx(2.0 * (1.0 - math.exp(-n * DT / tau)), rel=1e-12)
        assert controller.boost_component == small_curve().assist_torque(controller.filtered_torque, 0.0)
    assert first_order_gain(cutoff, DT) == pytest.approx(1.0 - math.exp(-DT / tau), rel=1e-15)


def test_reset_forgets_the_filter(seed001_steering) -> None:
    controller = AssistController(assist_params_from_mapping(controller_mapping(
        torque_sensor_cutoff_frequency=20.0)), seed001_steering, DT)
    settled(controller, 2.0, 0.0)
    controller.reset()
    assert controller.filtered_torque == 0.0 and controller.current_command == 0.0
    controller.step(2.0, 0.0, 0.0, 0.0, 0.0)
    assert controller.filtered_torque == pytest.approx(2.0 * first_order_gain(20.0, DT))


def test_manual_mode_gives_zero(seed001_steering) -> None:
    controller = AssistController(load_assist_params(MANUAL_FILE), seed001_steering, DT)
    for torque, speed, angle, rate in ((5.0, 0.0, 1.0, 3.0), (-3.0, 30.0, -0.2, -1.0)):
        assert controller.step(torque, speed, angle, rate, 0.0) == 0.0
        assert controller.current_command == 0.0 and controller.assist_torque_column == 0.0
        assert not controller.saturated


def test_manual_mode_with_voltage_output_keeps_the_current_zero(seed001_steering) -> None:
    params = dataclasses.replace(load_assist_params(MANUAL_FILE), output="voltage")
    controller = AssistController(params, seed001_steering, DT)
    voltage = controller.step(5.0, 0.0, 0.0, 2.0, 0.0)
    assert voltage == pytest.approx(0.02 * 30.0 * 2.0)               # U = K_e G_a w_c: back-EMF only
    assert controller.current_command == 0.0


def test_voltage_output_feed_forward(seed001_steering) -> None:
    controller = AssistController(assist_params_from_mapping(controller_mapping(output="voltage")), seed001_steering,
                                  DT)
    rate = 1.5
    voltage = settled(controller, 2.0, 0.0, rate=rate)
    current = 10.0 / 0.6
    assert controller.current_command == pytest.approx(current)
    assert voltage == pytest.approx(0.15 * current + 0.02 * 30.0 * rate)   # U = R i + K_e G_a w_c
    assert controller.voltage_command == voltage
    assert not controller.saturated


def test_voltage_limit(seed001_steering) -> None:
    controller = AssistController(assist_params_from_mapping(controller_mapping(
        output="voltage", voltage_limit=2.0)), seed001_steering, DT)
    assert settled(controller, -2.0, 0.0, rate=-1.0) == -2.0
    assert controller.saturated
    assert controller.current_command == pytest.approx(-10.0 / 0.6)   # the current request is unchanged


# --------------------------------------------------------------------------------------------
# Files
# --------------------------------------------------------------------------------------------

def test_shipped_files_load(default_params) -> None:
    assert default_params.mode == "assist" and default_params.output == "current"
    assert default_params.boost_curve.speed_breakpoints == (0.0, 5.0, 10.0, 20.0, 30.0, 40.0)
    assert default_params.current_limit == 80.0
    # the assist limit is reachable within the current limit with the seed-001 motor (0.6 N*m/A)
    assert default_params.assist_torque_limit <= default_params.current_limit * 0.6
    assert load_assist_params(MANUAL_FILE).mode == "none"


def default_data() -> dict[str, Any]:
    return yaml.safe_load(DEFAULT_FILE.read_text(encoding="utf-8"))


def _nonmonotonic_torques(d):
    d["boost_curve"]["torque_breakpoints"]["value"][3] = 0.9


def _nonmonotonic_speeds(d):
    d["boost_curve"]["speed_breakpoints"]["value"] = [0.0, 10.0, 5.0, 20.0, 30.0, 40.0]


def _missing_row(d):
    d["boost_curve"]["assist_torque"]["value"].pop()


def _short_row(d):
    d["boost_curve"]["assist_torque"]["value"][2].pop()


def _negative_assist(d):
    d["boost_curve"]["assist_torque"]["value"][1] = [-v for v in d["boost_curve"]["assist_torque"]["value"][1]]


def _falling_curve(d):
    d["boost_curve"]["assist_torque"]["value"][2][6] = 4.0


def _string_in_table(d):
    d["boost_curve"]["assist_torque"]["value"][0][4] = "ten"


def _string_scalar(d):
    d["current_limit"] = {"value": "eighty", "unit": "A"}


def _unknown_top_key(d):
    d["boost_gain"] = 3.0


def _unknown_table_key(d):
    d["boost_curve"]["interpolation"] = "cubic"


def _unknown_section_key(d):
    d["active_return"]["gian"] = 1.0


def _wrong_unit(d):
    d["boost_curve"]["speed_breakpoints"]["unit"] = "km/h"


def _assist_inside_deadband(d):
    d["boost_curve"]["deadband"]["value"] = 1.2


def _deadband_beyond_table(d):
    d["boost_curve"]["deadband"]["value"] = 6.0


def _missing_boost_curve(d):
    del d["boost_curve"]


def _negative_damping(d):
    d["damping"]["gain"]["value"][0] = -0.1


def _damping_shape(d):
    d["damping"]["gain"]["value"].append(1.0)


def _infinite_number(d):
    d["boost_curve"]["assist_torque"]["value"][3][8] = float("inf")


def _wrong_format(d):
    d["format"] = "eps_sim/vehicle/1"


@pytest.mark.parametrize("spoil, key", [
    (_nonmonotonic_torques, "boost_curve.torque_breakpoints"),
    (_nonmonotonic_speeds, "boost_curve.speed_breakpoints"),
    (_missing_row, "boost_curve.assist_torque"),
    (_short_row, "boost_curve.assist_torque"),
    (_negative_assist, "boost_curve.assist_torque"),
    (_falling_curve, "boost_curve.assist_torque"),
    (_string_in_table, "boost_curve.assist_torque"),
    (_infinite_number, "boost_curve.assist_torque"),
    (_string_scalar, "current_limit"),
    (_unknown_top_key, "boost_gain"),
    (_unknown_table_key, "boost_curve.interpolation"),
    (_unknown_section_key, "active_return.gian"),
    (_wrong_unit, "boost_curve.speed_breakpoints"),
    (_assist_inside_deadband, "boost_curve.assist_torque"),
    (_deadband_beyond_table, "boost_curve.deadband"),
    (_missing_boost_curve, "boost_curve"),
    (_negative_damping, "damping.gain"),
    (_damping_shape, "damping.gain"),
    (_wrong_format, "format"),
])
def test_bad_file_raises_parameter_error_naming_file_and_key(tmp_path: Path, spoil, key: str) -> None:
    data = copy.deepcopy(default_data())
    spoil(data)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    with pytest.raises(ParameterError, match=re.escape(f"{path}: {key}: ")) as info:
        load_assist_params(path)
    assert info.value.file == str(path)
    assert info.value.key == key, info.value
    assert str(path) in str(info.value) and key in str(info.value)


@pytest.mark.parametrize("spoil, reason", [
    pytest.param(_nonmonotonic_torques, "strictly increasing", id="nonmonotonic-torques"),
    pytest.param(_missing_row, "rows = speeds", id="missing-row"),
    pytest.param(_negative_assist, ">= 0", id="negative-assist"),
    pytest.param(_falling_curve, "decreases with torque", id="falling-curve"),
    pytest.param(_string_in_table, "not a number: 'ten'", id="string-in-table"),
    pytest.param(_wrong_unit, "expected 'm/s'", id="wrong-unit"),
])
def test_bad_file_reasons_are_specific(tmp_path: Path, spoil, reason: str) -> None:
    data = copy.deepcopy(default_data())
    spoil(data)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    with pytest.raises(ParameterError, match=reason):
        load_assist_params(path)


# --------------------------------------------------------------------------------------------
# Closed-loop stability with the seed-001 column and motor, 1 ms controller, one-step delay
# --------------------------------------------------------------------------------------------
#
# Plant (column frame; the motor is rigid with the column, theta_m = G_a theta_c):
#   (J_h + J_arm) th_h'' = -(B_h + B_arm) w_h - K_arm th_h - K_s (th_h - th_c) + T_driver
#   J_eq th_c''          = -B_eq w_c + K_s (th_h - th_c) - K_road th_c + T_assist
# with J_eq = J_c + G_a^2 J_m, B_eq = B_c + G_a^2 B_m; an ideal current loop (the assist torque
# is G_a K_a i_cmd), held over the step (ZOH) and one step late (computed from the samples of
# the previous step). The controller linearised at (torque T0, speed v, column angle 0):
#   T_f+ = (1 - a_T) T_f + a_T T_s          w_prev+ = w_c
#   a_f+ = (1 - a_a) a_f + a_a (w_c - w_prev) / dt
#   u    = k_boost(T0, v) T_f+ - B(v) w_c - K_ret(v, T0) th_c + J_comp a_f+
# Driver: hands off, or holding the wheel (arm inertia, damping and stiffness; chosen values).
# K_road stands for the tyres' aligning/scrub stiffness reflected to the column, 1-50 N*m/rad.

DRIVERS = {"hands_off": (0.0, 0.0, 0.0), "hands_on": (0.08, 1.0, 10.0)}   # J_arm, B_arm, K_arm
ROAD_STIFFNESSES = (1.0, 50.0)


def plant(steering: SteeringParams, road_stiffness: float, arm: tuple[float, float, float]):
    """Continuous 2-mass model: state (th_h, w_h, th_c, w_c), inputs (T_assist, T_driver)."""
    j_arm, b_arm, k_arm = arm
    j_h = steering.handwheel_inertia + j_arm
    b_h = steering.handwheel_damping + b_arm
    k_s = steering.torsion_bar_stiffness
    g_a = steering.motor_gear_ratio
    j_eq = steering.column_inertia + g_a ** 2 * steering.motor_inertia
    b_eq = steering.column_damping + g_a ** 2 * steering.motor_damping
    a = np.array([[0.0, 1.0, 0.0, 0.0],
                  [-(k_s + k_arm) / j_h, -b_h / j_h, k_s / j_h, 0.0],
                  [0.0, 0.0, 0.0, 1.0],
                  [k_s / j_eq, 0.0, -(k_s + road_stiffness) / j_eq, -b_eq / j_eq]])
    b = np.array([[0.0, 0.0], [0.0, 1.0 / j_h], [0.0, 0.0], [1.0 / j_eq, 0.0]])
    return a, b


def linearised_gains(params, torque: float, speed: float) -> dict[str, float]:
    """Small-signal gains of the assist law at filtered torque ``torque`` and column angle 0."""
    h = 1e-6
    curve = params.boost_curve
    boost_slope = (curve.assist_torque(torque + h, speed) - curve.assist_torque(torque - h, speed)) / (2 * h)
    ret = params.active_return
    speed_fade = min(max((speed - ret.fade_in_start_speed) / (ret.fade_in_full_speed - ret.fade_in_start_speed),
                         0.0), 1.0)
    torque_fade = min(max(1.0 - (abs(torque) - ret.torque_threshold) / ret.torque_fade_width, 0.0), 1.0)
    inertia = params.inertia_compensation
    return {"boost": boost_slope, "damping": params.damping.value(speed),
            "return": ret.gain * speed_fade * torque_fade,
            "inertia": inertia.gain, "accel_filter": first_order_gain(inertia.acceleration_filter_cutoff, DT),
            "torque_filter": first_order_gain(params.torque_sensor_cutoff_frequency, DT)}


def controller_matrices(gains: dict[str, float], torsion_bar_stiffness: float):
    """The linear controller z+ = Ac z + Bc y, u = Cc z + Dc y; z = (T_f, w_prev, a_f), y = (th_h, w_h, th_c, w_c)."""
    a_t, a_a = gains["torque_filter"], gains["accel_filter"]
    sensor = np.array([torsion_bar_stiffness, 0.0, -torsion_bar_stiffness, 0.0])   # T_s = K_s (th_h - th_c)
    rate = np.array([0.0, 0.0, 0.0, 1.0])
    angle = np.array([0.0, 0.0, 1.0, 0.0])
    ac = np.array([[1 - a_t, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, -a_a / DT, 1 - a_a]])
    bc = np.vstack([a_t * sensor, rate, a_a * rate / DT])
    # u uses the updated states: u = c+ . (Ac z + Bc y) + direct terms
    c_plus = np.array([gains["boost"], 0.0, gains["inertia"]])
    cc = c_plus @ ac
    dc = c_plus @ bc - gains["damping"] * rate - gains["return"] * angle
    return ac, bc, cc, dc


def closed_loop(steering: SteeringParams, gains: dict[str, float], road_stiffness: float,
                arm: tuple[float, float, float]) -> np.ndarray:
    """Discrete closed loop on (x, z, u_applied): u computed at step k is applied over step k+1."""
    a, b = plant(steering, road_stiffness, arm)
    ad, bd = zoh_discretise(a, b[:, :1], DT)
    ac, bc, cc, dc = controller_matrices(gains, steering.torsion_bar_stiffness)
    m = np.zeros((8, 8))
    m[:4, :4] = ad
    m[:4, 7] = bd[:, 0]
    m[4:7, :4] = bc
    m[4:7, 4:7] = ac
    m[7, :4] = dc
    m[7, 4:7] = cc
    return m


def operating_torques(params, speed: float) -> list[float]:
    """Filtered torques covering every segment of the boost curve (mid-points), zero and beyond the end."""
    torques = params.boost_curve.torque_breakpoints
    return [0.0] + [0.5 * (lo + hi) for lo, hi in zip(torques, torques[1:])] + [torques[-1] + 1.0]


def spectral_radius(matrix: np.ndarray) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(matrix))))


def worst_spectral_radius(params, steering: SteeringParams, speed: float, boost_scale: float = 1.0) -> float:
    worst = 0.0
    for torque in operating_torques(params, speed):
        gains = linearised_gains(params, torque, speed)
        gains["boost"] *= boost_scale
        for arm in DRIVERS.values():
            for road in ROAD_STIFFNESSES:
                worst = max(worst, spectral_radius(closed_loop(steering, gains, road, arm)))
    return worst


@pytest.mark.parametrize("speed", [0.0, 10.0, 30.0])
def test_default_file_closed_loop_is_stable(default_params, seed001_steering, speed: float) -> None:
    assert worst_spectral_radius(default_params, seed001_steering, speed) < 1.0
    # and keeps a gain margin of at least 6 dB on the boost slope
    assert worst_spectral_radius(default_params, seed001_steering, speed, boost_scale=2.0) < 1.0


def test_stability_check_detects_an_unstable_loop(default_params, seed001_steering) -> None:
    """The check can fail: too steep a boost curve, or the same curve on a motor with little
    friction (B_m = 0.0005 N*m*s/rad instead of 0.02) close an unstable loop round the torsion bar."""
    assert worst_spectral_radius(default_params, seed001_steering, 0.0, boost_scale=20.0) > 1.0
    light_motor = dataclasses.replace(seed001_steering, motor_damping=0.0005)
    assert worst_spectral_radius(default_params, light_motor, 0.0) > 1.0


@pytest.mark.parametrize("torque, speed", [(0.65, 10.0), (2.5, 10.0), (3.5, 30.0), (4.5, 0.0)])
def test_linearisation_matches_the_controller(default_params, seed001_steering, torque: float, speed: float) -> None:
    """The linear controller of the stability check is the real one, to rounding, for small signals."""
    k_s = seed001_steering.torsion_bar_stiffness
    controller = AssistController(default_params, seed001_steering, DT)
    settled(controller, torque, speed, steps=500)
    base = controller.assist_torque_column
    ac, bc, cc, dc = controller_matrices(linearised_gains(default_params, torque, speed), k_s)
    rng = np.random.default_rng(1)
    z = np.zeros(3)
    for _ in range(300):
        d_torque, d_angle, d_rate = rng.normal(scale=(1e-3, 1e-3, 1e-2))
        y = np.array([d_torque / k_s + d_angle, 0.0, d_angle, d_rate])   # K_s (th_h - th_c) = d_torque
        u = cc @ z + dc @ y
        z = ac @ z + bc @ y
        controller.step(torque + d_torque, speed, d_angle, d_rate, 0.0)
        assert controller.assist_torque_column - base == pytest.approx(u, abs=1e-9)
    assert not controller.saturated


@pytest.mark.parametrize("speed, driver_torque", [(0.0, 3.0), (10.0, 2.0), (0.0, 8.0), (10.0, 0.5), (10.0, 1.5)],
                         ids=["parking", "fading-out-return", "parking-high-torque", "full-return", "half-return"])
def test_default_controller_settles_in_closed_loop(default_params, seed001_steering, speed: float,
                                                   driver_torque: float) -> None:
    """The real controller on the 2-mass plant (hands off, driver torque step) settles at the
    static balance K_road th_c = T_s + assist(T_s) + T_return(th_c), with T_s = driver torque and the
    active return of the controller file's formula (eps_sim.control.assist, module docstring):
    T_return = -K_r th_c fade_v fade_T, the fades linear from their start to their full value."""
    road = 50.0
    a, b = plant(seed001_steering, road, DRIVERS["hands_off"])
    ad, bd = zoh_discretise(a, b, DT)
    controller = AssistController(default_params, seed001_steering, DT)
    k_s = seed001_steering.torsion_bar_stiffness
    x = np.zeros(4)
    applied = 0.0
    for _ in range(6000):
        torsion = k_s * (x[0] - x[2])
        current = controller.step(torsion, speed, x[2], x[3], applied / 0.6)
        x = ad @ x + bd @ np.array([applied, driver_torque])
        applied = current * seed001_steering.motor_gear_ratio * seed001_steering.motor_torque_constant
    torsion = k_s * (x[0] - x[2])
    assert torsion == pytest.approx(driver_torque, abs=1e-3)
    assist = min(default_params.boost_curve.assist_torque(driver_torque, speed), default_params.assist_torque_limit)
    ret = default_params.active_return
    fade_v = min(max((speed - ret.fade_in_start_speed) / (ret.fade_in_full_speed - ret.fade_in_start_speed), 0.0), 1.0)
    fade_t = min(max(1.0 - (driver_torque - ret.torque_threshold) / ret.torque_fade_width, 0.0), 1.0)
    # K_road th = T_s + assist - K_r fade_v fade_t th, solved for th (the return's limit is not reached here)
    expected = (driver_torque + assist) / (road + ret.gain * fade_v * fade_t)
    assert ret.gain * fade_v * fade_t * abs(expected) < ret.torque_limit
    assert x[2] == pytest.approx(expected, abs=1e-3 * max(abs(expected), 1e-3))
    assert abs(x[1]) < 1e-4 and abs(x[3]) < 1e-4
