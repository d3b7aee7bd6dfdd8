"""The batch engine's step loop against the plain one-step exchange of eps_sim.parts, and the boost
curve's kept speed selection against a fresh lookup.

The engine logs through its generated row recorder (eps_sim.batch.engine.row_recorder); the
reference here does the exchange as the parts define it: ``compile_gather`` then ``step(k)`` on
every part, the outputs read with ``getattr``. The two must give the same floats, bit for bit
(the ROS nodes call ``step``).
"""
from __future__ import annotations

import copy
import dataclasses
import math
import random
import struct
from pathlib import Path

import numpy as np
import pytest

from eps_sim.batch.engine import PART_CLASSES, PARTS, BatchEngine
from eps_sim.control import BoostCurve, load_assist_params
from eps_sim.parts.wiring import OUTPUT_HOLDER, compile_gather
from eps_sim.scenario import ModelChoice, Scenario, load_scenario

HERE = Path(__file__).resolve().parent
CONFIG = HERE.parent / "config"
STEPS = 600


def reference_signals(scenario: Scenario, steps: int) -> dict[str, np.ndarray]:
    """Steps 0..``steps`` of the plain exchange: gather, then ``step(k)`` on the four parts."""
    engine = BatchEngine(scenario)  # only for its parts, built as the engine builds them
    parts = (engine.driver, engine.controller, engine.plant, engine.vehicle)
    gather = compile_gather(engine.driver.mode, unread={"driver": engine.driver.unread_inputs})
    holders = [part if not OUTPUT_HOLDER[name] else getattr(part, OUTPUT_HOLDER[name].lstrip("."))
               for name, part in zip(PARTS, parts)]
    names = [(holder, f"{part}.{output}") for holder, part, cls in zip(holders, PARTS, PART_CLASSES)
             for output in cls.OUTPUTS]
    rows = [[getattr(holder, key.split(".")[1]) for holder, key in names]]
    for k in range(1, steps + 1):
        gather(*parts)
        for part in parts:
            part.step(k)
        rows.append([getattr(holder, key.split(".")[1]) for holder, key in names])
    table = np.array(rows, dtype=np.float64)
    return {key: table[:, column] for column, (_, key) in enumerate(names)}


def with_speed_table(scenario: Scenario) -> Scenario:
    driver = copy.deepcopy(scenario.driver)
    driver["speed"] = {"type": "table", "time": [0.0, 0.2, 0.4], "speed": [15.0, 22.0, 18.0]}
    return dataclasses.replace(scenario, driver=driver)


def with_lane_change(scenario: Scenario) -> Scenario:
    driver = copy.deepcopy(scenario.driver)
    driver.pop("manoeuvre")
    driver["path"] = {"type": "double_lane_change", "vehicle_width": 1.8, "wheelbase": 2.6, "start_x": 5.0}
    return dataclasses.replace(scenario, driver=driver)


def scenarios() -> dict[str, Scenario]:
    step = load_scenario(HERE / "data" / "short_step.yaml")
    brush = load_scenario(HERE / "data" / "short_torque_brush.yaml")
    return {
        "step": step,
        "torque_brush": brush,
        "step_speed_table": with_speed_table(step),
        "lane_change_angle": with_lane_change(step),
        "lane_change_torque_brush": with_lane_change(brush),
        "bicycle_manual": dataclasses.replace(step, controller_path=None,
                                              model=ModelChoice(dof="bicycle", linear=True)),
    }


@pytest.mark.parametrize("name", sorted(scenarios()))
def test_generated_loop_equals_the_plain_exchange_bit_for_bit(name):
    scenario = scenarios()[name]
    expected = reference_signals(scenario, STEPS)
    traj = BatchEngine(scenario).run(STEPS)
    assert set(traj.signals) == set(expected)
    for key, values in expected.items():
        assert traj[key].tobytes() == values.tobytes(), key  # bytes: NaN fields compare equal too
    assert len(traj.time) == STEPS + 1


