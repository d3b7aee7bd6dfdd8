"""Namespaces: every topic of the simulator is relative (eps_sim.lockstep.protocol.ros_name), so
``eps-sim run --namespace NS`` (``-r __ns:=NS`` on every node) moves a whole simulator, and two of
them run side by side in one ROS domain, next to one at the root."""
from __future__ import annotations

import json
import subprocess
import sys
import time

import pytest

from eps_sim.lockstep import protocol
from eps_sim.nodes import topics
from eps_sim.runner import RunError, check_namespace, run_plan
from eps_sim.scenario import load_scenario

from helpers import DATA, by_topic, isolated_env, run_python_m


def test_names_are_relative_and_map_back_at_any_namespace():
    assert protocol.ros_name(topics.ODOM) == "vehicle/odom" and protocol.ros_name("clock") == "clock"
    assert protocol.sim_name("/", "/vehicle/odom") == "/vehicle/odom"
    assert protocol.sim_name("/car1", "/car1/vehicle/odom") == "/vehicle/odom"
    assert protocol.sim_name("/car1", "/car10/vehicle/odom") is None        # another namespace
    assert protocol.sim_name("/car1", "/rosout") is None


@pytest.mark.parametrize("given, full", [("car1", "/car1"), ("/car1", "/car1"), ("/fleet/car_2", "/fleet/car_2"),
                                         ("/", "/"), ("", "/")])
def test_a_namespace_is_made_absolute(given, full):
    assert check_namespace(given) == full


@pytest.mark.parametrize("bad, why", [("1car", "starts with a number"), ("/car 1", "other than alphanumerics"),
                                      ("/car1/", "must not end with a '/'"), ("//car1", "repeated '/'")])
def test_an_invalid_namespace_is_one_line_naming_it(bad, why):
    with pytest.raises(RunError, match=f"--namespace '{bad}': not a valid ROS namespace: .*{why}"):
        check_namespace(bad, what="--namespace")
    done = run_python_m("eps_sim.cli", "run", DATA / "short_step.yaml", "--out", "never_made",
                        "--namespace", bad, timeout=60)
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert f"--namespace '{bad}': not a valid ROS namespace" in done.stderr


@pytest.mark.parametrize("composition", ["single", "processes"])
def test_every_node_of_the_plan_gets_the_namespace(tmp_path, composition):
    scenario = load_scenario(DATA / "short_step.yaml")
    plan = run_plan(scenario, tmp_path, composition=composition, namespace="/car1")
    arguments = [a for p in plan.processes for a in p.arguments]
    assert sum("__ns:=/car1" in a for a in arguments) == 6              # 4 participants, recorder, sim_clock
    root = run_plan(scenario, tmp_path, composition=composition)
    assert not any("__ns:=" in a for p in root.processes for a in p.arguments)


@pytest.mark.ros
@pytest.mark.slow
def test_two_namespaced_simulators_and_one_at_the_root_run_at_once_in_one_domain(tmp_path):
    """Three runs of one scenario at the same time on one domain: /car1 (every node its own
    process), /car2 (composed) and the root. Had any topic stayed absolute, the lockstep would see
    a second publisher of it and fail the run (a foreign sample); each bag holds exactly the root
    run's messages, under the root names."""
    env = isolated_env()
    runs = {"car1": ["--namespace", "/car1", "--composition", "processes"],
            "car2": ["--namespace", "car2", "--composition", "single"],
            "root": []}
    procs = {name: subprocess.Popen([sys.executable, "-m", "eps_sim.cli", "-q", "run", str(DATA / "short_step.yaml"),
                                     "--out", str(tmp_path / name), "--wall-timeout", "150", *extra],
                                    env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
             for name, extra in runs.items()}
    deadline = time.monotonic() + 180
    outputs = {name: p.communicate(timeout=max(1.0, deadline - time.monotonic()))[0] for name, p in procs.items()}
    assert {name: p.returncode for name, p in procs.items()} == {name: 0 for name in runs}, outputs
    assert {name: json.loads((tmp_path / name / "run.json").read_text())["namespace"] for name in runs} == \
        {"car1": "/car1", "car2": "/car2", "root": "/"}
    reference = by_topic(tmp_path / "root" / "bag")
    assert sorted(reference) == sorted(t for t, _, _ in topics.ALL_TOPICS)
    assert len(reference[topics.ODOM]) == load_scenario(DATA / "short_step.yaml").timing.steps + 1
    for name in ("car1", "car2"):
        assert by_topic(tmp_path / name / "bag") == reference, name
