"""EPS supervision (eps_sim.control.supervision, a controller file's ``supervision:``): the winding-temperature
estimate against its closed form, each monitor tripping at the step a hand count gives, the safe state's
ramp, a fault-free run untouched, the states on /eps/status equal to the batch run's, bad sections refused."""
from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from eps_sim.batch.engine import BatchEngine
from eps_sim.batch.variants import NotVectorisable, VariantEngine
from eps_sim.control import load_assist_params
from eps_sim.control.supervision import (CURRENT_TRACKING, DERATING, NORMAL, RAMPING_OUT, SAFE_STATE,
                                         TORQUE_SENSOR_MISMATCH, TORQUE_SENSOR_RANGE, TORQUE_SENSOR_RATE, Supervisor)
from eps_sim.params.errors import ParameterError
from eps_sim.scenario import load_scenario

from helpers import REPO, fault_scenario, run_python_m

SUPERVISED = REPO / "config" / "controllers" / "column_eps_supervised.yaml"
DEFAULT = REPO / "config" / "controllers" / "column_eps_default.yaml"
START_STEP = 2001       # the first step of a fault at 2 s
DT = 0.001


def scenario_file(tmp_path: Path, faults, controller: Path = SUPERVISED, name: str = "s.yaml", **changes) -> Path:
    """The shipped 80 km/h steady turn with ``faults`` (None: none) and ``controller``."""
    return fault_scenario(tmp_path, faults, name, controller, **changes)


def run(path: Path):
    return BatchEngine(load_scenario(path)).run()


def params():
    return load_assist_params(SUPERVISED).supervision


def test_the_winding_temperature_follows_the_first_order_model_and_derates_the_assist():
    """Constant 60 A: T(t) = T_amb + R i^2 R_th (1 - exp(-t / (R_th C_th))) at every step (the exact step of
    the model), and the assist scale 1 - clip((T - T_start) / (T_end - T_start)) (1 - f_min) once it is hot."""
    supervision = params()
    thermal = supervision.thermal
    import dataclasses
    hot = dataclasses.replace(supervision, current_tracking=None, torque_sensor=None,
                              thermal=dataclasses.replace(thermal, ambient_temperature=100.0))
    watch = Supervisor(hot, motor_resistance=0.15, dt=DT)
    rise = 0.15 * 60.0 ** 2 * thermal.thermal_resistance
    tau = thermal.thermal_resistance * thermal.thermal_capacitance
    states, scales, temperatures = [], [], []
    for _ in range(60000):
        assert watch.step(10.0, 1.0, 60.0) == pytest.approx(10.0 * watch.assist_scale, rel=1e-15)
        states.append(watch.state)
        scales.append(watch.assist_scale)
        temperatures.append(watch.winding_temperature)
    t = DT * np.arange(1, 60001)
    np.testing.assert_allclose(temperatures, 100.0 + rise * (1.0 - np.exp(-t / tau)), rtol=1e-11)
    expected = 1.0 - np.clip((np.array(temperatures) - 110.0) / 40.0, 0.0, 1.0) * (1.0 - 0.3)
    np.testing.assert_allclose(scales, expected, rtol=1e-15)
    assert states[0] == NORMAL and states[-1] == DERATING and 0.3 < scales[-1] < 0.99


