"""eps-sim fit / validate from foreign bags (rosbags-written, other topics and units), the table
manoeuvre that replays recorded inputs, the known answers, and the one-line refusals."""
from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from eps_sim.batch.engine import BatchEngine
from eps_sim.driver import make_driver_config
from eps_sim.fit.known_answer import load_known_answer, record
from eps_sim.fit.problem import FitProblem
from eps_sim.fit.recordings import Segment
from eps_sim.fit.replay import SegmentReplay, base_with, write_base_scenario
from eps_sim.fit.signals import QUANTITIES
from eps_sim.fit.spec import load_spec
from eps_sim.params.errors import ParameterError
from eps_sim.params.vehicle import load_vehicle
from eps_sim.scenario import load_scenario, write_variant
from helpers import eps_sim

DATA = Path(__file__).parent / "data"
REPO = Path(__file__).resolve().parents[1]
SMALL_SPEC = DATA / "fit_small.yaml"
SMALL_ANSWER = DATA / "fit_small_recordings.yaml"


def refusal(proc: subprocess.CompletedProcess) -> str:
    """The one line a refused command prints (exit 2, no traceback)."""
    assert "Traceback" not in proc.stderr, proc.stderr
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    return lines[0]


@pytest.fixture(scope="module")
def small_bags(tmp_path_factory) -> Path:
    """The small known answer's bag (a 4 s step, mcap, written with rosbags) in a directory of its own."""
    out = tmp_path_factory.mktemp("fit_bags")
    record(load_known_answer(SMALL_ANSWER), out)
    return out


def spec_variant(tmp_path: Path, **changes) -> Path:
    """fit_small.yaml with top-level keys changed (its files by absolute path), as a file."""
    data = yaml.safe_load(SMALL_SPEC.read_text(encoding="utf-8"))
    data["vehicle"] = str(REPO / "config" / "vehicles" / "seed000_luo2020.yaml")
    data["controller"] = str(REPO / "config" / "controllers" / "column_eps_default.yaml")
    data.update(changes)
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


# ------------------------------------------------------------------ the table manoeuvre
def test_a_table_manoeuvre_is_its_breakpoints_at_their_times_and_its_slope_between():
    config = make_driver_config({"mode": "angle", "speed": {"type": "constant", "value": 20.0},
                                 "manoeuvre": {"type": "table", "time": [0.0, 1.0, 1.5],
                                               "value": {"value": [0.0, 0.0, 0.4], "unit": "rad"}}})
    table = config.manoeuvre
    assert [table.value(t) for t in (0.0, 1.0, 1.5, 9.0)] == [0.0, 0.0, 0.4, 0.4]
    assert table.value(1.25) == pytest.approx(0.2, abs=1e-15)
    assert [table.rate(t) for t in (0.5, 1.0, 1.2, 1.5)] == [0.0, pytest.approx(0.8), pytest.approx(0.8), 0.0]
    assert table.completion_time == 1.5


@pytest.mark.parametrize("manoeuvre, key, reason", [
    ({"type": "table", "time": [0.0, 1.0]}, "driver.manoeuvre.value", "missing"),
    ({"type": "table", "time": [0.0, 1.0], "value": [0.0]}, "driver.manoeuvre.value", "has 1 entries, time has 2"),
    ({"type": "table", "time": [0.0, 2.0, 1.0], "value": [0, 0, 0]}, "driver.manoeuvre.time[2]", "must be > the previous"),
    ({"type": "table", "time": [0.0, 1.0], "value": {"value": [0, 1], "unit": "N*m"}}, "driver.manoeuvre.value",
     "unit is 'N*m', expected 'rad'"),
    ({"type": "table", "time": [0.0, 1.0], "value": [0, 1], "amplitude": 1}, "driver.manoeuvre.amplitude", "unknown key"),
], ids=["no-value", "lengths", "decreasing", "unit", "unknown-key"])
def test_a_bad_table_manoeuvre_is_refused_naming_its_key(manoeuvre, key, reason):
    with pytest.raises(ParameterError, match=re.escape(reason)) as caught:
        make_driver_config({"mode": "angle", "speed": {"type": "constant", "value": 20.0}, "manoeuvre": manoeuvre},
                           "scenario.yaml")
    assert caught.value.key == key


# ------------------------------------------------------------------ the replay
def _source_run(tmp_path: Path):
    """A batch run driven by a coarse table (its rate is the segment slope, as the replay's is)."""
    scenario_path = write_variant(DATA / "fit_step.yaml", tmp_path, driver={
        "mode": "angle", "speed": {"type": "table", "time": [0.0, 2.0, 4.0], "speed": [20.0, 24.0, 24.0]},
        "manoeuvre": {"type": "table", "time": [0.0, 0.5, 0.65, 2.5, 2.8], "value": [0.0, 0.0, 0.3, 0.3, -0.1]}})
    scenario = load_scenario(scenario_path)
    return scenario, BatchEngine(scenario).run()


