"""EPS faults (eps_sim.faults, the scenario's ``faults:`` section): each fault's effect against a hand
calculation, a fault's start and end, seeded faults deterministic, bad definitions refused with the file,
key and reason, and a faulted ROS run equal to the faulted batch run."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from eps_sim.batch.engine import BatchEngine
from eps_sim.batch.variants import NotVectorisable, VariantEngine
from eps_sim.params.errors import ParameterError
from eps_sim.parts import ControllerPart
from eps_sim.scenario import load_scenario, write_variant

from helpers import ASSIST_LOSS, REPO, fault_scenario, run_python_m

START_STEP = 2001          # the first step of a fault at 2 s: the step over [2.000, 2.001] s


with_faults = fault_scenario


def run(path: Path):
    return BatchEngine(load_scenario(path)).run()


#: A weave instead of the steady turn: a command that changes every step (a delay or a lost frame of a
#: constant command would change nothing, and a test of it could not fail).
WEAVE = {"mode": "angle", "speed": {"type": "constant", "value": 22.222},
         "manoeuvre": {"type": "sine", "amplitude": 0.4, "frequency": 0.7}}


@pytest.fixture(scope="module")
def fault_free(tmp_path_factory):
    return run(with_faults(tmp_path_factory.mktemp("free"), None))


def received(trajectory) -> np.ndarray:
    """The command the plant receives in step k: the controller's output of step k - 1 (index k)."""
    command = trajectory["controller.motor_command"]
    return np.concatenate([[command[0]], command[:-1]])


def test_total_assist_loss_in_a_steady_turn_leaves_the_torsion_bar_the_whole_rack_load(tmp_path, fault_free):
    """From the step after 2 s the motor current is 0; before, the run is the fault-free one bit for bit.
    Settled again, the torsion bar carries the rack load alone: T_tb = -M_sa / i_s (static equilibrium
    of the column without motor torque, angle mode), and the handwheel torque equals the manual car's."""
    faulted = run(ASSIST_LOSS)
    for name, values in fault_free.signals.items():
        assert np.array_equal(faulted[name][:START_STEP], values[:START_STEP], equal_nan=True), name
    assert faulted["plant.motor_current"][START_STEP - 1] == fault_free["plant.motor_current"][START_STEP - 1] > 5.0
    assert np.all(faulted["plant.motor_current"][START_STEP:] == 0.0)
    assert np.all(faulted["plant.motor_torque"][START_STEP:] == 0.0)
    ratio = load_scenario(ASSIST_LOSS).vehicle.steering.steering_ratio
    end_torque = faulted["plant.torsion_bar_torque"][-1]
    assert end_torque == pytest.approx(-faulted["vehicle.steering_axis_moment"][-1] / ratio, rel=2e-3)
    manual = run(with_faults(tmp_path, None, controller=str(REPO / "config" / "controllers" / "manual.yaml")))
    assert faulted["plant.handwheel_torque"][-1] == pytest.approx(manual["plant.handwheel_torque"][-1], rel=2e-3)
    assert end_torque > 2.0 * fault_free["plant.torsion_bar_torque"][-1]     # the driver feels it: 2.4 -> 5.6 N*m


def test_the_ramp_down_scales_the_command_linearly_to_zero(tmp_path):
    faulted = run(with_faults(tmp_path, [{"type": "assist_ramp_down", "start": {"time": 2.0}, "ramp_time": 0.5}]))
    command, current, t = received(faulted), faulted["plant.motor_current"], faulted.time
    k = np.arange(START_STEP, START_STEP + 500)
    expected = command[k] * np.maximum(0.0, 1.0 - ((k - 1) * 0.001 - 2.0) / 0.5)
    np.testing.assert_allclose(current[k], expected, rtol=1e-12, atol=1e-12)
    assert current[START_STEP] == command[START_STEP]            # full at the start of the ramp
    assert np.all(current[START_STEP + 500:] == 0.0) and t[START_STEP + 500] == pytest.approx(2.501)


@pytest.mark.parametrize("duration", [1e30, 1e300])
def test_a_fault_lasting_far_past_the_run_is_the_permanent_one(tmp_path, duration):
    """A duration beyond 2^52 steps once hung the run's set-up (the first step past the fault's end was
    looked for one step at a time where (k - 1) dt no longer tells consecutive k apart)."""
    fault = {"type": "assist_limit", "fraction": 0.3, "start": {"time": 2.0}}
    lasting = run(with_faults(tmp_path, [{**fault, "duration": duration}], name="lasting.yaml"))
    permanent = run(with_faults(tmp_path, [fault], name="permanent.yaml"))
    assert all(np.array_equal(lasting[name], permanent[name], equal_nan=True) for name in permanent.signals)
    assert lasting["plant.motor_current"][START_STEP] == pytest.approx(0.3 * received(lasting)[START_STEP])


@pytest.mark.parametrize("fault, expected", [
    ({"type": "assist_limit", "fraction": 0.3}, lambda c: 0.3 * c),
    ({"type": "assist_wrong_sign"}, lambda c: -c),
    ({"type": "motor_current_limit", "limit": 4.0}, lambda c: np.clip(c, -4.0, 4.0)),
])
def test_power_stage_faults_deliver_the_command_so_transformed(tmp_path, fault, expected):
    faulted = run(with_faults(tmp_path, [{**fault, "start": {"time": 2.0}, "duration": 1.0}]))
    command, current = received(faulted), faulted["plant.motor_current"]
    during = slice(START_STEP, START_STEP + 1000)
    assert np.array_equal(current[during], expected(command[during]))
    assert np.array_equal(current[START_STEP + 1000:], command[START_STEP + 1000:])   # ended at 3 s
    assert not np.array_equal(current[during], command[during])


def test_a_thermal_derating_scales_the_command_by_its_winding_models_derating(tmp_path):
    """The power stage's protection from 2 s with the winding at 140 degC: step by step, an independent
    recursion of C_th dT/dt = R i^2 - (T - T_amb)/R_th on the delivered current of the step before and the
    derating 1 - clip((T - 110)/40) (1 - 0.3) give the delivered current."""
    thermal = {"thermal_resistance": 0.8, "thermal_capacitance": 250.0, "ambient_temperature": 25.0,
               "initial_temperature": 140.0, "derating_start": 110.0, "derating_end": 150.0, "minimum_fraction": 0.3}
    faulted = run(with_faults(tmp_path, [{"type": "thermal_derating", "start": {"time": 2.0}, **thermal}]))
    command, current = received(faulted), faulted["plant.motor_current"]
    decay = np.exp(-0.001 / (0.8 * 250.0))
    temperature, expected = 140.0, []
    for k in range(START_STEP, len(current)):
        temperature = 25.0 + (temperature - 25.0) * decay + 0.15 * 0.8 * (1.0 - decay) * current[k - 1] ** 2
        expected.append(command[k] * (1.0 - min(1.0, max(0.0, (temperature - 110.0) / 40.0)) * 0.7))
    np.testing.assert_allclose(current[START_STEP:], expected, rtol=1e-12)
    assert np.array_equal(current[:START_STEP], command[:START_STEP])
    assert 0.45 < current[START_STEP] / command[START_STEP] < 0.5          # 140 degC: 1 - 0.75 x 0.7 = 0.475


def test_the_active_faults_are_a_bit_mask_of_the_sections_faults(tmp_path):
    faults = [{"type": "assist_limit", "start": {"time": 1.0}, "fraction": 0.5},
              {"type": "command_delay", "start": {"time": 2.0}, "duration": 1.0, "steps": 2}]
    masks = {}
    for steps in (1000, 1001, 2001, 3000, 3001):      # steps 1001..: the limit; 2001..3000: the delay too
        engine = BatchEngine(load_scenario(with_faults(tmp_path, faults)))
        engine.run(steps)
        masks[steps] = engine.plant.faults.active_faults
    assert masks == {1000: 0.0, 1001: 1.0, 2001: 3.0, 3000: 3.0, 3001: 1.0}