def test_a_lost_assist_trips_the_current_tracking_monitor_and_the_assist_ramps_out(tmp_path):
    """Assist lost at 2 s (plant step 2001 delivers 0 A): controller step 2002 is the first to measure it
    against the 6.1 A it sent in step 2000; 10 steps of debounce trip the monitor in step 2011; the scale
    then falls by dt / 0.2 s a step, to 0 (the safe state) in step 2011 + 199."""
    faulted = run(scenario_file(tmp_path, [{"type": "assist_loss", "start": {"time": 2.0}}]))
    state, tripped = faulted["controller.supervision_state"], faulted["controller.tripped_monitor"]
    scale, command = faulted["controller.assist_scale"], faulted["controller.motor_command"]
    trip = START_STEP + 10
    assert np.all(state[:trip] == NORMAL) and np.all(tripped[:trip] == 0.0)
    assert np.all(tripped[trip:] == CURRENT_TRACKING)
    k = np.arange(trip, trip + 199)
    np.testing.assert_allclose(scale[k], 1.0 - (k - trip + 1) * 0.005, rtol=0, atol=1e-12)
    assert np.all(state[k] == RAMPING_OUT) and np.all(state[trip + 199:] == SAFE_STATE)
    assert np.all(scale[trip + 199:] == 0.0) and np.all(command[trip + 199:] == 0.0)


def test_a_sensor_dropout_trips_the_rate_check_at_once_and_the_range_check_a_gross_offset(tmp_path):
    dropout = run(scenario_file(tmp_path, [{"type": "torque_sensor_dropout", "start": {"time": 2.0},
                                           "duration": 0.5}], name="a.yaml"))
    tripped = dropout["controller.tripped_monitor"]
    assert np.all(tripped[:START_STEP + 1] == 0.0) and np.all(tripped[START_STEP + 1:] == TORQUE_SENSOR_RATE)
    offset = run(scenario_file(tmp_path, [{"type": "torque_sensor_offset", "start": {"time": 2.0}, "offset": 19.0}],
                               name="b.yaml"))
    # 2.4 + 19 N*m is out of range, and the 19 N*m jump is too fast: the range check is named first
    assert offset["controller.tripped_monitor"][START_STEP + 1] == TORQUE_SENSOR_RANGE


def test_a_slow_drift_the_checks_cannot_see_passes(tmp_path):
    """One channel cannot tell a small offset from the driver: the monitors stay quiet (dual channel: not yet)."""
    faulted = run(scenario_file(tmp_path, [{"type": "torque_sensor_offset", "start": {"time": 2.0}, "offset": 0.3}]))
    assert np.all(faulted["controller.supervision_state"] == NORMAL)


def test_a_lost_second_channel_trips_the_channel_check_and_a_stuck_first_one_too(tmp_path):
    """The law reads channel 1, the check compares it with channel 2: channel 2 lost at 2 s reads 0 against
    2.4 N*m, tripped in the first controller step that sees it; channel 1 stuck in a weave parts from the
    true torque (channel 2) and trips once they are 0.5 N*m apart."""
    lost = run(scenario_file(tmp_path, [{"type": "torque_sensor_dropout", "start": {"time": 2.0}, "channel": 2}],
                             name="a.yaml"))
    assert np.all(lost["plant.torsion_bar_torque_2"][START_STEP:] == 0.0)
    assert np.array_equal(lost["plant.torsion_bar_torque"][:START_STEP], lost["plant.torsion_bar_torque_2"][:START_STEP])
    tripped = lost["controller.tripped_monitor"]
    assert np.all(tripped[:START_STEP + 1] == 0.0) and np.all(tripped[START_STEP + 1:] == TORQUE_SENSOR_MISMATCH)
    weave = {"mode": "angle", "speed": {"type": "constant", "value": 22.222},
             "manoeuvre": {"type": "sine", "amplitude": 0.4, "frequency": 0.7}}
    stuck = run(scenario_file(tmp_path, [{"type": "torque_sensor_stuck", "start": {"time": 1.0}, "channel": 1}],
                              name="b.yaml", driver=weave, initial=None))
    apart = np.abs(stuck["plant.torsion_bar_torque"] - stuck["plant.torsion_bar_torque_2"]) > 0.5
    k = int(np.argmax(apart))
    assert k > 1000 and np.all(stuck["controller.tripped_monitor"][:k + 1] == 0.0)
    assert stuck["controller.tripped_monitor"][k + 1] == TORQUE_SENSOR_MISMATCH    # one step later: its input


