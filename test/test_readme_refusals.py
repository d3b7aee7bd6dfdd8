"""README's "Parameter files" refusals at the interface a user meets them, `eps-sim batch`: each bad file
(the loader's cross-field checks, a road-wheel input in torque mode, an initial state the model does not
have, a steady state with both states or with the path-following driver) is one line naming the file,
the key and the reason, exit status 2, and no output directory."""
from __future__ import annotations

import copy
from pathlib import Path

import pytest
import yaml

from helpers import REPO, run_python_m

CONFIG = REPO / "config"
STEP = yaml.safe_load((CONFIG / "scenarios" / "step_steer.yaml").read_text())
LANE_CHANGE = yaml.safe_load((CONFIG / "scenarios" / "iso3888_1_double_lane_change.yaml").read_text())
VEHICLE = yaml.safe_load((CONFIG / "vehicles" / "seed000_luo2020.yaml").read_text())
CONTROLLER = yaml.safe_load((CONFIG / "controllers" / "column_eps_default.yaml").read_text())


def soft_tyres_with_a_front_bar(vehicle):
    """The suspension sized by its springs and bars (no roll_gradient) on tyres softer than the ride rate."""
    vehicle["suspension"].pop("roll_gradient")
    vehicle["suspension"]["front_anti_roll_bar"] = {"value": 20000.0, "unit": "N*m/rad", "source": "test"}
    vehicle["suspension"]["tyre_vertical_stiffness"] = {"value": 1000.0, "unit": "N/m", "source": "test"}


def too_much_inertia_compensation(controller):
    controller["inertia_compensation"]["gain"]["value"] = 1.0


CASES = {
    "suspension the tyres cannot carry": (
        STEP, soft_tyres_with_a_front_bar, None, None,
        "{vehicle}: suspension: ride rate 9255.96 N/m needs a tyre stiffer than 1000 N/m (the tyre alone is softer "
        "than the required series rate)"),
    "inertia compensation above the column's inertia": (
        STEP, None, too_much_inertia_compensation, None,
        "{controller}: inertia_compensation.gain: 1 kg*m^2 must be below the column's inertia J_c + G_a^2 J_m "
        "(0.0494 kg*m^2): positive acceleration feedback beyond it is unstable (steering of {vehicle})"),
    "road-wheel input in torque mode": (
        STEP, None, None, lambda s: s["driver"].update(input="road_wheel", mode="torque"),
        "{scenario}: driver.input: road_wheel needs mode angle (got mode 'torque'): the road-wheel angle is "
        "prescribed, the steering rigid"),
    "a handwheel state in angle mode": (
        STEP, None, None, lambda s: s.update(initial={"steering": {"theta_h": 0.1}}),
        "{scenario}: initial.steering.theta_h: not a state of this column (in angle mode the handwheel is the "
        "driver's input) (states: theta_c, omega_c)"),
    "a steady state and states": (
        STEP, None, None, lambda s: s.update(initial={"steady_state": True, "vehicle": {"r": 0.1}}),
        "{scenario}: initial.steady_state: give either steady_state or states, not both (the steady state sets "
        "every state)"),
    "a steady state with the path-following driver": (
        LANE_CHANGE, None, None, lambda s: s.update(initial={"steady_state": True}),
        "{scenario}: initial.steady_state: the path-following driver's input depends on the "),
}


@pytest.mark.parametrize("case", CASES)
def test_a_bad_file_is_one_line_naming_file_key_and_reason(tmp_path: Path, case: str):
    scenario_data, change_vehicle, change_controller, change_scenario = CASES[case][:4]
    expected = CASES[case][4]
    data = copy.deepcopy(scenario_data)
    files = {"vehicle": CONFIG / "vehicles" / "seed000_luo2020.yaml",
             "controller": CONFIG / "controllers" / "column_eps_default.yaml"}
    for kind, change, content in (("vehicle", change_vehicle, VEHICLE), ("controller", change_controller, CONTROLLER)):
        if change is not None:
            changed = copy.deepcopy(content)
            change(changed)
            files[kind] = tmp_path / f"{kind}.yaml"
            files[kind].write_text(yaml.safe_dump(changed, sort_keys=False))
    data.update(vehicle=str(files["vehicle"]), controller=str(files["controller"]))
    if change_scenario is not None:
        change_scenario(data)
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(yaml.safe_dump(data, sort_keys=False))
    out = tmp_path / "out"
    proc = run_python_m("eps_sim.cli", "batch", str(scenario), "--out", str(out), timeout=120)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("eps-sim: error: " + expected.format(scenario=scenario, **files)), lines[0]
    assert not out.exists()