def test_the_vehicles_faults_have_their_own_mask_with_the_sections_bits(tmp_path):
    """The plant's mask holds the EPS faults, the vehicle's the tyre and speed-signal faults, each at
    its index in the section (what /eps/faults and /vehicle/faults carry)."""
    faults = [{"type": "cornering_stiffness_drop", "start": {"time": 1.0}, "axle": "front", "fraction": 0.8},
              {"type": "assist_limit", "start": {"time": 1.5}, "fraction": 0.5},
              {"type": "vehicle_speed_frozen", "start": {"time": 2.0}, "duration": 1.0}]
    masks = {}
    for steps in (1000, 1001, 1501, 2001, 3000, 3001):
        engine = BatchEngine(load_scenario(with_faults(tmp_path, faults)))
        engine.run(steps)
        masks[steps] = (engine.plant.faults.active_faults, engine.vehicle.faults.active_faults)
    assert masks == {1000: (0.0, 0.0), 1001: (0.0, 1.0), 1501: (2.0, 1.0), 2001: (2.0, 5.0), 3000: (2.0, 5.0),
                     3001: (2.0, 1.0)}


def test_a_delayed_command_arrives_n_steps_late(tmp_path):
    faulted = run(with_faults(tmp_path, [{"type": "command_delay", "start": {"time": 2.0}, "steps": 7}],
                              driver=WEAVE, initial=None))
    command, current = received(faulted), faulted["plant.motor_current"]
    k = np.arange(START_STEP, len(current))
    assert np.array_equal(current[k], command[k - 7])
    assert np.array_equal(current[:START_STEP], command[:START_STEP])
    assert np.all(command[k] != command[k - 7])                    # (the command does change)


def test_dropped_commands_hold_the_last_one_and_are_the_same_under_the_same_seed(tmp_path):
    drop = {"type": "command_drop", "start": {"time": 2.0}, "probability": 0.3, "seed": 11}
    first = run(with_faults(tmp_path, [drop], "a.yaml", driver=WEAVE, initial=None))
    again = run(with_faults(tmp_path, [drop], "b.yaml", driver=WEAVE, initial=None))
    other = run(with_faults(tmp_path, [{**drop, "seed": 12}], "c.yaml", driver=WEAVE, initial=None))
    assert all(np.array_equal(first[n], again[n], equal_nan=True) for n in first.signals)   # deterministic
    assert not np.array_equal(first["plant.motor_current"], other["plant.motor_current"])
    command, current = received(first), first["plant.motor_current"]
    k = np.arange(START_STEP, len(current))
    held = current[k] == current[k - 1]
    assert np.all(held | (current[k] == command[k]))               # each step: delivered or held
    lost = np.mean(current[k] != command[k])
    assert 0.2 < lost < 0.4                                        # about the probability
    assert np.array_equal(current[:START_STEP], command[:START_STEP])


@pytest.mark.parametrize("steps_drawn_ahead", [4000, 1])
def test_the_lost_frames_are_the_steps_whose_seeded_draw_is_below_the_probability(steps_drawn_ahead):
    """Two overlapping drop faults: step k's frame is lost where either fault acts and its k-th draw of
    PCG64(seed) is below its probability; the same whether the draws were made ahead for the run or are
    drawn on as the run goes (a node that does not know its run's length)."""
    from eps_sim.faults import make_fault, plant_faults
    faults = (make_fault("command_drop", 0.5, 2.0, probability=0.3, seed=11),
              make_fault("command_drop", 1.5, None, probability=0.1, seed=12))
    steering = load_scenario(REPO / "config" / "scenarios" / "step_steer.yaml").vehicle.steering
    bus = plant_faults(faults, 0.001, steering, steps_drawn_ahead)
    received = np.arange(1.0, 4001.0)              # step k's command: k (never repeated)
    delivered = []
    for k in range(1, 4001):
        if k >= bus.schedule.next_change:
            bus.enter(k, (0.0, 0.0))
        delivered.append(bus.command(k, received[k - 1], 0.0))
    draws = [np.random.Generator(np.random.PCG64(seed)).random(4000) for seed in (11, 12)]
    k = np.arange(1, 4001)
    lost = ((k >= 501) & (k < 2501) & (draws[0] < 0.3)) | ((k >= 1501) & (draws[1] < 0.1))
    delivered = np.array(delivered)
    assert np.array_equal(delivered[~lost], received[~lost])
    held = np.flatnonzero(lost)
    assert np.array_equal(delivered[held], delivered[held - 1]) and 400 < len(held) < 1200


# ------------------------------------------------------------------ the torque sensor
def true_torque(trajectory, scenario) -> np.ndarray:
    """The torsion-bar torque K_s (theta_h - theta_c) of each step, from the column's angles."""
    stiffness = scenario.vehicle.steering.torsion_bar_stiffness
    return stiffness * (trajectory["plant.theta_h"] - trajectory["plant.theta_c"])