def test_run_of_zero_steps_is_the_initial_condition():
    scenario = scenarios()["step"]
    traj = BatchEngine(scenario).run(0)
    expected = reference_signals(scenario, 0)
    assert all(traj[key].tobytes() == values.tobytes() for key, values in expected.items())


def bilinear(curve: BoostCurve, torque: float, speed: float) -> float:
    """The boost lookup written out in full, nothing kept between calls (the formula of
    BoostCurve.assist_torque: the curve at the speed first, then along the torque axis)."""
    magnitude = -torque if torque < 0.0 else torque
    torques, rows, speeds = curve._torques, curve._rows, curve.speed_breakpoints
    if magnitude <= torques[0]:
        return 0.0
    if magnitude >= torques[-1]:
        j, wt = len(torques) - 2, 1.0
    else:
        j = max(i for i, t in enumerate(torques) if t <= magnitude)
        wt = (magnitude - torques[j]) / (torques[j + 1] - torques[j])

    def steps(row):   # along the torque axis: row[j + 1] - row[j]
        return [b - a for a, b in zip(row, row[1:])]

    if speed <= speeds[0]:
        curve, curve_steps = rows[0], steps(rows[0])
    elif speed >= speeds[-1]:
        curve, curve_steps = rows[-1], steps(rows[-1])
    else:
        i = max(i for i, s in enumerate(speeds) if s <= speed)
        ws = (speed - speeds[i]) / (speeds[i + 1] - speeds[i])
        curve = [low + ws * (high - low) for low, high in zip(rows[i], rows[i + 1])]
        curve_steps = [low + ws * (high - low) for low, high in zip(steps(rows[i]), steps(rows[i + 1]))]
    value = curve[j] + wt * curve_steps[j]
    return value if torque >= 0.0 else -value


def test_boost_lookup_keeps_its_speed_selection_only_for_that_exact_speed():
    curve = load_assist_params(CONFIG / "controllers" / "column_eps_default.yaml").boost_curve
    rng = random.Random(7)
    speeds = [0.0, -0.0, 5.0, 40.0, 55.0, -3.0, 22.222, 22.222 + 1e-12, 19.999999999, math.inf]
    speeds += [rng.uniform(-5.0, 50.0) for _ in range(40)]
    torques = [0.0, -0.0, 0.3, -0.3, 6.0, -7.0, math.inf, 0.3000000000000001]
    torques += [rng.uniform(-8.0, 8.0) for _ in range(40)]
    # runs of one speed (the selection kept) and changes at every call (selected anew)
    calls = [(t, s) for s in speeds for t in torques]
    calls += [(rng.choice(torques), rng.choice(speeds)) for _ in range(4000)]
    for torque, speed in calls:
        got = curve.assist_torque(torque, speed)
        assert struct.pack("d", got) == struct.pack("d", bilinear(curve, torque, speed)), (torque, speed)
    # the kept selection is not part of the value: equal curves stay equal (and hash alike)
    fresh = load_assist_params(CONFIG / "controllers" / "column_eps_default.yaml").boost_curve
    assert curve == fresh and hash(curve) == hash(fresh)


def test_boost_lookup_at_a_nan_speed_or_torque_is_nan():
    """A NaN input gives a NaN assist (which the run's finiteness checks report), not an
    IndexError from the interval search, as it did before the lookup ran on arrays too."""
    curve = BoostCurve((0.0, 1.0, 3.0), (0.0, 20.0), ((0.0, 4.0, 16.0), (0.0, 1.0, 3.0)), 0.5)
    assert curve.assist_torque(0.1, math.nan) == 0.0  # inside the deadband the speed does not count
    assert math.isnan(curve.assist_torque(2.0, math.nan))
    assert math.isnan(curve.assist_torque(math.nan, 10.0))
    assert curve.assist_torque(2.0, 10.0) == pytest.approx((10.0 + 2.0) / 2)  # and it still works after


