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


#: The example controller, publishing a status stamped as each command (what a controller with its own
#: supervision would put on /eps/status, in its layout: eps_sim.nodes.topics.STATUS_NAMES).
WITH_STATUS = """
import importlib.util, sys
spec = importlib.util.spec_from_file_location("external_eps_controller", {script!r})
example = importlib.util.module_from_spec(spec)
spec.loader.exec_module(example)
from sensor_msgs.msg import JointState


class WithStatus(example.ExternalEpsController):
    def __init__(self):
        super().__init__()
        status = self.create_publisher(JointState, "eps/status", example.QOS)
        send = self.pub.publish

        def publish(command):
            send(command)
            step = (command.header.stamp.sec * example.NS + command.header.stamp.nanosec) // self.dt_ns
            out = JointState(name={names!r}, position=[0.0, 0.0, 1.0, 25.0 + step])
            out.header.stamp = command.header.stamp
            status.publish(out)
        self.pub.publish = publish


example.ExternalEpsController = WithStatus
example.main(sys.argv)
"""


@pytest.mark.ros
def test_an_external_controllers_own_status_on_eps_status_is_recorded(tmp_path):
    """README: an external controller may publish its own status on /eps/status. eps-sim's plan records it
    as it comes (not acked: the recorder cannot know it will come), so the bag and its analysis have it."""
    script = tmp_path / "with_status.py"
    script.write_text(WITH_STATUS.format(script=str(SCRIPT), names=list(topics.STATUS_NAMES)))
    scenario = load_scenario(DATA / "short_step.yaml")
    result = run_scenario(scenario, tmp_path / "run", participants=("driver_input", "steering_plant", "vehicle_body"),
                          extra_nodes=[("external_eps_controller", [sys.executable, str(script)])],
                          extra_required=[topics.MOTOR_COMMAND], env=isolated_env(), wall_timeout_s=120)
    assert result.returncode == 0, result.message
    from eps_sim.analysis.signals import load_signals
    sig = load_signals(tmp_path / "run" / "bag")
    n = scenario.timing.steps + 1
    assert "/eps/status" in sig.topics and "/eps/assist_torque" not in sig.topics
    temperature = sig["controller.winding_temperature"]
    # every step's status is in the bag, the values its own; the last one may miss the bag's close (the
    # recorder does not wait for it)
    from eps_sim.bag import read_messages
    steps = [(m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec) // scenario.timing.dt_ns
             for _, _, m in read_messages(tmp_path / "run" / "bag", [topics.STATUS])]
    assert steps in (list(range(n)), list(range(n - 1))), steps[-3:]
    assert np.array_equal(temperature[:-1], 25.0 + np.arange(n - 1)), temperature[-5:]
    assert np.all(sig["controller.supervision_state"] == 0.0) and np.all(sig["controller.assist_scale"] == 1.0)
