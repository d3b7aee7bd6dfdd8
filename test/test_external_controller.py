"""scripts/external_eps_controller.py (rclpy + messages only) replaces eps_controller and steers the car."""
from __future__ import annotations

import ast
import sys
from pathlib import Path

import numpy as np
import pytest

from eps_sim.batch.engine import BatchEngine
from eps_sim.nodes import topics
from eps_sim.runner import run_scenario
from eps_sim.scenario import load_scenario

from helpers import DATA, isolated_env, signals_from_bag

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "external_eps_controller.py"


def test_example_imports_only_rclpy_and_message_packages():
    tree = ast.parse(SCRIPT.read_text())
    modules = {n.module.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    modules |= {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    assert modules <= {"rclpy", "rosgraph_msgs", "sensor_msgs", "std_msgs", "geometry_msgs", "diagnostic_msgs"}, modules


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.parametrize("namespace", ["/", "/car1"])
def test_external_controller_replaces_the_builtin_one_and_assists(tmp_path, namespace):
    """Also in a namespace: its relative topic names move with ``-r __ns:=`` as the simulator's do."""
    scenario = load_scenario(DATA / "short_step.yaml")
    cmd = [sys.executable, str(SCRIPT), "--ros-args", "-p", "assist_gain:=3.0", "-r", f"__ns:={namespace}"]
    recorded = [t for t, _, publisher in topics.ALL_TOPICS if publisher != "eps_controller"] + [topics.MOTOR_COMMAND]
    result = run_scenario(scenario, tmp_path, participants=("driver_input", "steering_plant", "vehicle_body"),
                          extra_nodes=[("external_eps_controller", cmd)], extra_required=[topics.MOTOR_COMMAND],
                          record_topics=recorded, env=isolated_env(), wall_timeout_s=120, namespace=namespace)
    assert result.returncode == 0, result.message
    # it stopped by itself on sim_clock's end-of-run signal, as the built-in nodes do
    assert "sim_clock ended the run: done" in (tmp_path / "logs" / "external_eps_controller.log").read_text()
    sig = signals_from_bag(tmp_path / "bag")
    n = scenario.timing.steps + 1
    assert len(sig["controller.motor_command"]) == n
    # it followed the stamping rule: command k = 3 * torsion(k-1) / 0.6, exactly
    expected = np.clip(3.0 * sig["plant.torsion_bar_torque"][:-1] / 0.6, -60, 60)
    assert np.array_equal(sig["controller.motor_command"][1:], expected)
    # and it steered the car: yaw rate builds up, with less driver effort than manual steering
    assert sig["vehicle.r"][-1] > 0.1
    manual = type(scenario)(**{**scenario.__dict__, "controller_path": None})
    torsion_manual = BatchEngine(manual).run()["plant.torsion_bar_torque"]
    assert sig["plant.torsion_bar_torque"][-1] < 0.5 * torsion_manual[-1]