def _ramped(dof: str) -> Scenario:
    """The default step steer (a 1 kHz sine of handwheel angle instead of the step) on a speed table that
    ramps 10 -> 30 m/s, holds, drops to 12.5 and ramps to 40 m/s: a new speed at most steps."""
    scenario = load_scenario(CONFIG / "scenarios" / "step_steer.yaml")
    times = [k * 0.01 for k in range(601)]
    return dataclasses.replace(scenario, model=dataclasses.replace(scenario.model, dof=dof), driver={
        "mode": "angle", "speed": {"type": "table", "time": [0.0, 1.0, 2.0, 2.5, 6.0], "speed": [10.0, 30.0, 30.0, 12.5, 40.0]},
        "manoeuvre": {"type": "table", "time": times, "value": [0.3 * math.sin(0.2 * k) for k in range(601)]}})


@pytest.mark.parametrize("dof", ["roll3dof", "bicycle"])
def test_a_linear_body_under_a_changing_speed_is_prepared_ahead_and_runs_the_same_floats(dof, monkeypatch):
    """A prescribed speed that changes at most steps cost the linear body one linearisation (and expm) a
    step, ~50x a step at constant speed: VehiclePart prepares the next PREPARED_STEPS steps' speeds at
    once (Driver.commanded_speeds, VehicleBody.prepare_speeds). The run's every signal is, bit for bit,
    the run without it, and no step linearises alone."""
    from eps_sim.models.vehicle.body import VehicleBody
    from eps_sim.parts.vehicle_part import VehiclePart
    scenario = _ramped(dof)
    alone = BatchEngine(scenario)
    alone.vehicle.step = VehiclePart.step.__get__(alone.vehicle)          # the plain step: one speed at a time
    expected = alone.run()
    one_at_a_time = []
    linearise = VehicleBody._linear_coefficients
    monkeypatch.setattr(VehicleBody, "_linear_coefficients",
                        lambda body, speed: one_at_a_time.append(speed) or linearise(body, speed))
    engine = BatchEngine(scenario)
    assert engine.vehicle.step.__func__ is VehiclePart._step_prepared
    got = engine.run()
    assert one_at_a_time == [10.0]                                          # the initial prepare() only
    assert len(set(expected.signals["vehicle.speed"])) > 3000
    for name, values in expected.signals.items():
        assert np.array_equal(got.signals[name], values, equal_nan=True), name


def test_the_driver_commands_the_speeds_it_forecasts():
    scenario = _ramped("roll3dof")
    engine = BatchEngine(scenario)
    forecast = engine.driver.driver.commanded_speeds(-1, 3001)           # steps 0 .. 2999 (no step before 0)
    assert list(engine.run(2999).signals["driver.speed"]) == forecast
    constant = BatchEngine(load_scenario(CONFIG / "scenarios" / "step_steer.yaml"))
    assert constant.driver.driver.commanded_speeds(0, 10) is None
    assert constant.vehicle.step.__func__ is type(constant.vehicle).step


def test_a_body_prepared_for_many_speeds_keeps_each_ones_own_matrices(seed000):
    from eps_sim.models.vehicle.body import VehicleBody
    for dof in ("roll3dof", "bicycle"):
        body = VehicleBody(seed000, dof, True, dt=0.001)
        body.prepare(20.0)
        speeds = [5.0, 20.0, 33.3, math.nan, 0.05, 33.3, 47.125, -3.0]
        body.prepare_speeds(speeds)
        assert body._selected_speed == 20.0
        assert list(body._cache) == [20.0, 5.0, 33.3, 47.125]                 # refused speeds left to step()
        for speed in (5.0, 33.3, 47.125):
            assert body._cache[speed] == VehicleBody(seed000, dof, True, dt=0.001)._linear_coefficients(speed)
        full = VehicleBody(seed000, dof, True, dt=0.001)
        full.prepare_speeds([10.0 + k * 1e-3 for k in range(VehicleBody.CACHE_SIZE - 1)])
        full.prepare_speeds([10.0, 9.0])                                      # 10.0 kept: one new speed fits
        assert len(full._cache) == VehicleBody.CACHE_SIZE and 9.0 in full._cache
        full.prepare_speeds([8.0, 10.5])                                      # no room: these two alone
        assert list(full._cache) == [8.0, 10.5]
