"""Loading many variants of one scenario is cached (parsed YAML, the checked sections of a vehicle, a
controller, a driver), and the caches change nothing: each caller gets its own data, an edited file
is read anew, and a refused value is refused every time."""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from eps_sim.driver import make_driver_config
from eps_sim.params.errors import ParameterError
from eps_sim.params.vehicle import load_vehicle
from eps_sim.params.yamlfile import read_yaml
from eps_sim.scenario import load_scenario

REPO = Path(__file__).resolve().parents[1]
VEHICLE = REPO / "config" / "vehicles" / "seed000_luo2020.yaml"


def test_each_read_of_a_file_is_the_callers_own_copy(tmp_path):
    first = read_yaml(VEHICLE)
    first["body"]["mass"]["value"] = -1.0
    first.clear()
    assert read_yaml(VEHICLE)["body"]["mass"]["value"] == 1000.0


def test_an_edited_vehicle_file_is_loaded_anew(tmp_path):
    path = tmp_path / "car.yaml"
    shutil.copy(VEHICLE, path)
    assert load_vehicle(path).body.mass == 1000.0
    path.write_text(path.read_text(encoding="utf-8").replace("value: 1000.0, unit: kg", "value: 1250.0, unit: kg", 1),
                    encoding="utf-8")
    assert load_vehicle(path).body.mass == 1250.0
    path.write_text(path.read_text(encoding="utf-8").replace("value: 1250.0, unit: kg", "value: -3.0, unit: kg", 1),
                    encoding="utf-8")
    with pytest.raises(ParameterError, match=r"car\.yaml: body\.mass"):
        load_vehicle(path)


def test_a_refused_override_is_refused_every_time_and_a_good_one_after_it_loads():
    scenario = REPO / "config" / "scenarios" / "step_steer.yaml"
    for _ in range(2):
        with pytest.raises(ParameterError, match=r"vehicle\.body\.mass"):
            load_scenario(scenario, {"vehicle.body.mass": -5.0})
    assert load_scenario(scenario, {"vehicle.body.mass": 1100.0}).vehicle.body.mass == 1100.0
    assert load_scenario(scenario).vehicle.body.mass == 1000.0


def test_a_driver_section_is_checked_again_when_it_differs():
    driver = read_yaml(REPO / "config" / "scenarios" / "step_steer.yaml")["driver"]
    assert make_driver_config(driver, "a.yaml") == make_driver_config(read_yaml(
        REPO / "config" / "scenarios" / "step_steer.yaml")["driver"], "a.yaml")
    driver["speed"]["value"] = 31.0
    assert make_driver_config(driver, "a.yaml").speed.value == 31.0
    driver["speed"]["value"] = "fast"
    with pytest.raises(ParameterError, match=r"a\.yaml: driver\.speed"):
        make_driver_config(driver, "a.yaml")
    with pytest.raises(ParameterError, match=r"a\.yaml: driver\.speed"):
        make_driver_config(driver, "a.yaml")


def test_a_section_of_a_file_is_checked_once_for_the_same_data_and_again_when_it_differs():
    """Two variants that change the steering share the checked body section of the file (the same
    object) and get their own steering; a refused value in the changed section is refused every time."""
    scenario = REPO / "config" / "scenarios" / "step_steer.yaml"
    stiffer = load_scenario(scenario, {"vehicle.steering.torsion_bar_stiffness": 150.0}).vehicle
    softer = load_scenario(scenario, {"vehicle.steering.torsion_bar_stiffness": 90.0}).vehicle
    assert stiffer.body is softer.body and stiffer.roll is softer.roll
    assert (stiffer.steering.torsion_bar_stiffness, softer.steering.torsion_bar_stiffness) == (150.0, 90.0)
    assert load_scenario(scenario).vehicle.steering.torsion_bar_stiffness == \
        read_yaml(load_scenario(scenario).vehicle_path)["steering"]["torsion_bar_stiffness"]["value"]
    for _ in range(2):
        with pytest.raises(ParameterError, match=r"vehicle\.steering\.torsion_bar_stiffness.*-1"):
            load_scenario(scenario, {"vehicle.steering.torsion_bar_stiffness": -1.0})


def test_a_scenario_file_loads_its_variants_from_the_files_as_it_read_them(tmp_path):
    """ScenarioFile (a sweep's task) reads the vehicle file once: a variant loaded after the file was
    edited has the values read at the start; load_scenario, a new read, has the edited ones."""
    import yaml
    from eps_sim.scenario import ScenarioFile
    shutil.copy(VEHICLE, tmp_path / "car.yaml")
    data = read_yaml(REPO / "config" / "scenarios" / "step_steer.yaml")
    data["vehicle"] = "car.yaml"
    data["controller"] = str(REPO / "config" / "controllers" / "column_eps_default.yaml")
    (tmp_path / "run.yaml").write_text(yaml.safe_dump(data), encoding="utf-8")
    task = ScenarioFile(tmp_path / "run.yaml")
    car = tmp_path / "car.yaml"
    car.write_text(car.read_text(encoding="utf-8").replace("value: 1000.0, unit: kg", "value: 1250.0, unit: kg", 1),
                   encoding="utf-8")
    change = {"vehicle.steering.torsion_bar_stiffness": 150.0}
    assert task.load(change).vehicle.body.mass == 1000.0
    assert load_scenario(tmp_path / "run.yaml", change).vehicle.body.mass == 1250.0
