"""Bad input, everywhere: parameters, YAML files, nodes and the report (issue 10, point 5).

Every bad value gets one line naming the file or parameter, the key and the reason, a non-zero
exit status, no traceback and nothing written. Nodes are started as processes on a reserved
domain with localhost discovery; they fail at start, so they need no peers.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from rclpy.parameter import Parameter

from eps_sim import paths
from eps_sim.nodes.common import StartupError
from eps_sim.nodes.driver_input import DriverInputNode
from eps_sim.nodes.eps_controller import EpsControllerNode
from eps_sim.nodes.sim_clock import SimClockNode
from eps_sim.nodes.steering_plant import SteeringPlantNode
from eps_sim.nodes.vehicle_body import VehicleBodyNode
from eps_sim.params import ParameterError, load_vehicle
from eps_sim.params.yamlfile import read_yaml
from eps_sim.report import runs
from eps_sim.scenario import load_scenario, write_variant
from eps_sim.testing.domains import DomainReservationError, reserve_domain
from helpers import eps_sim, isolated_env, run_python_m

SCENARIO = "scenarios/step_steer.yaml"
NODES = {"driver_input": "eps_sim.nodes.driver_input", "eps_controller": "eps_sim.nodes.eps_controller",
         "steering_plant": "eps_sim.nodes.steering_plant", "vehicle_body": "eps_sim.nodes.vehicle_body",
         "sim_clock": "eps_sim.nodes.sim_clock", "recorder": "eps_sim.recorder.node"}
PARTICIPANTS = {"driver_input": DriverInputNode, "eps_controller": EpsControllerNode,
                "steering_plant": SteeringPlantNode, "vehicle_body": VehicleBodyNode}


def scenario():
    return load_scenario(paths.resolve(SCENARIO))


@pytest.fixture
def node_env():
    """The environment of a node process: a ROS domain reserved for the test, localhost discovery."""
    with reserve_domain() as lease:
        yield dict(os.environ, ROS_DOMAIN_ID=str(lease.domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")


def start_node(env: dict, name: str, *ros_args: str) -> subprocess.CompletedProcess:
    """Start node ``name`` as its own process (it is expected to fail at start)."""
    return subprocess.run([sys.executable, "-m", NODES[name], "--ros-args", *ros_args], capture_output=True,
                          text=True, timeout=60, env=env)


def assert_one_line(proc: subprocess.CompletedProcess, line: str, status: int = 2) -> None:
    assert "Traceback" not in proc.stderr, proc.stderr
    assert proc.returncode == status, proc.stderr
    assert [x for x in proc.stderr.splitlines() if x.strip()] == [line]


def batch_refuses(scenario_file: Path, line: str, tmp_path: Path) -> None:
    """``eps-sim batch`` of a bad scenario: one line, exit 2, no output directory."""
    out = tmp_path / "out"
    assert_one_line(eps_sim("batch", str(scenario_file), "--out", str(out)), f"eps-sim: error: {line}")
    assert not out.exists()


# ------------------------------------------------------------------ ROS parameter overrides
@pytest.mark.ros
@pytest.mark.parametrize("node", sorted(NODES))
def test_an_override_goes_through_the_loaders_cross_field_checks_in_every_node(node_env, node):
    vehicle = scenario().vehicle_path
    proc = start_node(node_env, node, "-p", "vehicle.body.sprung_mass:=5000.0")
    assert_one_line(proc, f"[{node}] error: ROS parameters over {vehicle}: vehicle.body: sprung_mass (5000 kg) "
                          "exceeds mass (1000 kg) (given: vehicle.body.sprung_mass:=5000.0)")


@pytest.mark.ros
def test_an_out_of_range_override_names_the_parameter_and_the_range_like_the_file_would(node_env):
    controller = scenario().controller_path
    proc = start_node(node_env, "eps_controller", "-p", "controller.current_limit:=-1")  # an integer, as rcl reads it
    assert_one_line(proc, f"[eps_controller] error: ROS parameters over {controller}: controller.current_limit: "
                          "must be > 0 A (got -1)")


@pytest.mark.ros
def test_a_misspelt_parameter_is_an_error_naming_the_closest_valid_name(node_env):
    proc = start_node(node_env, "steering_plant", "-p", "vehicle.steering.torsion_bar_stifness:=120.0")
    assert_one_line(proc, "[steering_plant] error: ROS parameters: vehicle.steering.torsion_bar_stifness: "
                          "unknown parameter; did you mean vehicle.steering.torsion_bar_stiffness?")


def test_a_field_that_is_no_number_is_not_a_parameter():
    with pytest.raises(ParameterError, match=re.escape("vehicle.tyres.model: not a numeric quantity")) as err:
        load_scenario(paths.resolve(SCENARIO), {"vehicle.tyres.model": "brush"})
    assert str(err.value) == ("ROS parameters: vehicle.tyres.model: not a numeric quantity: only those are "
                              "parameters; change it in the file")


@pytest.mark.ros
def test_names_outside_the_file_prefixes_are_left_to_the_node(ros_context):
    """stats_file (the lead's) and a node's own names are not under vehicle./controller./driver."""
    node = VehicleBodyNode(context=ros_context, parameter_overrides=[
        Parameter("stats_file", value=""), Parameter("my_flag", value=True)])
    node.close()
    with pytest.raises(StartupError, match=r"vehicle\.body\.mas: unknown parameter; did you mean vehicle\.body\.mass"):
        VehicleBodyNode(context=ros_context, parameter_overrides=[Parameter("vehicle.body.mas", value=1.0)])


def another_value(value):
    """A value of the same type as ``value`` that differs from it."""
    return {bool: lambda v: not v, int: lambda v: v + 1, float: lambda v: v + 1.0,
            str: lambda v: v + "x"}.get(type(value), lambda v: list(v) + ["x"])(value)


@pytest.mark.ros
@pytest.mark.parametrize("name", [*sorted(PARTICIPANTS), "sim_clock"])
def test_runtime_set_parameters_is_refused_and_changes_nothing(ros_context, name):
    """Only what is read while running may change: use_sim_time (rclpy) and sim_clock's step_n
    (read by every ~/step call)."""
    node = (PARTICIPANTS.get(name) or SimClockNode)(context=ros_context)
    try:
        assert len(node._parameters) >= (20 if name != "sim_clock" else 8)
        for n in node._parameters:
            before = node.get_parameter(n).value
            changed = another_value(before)
            result = node.set_parameters([Parameter(n, value=changed)])[0]
            if n in ("use_sim_time", "step_n"):
                assert result.successful and node.get_parameter(n).value == changed, n
                continue
            assert not result.successful and "read-only" in result.reason, n
            assert node.describe_parameter(n).read_only, n
            assert node.get_parameter(n).value == before, n
    finally:
        node.close()


@pytest.mark.ros
def test_the_recorders_parameters_are_read_only(ros_context, tmp_path):
    from eps_sim.recorder.node import RecorderNode
    node = RecorderNode(context=ros_context, parameter_overrides=[Parameter("out", value=str(tmp_path / "bag"))])
    try:
        for n in ("out", "topics", "topic_regex", "lockstep", "overwrite", "flush_interval_messages",
                  "flush_interval_seconds", "stats_file"):
            before = node.get_parameter(n).value
            changed = another_value(before)
            result = node.set_parameters([Parameter(n, value=changed)])[0]
            assert not result.successful and "read-only" in result.reason, n
            assert node.get_parameter(n).value == before, n
    finally:
        node.close()


@pytest.mark.ros
def test_every_node_declares_and_uses_the_values_its_model_uses(ros_context):
    """The same -p vehicle.steering.X to every node reaches every model that uses X."""
    steering = scenario().vehicle.steering
    k_a, g_b = 2 * steering.motor_torque_constant, 1.5 * steering.steering_ratio
    given = [Parameter("vehicle.steering.motor_torque_constant", value=k_a),
             Parameter("vehicle.steering.steering_ratio", value=g_b),
             Parameter("controller.current_limit", value=50),                # an integer for a float
             Parameter("driver.manoeuvre.amplitude", value=0.25)]
    nodes = {name: cls(context=ros_context, parameter_overrides=given) for name, cls in PARTICIPANTS.items()}
    try:
        controller, plant = nodes["eps_controller"], nodes["steering_plant"]
        driver, body = nodes["driver_input"], nodes["vehicle_body"]
        assert controller.part.controller._torque_per_amp == steering.motor_gear_ratio * k_a
        assert controller.part.controller._current_limit == 50.0
        assert plant.part.column.params.motor_torque_constant == k_a
        assert driver.part.driver.steering_ratio == g_b
        assert driver.part.driver.config.manoeuvre.params.amplitude == 0.25
        for node, name, value in [(controller, "vehicle.steering.motor_torque_constant", k_a),
                                  (plant, "vehicle.steering.motor_torque_constant", k_a),
                                  (driver, "vehicle.steering.steering_ratio", g_b),
                                  (controller, "controller.current_limit", 50.0),
                                  (driver, "driver.manoeuvre.amplitude", 0.25),
                                  (body, "driver.speed.value", 22.222)]:
            assert node.get_parameter(name).value == value, (node.get_name(), name)
        # what each declares: its own sets, none of the others'
        assert controller.has_parameter("controller.inertia_compensation.gain")
        assert controller.has_parameter("vehicle.steering.column_inertia")
        assert not controller.has_parameter("vehicle.body.mass")
        assert driver.has_parameter("driver.manoeuvre.start_time") and not driver.has_parameter("controller.current_limit")
        assert body.has_parameter("vehicle.body.mass") and not body.has_parameter("vehicle.steering.steering_ratio")
    finally:
        for node in nodes.values():
            node.close()


@pytest.mark.ros
def test_one_wildcard_parameter_file_reaches_every_node(ros_context, tmp_path):
    """README's way to override one value for a whole run by hand: a /** parameter file."""
    shared = tmp_path / "run.yaml"
    shared.write_text("/**:\n  ros__parameters:\n    vehicle.steering.torsion_bar_stiffness: 120\n")
    args = ["--ros-args", "--params-file", str(shared)]
    nodes = [cls(context=ros_context, cli_args=args) for cls in PARTICIPANTS.values()]
    try:
        for node in nodes:
            assert node.scenario.vehicle.steering.torsion_bar_stiffness == 120.0, node.get_name()
        plant = next(n for n in nodes if n.get_name() == "steering_plant")
        assert plant.part.column.params.torsion_bar_stiffness == 120.0
        declared = plant.get_parameter("vehicle.steering.torsion_bar_stiffness")   # (README: an integer is taken)
        assert declared.value == 120.0 and declared.type_ == Parameter.Type.DOUBLE
    finally:
        for node in nodes:
            node.close()


# ------------------------------------------------------------------ sim_clock
@pytest.mark.ros
def test_sim_clock_refuses_a_negative_lag(node_env, tmp_path):
    params = tmp_path / "sim_clock.yaml"
    params.write_text(yaml.safe_dump({"sim_clock": {"ros__parameters": {
        "required_topics": ["/vehicle/odom", "/recorder/ack:lag=-5"]}}}))
    proc = start_node(node_env, "sim_clock", "--params-file", str(params))
    assert_one_line(proc, "[sim_clock] error: parameter 'required_topics' = ['/vehicle/odom', '/recorder/ack:lag=-5']: "
                          "/recorder/ack: lag must be >= 0, not -5")


@pytest.mark.ros
@pytest.mark.parametrize("stride", ["0", "200"])
def test_the_recorder_refuses_an_ack_stride_outside_its_lag(node_env, tmp_path, stride):
    proc = start_node(node_env, "recorder", "-p", f"out:={tmp_path / 'bag'}", "-p", f"ack_stride:={stride}")
    assert_one_line(proc, f"[recorder] error: parameter 'ack_stride' = {stride}: outside the allowed range [1, 199]")
    assert not (tmp_path / "bag").exists() or not any((tmp_path / "bag").iterdir())


@pytest.mark.ros
@pytest.mark.parametrize("value, why", [("gzip", "'gzip': not supported (use none, zstd, lz4)"),
                                        ("1", "1: must be of type string")], ids=["unknown", "not-a-string"])
def test_the_recorder_refuses_an_unsupported_compression(node_env, tmp_path, value, why):
    proc = start_node(node_env, "recorder", "-p", f"out:={tmp_path / 'bag'}", "-p", f"compression:={value}")
    assert_one_line(proc, f"[recorder] error: parameter 'compression' = {why}")
    assert not (tmp_path / "bag").exists()


@pytest.mark.ros
@pytest.mark.parametrize("node, override, line", [
    ("driver_input", "strict:=maybe", "[driver_input] error: parameter 'strict' = 'maybe': must be of type bool"),
    ("vehicle_body", "stats_file:=3", "[vehicle_body] error: parameter 'stats_file' = 3: must be of type string"),
    ("recorder", "overwrite:=yes please", "[recorder] error: parameter 'overwrite' = 'yes please': must be of type bool"),
    ("sim_clock", "use_sim_time:=3", "[sim_clock] error: Trying to set parameter 'use_sim_time' to '3' of type "
                                     "'INTEGER', expecting type 'BOOL': use_sim_time"),
], ids=["participant", "participant-string", "recorder", "rclpy-own"])
def test_a_parameter_of_the_wrong_type_is_one_line_not_a_traceback(node_env, tmp_path, node, override, line):
    extra = ["-p", f"out:={tmp_path / 'bag'}"] if node == "recorder" else []
    assert_one_line(start_node(node_env, node, *extra, "-p", override), line)


def test_eps_sim_run_refuses_an_unsupported_compression(tmp_path):
    proc = eps_sim("run", str(paths.resolve(SCENARIO)), "--out", str(tmp_path / "out"), "--compression", "gzip")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "argument --compression: invalid choice: 'gzip' (choose from 'none', 'zstd', 'lz4')" in proc.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.ros
def test_sim_clock_refuses_a_negative_rate_factor(node_env):
    proc = start_node(node_env, "sim_clock", "-p", "rate_factor:=-2.0")
    assert_one_line(proc, "[sim_clock] error: parameter 'rate_factor' = -2.0: outside the allowed range [0.001, 1000]")


@pytest.mark.ros
def test_sim_clock_refuses_a_missing_params_file(node_env, tmp_path):
    missing = tmp_path / "nope.yaml"
    proc = start_node(node_env, "sim_clock", "--params-file", str(missing))
    assert_one_line(proc, f"[sim_clock] error: --params-file {missing}: <file>: no such file")


# ------------------------------------------------------------------ YAML files
def test_scientific_notation_is_a_number_in_every_yaml_file(tmp_path):
    path = tmp_path / "numbers.yaml"
    path.write_text("a: 1e9\nb: 1.5E-3\nc: -2e+5\nd: 10\ne: '1e9'\nf: 1e\n")
    assert read_yaml(path) == {"a": 1e9, "b": 1.5e-3, "c": -2e5, "d": 10, "e": "1e9", "f": "1e"}
    vehicle = read_yaml(paths.config_dir() / "vehicles" / "seed000_luo2020.yaml")
    vehicle["body"]["mass"] = "1e3"  # written into the file as the plain scalar 1e3, as a person types it
    copy = tmp_path / "car.yaml"
    copy.write_text(yaml.safe_dump(vehicle).replace("mass: '1e3'", "mass: 1e3"))
    assert "mass: 1e3\n" in copy.read_text() and load_vehicle(copy).body.mass == 1000.0


@pytest.mark.parametrize("content, where, reason", [
    (b"\x00\x01garbage", "<file>", "unacceptable character #x0000: control characters are not allowed"),
    (b"a: [1, 2\n", "line 2", "did not find expected ',' or ']'"),
    (b"a: 1\n b: 2\n", "line 2", "mapping values are not allowed"),
], ids=["binary", "unclosed_list", "bad_indent"])
def test_a_file_that_is_no_yaml_is_one_line_naming_file_and_place(tmp_path, content, where, reason):
    """PyYAML's own message spans lines (it quotes the source); the refusal is one line, as every other."""
    path = tmp_path / "scenario.yaml"
    path.write_bytes(content)
    with pytest.raises(ParameterError) as refused:
        read_yaml(path)
    assert "\n" not in str(refused.value)
    assert str(refused.value).startswith(f"{path}: {where}: invalid YAML: {reason}"), str(refused.value)
    proc = eps_sim("batch", str(path), "--out", str(tmp_path / "out"))
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert proc.stderr.startswith(f"eps-sim: error: {path}: {where}: invalid YAML: {reason}"), proc.stderr


def test_a_key_written_twice_is_refused_naming_both_lines_where_a_merge_may_override(tmp_path):
    """PyYAML keeps the last of two equal keys, silently: an edit of the first would be read as if it
    never happened. Refused on one line naming the file, both lines and the key; ``<<: *defaults``
    (a merge, the way YAML overrides) stays allowed."""
    original = (paths.config_dir() / "vehicles" / "seed000_luo2020.yaml").read_text().splitlines(keepends=True)
    first = next(n for n, line in enumerate(original) if line.lstrip().startswith("torsion_bar_stiffness:"))
    car = tmp_path / "car.yaml"
    car.write_text("".join(original[:first + 1] + ["  torsion_bar_stiffness: {value: 150.0, unit: \"N*m/rad\"}\n"]
                           + original[first + 1:]))
    reason = f"line {first + 2}: invalid YAML: the key 'torsion_bar_stiffness' appears twice (first on line {first + 1})"
    with pytest.raises(ParameterError, match=f"^{re.escape(str(car))}: {re.escape(reason)}$"):
        load_vehicle(car)
    scenario = write_variant(paths.resolve(SCENARIO), tmp_path, file_name="twice.yaml")
    data = read_yaml(scenario)
    data["vehicle"] = str(car)
    scenario.write_text(yaml.safe_dump(data, sort_keys=False))
    proc = eps_sim("batch", str(scenario), "--out", str(tmp_path / "out"))
    assert proc.returncode == 2 and proc.stderr == f"eps-sim: error: {car}: {reason}\n", proc.stderr
    merged = tmp_path / "merged.yaml"
    merged.write_text("defaults: &defaults {a: 1.0, b: 2.0}\nused:\n  <<: *defaults\n  b: 3.0\n")
    assert read_yaml(merged)["used"] == {"a": 1.0, "b": 3.0}


def test_a_run_of_more_steps_than_a_run_may_have_is_refused_naming_the_timing(tmp_path):
    """6 s in steps of 1 ns (every value in range) were 6e9 steps: the batch engine's log allocation
    failed with a MemoryError traceback. A run has at most MOST_STEPS (an hour at 1 kHz); that many pass."""
    from eps_sim.scenario import MOST_STEPS, load_scenario
    refused = write_variant(paths.resolve(SCENARIO), tmp_path, file_name="fine.yaml",
                            timing={"dt": 1e-9, "duration": 6.0})
    proc = eps_sim("batch", str(refused), "--out", str(tmp_path / "out"))
    assert proc.returncode == 2 and proc.stderr == (
        f"eps-sim: error: {refused}: timing: 6 s in steps of 1e-09 s is 6e+09 steps; a run has at most "
        f"{MOST_STEPS} (an hour at 1 kHz)\n"), proc.stderr
    most = write_variant(paths.resolve(SCENARIO), tmp_path, file_name="most.yaml", timing={"dt": 1e-5, "duration": 36.0})
    assert load_scenario(most).timing.steps == MOST_STEPS


def test_a_batch_run_whose_log_does_not_fit_in_memory_is_one_line(tmp_path):
    """The longest run's log (3.6e6 steps, about 1.5 GiB) in a process limited to 1 GiB of address space
    (about 0.8 GiB suffice for eps-sim batch of the default scenario): one line naming the size, exit 2."""
    import resource
    longest = write_variant(paths.resolve(SCENARIO), tmp_path, file_name="longest.yaml",
                            timing={"dt": 1e-5, "duration": 36.0})
    limit = 2 ** 30

    def limited() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    proc = subprocess.run([sys.executable, "-m", "eps_sim.cli", "batch", str(longest), "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, timeout=120, preexec_fn=limited)
    assert proc.returncode == 2 and re.fullmatch(
        r"eps-sim: error: out of memory: the run's log of 3600001 steps x \d+ bytes \(1\.\d GiB\) does not fit "
        r"in memory\n", proc.stderr), proc.stderr


@pytest.mark.parametrize("tag", ["eps_sim/controller/1", "eps_sim/vehicle/2", None, 1])
def test_a_vehicle_file_of_another_format_is_refused(tmp_path, tag):
    vehicle = read_yaml(paths.config_dir() / "vehicles" / "seed000_luo2020.yaml")
    vehicle["format"] = tag
    car = tmp_path / "car.yaml"
    car.write_text(yaml.safe_dump(vehicle))
    with pytest.raises(ParameterError, match=rf"^{re.escape(str(car))}: format: must be 'eps_sim/vehicle/1' "
                                             rf"\(got {re.escape(repr(tag))}\)$"):
        load_vehicle(car)
    del vehicle["format"]                          # optional, as in the other files
    car.write_text(yaml.safe_dump(vehicle))
    assert load_vehicle(car).body.mass == read_yaml(paths.config_dir() / "vehicles" / "seed000_luo2020.yaml")["body"]["mass"]["value"]


@pytest.mark.parametrize("section, value", [("model", []), ("lockstep", "fast"), ("record", 0), ("parameters", [1])])
def test_a_section_that_is_not_a_mapping_is_refused_not_read_as_the_defaults(tmp_path, section, value):
    """``model: []`` once ran with the default model (an empty list read as no section); null still means
    the defaults."""
    bad = write_variant(paths.resolve(SCENARIO), tmp_path, file_name="bad.yaml")
    data = read_yaml(bad)
    data[section] = value
    bad.write_text(yaml.safe_dump(data, sort_keys=False))
    expected = ("expected a mapping of parameter names to entries" if section == "parameters"
                else f"expected a mapping, got {type(value).__name__} {value!r}")
    with pytest.raises(ParameterError, match=f"^{re.escape(str(bad))}: {section}: {re.escape(expected)}$"):
        load_scenario(bad)
    data[section] = None
    bad.write_text(yaml.safe_dump(data, sort_keys=False))
    assert load_scenario(bad).name == "step_steer"


def test_a_duration_that_is_not_a_whole_number_of_steps_is_refused(tmp_path):
    bad = write_variant(paths.resolve(SCENARIO), tmp_path, timing={"duration": 1.0005})
    batch_refuses(bad, f"{bad}: timing.duration: 1.0005 s is not a whole number of steps of timing.dt = 0.001 s "
                       "(1000.5 steps)", tmp_path)
    near = write_variant(paths.resolve(SCENARIO), tmp_path, timing={"dt": 0.1, "duration": 2.3})  # 22.999999999999996
    assert load_scenario(near).timing.steps == 23


def test_a_manoeuvre_that_starts_after_the_end_is_refused(tmp_path):
    bad = write_variant(paths.resolve(SCENARIO), tmp_path, timing={"duration": 2.0})
    data = read_yaml(bad)
    data["driver"]["manoeuvre"]["start_time"] = 2.5
    bad.write_text(yaml.safe_dump(data, sort_keys=False))
    batch_refuses(bad, f"{bad}: driver.manoeuvre.start_time: 2.5 s is not before the end of the run "
                       "(timing.duration = 2 s)", tmp_path)


def _vehicle_copy(directory: Path, **tyres) -> Path:
    data = read_yaml(paths.config_dir() / "vehicles" / "seed000_luo2020.yaml")
    data["tyres"].update(tyres)
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / "car.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_the_magic_formula_file_is_resolved_next_to_the_vehicle_file_first(tmp_path):
    shipped = paths.config_dir() / "tyres" / "passenger_205_55r16.yaml"
    beside = tmp_path / "tyres" / "passenger_205_55r16.yaml"  # the same name as config/'s
    beside.parent.mkdir()
    beside.write_text(shipped.read_text())
    car = _vehicle_copy(tmp_path, model="magic_formula")
    assert load_vehicle(car).tyres.magic_formula_file == str(beside)
    beside.unlink()  # then config/
    assert load_vehicle(car).tyres.magic_formula_file == str(shipped)


def test_a_missing_referenced_file_is_an_error_of_the_file_and_key_that_name_it(tmp_path):
    car = _vehicle_copy(tmp_path, model="magic_formula", magic_formula_file="tyres/nope.yaml")
    with pytest.raises(ParameterError, match=re.escape(f"{car}: tyres.magic_formula_file: no such file")) as err:
        load_vehicle(car)
    assert str(err.value) == (f"{car}: tyres.magic_formula_file: no such file 'tyres/nope.yaml' (tried "
                              f"{tmp_path / 'tyres/nope.yaml'}, {paths.config_dir() / 'tyres/nope.yaml'})")
    bad = write_variant(paths.resolve(SCENARIO), tmp_path, timing={})
    data = read_yaml(bad)
    data["vehicle"] = "vehicles/nope.yaml"
    bad.write_text(yaml.safe_dump(data, sort_keys=False))
    batch_refuses(bad, f"{bad}: vehicle: no such file 'vehicles/nope.yaml' (tried {tmp_path / 'vehicles/nope.yaml'}, "
                       f"{paths.config_dir() / 'vehicles/nope.yaml'})", tmp_path)


# ------------------------------------------------------------------ report and hand-started nodes
@pytest.mark.ros
def test_the_report_honours_ros_domain_id(monkeypatch):
    monkeypatch.setenv("ROS_DOMAIN_ID", "57")
    with runs.run_domains(3) as ids:
        assert ids == [57, 57, 57]
    monkeypatch.delenv("ROS_DOMAIN_ID")
    with runs.run_domains(3) as ids:  # unset: ids reserved for the runs, held while they run
        assert len(set(ids)) == 3
        for i in ids:
            with pytest.raises(DomainReservationError, match="no free ROS domain id"):
                reserve_domain(pool=(i,))
    reserve_domain(pool=(ids[0],)).release()  # given back afterwards


def test_the_report_refuses_a_bad_ros_domain_id_before_writing_anything(tmp_path):
    out = tmp_path / "report"
    proc = run_python_m("eps_sim.report.cli", "--out", out, "--quick", timeout=60,
                        env=dict(os.environ, ROS_DOMAIN_ID="abc"))
    assert_one_line(proc, "eps-sim report: error: ROS_DOMAIN_ID = 'abc': must be an integer from 0 to 232")
    assert not out.exists()


@pytest.mark.ros
def test_a_hand_started_node_discovers_on_localhost_unless_told_otherwise(node_env):
    probe = ("import os, sys\nfrom eps_sim.nodes.common import StartupError, run_node\n"
             "class ProbeNode:\n    def __init__(self):\n"
             "        raise StartupError(os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'])\n"
             "sys.exit(run_node(ProbeNode, []))\n")
    unset = {k: v for k, v in node_env.items() if k != "ROS_AUTOMATIC_DISCOVERY_RANGE"}
    for given, seen in [(unset, "LOCALHOST"), (dict(node_env, ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET"), "SUBNET")]:
        proc = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60, env=given)
        assert_one_line(proc, f"[probe] error: {seen}")


# ------------------------------------------------------------------ the command line
def test_a_speed_below_the_models_minimum_is_refused_by_the_file_check(tmp_path):
    """0.05 m/s: the body would refuse it at its first step (the lateral models divide by u); the
    driver file's check says so first, naming the key (it said "> 0" before)."""
    bad = write_variant(paths.resolve(SCENARIO), tmp_path, timing={"duration": 1.5})
    data = read_yaml(bad)
    data["driver"]["speed"]["value"] = {"value": 0.05, "unit": "m/s"}
    bad.write_text(yaml.safe_dump(data, sort_keys=False))
    batch_refuses(bad, f"{bad}: driver.speed.value: must be >= 0.1 m/s (got 0.05)", tmp_path)


def test_a_value_a_model_refuses_during_a_batch_run_is_one_line(tmp_path, monkeypatch, capsys):
    import eps_sim.batch.engine as engine
    from eps_sim.cli import main

    def refusing(scenario, out=None):
        raise ValueError("VehicleBody needs a longitudinal speed >= 0.1 m/s\n(got 0.02)")
    monkeypatch.setattr(engine, "run_batch", refusing)
    assert main(["batch", str(paths.resolve(SCENARIO)), "--out", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err == (f"eps-sim: error: {paths.resolve(SCENARIO)}: the run stopped: VehicleBody "
                                       "needs a longitudinal speed >= 0.1 m/s (got 0.02)\n")
    assert not (tmp_path / "out").exists()


def a_car_with(tmp_path: Path, section: str, key: str, value: float) -> Path:
    """The default scenario, 1.2 s, on a copy of its car with one value changed."""
    vehicle = read_yaml(paths.config_dir() / "vehicles" / "seed000_luo2020.yaml")
    vehicle[section][key]["value"] = value
    car = tmp_path / "car.yaml"
    car.write_text(yaml.safe_dump(vehicle))
    path = write_variant(paths.resolve(SCENARIO), tmp_path, file_name="scenario.yaml", timing={"duration": 1.2})
    data = read_yaml(path)
    data["vehicle"] = str(car)
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


DIVERGED = ("the run diverged: vehicle.x is not finite from t = 0.001 s (step 1) on; a parameter or input beyond "
            "the model's range, or a dt too large for it")


def test_a_run_whose_state_stops_being_finite_raises_naming_the_signal_and_step(tmp_path):
    """g = 1e300 m/s^2 passes the checks (> 0) but overflows the loads at the first step: the run is
    not a trajectory of NaN that reads as done, it is Diverged, with the run up to there attached."""
    from eps_sim.batch.engine import BatchEngine, Diverged
    with pytest.raises(Diverged, match=f"^{re.escape(DIVERGED)}$") as raised:
        BatchEngine(load_scenario(a_car_with(tmp_path, "body", "gravity", 1e300))).run()
    trajectory = raised.value.trajectory
    assert (raised.value.signal, raised.value.step, raised.value.time_s) == ("vehicle.x", 1, 0.001)
    assert len(trajectory.time) == 1201 and np.isfinite(trajectory["vehicle.r"][0])
    assert np.isnan(trajectory["vehicle.r"][1:]).all()
    BatchEngine(load_scenario(a_car_with(tmp_path, "body", "gravity", 9.81))).run()   # the same car, sane: runs


def test_eps_sim_batch_of_a_diverging_run_keeps_the_run_and_says_where_in_one_line(tmp_path):
    scenario_file = a_car_with(tmp_path, "body", "gravity", 1e300)
    out = tmp_path / "out"
    assert_one_line(eps_sim("batch", str(scenario_file), "--out", str(out)),
                    f"eps-sim: error: {scenario_file}: {DIVERGED} (the run is in {out / 'trajectory.npz'})")
    assert json.loads((out / "run.json").read_text())["diverged"] == {"signal": "vehicle.x", "step": 1, "time_s": 0.001}
    with np.load(out / "trajectory.npz") as saved:
        assert saved["time"].shape == (1201,) and np.isnan(saved["vehicle__r"][1:]).all()


@pytest.mark.ros
@pytest.mark.parametrize("composition", ["single", "processes"])
def test_eps_sim_run_of_a_diverging_car_fails_the_lockstep_naming_topic_step_and_publisher(tmp_path, composition):
    """README ("Batch runs"): in `eps-sim run` the first non-finite sample fails the lockstep's integrity
    check -- exit 4, one line naming the topic, the step and its publisher (vehicle_body) -- and the bag
    is closed (test_eps_sim_batch_... above: the same car with a sane g runs)."""
    scenario_file = a_car_with(tmp_path, "body", "gravity", 1e300)
    out = tmp_path / "out"
    proc = eps_sim("run", str(scenario_file), "--out", str(out), "--composition", composition, env=isolated_env())
    assert proc.returncode == 4, proc.stdout + proc.stderr
    line = next(line for line in proc.stderr.splitlines() if "lockstep integrity:" in line)
    assert re.search(r"lockstep integrity: \w+: invalid sample on /vehicle/\S+ at step [12]: non-finite value", line), line
    assert "1 publisher(s): /vehicle_body" in line and "Traceback" not in proc.stderr, proc.stderr
    assert (out / "bag" / "metadata.yaml").is_file()


def test_eps_sim_faults_of_a_diverging_car_is_one_line_from_its_worker_processes(tmp_path):
    """The runs of `eps-sim faults` go through worker processes: a Diverged there is pickled back (once
    it came back as 'a process in the process pool was terminated abruptly')."""
    import pickle

    from eps_sim.batch.errors import Diverged
    again = pickle.loads(pickle.dumps(Diverged("vehicle.x", 1, 0.001, object(), "/a/b.yaml")))
    assert (str(again), again.scenario_path, again.trajectory) == (DIVERGED, "/a/b.yaml", None)
    scenario_file = a_car_with(tmp_path, "body", "gravity", 1e300)
    data = read_yaml(scenario_file)
    data["faults"] = [{"type": "assist_loss", "start": {"time": 0.5}}]
    scenario_file.write_text(yaml.safe_dump(data, sort_keys=False))
    out = tmp_path / "out"
    proc = eps_sim("faults", str(scenario_file), "--out", str(out))
    assert_one_line(proc, f"eps-sim: error: {out / 'scenarios' / 'fault_free.yaml'}: {DIVERGED}")


def test_a_speed_too_large_for_the_linear_models_discretisation_is_the_one_diverged_line(tmp_path):
    """u = 1e300 m/s (>= 0.1, accepted) makes e^(A dt) overflow: no numpy warnings, the run's one line."""
    scenario_file = write_variant(paths.resolve(SCENARIO), tmp_path, file_name="fast.yaml", timing={"duration": 1.2})
    data = read_yaml(scenario_file)
    data["driver"]["speed"]["value"] = 1e300
    scenario_file.write_text(yaml.safe_dump(data, sort_keys=False))
    out = tmp_path / "out"
    assert_one_line(eps_sim("batch", str(scenario_file), "--out", str(out)),
                    f"eps-sim: error: {scenario_file}: {DIVERGED} (the run is in {out / 'trajectory.npz'})")


def test_a_gear_ratio_too_large_for_a_float_squared_is_one_line_not_a_traceback(tmp_path):
    """G_a = 1e300 (> 0, accepted) once raised OverflowError in G_a ** 2 past the CLI."""
    proc = eps_sim("batch", str(a_car_with(tmp_path, "steering", "motor_gear_ratio", 1e300)), "--out", str(tmp_path / "out"))
    assert "Traceback" not in proc.stderr and proc.returncode == 2, proc.stderr
    assert [x for x in proc.stderr.splitlines() if x.strip()][0].startswith("eps-sim: error: "), proc.stderr


def test_the_version_and_every_commands_exit_statuses_are_in_the_help():
    from eps_sim import __version__
    from eps_sim.cli import build_parser
    version = eps_sim("--version")
    assert version.returncode == 0 and version.stdout == f"eps-sim {__version__}\n"
    parser = build_parser()
    commands = next(a for a in parser._actions if a.dest == "command").choices
    assert {"quickstart", "batch", "run", "bag", "replay", "analyze", "report", "stability", "sweep"} <= set(commands)
    def every_command(parser, name):
        yield name, parser
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for sub, command in action.choices.items():
                    yield from every_command(command, f"{name} {sub}")
    checked = dict(every_command(parser, "eps-sim"))
    assert {"eps-sim bag info", "eps-sim bag recover", "eps-sim replay"} <= set(checked)
    for name, command in checked.items():     # README: every command's --help ends with its exit statuses
        assert command.format_help().strip().split("\n\n")[-1].startswith("exit status"), name


# ------------------------------------------------------------------ a scenario's own parameters
def _with_parameters(tmp_path: Path, parameters) -> Path:
    path = write_variant(paths.resolve(SCENARIO), tmp_path)
    data = read_yaml(path)
    data["parameters"] = parameters
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


DAMPING = {"value": 0.002, "unit": "N*m*s/rad", "source": "chosen", "note": "a test"}


def test_a_scenarios_parameters_replace_the_files_entries_under_the_callers_overrides(tmp_path):
    path = _with_parameters(tmp_path, {"vehicle.steering.motor_damping": DAMPING})
    assert load_scenario(path).vehicle.steering.motor_damping == 0.002
    assert load_scenario(path, {"vehicle.steering.motor_damping": 0.01}).vehicle.steering.motor_damping == 0.01
    assert load_scenario(paths.resolve(SCENARIO)).vehicle.steering.motor_damping == 0.02     # the file's


@pytest.mark.ros
def test_every_node_uses_the_scenarios_parameters(ros_context, tmp_path):
    path = _with_parameters(tmp_path, {"vehicle.steering.motor_damping": DAMPING})
    plant = SteeringPlantNode(context=ros_context, parameter_overrides=[Parameter("scenario_file", value=str(path))])
    try:
        assert plant.get_parameter("vehicle.steering.motor_damping").value == 0.002
        assert plant.part.column.params.motor_damping == 0.002
    finally:
        plant.close()


@pytest.mark.parametrize("parameters, key, why", [
    ([1, 2], "parameters", "expected a mapping of parameter names to entries"),
    ({"body.mass": {**DAMPING}}, "parameters.body.mass", "must start with one of vehicle., controller., driver."),
    ({"vehicle.steering.motor_damping": 0.002}, "parameters.vehicle.steering.motor_damping",
     "expected an entry {value, unit, source}"),
    ({"vehicle.steering.motor_damping": {"value": 0.002, "unit": "N*m*s/rad"}},
     "parameters.vehicle.steering.motor_damping", "missing source"),
    ({"vehicle.steering.motor_dampng": {**DAMPING}}, "parameters.vehicle.steering.motor_dampng",
     "vehicle.steering.motor_damping"),
    ({"vehicle.steering.motor_damping": {**DAMPING, "unit": "kg"}}, "parameters.vehicle.steering.motor_damping",
     "unit is 'kg', expected 'N*m*s/rad'"),
    ({"vehicle.steering.motor_damping": {**DAMPING, "value": -1.0}}, "parameters.vehicle.steering.motor_damping",
     "must be >= 0 N*m*s/rad (got -1)"),
    ({"controller.current_limit": {"value": 5.0, "unit": "kA", "source": "x"}}, "parameters.controller.current_limit",
     "unit is 'kA', expected 'A'"),
])
def test_a_bad_scenario_parameter_names_the_scenario_file_and_key(tmp_path, parameters, key, why):
    path = _with_parameters(tmp_path, parameters)
    with pytest.raises(ParameterError, match=re.escape(f"{path}: {key}: ") + ".*" + re.escape(why)) as caught:
        load_scenario(path)
    assert caught.value.file == str(path) and caught.value.key == key and why in caught.value.reason, caught.value
    out = tmp_path / "out"
    done = eps_sim("batch", str(path), "--out", str(out))
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1 and f"{path}: {key}: " in done.stderr
    assert not out.exists()


@pytest.mark.parametrize("option, value, line", [
    ("--summary-speed", "nan", "--summary-speed must be a speed > 0 m/s (got nan)"),
    ("--summary-speed", "0", "--summary-speed must be a speed > 0 m/s (got 0.0)"),
    ("--speeds", "1:60:0", "--speeds: n must be >= 1 (got 0)"),
    ("--speeds", "40:5:4", "--speeds must rise: start < stop (got '40:5:4')"),
    ("--speeds", "20:20:3", "--speeds must rise: start < stop (got '20:20:3')"),
])
def test_eps_sim_stability_refuses_a_bad_option_value_in_one_line(tmp_path, option, value, line):
    proc = eps_sim("stability", "--scenario", str(paths.resolve(SCENARIO)), "--no-plots", "--speeds", "5:40:4",
                   option, value, "--out", str(tmp_path / "out"))
    assert_one_line(proc, f"eps-sim stability: error: {line}")
    assert not (tmp_path / "out").exists()