@pytest.mark.parametrize("fault, reading", [
    ({"type": "torque_sensor_offset", "offset": 0.7}, lambda torque, k: torque[k] + 0.7),
    ({"type": "torque_sensor_gain", "gain": -0.5}, lambda torque, k: -0.5 * torque[k]),
    ({"type": "torque_sensor_dropout"}, lambda torque, k: np.zeros(len(k))),
    ({"type": "torque_sensor_noise", "std": 0.25, "seed": 5},
     lambda torque, k: torque[k] + 0.25 * np.random.Generator(np.random.PCG64(5)).standard_normal(6000)[k - 1]),
    ({"type": "torque_sensor_stuck"}, lambda torque, k: np.full(len(k), torque[START_STEP - 1])),
])
def test_the_torque_sensor_reads_the_faulted_torque_and_the_controller_gets_that_reading(tmp_path, fault, reading):
    """The plant reports the sensor's reading as the torsion-bar torque (what /steering/joint_states carries and
    every controller reads); the column's angles give the true torque; after the fault's end the two agree."""
    path = with_faults(tmp_path, [{**fault, "start": {"time": 2.0}, "duration": 1.0}], driver=WEAVE, initial=None)
    scenario = load_scenario(path)
    faulted = BatchEngine(scenario).run()
    torque, reported = true_torque(faulted, scenario), faulted["plant.torsion_bar_torque"]
    k = np.arange(START_STEP, START_STEP + 1000)
    np.testing.assert_allclose(reported[k], reading(torque, k), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(reported[:START_STEP], torque[:START_STEP], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(reported[START_STEP + 1000:], torque[START_STEP + 1000:], rtol=1e-12, atol=1e-12)
    assert np.max(np.abs(reported[k] - torque[k])) > 0.05            # the reading is wrong while it acts
    controller = ControllerPart(scenario)                            # the controller got the reading: its law
    commands = [controller.controller.step(reported[j - 1], faulted["vehicle.speed"][j - 1],
                                           faulted["plant.theta_c"][j - 1], faulted["plant.omega_c"][j - 1],
                                           faulted["plant.motor_current"][j - 1]) for j in range(1, START_STEP + 1100)]
    np.testing.assert_array_equal(commands, faulted["controller.motor_command"][1:START_STEP + 1100])


def _normal(seed: int) -> np.ndarray:
    return np.random.Generator(np.random.PCG64(seed)).standard_normal(6000)


@pytest.mark.parametrize("faults, reading", [
    ([{"type": "torque_sensor_noise", "std": 0.25, "seed": 5}, {"type": "torque_sensor_offset", "offset": 0.7}],
     lambda torque, k: torque[k] + 0.7 + 0.25 * _normal(5)[k - 1]),
    ([{"type": "torque_sensor_noise", "std": 0.25, "seed": 5}, {"type": "torque_sensor_gain", "gain": -0.5}],
     lambda torque, k: -0.5 * (torque[k] + 0.25 * _normal(5)[k - 1])),
    ([{"type": "torque_sensor_gain", "gain": 2.0}, {"type": "torque_sensor_offset", "offset": -0.3}],
     lambda torque, k: 2.0 * torque[k] - 0.3),
    ([{"type": "torque_sensor_stuck"}, {"type": "torque_sensor_noise", "std": 0.1, "seed": 2}],
     lambda torque, k: torque[START_STEP - 1] + 0.1 * _normal(2)[k - 1]),
    ([{"type": "torque_sensor_noise", "std": 0.1, "seed": 2}, {"type": "torque_sensor_dropout"}],
     lambda torque, k: np.zeros(len(k))),
    ([{"type": "torque_sensor_noise", "std": 0.1, "seed": 2}, {"type": "torque_sensor_noise", "std": 0.3, "seed": 7}],
     lambda torque, k: torque[k] + 0.1 * _normal(2)[k - 1] + 0.3 * _normal(7)[k - 1]),
], ids=["noise-offset", "noise-gain", "gain-offset", "stuck-noise", "noise-dropout", "two-noises"])
def test_a_channels_sensor_faults_act_in_the_order_listed(tmp_path, faults, reading):
    """Several sensor faults on one channel: each maps what the ones before it give (module docstring, item 4:
    one affine map G T + C + sum of w n_k), as the hand composition in the listed order."""
    path = with_faults(tmp_path, [{**fault, "start": {"time": 2.0}, "duration": 1.0} for fault in faults],
                       driver=WEAVE, initial=None)
    scenario = load_scenario(path)
    faulted = BatchEngine(scenario).run()
    torque, reported = true_torque(faulted, scenario), faulted["plant.torsion_bar_torque"]
    k = np.arange(START_STEP, START_STEP + 1000)
    np.testing.assert_allclose(reported[k], reading(torque, k), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(reported[START_STEP + 1000:], torque[START_STEP + 1000:], rtol=1e-12, atol=1e-12)


def test_seeded_sensor_noise_is_the_same_under_the_same_seed_whatever_the_start(tmp_path):
    """The k-th draw belongs to step k: a later start uses the same numbers for the same steps."""
    noise = {"type": "torque_sensor_noise", "std": 0.2, "seed": 9}
    early = run(with_faults(tmp_path, [{**noise, "start": {"time": 1.0}}], "a.yaml"))
    late = run(with_faults(tmp_path, [{**noise, "start": {"time": 2.0}}], "b.yaml"))
    again = run(with_faults(tmp_path, [{**noise, "start": {"time": 2.0}}], "c.yaml"))
    assert all(np.array_equal(late[n], again[n], equal_nan=True) for n in late.signals)
    scenario = load_scenario(ASSIST_LOSS)
    k = np.arange(START_STEP, START_STEP + 50)
    draws = np.random.Generator(np.random.PCG64(9)).standard_normal(6000)
    for trajectory in (early, late):
        noise_added = trajectory["plant.torsion_bar_torque"][k] - true_torque(trajectory, scenario)[k]
        np.testing.assert_allclose(noise_added, 0.2 * draws[k - 1], rtol=1e-9, atol=1e-12)


# ------------------------------------------------------------------ the vehicle-speed signal
def test_a_lost_speed_signal_makes_the_law_schedule_its_assist_for_standstill(tmp_path, fault_free):
    """The signal the controller reads is 0 m/s from the fault's first step (the car's own speed and the odometry
    stay 22.2 m/s); the law's commands are its law on that signal; the parking assist makes the handwheel light."""
    path = with_faults(tmp_path, [{"type": "vehicle_speed_lost", "start": {"time": 2.0}, "duration": 1.0}])
    scenario = load_scenario(path)
    faulted = BatchEngine(scenario).run()
    signal, speed = faulted["vehicle.speed_signal"], faulted["vehicle.speed"]
    during = slice(START_STEP, START_STEP + 1000)
    assert np.all(signal[during] == 0.0) and np.all(speed == pytest.approx(22.222))
    assert np.array_equal(signal[:START_STEP], speed[:START_STEP]) and np.array_equal(signal[START_STEP + 1000:],
                                                                                     speed[START_STEP + 1000:])
    from eps_sim.batch.engine import build_parts
    _, settled, _, _ = build_parts(scenario)                 # the controller in the run's steady start
    commands = [settled.controller.step(faulted["plant.torsion_bar_torque"][j - 1], signal[j - 1],
                                        faulted["plant.theta_c"][j - 1], faulted["plant.omega_c"][j - 1],
                                        faulted["plant.motor_current"][j - 1]) for j in range(1, START_STEP + 1100)]
    np.testing.assert_array_equal(commands, faulted["controller.motor_command"][1:START_STEP + 1100])
    assert faulted["plant.handwheel_torque"][START_STEP + 999] < fault_free["plant.handwheel_torque"][-1] - 0.5


def test_a_frozen_speed_signal_holds_the_value_of_the_step_before(tmp_path):
    accelerating = {"mode": "angle", "speed": {"type": "table", "time": [0.0, 5.0], "speed": [15.0, 30.0]},
                    "manoeuvre": {"type": "constant", "value": 0.4}}
    faulted = run(with_faults(tmp_path, [{"type": "vehicle_speed_frozen", "start": {"time": 2.0}}],
                              driver=accelerating, initial=None))
    signal, speed = faulted["vehicle.speed_signal"], faulted["vehicle.speed"]
    assert np.all(signal[START_STEP:] == speed[START_STEP - 1]) and speed[-1] > speed[START_STEP - 1] + 8.0
    assert np.array_equal(signal[:START_STEP], speed[:START_STEP])


# ------------------------------------------------------------------ the column's and the tyres' parameters
def changed_vehicle(tmp_path: Path, section: str, **values) -> str:
    """The seed car with ``section`` values multiplied (a key ending in ``+``: added), as a file."""
    data = yaml.safe_load((REPO / "config" / "vehicles" / "seed000_luo2020.yaml").read_text(encoding="utf-8"))
    for name, change in values.items():
        add = name.endswith("_plus")
        name = name.removesuffix("_plus")
        entry = data[section].get(name, {"value": 0.0})
        value = entry["value"] if isinstance(entry, dict) else entry
        new = value + change if add else value * change
        data[section][name] = {**entry, "value": new} if isinstance(entry, dict) else new
    path = tmp_path / "changed_vehicle.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return str(path)


@pytest.mark.parametrize("fault, section, values", [
    ({"type": "column_friction_increase", "friction": 1.5}, "steering", {"column_coulomb_friction_plus": 1.5}),
    ({"type": "motor_friction_increase", "friction": 0.1}, "steering", {"column_coulomb_friction_plus": None}),
    ({"type": "torsion_bar_stiffness_change", "fraction": 0.5}, "steering", {"torsion_bar_stiffness": 0.5}),
    ({"type": "cornering_stiffness_drop", "axle": "front", "fraction": 0.7}, "tyres",
     {"front_cornering_stiffness": 0.7}),
    ({"type": "cornering_stiffness_drop", "axle": "rear", "fraction": 0.6}, "tyres",
     {"rear_cornering_stiffness": 0.6}),
])
@pytest.mark.parametrize("model", [{"dof": "roll3dof", "linear": True},
                                   {"dof": "bicycle", "linear": False, "tyre_model": "brush"}])
def test_a_parameter_fault_from_the_start_is_the_car_with_that_parameter(tmp_path, fault, section, values, model):
    """A fault that changes the column's or the tyres' parameters, active from the first step of a run from
    rest, gives bit for bit the run of the car built with the changed parameters (the same step constants).
    (Not the open phase: the controller converts torque to current with the car's K_a, which the fault leaves
    as it is -- the next test.)"""
    if "column_coulomb_friction_plus" in values and values["column_coulomb_friction_plus"] is None:
        gear = load_scenario(ASSIST_LOSS).vehicle.steering.motor_gear_ratio
        values = {"column_coulomb_friction_plus": gear * fault["friction"]}   # reflected through the gear
    common = dict(driver=WEAVE, initial=None, model=model)
    faulted = run(with_faults(tmp_path, [{**fault, "start": {"time": 0.0}}], "f.yaml", **common))
    changed = run(with_faults(tmp_path, None, "c.yaml", vehicle=changed_vehicle(tmp_path, section, **values), **common))
    nominal = run(with_faults(tmp_path, None, "n.yaml", **common))
    for name in changed.signals:
        assert np.array_equal(faulted[name], changed[name], equal_nan=True), name
    assert not np.array_equal(faulted["plant.handwheel_torque"], nominal["plant.handwheel_torque"])


def test_a_parameter_fault_keeps_the_state_and_ends(tmp_path, fault_free):
    """An open phase from 2 s to 3 s: the run is the fault-free one before; in the fault the motor torque is
    the fraction of K_a i; after it, K_a i again (the column goes on from the state it is in)."""
    faulted = run(with_faults(tmp_path, [{"type": "motor_open_phase", "start": {"time": 2.0}, "duration": 1.0,
                                          "torque_fraction": 0.5}]))
    for name, values in fault_free.signals.items():
        assert np.array_equal(faulted[name][:START_STEP], values[:START_STEP], equal_nan=True), name
    torque_constant = load_scenario(ASSIST_LOSS).vehicle.steering.motor_torque_constant
    during, after = slice(START_STEP, START_STEP + 1000), slice(START_STEP + 1000, None)
    current, motor_torque = faulted["plant.motor_current"], faulted["plant.motor_torque"]
    np.testing.assert_allclose(motor_torque[during], 0.5 * torque_constant * current[during], rtol=1e-12)
    np.testing.assert_allclose(motor_torque[after], torque_constant * current[after], rtol=1e-12)
    # settled in the fault: the column's static equilibrium, the torsion bar and the halved assist holding the
    # rack load, T_tb = -M_sa / i_s - G_a (f K_a) i; the robot feels it
    end = START_STEP + 999
    ratio = load_scenario(ASSIST_LOSS).vehicle.steering.steering_ratio
    rack = -faulted["vehicle.steering_axis_moment"][end] / ratio
    assert faulted["plant.torsion_bar_torque"][end] == pytest.approx(rack - faulted["plant.assist_torque_column"][end],
                                                                      rel=2e-3)
    assert faulted["plant.handwheel_torque"][end] > fault_free["plant.handwheel_torque"][-1] + 0.5
    assert abs(faulted["plant.handwheel_torque"][-1] - fault_free["plant.handwheel_torque"][-1]) < 0.05


def test_a_front_stiffness_drop_in_a_steady_turn_adds_understeer(tmp_path, fault_free):
    """Linear 3-DOF car, front cornering stiffness to 70 % at 2 s: settled again at the same road-wheel angle
    the yaw rate falls as the steady-state gain of the bicycle with the dropped stiffness says:
    r/delta = (u/l) / (1 + K u^2 / l), K = m (b/C_f - a/C_r) / l (the steering robot holds the handwheel, the
    column's twist changes a little: compare r/delta)."""
    faulted = run(with_faults(tmp_path, [{"type": "cornering_stiffness_drop", "start": {"time": 2.0},
                                          "axle": "front", "fraction": 0.7}], model={"dof": "bicycle", "linear": True},
                              timing={"dt": 0.001, "duration": 8.0}))
    vehicle = load_scenario(ASSIST_LOSS).vehicle
    body, tyres = vehicle.body, vehicle.tyres
    a, b, mass, speed = body.cg_to_front_axle, body.cg_to_rear_axle, body.mass, 22.222
    length = a + b

    def gain(front, rear):
        understeer = mass * (b / front - a / rear) / length
        return (speed / length) / (1.0 + understeer * speed ** 2 / length)

    before = faulted["vehicle.r"][START_STEP - 1] / faulted["plant.road_wheel_angle"][START_STEP - 1]
    after = faulted["vehicle.r"][-1] / faulted["plant.road_wheel_angle"][-1]
    front, rear = tyres.front_cornering_stiffness, tyres.rear_cornering_stiffness
    assert before == pytest.approx(gain(front, rear), rel=1e-6)
    assert after == pytest.approx(gain(0.7 * front, rear), rel=1e-6)
    assert after < 0.95 * before


# ------------------------------------------------------------------ conditional starts
def first_step_where(holds) -> int:
    """The first step k >= 1 whose input (index k - 1) satisfies ``holds`` (an array over steps 0..N)."""
    return int(np.argmax(holds[:-1])) + 1


def test_a_fault_starts_at_the_first_step_its_condition_holds(tmp_path):
    """Assist lost once a_y > 2 m/s^2 (the plant reads the vehicle's lateral acceleration of the step
    before): the run is the fault-free one up to that step, no current from it; the recorded signal finds
    the same start (eps-sim faults' rule)."""
    from eps_sim.analysis.fault_reaction import started_at
    free = run(with_faults(tmp_path, None, "free.yaml", driver=WEAVE, initial=None))
    path = with_faults(tmp_path, [{"type": "assist_loss", "start": {"when": "vehicle.a_y", "above": 2.0}}],
                       driver=WEAVE, initial=None)
    scenario = load_scenario(path)
    engine = BatchEngine(scenario)
    faulted = engine.run()
    k0 = first_step_where(free["vehicle.a_y"] > 2.0)
    assert 50 < k0 < 1000 and free["vehicle.a_y"][k0 - 2] <= 2.0
    for name in free.signals:
        assert np.array_equal(faulted[name][:k0], free[name][:k0], equal_nan=True), name
    assert faulted["plant.motor_current"][k0 - 1] != 0.0 and np.all(faulted["plant.motor_current"][k0:] == 0.0)
    assert engine.plant.faults.schedule.starts[0] == pytest.approx((k0 - 1) * 0.001, abs=1e-12)
    assert started_at(scenario.faults[0], faulted.time, faulted.signals) == pytest.approx(faulted.time[k0 - 1])


def test_a_crossing_start_after_a_time_lasts_its_duration(tmp_path):
    """A stuck sensor once the handwheel angle crosses 0 after 0.2 s (the weave's first zero crossing back, at
    1/(2 f) = 0.714 s), for 0.5 s."""
    free = run(with_faults(tmp_path, None, "free.yaml", driver=WEAVE, initial=None))
    faulted = run(with_faults(tmp_path, [{"type": "torque_sensor_stuck", "duration": 0.5,
                                          "start": {"when": "plant.theta_h", "crosses": 0.0, "after": 0.2}}],
                              driver=WEAVE, initial=None))
    angle = free["plant.theta_h"]
    k0 = first_step_where(np.r_[False, (angle[:-1] > 0.0) & (angle[1:] <= 0.0)] & (free.time >= 0.2))
    assert free.time[k0 - 1] == pytest.approx(1 / (2 * 0.7), abs=2e-3)
    reported = faulted["plant.torsion_bar_torque"]
    assert np.array_equal(faulted["plant.theta_h"][:k0], angle[:k0])
    assert np.all(reported[k0:k0 + 500] == reported[k0 - 1]) and reported[k0 + 500] != reported[k0 - 1]


def test_a_tyre_fault_starts_on_the_vehicles_own_signal(tmp_path):
    """The rear tyres lose stiffness once the yaw rate is below -0.05 rad/s (the weave's right turn)."""
    free = run(with_faults(tmp_path, None, "free.yaml", driver=WEAVE, initial=None))
    faulted = run(with_faults(tmp_path, [{"type": "cornering_stiffness_drop", "axle": "rear", "fraction": 0.5,
                                          "start": {"when": "vehicle.r", "below": -0.05}}], driver=WEAVE, initial=None))
    k0 = first_step_where(free["vehicle.r"] < -0.05)
    assert np.array_equal(faulted["vehicle.r"][:k0], free["vehicle.r"][:k0])
    assert faulted["vehicle.r"][k0] != free["vehicle.r"][k0]         # step k0 has the dropped stiffness


def test_conditional_plant_and_tyre_faults_of_one_section_each_start_in_their_own_part(tmp_path):
    """An EPS fault on a_y and a tyre fault on the yaw rate in one section: each part watches its own, and the
    plant's bit mask holds the EPS fault's bit only (bit 1; the tyres' fault 0 is the vehicle's)."""
    path = with_faults(tmp_path, [{"type": "cornering_stiffness_drop", "axle": "rear", "fraction": 0.5,
                                   "start": {"when": "vehicle.r", "below": -0.05}},
                                  {"type": "assist_loss", "start": {"when": "vehicle.a_y", "above": 2.0}}],
                       driver=WEAVE, initial=None)
    engine = BatchEngine(load_scenario(path))
    engine.run()
    plant, vehicle = engine.plant.faults.schedule, engine.vehicle.faults.schedule
    assert plant.active_faults == 2.0 and np.isnan(plant.starts[0]) and plant.starts[1] > 0.0
    assert np.isnan(vehicle.starts[1]) and vehicle.starts[0] > plant.starts[1]   # the right turn comes later


def test_a_condition_that_never_holds_leaves_the_run_fault_free(tmp_path, fault_free):
    faulted = run(with_faults(tmp_path, [{"type": "assist_loss", "start": {"when": "vehicle.a_y", "above": 50.0}}]))
    assert all(np.array_equal(faulted[n], fault_free[n], equal_nan=True) for n in fault_free.signals)


@pytest.mark.parametrize("faults, key, reason", [
    ([{"type": "assist_vanish", "start": {"time": 1.0}}], "faults[0].type", "unknown fault type 'assist_vanish'"),
    ([{"type": "assist_loss", "start": {"time": 5.0}}], "faults[0].start.time", "not before the end of the run"),
    ([{"type": "assist_loss", "start": {"time": -1.0}}], "faults[0].start.time", "must be a finite time >= 0"),
    ([{"type": "assist_loss", "start": 2.0}], "faults[0].start", "expected {time: s}"),
    ([{"type": "assist_loss", "start": {"time": 1.0}, "duration": 0}], "faults[0].duration", "> 0 s"),
    ([{"type": "assist_limit", "start": {"time": 1.0}, "fraction": 1.5}], "faults[0].fraction", "<= 1"),
    ([{"type": "command_delay", "start": {"time": 1.0}, "steps": 2.5}], "faults[0].steps", "whole number"),
    ([{"type": "assist_loss", "start": {"time": 1.0}, "gain": 2}], "faults[0].gain", "unknown key"),
    ([{"type": "thermal_derating", "start": {"time": 1.0}, "thermal_resistance": 0.8, "thermal_capacitance": 250.0,
       "ambient_temperature": 25.0, "derating_start": 110.0, "derating_end": 100.0, "minimum_fraction": 0.3}],
     "faults[0]", "must be above derating_start"),
    ([{"type": "cornering_stiffness_drop", "start": {"time": 1.0}, "axle": "middle", "fraction": 0.5}],
     "faults[0].axle", "middle"),
    ([{"type": "cornering_stiffness_drop", "start": {"time": 1.0}, "axle": "front"}], "faults[0].fraction", "missing"),
    ([{"type": "motor_open_phase", "start": {"time": 1.0}, "torque_fraction": 1.0}], "faults[0].torque_fraction", "< 1"),
    ([{"type": "torque_sensor_noise", "start": {"time": 1.0}, "std": 0.1, "seed": 2.5}], "faults[0].seed",
     "whole number"),
    ([{"type": "torque_sensor_gain", "start": {"time": 1.0}, "gain": float("nan")}], "faults[0].gain", "nan"),
    ([{"type": "assist_loss", "start": {"when": "vehicle.x", "above": 1.0}}], "faults[0].start.when",
     "not a signal a assist_loss fault sees"),
    ([{"type": "cornering_stiffness_drop", "axle": "front", "fraction": 0.5,
       "start": {"when": "plant.theta_h", "above": 1.0}}], "faults[0].start.when", "not a signal"),
    ([{"type": "assist_loss", "start": {"when": "vehicle.a_y", "above": 1.0, "below": 2.0}}], "faults[0].start",
     "exactly one of"),
    ([{"type": "assist_loss", "start": {"when": "vehicle.a_y", "above": "high"}}], "faults[0].start.above",
     "finite number"),
    ([{"type": "assist_loss", "start": {"when": "vehicle.a_y", "above": 1.0, "after": 9.0}}],
     "faults[0].start.after", "not before the end"),
    ([{"type": "assist_loss", "start": {"when": "vehicle.a_y", "over": 1.0}}], "faults[0].start.over",
     "unknown key"),
    ({"type": "assist_loss"}, "faults", "expected a list"),
])
def test_a_bad_fault_definition_is_refused_naming_file_key_and_reason(tmp_path, faults, key, reason):
    path = with_faults(tmp_path, faults)
    with pytest.raises(ParameterError, match=re.escape(f"{path}: {key}: ") + ".*" + re.escape(reason)) as caught:
        load_scenario(path)
    assert caught.value.key == key and reason in caught.value.reason, str(caught.value)
    proc = run_python_m("eps_sim.cli", "batch", path, "--out", tmp_path / "o", timeout=120)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert str(path) in proc.stderr and key in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "o").exists()


def test_faulted_variants_run_alone_in_a_sweep():
    with pytest.raises(NotVectorisable, match="faults"):
        VariantEngine([load_scenario(ASSIST_LOSS), load_scenario(ASSIST_LOSS)])


@pytest.mark.ros
def test_a_faulted_ros_run_equals_the_faulted_batch_run(tmp_path):
    """The faults act in the plant and vehicle parts, which the nodes step as the batch engine does (the bus,
    the power stage, the torque sensor, the column's and the tyres' parameters): the recorded bag carries the
    batch trajectory, field by field (every node its own process). The conditional start on a_y makes the
    plant take /vehicle/imu; the speed-signal fault makes the vehicle publish /vehicle/speed_signal, which the
    controller then reads instead of the odometry."""
    from helpers import isolated_env

    from eps_sim.analysis.signals import load_signals
    from eps_sim.runner import run_scenario
    path = with_faults(tmp_path, [{"type": "assist_ramp_down", "start": {"time": 0.5}, "ramp_time": 0.3},
                                  {"type": "command_drop", "start": {"time": 0.2}, "probability": 0.2, "seed": 3},
                                  {"type": "torque_sensor_noise", "start": {"time": 0.1}, "std": 0.1, "seed": 4},
                                  {"type": "torsion_bar_stiffness_change", "start": {"time": 0.3}, "fraction": 0.8},
                                  {"type": "cornering_stiffness_drop", "start": {"time": 0.4}, "axle": "rear",
                                   "fraction": 0.8},
                                  {"type": "assist_limit", "start": {"when": "vehicle.a_y", "above": 1.5},
                                   "fraction": 0.7},
                                  {"type": "vehicle_speed_lost", "start": {"time": 0.8}}],
                       timing={"dt": 0.001, "duration": 1.0}, driver=WEAVE, initial=None)
    scenario = load_scenario(path)
    batch = BatchEngine(scenario).run()
    result = run_scenario(scenario, tmp_path / "run", env=isolated_env(), wall_timeout_s=180, composition="processes")
    assert result.returncode == 0, result.message
    recorded = load_signals(tmp_path / "run" / "bag")
    compared = [name for name in recorded.signals if name in batch.signals]
    assert "plant.motor_current" in compared and len(compared) > 30
    # /eps/faults: the bit mask of the EPS faults active in each step (the tyre fault, bit 4, is not one)
    mask = recorded.signals["plant.active_faults"]
    t = recorded.time
    bits = {i: ((mask.astype(np.int64) >> i) & 1).astype(bool) for i in range(6)}
    k_limit = int(np.argmax(bits[5]))
    assert k_limit > 0 and recorded.signals["vehicle.a_y"][k_limit - 1] > 1.5 >= recorded.signals["vehicle.a_y"][k_limit - 2]
    for i, start in ((0, 0.5), (1, 0.2), (2, 0.1), (3, 0.3)):
        np.testing.assert_array_equal(bits[i], t - 0.001 >= start - 1e-9, err_msg=f"fault {i}")
    assert not bits[4].any() and bits[5][k_limit:].all() and not bits[5][:k_limit].any()
    # /vehicle/faults: the vehicle's (the rear tyres from 0.4 s: bit 4; the speed signal lost from 0.8 s: bit 6)
    vehicle_mask = recorded.signals["vehicle.active_faults"].astype(np.int64)
    acting = {start: (t - 0.001 >= start - 1e-9).astype(np.int64) for start in (0.4, 0.8)}
    np.testing.assert_array_equal(vehicle_mask, (acting[0.4] << 4) | (acting[0.8] << 6))
    assert not ((mask.astype(np.int64) >> 6) & 1).any()
    for name in compared:
        if name in ("vehicle.phi", "vehicle.psi"):      # read back through the odometry's quaternion
            np.testing.assert_allclose(recorded.signals[name], batch[name], rtol=0, atol=1e-12, err_msg=name)
        else:
            assert np.array_equal(recorded.signals[name], batch[name]), name


# ------------------------------------------------------------------ eps-sim faults: what each fault does
def faults_cli(*args) -> subprocess.CompletedProcess:
    return run_python_m("eps_sim.cli", "faults", *args, timeout=300)


def test_eps_sim_faults_measures_each_fault_against_the_fault_free_run(tmp_path, fault_free):
    """Two faults of one scenario, each run alone: the table's figures are those of the two batch runs
    taken by hand (the handwheel-torque step over 2 s, the deviations within 0.5/1/2 s of the start)."""
    import csv
    import json
    faults = [{"type": "assist_loss", "start": {"time": 2.0}},
              {"type": "assist_limit", "start": {"time": 1.0}, "duration": 1.5, "fraction": 0.5}]
    path = with_faults(tmp_path, faults)
    proc = faults_cli(path, "--out", tmp_path / "out")
    assert proc.returncode == 0, proc.stderr
    assert "0_assist_loss: from 2 s: handwheel torque step 3.312 N*m" in proc.stdout
    doc = json.loads((tmp_path / "out" / "faults.json").read_text())
    assert [f["name"] for f in doc["faults"]] == ["0_assist_loss", "1_assist_limit"] and doc["engine"] == "batch"
    loss = run(with_faults(tmp_path, faults[:1], "loss.yaml"))
    first = 2000                                              # t = 2.000 s, the fault's start
    step = np.max(np.abs(loss["plant.handwheel_torque"][first:first + 2001]
                         - fault_free["plant.handwheel_torque"][first:first + 2001]))
    metrics = doc["faults"][0]["metrics"]
    assert metrics["handwheel_torque_step_Nm"] == pytest.approx(step, rel=1e-12) and 3.0 < step < 3.5
    for deviation, seconds in zip(metrics["deviations"], (0.5, 1.0, 2.0)):
        w = slice(first, first + int(seconds * 1000) + 1)
        assert deviation["window_s"] == pytest.approx(seconds)
        assert deviation["yaw_rate_deg_s"] == pytest.approx(
            np.degrees(np.max(np.abs(loss["vehicle.r"][w] - fault_free["vehicle.r"][w]))), rel=1e-12)
        assert deviation["lateral_position_m"] == pytest.approx(
            np.max(np.abs(loss["vehicle.y"][w] - fault_free["vehicle.y"][w])), rel=1e-12)
    yaw = [d["yaw_rate_deg_s"] for d in metrics["deviations"]]
    assert yaw == sorted(yaw) and yaw[0] > 0.1                # the car turns less: deviations grow with the window
    rows = list(csv.DictReader(open(tmp_path / "out" / "faults.csv", encoding="utf-8")))
    assert [r["type"] for r in rows] == ["assist_loss", "assist_limit"]
    assert float(rows[1]["start_s"]) == 1.0 and float(rows[1]["handwheel_torque_step_Nm"]) > 0.5
    assert all((tmp_path / "out" / f"{f['name']}.png").stat().st_size > 10_000 for f in doc["faults"])


def test_eps_sim_faults_writes_one_page_of_the_table_the_criterion_the_verdicts_and_the_plots(tmp_path):
    """faults.md: a row a fault with faults.json's figures, the criterion's classes from its file, each
    fault's steering-limit verdicts, and a link to each plot it wrote; a supervised run's safe state too."""
    import json
    import re
    from eps_sim import paths
    from eps_sim.analysis.controllability import load_criterion
    faults = [{"type": "assist_loss", "start": {"time": 2.0}},
              {"type": "assist_limit", "start": {"time": 1.0}, "duration": 1.5, "fraction": 0.5}]
    out = tmp_path / "out"
    proc = faults_cli(with_faults(tmp_path, faults), "--out", out)
    assert proc.returncode == 0 and f"{out / 'faults.md'}" in proc.stdout, proc.stderr
    page = (out / "faults.md").read_text(encoding="utf-8")
    doc = json.loads((out / "faults.json").read_text())
    rows = {line.split(" | ")[0].lstrip("| "): line.split(" | ") for line in page.splitlines()
            if line.startswith("| 0_") or line.startswith("| 1_")}
    assert sorted(rows) == ["0_assist_loss", "1_assist_limit"], page
    for result in doc["faults"]:
        row, m = rows[result["name"]], result["metrics"]
        assert float(row[3]) == pytest.approx(m["handwheel_torque_step_Nm"], abs=5e-4)
        assert [float(v) for v in row[6].split(" / ")] == pytest.approx(
            [d["lateral_position_m"] for d in m["deviations"]], abs=5e-4)
        assert row[8] == ("pass" if m["steering_limits"]["passed"] else "FAIL")
        assert row[9].rstrip(" |") == result["controllability"]["class"]
        assert f"![{result['name']}]({result['name']}.png)" in page and (out / f"{result['name']}.png").is_file()
    criterion = load_criterion(doc["controllability_criterion"])
    for name in ("C0", "C1", "C2"):
        limits = getattr(criterion, name)
        assert f"| {name} | ≤ {limits.lateral_deviation:g} | ≤ {limits.handwheel_torque_step:g} |" in page
    verdicts = re.findall(r"^- (lateral acceleration|lateral jerk|override effort): .*: (pass|\*\*FAIL\*\*)$", page,
                          re.MULTILINE)
    assert len(verdicts) == 6, page                        # three limits a fault
    supervised = tmp_path / "supervised"
    proc = faults_cli(paths.config_dir() / "scenarios" / "supervised_assist_loss.yaml", "--out", supervised)
    assert proc.returncode == 0, proc.stderr
    safe = json.loads((supervised / "faults.json").read_text())["faults"][0]["metrics"]["time_to_safe_state_s"]
    row = next(line for line in (supervised / "faults.md").read_text().splitlines() if line.startswith("| 0_"))
    assert safe is not None and row.split(" | ")[7] == f"{safe:.3f}", row


def analyze_cli(*args) -> subprocess.CompletedProcess:
    return run_python_m("eps_sim.cli", "analyze", *args, timeout=300)


def test_analyze_finds_each_fault_of_a_run_and_against_the_fault_free_run_gives_the_figures_of_eps_sim_faults(
        tmp_path):
    """eps-sim analyze of a faulted run: when each fault acted (a timed one with its end, a conditional one
    at the step its condition held, one whose condition never held) and the torque step the driver felt
    against the torque before it (by hand); with --fault-free the figures and class of eps-sim faults,
    equal; --fault-free for a run without faults is one line."""
    import json
    faults = [{"type": "assist_loss", "start": {"time": 2.0}, "duration": 1.0},
              {"type": "assist_limit", "start": {"when": "vehicle.a_y", "above": 50.0}, "fraction": 0.5}]
    path = with_faults(tmp_path, faults)
    assert faults_cli(path, "--out", tmp_path / "faults").returncode == 0
    expected = json.loads((tmp_path / "faults" / "faults.json").read_text())["faults"]
    for name, scenario in (("faulted", path), ("free", tmp_path / "faults" / "scenarios" / "fault_free.yaml")):
        assert run_python_m("eps_sim.cli", "batch", scenario, "--out", tmp_path / name).returncode == 0
    faulted, free = tmp_path / "faulted" / "trajectory.npz", tmp_path / "free" / "trajectory.npz"
    alone = analyze_cli(faulted, "--out", tmp_path / "alone")
    assert alone.returncode == 0, alone.stderr
    assert "faults: 0 assist_loss from 2 s to 3 s: handwheel torque step 3.3" in alone.stdout, alone.stdout
    assert "faults: 1 assist_limit: not started" in alone.stdout
    found = json.loads((tmp_path / "alone" / "metrics.json").read_text())["metrics"]["faults"]["faults"]
    assert [(f["start_s"], f["end_s"], f["started"]) for f in found] == [(2.0, 3.0, True), (None, None, False)]
    torque = run(path)["plant.handwheel_torque"]
    assert found[0]["handwheel_torque_step_Nm"] == pytest.approx(np.max(np.abs(torque[2000:4001] - torque[1999])),
                                                                 rel=1e-12)
    assert "faults.png" in json.loads((tmp_path / "alone" / "metrics.json").read_text())["plots"]
    against = analyze_cli(faulted, "--fault-free", free, "--out", tmp_path / "against")
    assert against.returncode == 0, against.stderr
    got = json.loads((tmp_path / "against" / "metrics.json").read_text())["metrics"]["faults"]["faults"][0]
    want = expected[0]["metrics"]
    for key in ("handwheel_torque_step_Nm", "handwheel_torque_rate_max_Nm_s", "deviations"):
        assert got[key] == want[key], key
    assert got["controllability"]["class"] == expected[0]["controllability"]["class"]
    assert f"C{got['controllability']['class'][-1]} (lane_margin)" in against.stdout
    refused = analyze_cli(free, "--fault-free", free, "--out", tmp_path / "refused")
    assert refused.returncode == 2 and refused.stderr.count("\n") == 1 and "the run has no faults" in refused.stderr
    refused = analyze_cli(faulted, "--fault-free", faulted, "--out", tmp_path / "refused")
    assert refused.returncode == 2 and refused.stderr.count("\n") == 1, refused.stderr
    assert "not a fault-free run: its fault 0 (assist_loss) acted from 2 s" in refused.stderr
    refused = analyze_cli(faulted, "--controllability", tmp_path / "faults" / "faults.json", "--out", tmp_path / "refused")
    assert refused.returncode == 2 and "give --fault-free RUN too" in refused.stderr, refused.stderr
    assert not (tmp_path / "refused").exists()


def test_the_spans_of_a_recordings_faults_are_read_from_its_masks_bit_by_bit():
    """Bit i of /eps/faults or /vehicle/faults set in step k: faults[i] acted over [t_k-1, t_k]. A plant fault
    from step 101 to 200 and a vehicle fault from step 151 to the end, in a recording without the
    handwheel torque: the spans, and no torque figures (not a KeyError)."""
    from eps_sim.analysis.fault_reaction import fault_metrics
    from eps_sim.analysis.signals import RunSignals
    time = np.arange(301) * 1e-3
    plant, vehicle = np.zeros(301), np.zeros(301)
    plant[101:201] = 1.0                       # bit 0
    vehicle[151:] = 2.0                        # bit 1
    run = RunSignals(source="recording", kind="bag", time=time, dt=1e-3,
                     signals={"plant.active_faults": plant, "vehicle.active_faults": vehicle},
                     scenario={"faults": [{"type": "assist_loss"}, {"type": "cornering_stiffness_drop"},
                                          {"type": "assist_limit"}]})
    found = fault_metrics(run)["faults"]
    assert [(f["fault"], f["type"], f["start_s"], f["end_s"], f["started"]) for f in found] == [
        (0, "assist_loss", 0.1, 0.2, True), (1, "cornering_stiffness_drop", 0.15, None, True),
        (2, "assist_limit", None, None, False)]
    assert "handwheel_torque_step_Nm" not in found[0] and found[0]["handwheel_torque_step_against"] is None


@pytest.mark.ros
def test_analyze_of_a_recorded_faulted_run_reads_the_faults_from_the_bag_as_the_batch_engine_measures_them(tmp_path):
    """The bags of a faulted and a fault-free eps-sim run: the faults' spans from /eps/faults, and the
    figures against the fault-free bag equal those eps-sim faults measures in the batch engine."""
    import json
    from helpers import isolated_env
    faults = [{"type": "assist_loss", "start": {"time": 2.0}, "duration": 1.0}]
    path = with_faults(tmp_path, faults)
    assert faults_cli(path, "--out", tmp_path / "faults").returncode == 0
    want = json.loads((tmp_path / "faults" / "faults.json").read_text())["faults"][0]["metrics"]
    env = isolated_env()
    for name, scenario in (("faulted", path), ("free", tmp_path / "faults" / "scenarios" / "fault_free.yaml")):
        proc = subprocess.run([sys.executable, "-m", "eps_sim.cli", "-q", "run", str(scenario), "--out",
                               str(tmp_path / name)], capture_output=True, text=True, env=env, timeout=300)
        assert proc.returncode == 0, proc.stderr
    proc = analyze_cli(tmp_path / "faulted" / "bag", "--fault-free", tmp_path / "free" / "bag", "--out",
                       tmp_path / "out")
    assert proc.returncode == 0, proc.stderr
    got = json.loads((tmp_path / "out" / "metrics.json").read_text())["metrics"]["faults"]["faults"][0]
    assert (got["from"], got["start_s"], got["end_s"]) == ("bag", 2.0, 3.0)
    for key in ("handwheel_torque_step_Nm", "handwheel_torque_rate_max_Nm_s", "deviations"):
        assert got[key] == want[key], key


def test_eps_sim_faults_refuses_a_scenario_without_faults_and_a_bad_out(tmp_path):
    plain = with_faults(tmp_path, None)
    proc = faults_cli(plain, "--out", tmp_path / "out")
    assert proc.returncode == 2 and "faults: the scenario has no faults to run" in proc.stderr, proc.stderr
    (tmp_path / "file").write_text("x")
    proc = faults_cli(ASSIST_LOSS, "--out", tmp_path / "file")
    assert proc.returncode == 2 and "exists and is not a directory" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr


@pytest.mark.ros
def test_eps_sim_faults_through_the_simulator_gives_the_batch_figures(tmp_path):
    import json

    from helpers import isolated_env
    path = with_faults(tmp_path, [{"type": "assist_ramp_down", "start": {"time": 0.4}, "ramp_time": 0.2},
                                  {"type": "assist_limit", "fraction": 0.5,
                                   "start": {"when": "vehicle.a_y", "above": 3.0, "after": 0.6}}],
                       timing={"dt": 0.001, "duration": 1.2})
    batch = faults_cli(path, "--out", tmp_path / "batch")
    ros = subprocess.run([sys.executable, "-m", "eps_sim.cli", "faults", str(path), "--out", str(tmp_path / "ros"),
                          "--ros"], capture_output=True, text=True, timeout=300, env=isolated_env())
    assert batch.returncode == 0 and ros.returncode == 0, ros.stderr
    a, b = (json.loads((tmp_path / d / "faults.json").read_text()) for d in ("batch", "ros"))
    assert b["engine"] == "ros" and a["faults"][0]["metrics"]["handwheel_torque_step_Nm"] > 0.5
    assert a["faults"][0]["metrics"] == b["faults"][0]["metrics"]     # the same runs, bit for bit
    assert a["faults"][1]["metrics"]["start_s"] == pytest.approx(0.6)   # (the steady turn: a_y 3.7 m/s^2)
    assert a["faults"][1]["metrics"] == b["faults"][1]["metrics"]     # the start found in the bag's signals


def test_eps_sim_faults_reports_a_condition_that_never_held(tmp_path):
    path = with_faults(tmp_path, [{"type": "assist_loss", "start": {"time": 1.0}},
                                  {"type": "assist_loss", "start": {"when": "vehicle.a_y", "above": 50.0}}],
                       timing={"dt": 0.001, "duration": 2.0})
    proc = faults_cli(path, "--out", tmp_path / "out")
    assert proc.returncode == 0, proc.stderr
    assert "1_assist_loss: not started (its condition never held)" in proc.stdout
    assert "0_assist_loss: from 1 s:" in proc.stdout
    rows = (tmp_path / "out" / "faults.csv").read_text().splitlines()
    assert rows[2].split(",")[:4] == ["1_assist_loss", "assist_loss", "", "not started"]


def test_a_fault_matrix_runs_every_start_and_speed_against_its_own_fault_free_run(tmp_path):
    """--start-times 1,2 --speeds 15,25: four results; the one at 2 s and 25 m/s is, figure for figure, the
    reaction of the two batch runs made by hand at 25 m/s; in the steady turn the start does not matter."""
    import json

    from eps_sim.analysis.fault_reaction import reaction
    proc = faults_cli(ASSIST_LOSS, "--out", tmp_path / "out", "--start-times", "1,2", "--speeds", "15,25")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((tmp_path / "out" / "faults.json").read_text())
    rows = {(r["start_time_s"], r["speed_m_s"]): r["metrics"] for r in summary["faults"]}
    assert sorted(rows) == [(1.0, 15.0), (1.0, 25.0), (2.0, 15.0), (2.0, 25.0)]
    at = {"driver.speed.value": 25.0}
    free = BatchEngine(load_scenario(with_faults(tmp_path, None, "free.yaml"), parameter_overrides=at)).run()
    faulted = BatchEngine(load_scenario(ASSIST_LOSS, parameter_overrides=at)).run()
    names = ("plant.handwheel_torque", "plant.motor_current", "vehicle.r", "vehicle.y")
    by_hand = reaction({n: free[n] for n in names}, {n: faulted[n] for n in names}, faulted.time, 2.0)
    limits = rows[(2.0, 25.0)].pop("steering_limits")
    assert rows[(2.0, 25.0)] == json.loads(json.dumps(by_hand))
    # the limits over [t_f, end]: the faulted turn at 25 m/s is above 3 m/s^2 (its a_y, filtered from 2 s on)
    assert limits["lateral_acceleration"]["passed"] is False and limits["lateral_acceleration"]["at_s"] >= 2.0
    assert set(limits) == {"lateral_acceleration", "lateral_jerk", "override_effort", "passed"}
    for speed in (15.0, 25.0):
        assert rows[(1.0, speed)]["handwheel_torque_step_Nm"] == pytest.approx(
            rows[(2.0, speed)]["handwheel_torque_step_Nm"], rel=1e-9)
    assert rows[(2.0, 25.0)]["handwheel_torque_step_Nm"] > 2 * rows[(2.0, 15.0)]["handwheel_torque_step_Nm"]
    assert (tmp_path / "out" / "0_assist_loss_matrix.png").is_file()
    assert len((tmp_path / "out" / "faults.csv").read_text().splitlines()) == 5


def test_a_fault_matrix_on_worker_processes_or_a_dask_cluster_gives_the_results_of_one_process(tmp_path):
    """The matrix's batch runs on the sweep's workers (--jobs 2, a Dask LocalCluster of two worker
    processes): faults.json and faults.csv as in one process (--jobs 1), figure for figure."""
    import json

    distributed = pytest.importorskip("distributed")
    from eps_sim.analysis.fault_reaction import run_faults
    short = write_variant(ASSIST_LOSS, tmp_path, file_name="assist_loss_short.yaml", timing={"duration": 3.0})
    matrix = {"start_times": [1.0, 2.0], "speeds": [15.0, 25.0]}
    alone = run_faults(short, tmp_path / "one", jobs=1, **matrix)
    on_workers = run_faults(short, tmp_path / "two", jobs=2, **matrix)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        on_cluster = run_faults(short, tmp_path / "dask", scheduler=cluster.scheduler_address, **matrix)
    assert len(alone["faults"]) == 4 and all(r["started"] for r in alone["faults"])
    for other, where in ((on_workers, "two"), (on_cluster, "dask")):
        assert json.dumps(other["faults"]) == json.dumps(alone["faults"]), where
        assert (tmp_path / where / "faults.csv").read_bytes() == (tmp_path / "one" / "faults.csv").read_bytes()


@pytest.mark.parametrize("args, line", [
    (("--ros", "--jobs", "2"), "eps-sim faults: error: --ros runs through the simulator one run after another; "
                               "--jobs and --scheduler are for the batch engine\n"),
    (("--scheduler", "tcp://127.0.0.1:9", "--scheduler-timeout", "0.5"),
     "eps-sim faults: error: --scheduler tcp://127.0.0.1:9: "),
], ids=["ros-with-jobs", "no-scheduler"])
def test_where_the_runs_go_is_refused_in_one_line(tmp_path, args, line):
    proc = faults_cli(ASSIST_LOSS, "--out", tmp_path / "out", *args)
    assert proc.returncode == 2 and proc.stderr.startswith(line) and proc.stderr.count("\n") == 1, proc.stderr


@pytest.mark.parametrize("option, value, reason", [
    ("--start-times", "9", "--start-times: 9 s is not in [0, 5) s"),
    ("--speeds", "0.01", "--speeds: 0.01 m/s: driver.speed.value"),
])
def test_a_bad_fault_matrix_is_one_error_line(tmp_path, option, value, reason):
    proc = faults_cli(ASSIST_LOSS, "--out", tmp_path / "out", option, value)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1 and reason in proc.stderr, proc.stderr


def test_one_shipped_example_per_fault_type_and_each_changes_the_run(tmp_path):
    """Each example of config/scenarios/faults has one fault and is named after it, every fault type has one,
    and each changes the run: its handwheel-torque step against the fault-free run (eps-sim faults' figure,
    fault_reaction.reaction) is above 0.01 N*m. Each example runs as shipped up to 0.5 s after its fault's
    start (a copy with that duration in tmp_path; the step is then taken over those 0.5 s of its 2 s window,
    and a run's first 0.5 s after the start are the same steps whatever its end), against the fault-free run
    of the copy, made once for the examples that differ in their fault only."""
    from eps_sim import paths
    from eps_sim.analysis.fault_reaction import NEEDED, reaction, started_at
    from eps_sim.faults import FAULT_TYPES
    examples = sorted((REPO / "config" / "scenarios" / "faults").glob("*.yaml"))
    kinds, free_runs = {}, {}
    for path in examples:
        faults = load_scenario(path).faults
        assert len(faults) == 1 and path.stem == faults[0].type, path.name      # named after its fault
        kinds[faults[0].type] = path
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
        for key in ("vehicle", "controller"):
            data[key] = str(paths.resolve(data[key], path).resolve())
        if faults[0].condition is None:          # (a conditional start: the whole run)
            data["timing"]["duration"] = {"value": faults[0].start + 0.5, "unit": "s"}
        copy = tmp_path / path.name
        copy.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
        free = {key: value for key, value in data.items() if key != "faults"}
        same = yaml.safe_dump({key: value for key, value in free.items() if key not in ("name", "description")})
        if same not in free_runs:
            free_path = tmp_path / f"fault_free_{len(free_runs)}.yaml"
            free_path.write_text(yaml.safe_dump(free, sort_keys=False), encoding="utf-8")
            free_runs[same] = run(free_path)
        fault_free, faulted = free_runs[same], run(copy)
        start = started_at(load_scenario(copy).faults[0], faulted.time, faulted.signals)
        figures = reaction({n: fault_free[n] for n in NEEDED}, {n: faulted[n] for n in NEEDED}, faulted.time, start)
        assert figures["handwheel_torque_step_Nm"] > 0.01, path.name
    assert set(kinds) == set(FAULT_TYPES)


def test_a_worker_killed_during_the_fault_runs_is_one_error(tmp_path, monkeypatch):
    """A batch worker of `eps-sim faults --jobs 2` killed (kill -9, the OOM killer) takes the pool with it:
    one error saying so and how to go on (the CLI prints RuntimeErrors on one line, exit 2), no traceback."""
    import functools
    import os
    import signal as signals
    from eps_sim.analysis import fault_reaction
    short = write_variant(ASSIST_LOSS, tmp_path, file_name="assist_loss_short.yaml", timing={"duration": 3.0})
    run = fault_reaction.batch_signals

    @functools.wraps(run)
    def dies(path, needed):
        os.kill(os.getpid(), signals.SIGKILL)
    monkeypatch.setattr(fault_reaction, "batch_signals", dies)
    with pytest.raises(RuntimeError, match=r"^a worker process died \(killed, or out of memory\) before the runs were "
                                           r"done: run again \(--jobs 1 runs them in this process\)$"):
        fault_reaction.run_faults(short, tmp_path / "out", jobs=2)


def test_a_dask_scheduler_lost_during_the_fault_runs_is_one_error(tmp_path, monkeypatch):
    """`eps-sim faults --scheduler` whose scheduler is lost (its futures cancelled, as distributed's client
    cancels them when the connection goes): one error naming the scheduler (the CLI's one line, exit 2).
    The cluster here is a stand-in whose futures fail that way."""
    from concurrent.futures import CancelledError, Future
    from eps_sim.analysis import fault_reaction
    from eps_sim.sweep import run as sweep_run

    class LostScheduler:
        LOST = (CancelledError,)         # what its futures raise, as DaskWorkers.LOST holds

        def __init__(self, address, timeout_s):
            self.jobs = 2

        def submit(self, *args):
            future = Future()
            future.set_exception(CancelledError("scheduler-connection-lost"))
            return future

        def close(self, cancel):
            pass
    monkeypatch.setattr(sweep_run, "DaskWorkers", LostScheduler)
    short = write_variant(ASSIST_LOSS, tmp_path, file_name="assist_loss_short.yaml", timing={"duration": 3.0})
    with pytest.raises(RuntimeError, match=r"^--scheduler tcp://10\.0\.0\.1:8786: the scheduler was lost before the "
                                           r"runs were done: run again$"):
        fault_reaction.run_faults(short, tmp_path / "out", scheduler="tcp://10.0.0.1:8786")
