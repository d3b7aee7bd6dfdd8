"""A fault's numbers are parameters: ``faults.<i>.<name>`` as an override, a scenario's ``parameters``
entry, a swept value and a node's read-only ROS parameter (issue 15), checked by the fault loader."""
from __future__ import annotations

import csv
import math
import re

import numpy as np
import pytest
import yaml

from eps_sim.batch.engine import BatchEngine
from eps_sim.params.errors import ParameterError
from eps_sim.scenario import load_scenario, write_variant
from eps_sim.sweep.run import run_variant
from eps_sim.sweep.spec import load_spec
from helpers import REPO, run_python_m

FAULTS = REPO / "config" / "scenarios" / "faults"
SHORT = {"timing": {"dt": 0.001, "duration": 2.5}}        # each example's fault starts at 2 s


def short_copy(name: str, tmp_path, **sections):
    """config/scenarios/faults/NAME.yaml ending 0.5 s after its fault starts, with sections changed."""
    return write_variant(FAULTS / f"{name}.yaml", tmp_path, file_name=f"{name}_short.yaml", **SHORT, **sections)


def with_faults(path, tmp_path, faults: list, file_name: str):
    """A copy of scenario ``path`` whose ``faults`` section is ``faults`` (as the file would state it)."""
    data = yaml.safe_load(path.read_text())
    data["faults"] = faults
    target = tmp_path / file_name
    target.write_text(yaml.safe_dump(data, sort_keys=False))
    return target


def same_run(a, b) -> None:
    ta, tb = BatchEngine(a).run(), BatchEngine(b).run()
    assert ta.signals.keys() == tb.signals.keys()
    for name in ta.signals:
        np.testing.assert_array_equal(ta[name], tb[name], err_msg=name)


@pytest.mark.parametrize("overrides, stated", [
    ({"faults.0.fraction": 0.25}, {"type": "assist_limit", "start": {"time": 2.0}, "fraction": 0.25}),
    ({"faults.0.start.time": 1.5}, {"type": "assist_limit", "start": {"time": 1.5}, "fraction": 0.5}),
    ({"faults.0.duration": 0.2}, {"type": "assist_limit", "start": {"time": 2.0}, "fraction": 0.5, "duration": 0.2}),
], ids=["parameter", "start", "duration"])
def test_an_override_of_a_faults_number_is_the_scenario_written_with_it(tmp_path, overrides, stated):
    base = short_copy("assist_limit", tmp_path)
    overridden = load_scenario(base, overrides)
    written = load_scenario(with_faults(base, tmp_path, [stated], "written.yaml"))
    assert overridden.faults == written.faults
    name, value = next(iter(overrides.items()))
    prefix, _, field = name.rpartition(".")
    assert getattr(overridden.parameter_sets()[prefix], field) == value
    same_run(overridden, written)
    assert load_scenario(base).faults != overridden.faults          # (the override changed the run's fault)


def test_every_number_of_a_fault_is_a_parameter_set_and_its_choices_are_not(tmp_path):
    sets = load_scenario(FAULTS / "torque_sensor_noise.yaml").parameter_sets()
    noise = sets["faults.0"]
    assert (noise.std, noise.seed, noise.duration, noise.channel) == (0.3, 7.0, math.inf, "both")
    assert sets["faults.0.start"].time == 2.0
    thermal = load_scenario(FAULTS / "thermal_derating.yaml").parameter_sets()["faults.0"]
    assert thermal.thermal_resistance > 0 and thermal.duration == math.inf
    with pytest.raises(ParameterError, match=re.escape("faults.0.channel: not a numeric quantity")):
        load_scenario(FAULTS / "torque_sensor_noise.yaml", {"faults.0.channel": 1.0})


def test_a_conditional_starts_earliest_time_is_a_parameter_and_its_level_is_not(tmp_path):
    base = short_copy("assist_limit", tmp_path)
    conditional = with_faults(base, tmp_path, [{"type": "assist_loss", "start": {"when": "plant.theta_h", "above": 0.1,
                                                                                 "after": 0.5}}], "conditional.yaml")
    loaded = load_scenario(conditional, {"faults.0.start.after": 1.25})
    assert loaded.faults[0].start == 1.25 and loaded.faults[0].condition.level == 0.1
    assert loaded.parameter_sets()["faults.0.start"].after == 1.25
    with pytest.raises(ParameterError, match=re.escape("faults.0.start.above: unknown parameter; did you mean "
                                                       "faults.0.start.after?")):
        load_scenario(conditional, {"faults.0.start.above": 0.2})


@pytest.mark.parametrize("overrides, message", [
    ({"faults.0.fraction": 1.5}, "ROS parameters over {path}: faults.0.fraction: must be <= 1"),
    ({"faults.0.start.time": 2.5}, "ROS parameters over {path}: faults.0.start.time: 2.5 s is not before the end of "
                                   "the run (2.5 s)"),
    ({"faults.0.duration": -1.0}, "ROS parameters over {path}: faults.0.duration: must be a finite time > 0 s"),
    ({"faults.0.fracton": 0.3}, "ROS parameters: faults.0.fracton: unknown parameter; did you mean faults.0.fraction?"),
    ({"faults.1.fraction": 0.3}, "ROS parameters: faults.1.fraction: unknown parameter; did you mean "
                                 "faults.0.fraction?"),
], ids=["out-of-range", "start-after-end", "negative-duration", "typo", "no-such-fault"])
def test_a_bad_fault_override_is_one_error_naming_the_parameter(tmp_path, overrides, message):
    base = short_copy("assist_limit", tmp_path)
    with pytest.raises(ParameterError, match=re.escape(message.format(path=base))):
        load_scenario(base, overrides)


