"""eps-sim validate and fit on the simulator's own bags: a car with a stiffer torsion bar run by
`eps-sim run` (ROS lockstep, the recorder), then replayed from its bag without a map."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from helpers import isolated_env

from eps_sim.runner import run_scenario
from eps_sim.scenario import load_scenario, write_variant

pytestmark = [pytest.mark.ros, pytest.mark.slow]

DATA = Path(__file__).parent / "data"
REPO = Path(__file__).resolve().parents[1]
VEHICLE = REPO / "config" / "vehicles" / "seed000_luo2020.yaml"
CONTROLLER = REPO / "config" / "controllers" / "column_eps_default.yaml"
RECORDED_STIFFNESS = 135.0          # N*m/rad; the vehicle file's: 115


def eps_sim(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "eps_sim.cli", *args], capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def own_bag(tmp_path_factory) -> Path:
    """fit_step.yaml's car with a stiffer torsion bar, run by the ROS lockstep and recorded."""
    tmp = tmp_path_factory.mktemp("own")
    scenario_path = write_variant(DATA / "fit_step.yaml", tmp, file_name="stiffer.yaml", parameters={
        "vehicle.steering.torsion_bar_stiffness": {"value": RECORDED_STIFFNESS, "unit": "N*m/rad",
                                                   "source": "test: the recorded car"}})
    result = run_scenario(load_scenario(scenario_path), tmp / "run", env=isolated_env(), wall_timeout_s=120)
    assert result.returncode == 0, result.message
    return tmp / "run" / "bag"


def _stiffer_vehicle(tmp_path: Path) -> Path:
    data = yaml.safe_load(VEHICLE.read_text(encoding="utf-8"))
    data["steering"]["torsion_bar_stiffness"]["value"] = RECORDED_STIFFNESS
    data["tyres"]["magic_formula_file"] = str(REPO / "config" / "tyres" / "passenger_205_55r16.yaml")
    path = tmp_path / "stiffer.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def test_validate_tells_the_recorded_car_from_the_file_car(own_bag, tmp_path):
    proc = eps_sim("validate", str(own_bag), "--vehicle", str(VEHICLE), "--controller", str(CONTROLLER),
                   "--out", str(tmp_path / "file_car"))
    assert proc.returncode == 0, proc.stderr
    file_car = json.loads((tmp_path / "file_car" / "validation.json").read_text())["scores"]["all:given"]
    proc = eps_sim("validate", str(own_bag), "--vehicle", str(_stiffer_vehicle(tmp_path)), "--controller",
                   str(CONTROLLER), "--out", str(tmp_path / "recorded_car"))
    assert proc.returncode == 0, proc.stderr
    recorded_car = json.loads((tmp_path / "recorded_car" / "validation.json").read_text())["scores"]["all:given"]
    # the inputs are the bag's (the handwheel angle, the speed), the rest is compared
    assert {"torsion_bar_torque", "motor_current", "yaw_rate", "lateral_acceleration"} <= set(recorded_car)
    assert "handwheel_angle" not in recorded_car and "speed" not in recorded_car
    for name in ("torsion_bar_torque", "motor_current", "yaw_rate"):
        # the replay differs from the run only by its rate: the recorded angle's difference quotient
        assert recorded_car[name]["nrmse"] < 1e-4, (name, recorded_car[name])
        assert file_car[name]["nrmse"] > 30 * recorded_car[name]["nrmse"], name


def test_fit_finds_the_recorded_torsion_bar_from_the_bag_alone(own_bag, tmp_path):
    spec = tmp_path / "spec.yaml"
    spec.write_text(yaml.safe_dump({
        "format": "eps_sim/fit/1", "name": "own_bag", "vehicle": str(VEHICLE), "controller": str(CONTROLLER),
        "model": {"dof": "roll3dof", "linear": True},
        "recordings": [{"name": "step", "bag": str(own_bag)}],
        "inputs": ["handwheel_angle", "speed"],
        "outputs": {"torsion_bar_torque": {}, "yaw_rate": {}},
        "parameters": {"vehicle.steering.torsion_bar_stiffness": {"low": 50.0, "high": 400.0},
                       "vehicle.steering.column_damping": {"low": 0.01, "high": 3.0}}}), encoding="utf-8")
    proc = eps_sim("fit", str(spec), "--out", str(tmp_path / "fit"))
    assert proc.returncode == 0, proc.stderr
    fitted = {p["name"]: p for p in json.loads((tmp_path / "fit" / "report.json").read_text())["parameters"]}
    assert fitted["vehicle.steering.torsion_bar_stiffness"]["fitted"] == pytest.approx(RECORDED_STIFFNESS, rel=1e-3)
    assert fitted["vehicle.steering.column_damping"]["fitted"] == pytest.approx(0.3, rel=1e-2)