@pytest.mark.parametrize("inputs", [("handwheel_angle", "speed"), ("handwheel_angle", "speed", "motor_current")],
                         ids=["controller", "recorded-current"])
def test_replaying_a_runs_own_inputs_gives_its_outputs_again(tmp_path, inputs):
    scenario, source = _source_run(tmp_path)
    values = {name: np.asarray(source[q.simulated]) for name, q in QUANTITIES.items()}
    replay = SegmentReplay(Segment("run", "train", 0.0, values, scenario.timing.dt), inputs, "angle", "rest")
    base = write_base_scenario(tmp_path, "replay", scenario.vehicle_path, scenario.controller_path,
                               {"dof": "roll3dof", "linear": True}, scenario.timing.dt)
    replayed = replay.run(base_with(base, {}))
    for name in ("handwheel_angle", "torsion_bar_torque", "motor_current", "yaw_rate", "lateral_acceleration",
                 "roll_angle", "speed"):
        simulated = QUANTITIES[name].simulated
        np.testing.assert_allclose(replayed[simulated], source[simulated], rtol=1e-9,
                                   atol=1e-12 * np.abs(source[simulated]).max(), err_msg=name)
    if "motor_current" in inputs:   # the plant's current is the recorded one, step for step
        np.testing.assert_array_equal(replayed["plant.motor_current"][1:], source["plant.motor_current"][1:])
        assert np.isnan(replayed["controller.assist_torque"][1:]).all()


def test_a_torque_mode_replay_gives_the_runs_outputs_again(tmp_path):
    # the handwheel torque is held over the next step (as the speed): the replay commands it one step ahead
    scenario_path = write_variant(DATA / "fit_step.yaml", tmp_path, driver={
        "mode": "torque", "speed": {"type": "constant", "value": 22.222},
        "manoeuvre": {"type": "table", "time": [0.0, 0.5, 0.7, 4.0], "value": [0.0, 0.0, 2.5, 2.5]}})
    scenario = load_scenario(scenario_path)
    source = BatchEngine(scenario).run()
    values = {name: np.asarray(source[q.simulated]) for name, q in QUANTITIES.items()}
    replay = SegmentReplay(Segment("run", "train", 0.0, values, scenario.timing.dt), ("handwheel_torque", "speed"),
                           "torque", "rest")
    base = write_base_scenario(tmp_path, "replay", scenario.vehicle_path, scenario.controller_path,
                               {"dof": "roll3dof", "linear": True}, scenario.timing.dt)
    replayed = replay.run(base_with(base, {}))
    for name in ("handwheel_torque", "handwheel_angle", "torsion_bar_torque", "yaw_rate"):
        simulated = QUANTITIES[name].simulated
        np.testing.assert_allclose(replayed[simulated], source[simulated], rtol=1e-9,
                                   atol=1e-12 * np.abs(source[simulated]).max(), err_msg=name)


def test_a_noisy_recorded_speed_is_replayed_to_its_resolution(tmp_path):
    # a real car's speed differs every step: the replay rounds it (speed_resolution, default 0.01 m/s), so a
    # linear body takes a matrix exponential per distinct speed, not per step; the outputs barely move
    scenario, source = _source_run(tmp_path)
    values = {name: np.asarray(source[q.simulated]) for name, q in QUANTITIES.items()}
    values["speed"] = values["speed"] + np.random.default_rng(3).normal(0.0, 0.02, values["speed"].size)
    base = write_base_scenario(tmp_path, "replay", scenario.vehicle_path, scenario.controller_path,
                               {"dof": "roll3dof", "linear": True}, scenario.timing.dt)
    segment = Segment("run", "train", 0.0, values, scenario.timing.dt)
    rounded = SegmentReplay(segment, ("handwheel_angle", "speed"), "angle", "rest", 0.01).run(base_with(base, {}))
    exact = SegmentReplay(segment, ("handwheel_angle", "speed"), "angle", "rest", 0.0).run(base_with(base, {}))
    speeds = rounded["vehicle.speed"][1:]
    first = rounded["vehicle.speed"][1]        # (the speed of step 1 is the command of step 0)
    np.testing.assert_allclose(speeds - first, np.round((speeds - first) / 0.01) * 0.01, rtol=0, atol=1e-9)
    assert np.unique(speeds).size < 0.2 * np.unique(exact["vehicle.speed"]).size
    assert np.abs(speeds - exact["vehicle.speed"][1:]).max() <= 0.005 + 1e-12
    for name in ("plant.torsion_bar_torque", "vehicle.r", "vehicle.a_y"):
        np.testing.assert_allclose(rounded[name], exact[name], rtol=0, atol=1e-3 * np.abs(exact[name]).max())