def test_a_scenario_states_a_fault_value_with_its_source_and_a_bad_one_names_the_scenario(tmp_path):
    entry = {"value": 0.3, "unit": "1", "source": "supplier's limp-mode specification"}
    stated = short_copy("assist_limit", tmp_path, parameters={"faults.0.fraction": entry})
    assert load_scenario(stated).faults[0].params.fraction == 0.3
    assert load_scenario(stated, {"faults.0.fraction": 0.7}).faults[0].params.fraction == 0.7   # the caller's wins
    bad = short_copy("assist_limit", tmp_path, parameters={"faults.0.fraction": dict(entry, value=2.0)})
    with pytest.raises(ParameterError, match=re.escape(f"{bad}: parameters.faults.0.fraction: must be <= 1")):
        load_scenario(bad)


def sweep(*args):
    return run_python_m("eps_sim.cli", "sweep", *map(str, args), timeout=300)


def test_a_sweep_varies_a_faults_numbers_and_each_row_is_its_single_run(tmp_path):
    base = short_copy("assist_ramp_down", tmp_path)
    spec_path = tmp_path / "sweep.yaml"
    spec_path.write_text(yaml.safe_dump({
        "format": "eps_sim/sweep/1", "name": "ramp_times", "scenario": str(base),
        "parameters": {"faults.0.ramp_time": {"values": [0.05, 0.2]}, "faults.0.start.time": {"values": [1.5, 2.0]}},
        "sampling": {"method": "grid"}, "metrics": "all"}))
    done = sweep(spec_path, "--out", tmp_path / "out", "--jobs", "1")
    assert done.returncode == 0, done.stderr
    assert "4 variants (4 ok, 0 invalid, 0 failed)" in done.stdout
    with open(tmp_path / "out" / "results.csv", newline="", encoding="utf-8") as f:
        table = list(csv.DictReader(f))
    variants = load_spec(spec_path).variants()
    assert [(float(r["faults.0.ramp_time"]), float(r["faults.0.start.time"])) for r in table] == \
        [(v["faults.0.ramp_time"], v["faults.0.start.time"]) for v in variants]
    rows = []
    for row, overrides in zip(table, variants):
        status, metrics = run_variant(str(base), overrides, None)
        assert status == "ok" == row["status"]
        for name, value in metrics.items():
            assert math.isclose(value, float(row[name]), rel_tol=1e-9, abs_tol=1e-12), name
        rows.append(tuple(sorted(metrics.items())))
    assert len(set(rows)) == 4              # each combination of the fault's numbers is a run of its own
    exported = tmp_path / "variant3" / "scenario.yaml"
    done = sweep(spec_path, "--export", 3, "--out", exported)
    assert done.returncode == 0, done.stderr
    assert load_scenario(exported).faults == load_scenario(base, variants[3]).faults
    same_run(load_scenario(exported), load_scenario(base, variants[3]))


@pytest.mark.ros
def test_the_node_that_applies_a_fault_declares_its_numbers_and_takes_an_override(ros_context, tmp_path):
    """``ros2 run eps_sim steering_plant --ros-args -p faults.0.fraction:=0.25``: the plant declares the
    EPS fault's numbers (read-only, the override's value) and runs with them; vehicle_body declares the
    tyre fault's, not the plant's."""
    from rclpy.parameter import Parameter

    from eps_sim.nodes.steering_plant import SteeringPlantNode
    from eps_sim.nodes.vehicle_body import VehicleBodyNode
    both = with_faults(short_copy("assist_limit", tmp_path), tmp_path, [
        {"type": "assist_limit", "start": {"time": 2.0}, "fraction": 0.5},
        {"type": "cornering_stiffness_drop", "start": {"time": 1.0}, "axle": "front", "fraction": 0.7}], "both.yaml")
    overrides = [Parameter("scenario_file", value=str(both)), Parameter("faults.0.fraction", value=0.25),
                 Parameter("faults.1.start.time", value=1.5)]
    plant = SteeringPlantNode(context=ros_context, parameter_overrides=overrides)
    body = VehicleBodyNode(context=ros_context, parameter_overrides=overrides)
    try:
        assert plant.get_parameter("faults.0.fraction").value == 0.25
        assert plant.get_parameter("faults.0.start.time").value == 2.0
        assert plant.get_parameter("faults.0.duration").value == math.inf
        assert not plant.has_parameter("faults.1.fraction")
        assert plant.scenario.faults[0].params.fraction == 0.25
        assert body.get_parameter("faults.1.fraction").value == 0.7
        assert body.get_parameter("faults.1.start.time").value == 1.5 and body.scenario.faults[1].start == 1.5
        assert not body.has_parameter("faults.0.fraction")
    finally:
        plant.close()
        body.close()