def test_a_fault_free_weave_from_rest_trips_nothing(tmp_path):
    """No false alarm: the robot's 0.7 Hz weave starting at full rate from rest (the torsion bar briefly at
    10 N*m) leaves every monitor quiet."""
    weave = {"mode": "angle", "speed": {"type": "constant", "value": 22.222},
             "manoeuvre": {"type": "sine", "amplitude": 0.4, "frequency": 0.7}}
    free = run(scenario_file(tmp_path, None, driver=weave, initial=None))
    assert np.max(np.abs(free["plant.torsion_bar_torque"])) > 9.0
    assert np.all(free["controller.supervision_state"] == NORMAL) and np.all(free["controller.assist_scale"] == 1.0)


def test_a_fault_of_the_second_channel_alone_leaves_an_unchecked_assist_alone(tmp_path):
    free = run(scenario_file(tmp_path, None, controller=DEFAULT, name="a.yaml"))
    faulted = run(scenario_file(tmp_path, [{"type": "torque_sensor_offset", "start": {"time": 2.0}, "offset": 1.0,
                                            "channel": "2"}], controller=DEFAULT, name="b.yaml"))
    for name in free.signals:
        if name != "plant.torsion_bar_torque_2":
            assert np.array_equal(faulted[name], free[name], equal_nan=True), name
    np.testing.assert_allclose(faulted["plant.torsion_bar_torque_2"][START_STEP:],
                               free["plant.torsion_bar_torque"][START_STEP:] + 1.0, rtol=1e-12)


def test_without_a_fault_the_supervised_controller_is_the_default_one(tmp_path):
    supervised = run(scenario_file(tmp_path, None, name="a.yaml"))
    plain = run(scenario_file(tmp_path, None, controller=DEFAULT, name="b.yaml"))
    for name in plain.signals:
        if name in ("controller.winding_temperature",):
            continue
        assert np.array_equal(supervised[name], plain[name], equal_nan=True), name
    assert np.all(supervised["controller.assist_scale"] == 1.0)
    assert 25.0 < supervised["controller.winding_temperature"][-1] < 26.0      # 6 A for 5 s: warm, not hot
    assert np.all(np.isnan(plain["controller.winding_temperature"]))          # no estimate without supervision


def test_supervised_variants_run_alone_in_a_sweep(tmp_path):
    scenario = load_scenario(scenario_file(tmp_path, None))
    with pytest.raises(NotVectorisable, match="supervision"):
        VariantEngine([scenario, scenario])


def controller_file(tmp_path: Path, **changes) -> Path:
    data = yaml.safe_load(SUPERVISED.read_text(encoding="utf-8"))
    data["extends"] = str(DEFAULT)
    for key, value in changes.items():
        target = data
        *parents, last = key.split(".")
        for parent in parents:
            target = target[parent]
        target[last] = value
    path = tmp_path / "controller.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


@pytest.mark.parametrize("changes, key, reason", [
    ({"output": "voltage"}, "supervision", "output: current"),
    ({"supervision.thermal.derating_end": 100.0}, "supervision.thermal", "must be above derating_start"),
    ({"supervision.safe_state.ramp_time": 0.0}, "supervision.safe_state.ramp_time", "> 0"),
    ({"supervision.current_tracking.gain": 1.0}, "supervision.current_tracking.gain", "unknown key"),
    ({"extends": "no_such_controller.yaml"}, "<file>", "no such file"),
])
def test_a_bad_supervision_section_is_refused_naming_file_key_and_reason(tmp_path, changes, key, reason):
    path = controller_file(tmp_path, **changes)
    with pytest.raises(ParameterError, match=re.escape(f": {key}: ") + ".*" + re.escape(reason)) as caught:
        load_assist_params(path)
    assert caught.value.key == key and reason in caught.value.reason, str(caught.value)