def test_a_replay_that_would_change_the_inputs_would_be_seen(tmp_path):
    # the check above can fail: a replay one step late is far from the run
    scenario, source = _source_run(tmp_path)
    values = {name: np.asarray(source[q.simulated]) for name, q in QUANTITIES.items()}
    values["handwheel_angle"] = np.concatenate(([0.0], values["handwheel_angle"][:-1]))
    replay = SegmentReplay(Segment("run", "train", 0.0, values, scenario.timing.dt), ("handwheel_angle", "speed"),
                           "angle", "rest")
    base = write_base_scenario(tmp_path, "replay", scenario.vehicle_path, scenario.controller_path,
                               {"dof": "roll3dof", "linear": True}, scenario.timing.dt)
    late = replay.run(base_with(base, {}))["plant.torsion_bar_torque"]
    assert np.abs(late - source["plant.torsion_bar_torque"]).max() > 1e-3 * np.abs(source["plant.torsion_bar_torque"]).max()


# ------------------------------------------------------------------ the small known answer (CLI)
@pytest.fixture(scope="module")
def small_fit(small_bags, tmp_path_factory):
    out = tmp_path_factory.mktemp("fit_out")
    proc = eps_sim("-v", "fit", str(SMALL_SPEC), "--bag-dir", str(small_bags), "--out", str(out), "--jobs", "1")
    return proc, out


def test_the_fit_recovers_the_changed_values_within_their_reported_uncertainty(small_fit):
    proc, out = small_fit
    assert proc.returncode == 0, proc.stderr
    report = json.loads((out / "report.json").read_text())
    assert report["converged"]
    truth = load_known_answer(SMALL_ANSWER).car
    truth["offset.torsion_bar_torque"] = 0.3
    fitted = {p["name"]: p for p in report["parameters"]}
    assert set(fitted) == set(truth)
    for name, true in truth.items():
        p = fitted[name]
        assert p["determined"], name
        assert abs(p["fitted"] - true) < 3.0 * p["standard_error"], (name, p, true)
        assert abs(p["start"] - true) > 10.0 * p["standard_error"], name    # the start was clearly wrong
    assert report["cost"] < 0.1 * report["cost_start"]


def test_the_fit_writes_a_sourced_vehicle_file_that_loads(small_fit):
    proc, out = small_fit
    path = out / "seed000_luo2020_fitted.yaml"
    vehicle = load_vehicle(path)
    report = json.loads(((out / "report.json")).read_text())
    fitted = {p["name"]: p for p in report["parameters"]}
    assert vehicle.steering.torsion_bar_stiffness == fitted["vehicle.steering.torsion_bar_stiffness"]["fitted"]
    entry = yaml.safe_load(path.read_text())["steering"]["torsion_bar_stiffness"]
    assert entry["source"].startswith("fitted from step on ")
    assert entry["standard_error"] == fitted["vehicle.steering.torsion_bar_stiffness"]["standard_error"]
    assert entry["unit"] == "N*m/rad"


def test_the_report_scores_train_and_test_before_and_after(small_fit):
    proc, out = small_fit
    scores = json.loads((out / "report.json").read_text())["scores"]
    assert set(scores) == {"train:start", "train:fitted", "test:start", "test:fitted"}
    for role in ("train", "test"):
        for output in ("torsion_bar_torque", "yaw_rate", "lateral_acceleration"):
            assert scores[f"{role}:fitted"][output]["nrmse"] < scores[f"{role}:start"][output]["nrmse"], (role, output)
    md = (out / "report.md").read_text()
    assert "| vehicle.steering.torsion_bar_stiffness |" in md and "## Correlation" in md
    assert sorted(p.name for p in (out / "plots").iterdir()) == ["00_step_train.png", "01_step_test.png"]


def test_the_fit_shows_its_progress(small_fit):
    proc, _ = small_fit
    lines = [line for line in proc.stderr.splitlines() if line.startswith("eps-sim fit: replay ")]
    assert len(lines) >= 3 and "cost" in lines[0]
    assert "cost" in proc.stdout and "report.md" in proc.stdout


def test_a_parameter_without_effect_is_reported_as_not_determined_and_not_written(small_bags, tmp_path):
    # with the handwheel angle prescribed, its inertia does not change the torsion-bar torque, the yaw rate
    # or a_y: no value the fit gives it could be trusted
    params = yaml.safe_load(SMALL_SPEC.read_text())["parameters"]
    params["vehicle.steering.handwheel_inertia"] = {"low": 0.005, "high": 0.2}
    spec = spec_variant(tmp_path, parameters=params, recordings=[dict(
        yaml.safe_load(SMALL_SPEC.read_text())["recordings"][0], test=None)])
    proc = eps_sim("fit", str(spec), "--bag-dir", str(small_bags), "--out", str(tmp_path / "out"), "--jobs", "1")
    assert proc.returncode == 0, proc.stderr
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    inertia = next(p for p in report["parameters"] if p["name"] == "vehicle.steering.handwheel_inertia")
    assert not inertia["determined"] and inertia["standard_error"] is None and inertia["written"] == inertia["start"]
    assert any("handwheel_inertia" in w and "not determined" in w for w in report["warnings"])
    assert "NOT DETERMINED" in proc.stdout
    written = yaml.safe_load((tmp_path / "out" / "seed000_luo2020_fitted.yaml").read_text())
    assert "fitted" not in str(written["steering"]["handwheel_inertia"].get("source", ""))
    assert "fitted" in written["steering"]["torsion_bar_stiffness"]["source"]


def test_a_controller_value_is_fitted_and_written_into_a_controller_file(small_bags, tmp_path):
    # the bag's controller is the file's (active-return gain 2 N*m/rad); the fit starts it at 3
    params = yaml.safe_load(SMALL_SPEC.read_text())["parameters"]
    params["controller.active_return.gain"] = {"low": 0.0, "high": 10.0, "start": 3.0}
    spec = spec_variant(tmp_path, parameters=params, solver={"starts": 2, "seed": 3, "max_evaluations": 30})
    out = tmp_path / "out"
    proc = eps_sim("fit", str(spec), "--bag-dir", str(small_bags), "--out", str(out), "--jobs", "1")
    assert proc.returncode == 0, proc.stderr
    report = json.loads((out / "report.json").read_text())
    gain = next(p for p in report["parameters"] if p["name"] == "controller.active_return.gain")
    assert gain["start"] == 3.0 and abs(gain["fitted"] - 2.0) < 3 * gain["standard_error"], gain
    from eps_sim.control.assist import load_assist_params
    written = load_assist_params(out / "column_eps_default_fitted.yaml")
    assert written.active_return.gain == gain["fitted"]
    assert len(report["starts"]) == 2 and report["cost"] == min(s["cost"] for s in report["starts"])
    assert report["starts"][1]["start"] != report["starts"][0]["start"]       # drawn inside the bounds


def test_a_robust_loss_and_a_transient_are_taken(small_bags, tmp_path):
    spec = spec_variant(tmp_path, solver={"loss": "soft_l1", "f_scale": 2.0}, transient=0.4)
    out = tmp_path / "out"
    proc = eps_sim("fit", str(spec), "--bag-dir", str(small_bags), "--out", str(out), "--jobs", "1")
    assert proc.returncode == 0, proc.stderr
    report = json.loads((out / "report.json").read_text())
    truth = load_known_answer(SMALL_ANSWER).car
    for p in report["parameters"]:
        if p["name"] in truth:
            assert abs(p["fitted"] - truth[p["name"]]) < 3 * p["standard_error"], p
    scored = report["scores"]["train:fitted"]["yaw_rate"]["samples"]
    assert scored == 3000 - 400 + 1          # the train segment 0-3 s less its first 0.4 s


def test_a_fit_that_does_not_converge_says_so_and_writes_no_fitted_file(small_bags, tmp_path):
    spec = spec_variant(tmp_path, solver={"max_evaluations": 2})
    out = tmp_path / "out"
    proc = eps_sim("fit", str(spec), "--bag-dir", str(small_bags), "--out", str(out), "--jobs", "1")
    assert proc.returncode == 3, proc.stderr
    assert "Traceback" not in proc.stderr
    assert "did not converge" in proc.stderr and "last cost" in proc.stderr
    report = json.loads((out / "report.json").read_text())
    assert not report["converged"]
    assert [p["written"] for p in report["parameters"]] == [p["start"] for p in report["parameters"]]
    assert not list(out.glob("*_fitted.yaml"))
    assert "did not converge" in (out / "report.md").read_text()