def test_extends_takes_the_base_files_keys_and_this_files_replace_them():
    supervised, default = load_assist_params(SUPERVISED), load_assist_params(DEFAULT)
    assert supervised.boost_curve == default.boost_curve and supervised.current_limit == default.current_limit
    assert supervised.name == "column_eps_supervised" and default.supervision is None


def test_eps_sim_faults_reports_the_time_to_the_safe_state(tmp_path):
    path = scenario_file(tmp_path, [{"type": "assist_loss", "start": {"time": 2.0}}])
    proc = run_python_m("eps_sim.cli", "faults", path, "--out", tmp_path / "out", timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "safe state 210 ms after the start" in proc.stdout        # trip at 2.010 s + 0.2 s of ramp
    import json
    summary = json.loads((tmp_path / "out" / "faults.json").read_text())
    assert summary["faults"][0]["metrics"]["time_to_safe_state_s"] == pytest.approx(0.210)


@pytest.mark.ros
def test_the_supervision_states_on_eps_status_equal_the_batch_run(tmp_path):
    """A supervised ROS run with a lost assist records /eps/status, and every recorded signal, the
    supervision's included, is the batch run's."""
    from helpers import isolated_env

    from eps_sim.analysis.signals import load_signals
    from eps_sim.runner import run_scenario
    path = scenario_file(tmp_path, [{"type": "assist_loss", "start": {"time": 0.5}}],
                         timing={"dt": 0.001, "duration": 1.0})
    scenario = load_scenario(path)
    batch = BatchEngine(scenario).run()
    result = run_scenario(scenario, tmp_path / "run", env=isolated_env(), wall_timeout_s=180, composition="processes")
    assert result.returncode == 0, result.message
    recorded = load_signals(tmp_path / "run" / "bag")
    assert "/eps/status" in recorded.topics and "/steering/torque_sensor_2" in recorded.topics
    for name in ("controller.supervision_state", "controller.tripped_monitor", "controller.assist_scale",
                 "controller.winding_temperature", "plant.motor_current", "plant.handwheel_torque",
                 "plant.torsion_bar_torque_2"):
        assert np.array_equal(recorded.signals[name], batch[name]), name
    assert recorded.signals["controller.supervision_state"][-1] == SAFE_STATE
    assert math.isfinite(recorded.signals["controller.winding_temperature"][-1])


def test_the_recorder_waits_for_eps_status_only_when_the_built_in_controller_publishes_it(tmp_path):
    """A supervised scenario records /eps/status by default; run with an external controller in the built-in's
    place, the recorder is not told to wait for it (only the built-in one is sure to publish it)."""
    from eps_sim.nodes import topics
    from eps_sim.runner import run_plan
    scenario = load_scenario(scenario_file(tmp_path, [{"type": "assist_loss", "start": {"time": 2.0}}]))
    assert {"/eps/status", "/eps/faults", "/steering/torque_sensor_2"} <= set(topics.run_topics(scenario))
    plan = run_plan(scenario, tmp_path / "out", participants=("driver_input", "steering_plant", "vehicle_body"),
                    extra_required=[topics.MOTOR_COMMAND], composition="processes")     # as the launch file does
    (recorder,) = [p for p in plan.processes if p.name == "recorder"]
    (listed,) = [a for a in recorder.arguments if a.startswith("topics:=")]
    assert "/eps/status" not in listed and "/eps/faults" in listed and "/steering/torque_sensor_2" in listed
    assert "/eps/assist_torque" not in listed and "/eps/motor_command" in listed     # the rule asks the command only
    assert "topic_regex:=^(/eps/assist_torque|/eps/status)$" in recorder.arguments   # recorded if they come
    builtin = run_plan(scenario, tmp_path / "out", composition="processes")
    (recorder,) = [p for p in builtin.processes if p.name == "recorder"]
    assert not [a for a in recorder.arguments if a.startswith("topics:=")]        # its default: run_topics