def test_validate_scores_a_parameter_set_against_the_bags(small_bags, tmp_path):
    spec = spec_variant(tmp_path)
    out = tmp_path / "val"
    proc = eps_sim("validate", "--spec", str(spec), "--bag-dir", str(small_bags), "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    nominal = json.loads((out / "validation.json").read_text())["scores"]["all:given"]
    # the car the bag was recorded with scores at the noise (and the torque sensor's offset)
    true_vehicle = tmp_path / "true_vehicle.yaml"
    data = yaml.safe_load((REPO / "config" / "vehicles" / "seed000_luo2020.yaml").read_text())
    data["steering"]["torsion_bar_stiffness"]["value"] = 135.0
    data["tyres"]["front_cornering_stiffness"]["value"] = 43000.0
    data["tyres"]["magic_formula_file"] = str(REPO / "config" / "tyres" / "passenger_205_55r16.yaml")
    true_vehicle.write_text(yaml.safe_dump(data), encoding="utf-8")
    proc = eps_sim("validate", "--spec", str(spec), "--bag-dir", str(small_bags), "--vehicle", str(true_vehicle),
                   "--out", str(tmp_path / "val_true"))
    assert proc.returncode == 0, proc.stderr
    validation = json.loads((tmp_path / "val_true" / "validation.json").read_text())
    true = validation["scores"]["all:given"]
    assert true["yaw_rate"]["rmse"] == pytest.approx(np.radians(0.1), rel=0.1)          # the logger's noise
    assert true["lateral_acceleration"]["rmse"] == pytest.approx(0.05, rel=0.1)
    # the spec fits the torque sensor's offset: validate estimates it, and what is left is the noise
    assert validation["estimated_offsets"]["torsion_bar_torque"] == pytest.approx(0.3, abs=0.01)
    assert true["torsion_bar_torque"]["rmse"] == pytest.approx(0.05, rel=0.1)
    for output in ("yaw_rate", "lateral_acceleration"):
        assert nominal[output]["nrmse"] > 3 * true[output]["nrmse"], output
    assert "NRMSE" in proc.stdout and (tmp_path / "val_true" / "plots" / "00_step_train.png").is_file()


def test_the_foreign_bag_reader_applies_unit_scale_and_stamp(small_bags, tmp_path):
    # the same bag read with yaw in deg/s, and with a sign flip: the quantity changes as the map says
    recs = yaml.safe_load(SMALL_SPEC.read_text())["recordings"]
    spec = load_spec(spec_variant(tmp_path), bag_dir=small_bags)
    plain = FitProblem(spec, tmp_path / "a").recordings[0].values["yaw_rate"]
    recs[0]["map"]["yaw_rate"] = {"topic": "/imu/data", "field": "angular_velocity.z", "unit": "rad/s",
                                  "scale": -1.0, "stamp": "log"}
    flipped_spec = load_spec(spec_variant(tmp_path, recordings=recs), bag_dir=small_bags)
    flipped = FitProblem(flipped_spec, tmp_path / "b").recordings[0].values["yaw_rate"]
    np.testing.assert_allclose(flipped, -np.degrees(plain), rtol=1e-12)
    assert len(plain) == 4001


# ------------------------------------------------------------------ bad input: one line naming the key
def _map(**changes):
    entry = yaml.safe_load(SMALL_SPEC.read_text())["recordings"][0]
    entry["map"] = {**entry["map"], **changes}
    return [entry]


@pytest.mark.parametrize("changes, line", [
    (dict(recordings=_map(yaw_rate={"topic": "/imu/nothing", "field": "angular_velocity.z", "unit": "rad/s"})),
     "recordings[0] (step).map.yaw_rate: topic /imu/nothing is not in bag"),
    (dict(recordings=_map(yaw_rate={"topic": "/imu/data", "field": "angular_velocity.w", "unit": "rad/s"})),
     "recordings[0] (step).map.yaw_rate: /imu/data (sensor_msgs/msg/Imu) has no number at field angular_velocity.w"),
    (dict(recordings=_map(yaw_rate={"topic": "/imu/data", "field": "angular_velocity.z", "unit": "m/s"})),
     "recordings[0].map.yaw_rate.unit: 'm/s' does not convert to rad/s"),
    (dict(recordings=[dict(_map()[0], test=[[3.0, 9.0]])]),
     "recordings[0] (step).test[0]: [3, 9] s is outside the recording (step lasts 4 s)"),
    (dict(parameters={"vehicle.tyres.model": {"low": 0, "high": 1}}),
     "parameters.vehicle.tyres.model: not a numeric value of the vehicle or controller file"),
    (dict(parameters={"vehicle.steering.torsion_bar_stifness": {"low": 0, "high": 1}}),
     "parameters.vehicle.steering.torsion_bar_stifness: not a numeric value of the vehicle or controller file"),
    (dict(parameters={"vehicle.steering.torsion_bar_stiffness": {"low": 150.0, "high": 400.0}}),
     "parameters.vehicle.steering.torsion_bar_stiffness: the bounds [150, 400] N*m/rad exclude the start value 115"),
    (dict(inputs=["handwheel_angle"]), "inputs: must hold speed"),
    (dict(outputs={"yaw_rate": {"weight": -1}}), "outputs.yaw_rate.weight: must be > 0"),
], ids=["topic", "field", "unit", "segment", "not-a-quantity", "typo", "bounds", "no-speed", "weight"])
def test_a_bad_spec_or_bag_is_one_line_naming_the_key(small_bags, tmp_path, changes, line):
    spec = spec_variant(tmp_path, **changes)
    out = tmp_path / "out"
    printed = refusal(eps_sim("fit", str(spec), "--bag-dir", str(small_bags), "--out", str(out)))
    assert printed.startswith("eps-sim fit: error: ") and line in printed, printed
    assert not out.exists()                       # bad input writes nothing, not even the directory


def copy_bag(source: Path, target: Path, keep=lambda topic, t_s: True, change=lambda topic, message: None) -> Path:
    """A copy of a rosbags-readable bag (mcap), messages left out (``keep``) or changed in place (``change``)."""
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    with AnyReader([source], default_typestore=store) as reader, \
            Writer(target, version=8, storage_plugin=StoragePlugin.MCAP) as writer:
        out = {c.topic: writer.add_connection(c.topic, c.msgtype, typestore=store) for c in reader.connections}
        first = None
        for connection, t_ns, raw in reader.messages():
            first = t_ns if first is None else first
            if not keep(connection.topic, (t_ns - first) * 1e-9):
                continue
            message = reader.deserialize(raw, connection.msgtype)
            change(connection.topic, message)
            writer.write(out[connection.topic], t_ns, store.serialize_cdr(message, connection.msgtype))
    return target


def test_a_gap_in_a_topic_inside_a_segment_is_one_line_and_can_be_skipped(small_bags, tmp_path):
    copy_bag(small_bags / "step", tmp_path / "bags" / "step",
             keep=lambda topic, t: not (topic == "/imu/data" and 1.0 < t < 1.5))
    spec = spec_variant(tmp_path)
    printed = refusal(eps_sim("fit", str(spec), "--bag-dir", str(tmp_path / "bags"), "--out", str(tmp_path / "out")))
    assert "recordings[0] (step).map.yaw_rate: no sample from 1 to 1.5 s, inside train[0] [0, 3] s" in printed, printed
    recording = yaml.safe_load(SMALL_SPEC.read_text())["recordings"][0]
    skipping = spec_variant(tmp_path, recordings=[dict(recording, skip=[[0.9, 1.6]])])
    proc = eps_sim("fit", str(skipping), "--bag-dir", str(tmp_path / "bags"), "--out", str(tmp_path / "out2"),
                   "--jobs", "1")
    assert proc.returncode == 0, proc.stderr
    segments = json.loads((tmp_path / "out2" / "report.json").read_text())["segments"]
    assert [s["label"] for s in segments] == ["step train 0-0.9 s", "step train 1.6-3 s", "step test 3-4 s"]


def test_a_value_that_is_not_a_number_is_one_line_naming_its_time(small_bags, tmp_path):
    count = {"n": 0}

    def spoil(topic, message):
        if topic == "/imu/data":
            count["n"] += 1
            if count["n"] == 2001:
                message.angular_velocity.z = float("nan")
    copy_bag(small_bags / "step", tmp_path / "bags" / "step", change=spoil)
    printed = refusal(eps_sim("fit", str(spec_variant(tmp_path)), "--bag-dir", str(tmp_path / "bags"),
                              "--out", str(tmp_path / "out")))
    assert "map.yaw_rate: /imu/data angular_velocity.z is not a finite number (nan) at 2 s, 1 sample(s)" in printed


def test_a_corrupted_bag_is_one_line(small_bags, tmp_path):
    broken = tmp_path / "bags" / "step"
    broken.mkdir(parents=True)
    (broken / "metadata.yaml").write_text("rosbag2_bagfile_information: {version: 8, storage_identifier: mcap}\n")
    (broken / "step_0.mcap").write_bytes(b"\x89MCAP0\r\n" + b"garbage" * 100)
    printed = refusal(eps_sim("fit", str(spec_variant(tmp_path)), "--bag-dir", str(tmp_path / "bags"),
                              "--out", str(tmp_path / "out")))
    assert "recordings[0] (step): bag" in printed and "cannot be read" in printed, printed


def test_a_missing_bag_is_one_line(tmp_path):
    printed = refusal(eps_sim("fit", str(spec_variant(tmp_path)), "--bag-dir", str(tmp_path / "none"),
                              "--out", str(tmp_path / "out")))
    assert "recordings[0] (step): bag" in printed and "no such file or directory" in printed


def test_validate_without_a_spec_refuses_a_foreign_bag(small_bags, tmp_path):
    printed = refusal(eps_sim("validate", str(small_bags / "step"), "--vehicle", "vehicles/seed000_luo2020.yaml",
                              "--controller", "none", "--out", str(tmp_path / "out")))
    assert "a foreign bag needs a spec with a map" in printed


# ------------------------------------------------------------------ the shipped known answer
@pytest.mark.slow
def test_the_shipped_known_answer_recovers_every_changed_value(tmp_path):
    """config/fit/known_answer.yaml on the bags its script records (sqlite3, three manoeuvres, 60 s):
    the five changed values within three standard errors, the torque sensor's offset, and the handwheel
    inertia reported as not determined."""
    bags = tmp_path / "bags"
    script = subprocess.run([sys.executable, str(REPO / "scripts" / "record_known_answer.py"), "--out", str(bags)],
                            capture_output=True, text=True, timeout=300)
    assert script.returncode == 0, script.stderr
    assert sorted(p.name for p in bags.iterdir()) == ["chirp", "step", "weave"]
    assert yaml.safe_load((bags / "step" / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"]["storage_identifier"] == "sqlite3"
    out = tmp_path / "fit"
    # --jobs 1: the same fit as with workers (test_a_worker_that_dies_...), on one pytest-xdist worker's CPU
    proc = eps_sim("fit", str(REPO / "config" / "fit" / "known_answer.yaml"), "--bag-dir", str(bags), "--out", str(out),
                   "--jobs", "1")
    assert proc.returncode == 0, proc.stderr
    report = json.loads((out / "report.json").read_text())
    known = load_known_answer(REPO / "config" / "fit" / "known_answer_recordings.yaml")
    truth = dict(known.car, **{"offset.torsion_bar_torque": next(q.offset for q in known.logger
                                                                  if q.quantity == "torsion_bar_torque")})
    fitted = {p["name"]: p for p in report["parameters"]}
    for name, true in truth.items():
        assert fitted[name]["determined"] and abs(fitted[name]["fitted"] - true) < 3 * fitted[name]["standard_error"], \
            (name, fitted[name], true)
    assert not fitted["vehicle.steering.handwheel_inertia"]["determined"]
    # README's worked example goes on: the fitted file validated against the same bags
    proc = eps_sim("validate", "--spec", str(REPO / "config" / "fit" / "known_answer.yaml"), "--bag-dir", str(bags),
                   "--vehicle", str(out / "seed000_luo2020_fitted.yaml"), "--out", str(tmp_path / "validation"))
    assert proc.returncode == 0, proc.stderr
    scores = json.loads((tmp_path / "validation" / "validation.json").read_text())["scores"]
    for output, noise in (("torsion_bar_torque", 0.05), ("lateral_acceleration", 0.05), ("motor_current", 0.2)):
        assert scores["test:given"][output]["rmse"] == pytest.approx(noise, rel=0.15), output
    assert (tmp_path / "validation" / "validation.md").is_file()


def test_a_bound_the_files_refuse_is_one_line_naming_it(small_bags, tmp_path):
    spec = spec_variant(tmp_path, parameters={"vehicle.steering.torsion_bar_stiffness": {"low": 0.0, "high": 400.0}})
    printed = refusal(eps_sim("fit", str(spec), "--bag-dir", str(small_bags), "--out", str(tmp_path / "out")))
    assert "parameters.vehicle.steering.torsion_bar_stiffness.low: the files refuse the lower bound 0 N*m/rad" in printed


def test_a_worker_that_dies_does_not_stop_the_fit(small_bags, tmp_path, capfd):
    """A Jacobian worker killed mid-fit: the fit goes on in its own process, with the same result."""
    import os
    import signal as signals

    from eps_sim.fit import solve
    spec = load_spec(spec_variant(tmp_path), bag_dir=small_bags)
    problem = FitProblem(spec, tmp_path / "work")
    alone = solve.fit(problem, jobs=1)
    killed = []

    def kill_a_worker(evaluations, cost):
        import multiprocessing
        workers = multiprocessing.active_children()
        if evaluations >= 2 and not killed and workers:
            os.kill(workers[0].pid, signals.SIGKILL)
            killed.append(workers[0].pid)
    survived = solve.fit(problem, kill_a_worker, jobs=2)
    assert killed
    np.testing.assert_allclose(survived.x, alone.x, rtol=1e-9)
    assert survived.converged
    assert "a worker process died; the fit goes on in this process" in capfd.readouterr().err


def test_ctrl_c_stops_a_fit_with_one_line_and_no_worker_traceback(small_bags, tmp_path):
    import signal as signals
    out = tmp_path / "out"
    spec = spec_variant(tmp_path, solver={"starts": 50, "max_evaluations": 30})     # long enough to be stopped
    proc = subprocess.Popen([sys.executable, "-m", "eps_sim.cli", "-v", "fit", str(spec), "--bag-dir",
                             str(small_bags), "--out", str(out), "--jobs", "2"],
                            stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                            # as at a terminal: a background job (CI, a script's `&`) starts with SIGINT ignored
                            preexec_fn=lambda: signals.signal(signals.SIGINT, signals.SIG_DFL))
    lines = []
    for line in proc.stderr:                       # wait until it is replaying
        lines += [line] if line.startswith("eps-sim fit: replay ") else []
        if len(lines) == 3:
            break
    proc.send_signal(signals.SIGINT)
    _, rest = proc.communicate(timeout=60)
    assert proc.returncode == 130, (proc.returncode, rest)
    assert "Traceback" not in rest and "KeyboardInterrupt" not in rest, rest
    assert rest.strip().splitlines()[-1] == "eps-sim: interrupted"
    assert not list(out.glob("*_fitted.yaml"))


def test_a_magic_formula_coefficient_is_fitted_into_a_tyre_file(tmp_path):
    """tyre.* names a value of the vehicle's Magic Formula file: a car whose tyres have 15 % less cornering
    stiffness (LKY 0.85) logged, the nominal file fitted, the fitted tyre file written and referred to."""
    import dataclasses

    from eps_sim.fit.known_answer import write_logger_bag
    from eps_sim.models.tyres import load_magic_formula
    tyre_file = REPO / "config" / "tyres" / "passenger_205_55r16.yaml"
    true_tyre = tmp_path / "true_tyre.yaml"
    data = yaml.safe_load(tyre_file.read_text())
    data["scaling"]["LKY"] = 0.85
    true_tyre.write_text(yaml.safe_dump(data), encoding="utf-8")
    car = yaml.safe_load((REPO / "config" / "vehicles" / "seed000_luo2020.yaml").read_text())
    car["tyres"]["magic_formula_file"] = str(true_tyre)
    true_car = tmp_path / "true_car.yaml"
    true_car.write_text(yaml.safe_dump(car), encoding="utf-8")
    step = yaml.safe_load((DATA / "fit_step.yaml").read_text())
    step.update(vehicle=str(true_car), controller=str(REPO / "config" / "controllers" / "column_eps_default.yaml"),
                model={"dof": "roll3dof", "linear": False, "tyre_model": "magic_formula"},
                timing=dict(step["timing"], duration=2.0))    # the step and its settling: MF steps are dear
    (tmp_path / "mf.yaml").write_text(yaml.safe_dump(step), encoding="utf-8")
    scenario = load_scenario(tmp_path / "mf.yaml")
    known = dataclasses.replace(load_known_answer(SMALL_ANSWER), car={})
    trajectory = BatchEngine(scenario).run()
    write_logger_bag(known, trajectory.signals, scenario.timing.dt, tmp_path / "bags" / "step", np.random.default_rng(5))
    recording = yaml.safe_load(SMALL_SPEC.read_text())["recordings"][0]
    spec = spec_variant(tmp_path, model={"dof": "roll3dof", "linear": False, "tyre_model": "magic_formula"},
                        parameters={"tyre.scaling.LKY": {"low": 0.5, "high": 1.5}},
                        recordings=[dict(recording, test=[[1.5, 2.0]])],
                        initial="rest")      # as the recording began (a Magic Formula car's straight-ahead
                                             # steady state drifts with its shifts: 12 s of sim to settle)
    out = tmp_path / "out"
    proc = eps_sim("fit", str(spec), "--bag-dir", str(tmp_path / "bags"), "--out", str(out), "--jobs", "1")
    assert proc.returncode == 0, proc.stderr
    lky = next(p for p in json.loads((out / "report.json").read_text())["parameters"] if p["name"] == "tyre.scaling.LKY")
    assert lky["start"] == 1.0 and abs(lky["fitted"] - 0.85) < 3 * lky["standard_error"], lky
    fitted_tyre = out / "passenger_205_55r16_fitted.yaml"
    assert load_magic_formula(fitted_tyre).scaling.LKY == lky["fitted"]
    assert yaml.safe_load(fitted_tyre.read_text())["scaling"]["LKY"]["source"].startswith("fitted from step on ")
    vehicle = load_vehicle(out / "seed000_luo2020_fitted.yaml")            # refers to the fitted tyre file
    assert Path(vehicle.tyres.magic_formula_file) == fitted_tyre.resolve()


def test_a_tyre_coefficient_of_a_car_without_magic_formula_tyres_is_one_line(small_bags, tmp_path):
    spec = spec_variant(tmp_path, parameters={"tyre.scaling.LKY": {"low": 0.5, "high": 1.5}})
    printed = refusal(eps_sim("fit", str(spec), "--bag-dir", str(small_bags), "--out", str(tmp_path / "out")))
    assert "parameters.tyre.scaling.LKY: tyre.* names a Magic Formula coefficient, and this model's tyres are " \
           "'linear' (model.tyre_model)" in printed


@pytest.mark.parametrize("key, value, reason", [
    ("manoeuvres", ["step.yaml"], "manoeuvres: expected a mapping, got list"),
    ("topics", "imu", "topics: expected a mapping, got str 'imu'"),
    ("seed", "abc", "seed: must be a whole number >= 0 (got 'abc')"),
    ("seed", float("nan"), "seed: must be a whole number >= 0 (got nan)"),
    ("car", {"vehicle.body.mass": True}, "car: must map parameter names to numbers (SI)"),
])
def test_a_bad_known_answer_spec_is_one_error_naming_file_and_key(tmp_path, key, value, reason):
    """The known-answer spec (scripts/record_known_answer.py): a value of the wrong type is a ParameterError
    naming the key, not a TypeError or ValueError from deep inside the loader."""
    import yaml
    data = yaml.safe_load(SMALL_ANSWER.read_text())
    data[key] = value
    bad = SMALL_ANSWER.parent / f"._bad_{tmp_path.name}.yaml"     # beside the original: its relative paths hold
    bad.write_text(yaml.safe_dump(data))
    try:
        with pytest.raises(ParameterError, match=f"^{re.escape(str(bad))}: {re.escape(reason)}"):
            load_known_answer(bad)
    finally:
        bad.unlink()
