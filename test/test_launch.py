"""launch/sim.launch.py, checked without the launch package (not on PyPI; the Docker image runs it:
docker/test.sh): its actions, run through stand-ins of the launch classes, name installed
executables, existing parameter files and exactly `eps-sim run`'s processes; the processes it
starts, started here by hand, run the scenario to its end and stop by themselves."""
from __future__ import annotations

import importlib.util
import shlex
import subprocess
import sys
import types
from pathlib import Path

import pytest

from eps_sim import launching
from eps_sim.nodes import topics
from eps_sim.runner import COMPOSED, executable, run_plan
from eps_sim.scenario import load_scenario
from helpers import DATA, by_topic, isolated_env

REPO = Path(__file__).resolve().parents[1]
LAUNCH_FILE = REPO / "src/eps_sim/launch/sim.launch.py"


class Recorded:
    """A stand-in of a launch class: keeps its arguments."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


def stand_in_modules(monkeypatch) -> None:
    names = {"launch": ["LaunchDescription"],
             "launch.actions": ["DeclareLaunchArgument", "EmitEvent", "OpaqueFunction", "RegisterEventHandler"],
             "launch.event_handlers": ["OnProcessExit"], "launch.events": ["Shutdown"],
             "launch_ros": [], "launch_ros.actions": ["Node"]}
    for module, classes in names.items():
        m = types.ModuleType(module)
        for c in classes:
            setattr(m, c, type(c, (Recorded,), {}))
        monkeypatch.setitem(sys.modules, module, m)

    class LaunchConfiguration:
        def __init__(self, name):
            self.name = name

        def perform(self, context):
            return context[self.name]
    substitutions = types.ModuleType("launch.substitutions")
    substitutions.LaunchConfiguration = LaunchConfiguration
    monkeypatch.setitem(sys.modules, "launch.substitutions", substitutions)


def load_launch_file(monkeypatch):
    stand_in_modules(monkeypatch)
    spec = importlib.util.spec_from_file_location("sim_launch", LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def launched(monkeypatch, **values):
    """(declared arguments, the actions the OpaqueFunction returns) for launch arguments ``values``."""
    module = load_launch_file(monkeypatch)
    (entities,) = module.generate_launch_description().args
    declared = {e.args[0]: e.kwargs["default_value"] for e in entities if type(e).__name__ == "DeclareLaunchArgument"}
    (opaque,) = [e for e in entities if type(e).__name__ == "OpaqueFunction"]
    return declared, opaque.kwargs["function"](dict(declared, **values))


def installed_executables() -> set[str]:
    import re
    text = (REPO / "src/eps_sim/setup.py").read_text()
    return set(re.findall(r'^\s+"(\w+)": "eps_sim\.[\w.]+:main",$', text, re.M)) | {COMPOSED}


@pytest.mark.parametrize("composition", ["single", "processes"])
@pytest.mark.parametrize("external", ["false", "true"], ids=["builtin-controller", "external-controller"])
def test_the_launch_file_starts_eps_sim_runs_processes(monkeypatch, tmp_path, composition, external):
    out = tmp_path / "out"
    declared, actions = launched(monkeypatch, out=str(out), composition=composition, external_controller=external)
    assert declared == {name: default for name, default, _ in launching.LAUNCH_ARGUMENTS}
    nodes = [a for a in actions if type(a).__name__ == "Node"]
    scenario = load_scenario(REPO / "config" / declared["scenario"])
    participants = ("driver_input", "steering_plant", "vehicle_body") if external == "true" else \
        ("driver_input", "eps_controller", "steering_plant", "vehicle_body")
    plan = run_plan(scenario, out, participants=participants, composition=composition,
                    extra_required=[topics.MOTOR_COMMAND] if external == "true" else [])
    assert [(n.kwargs["executable"], n.kwargs["arguments"]) for n in nodes] == \
        [(p.executable, p.arguments) for p in plan.processes]
    for node in nodes:
        assert node.kwargs["package"] == "eps_sim" and node.kwargs["executable"] in installed_executables()
        words = [w for a in node.kwargs["arguments"] for w in shlex.split(a)] if composition == "single" \
            else node.kwargs["arguments"]
        files = [words[i + 1] for i, w in enumerate(words) if w == "--params-file"]
        files += [w.split(":=", 1)[1] for w in words if w.startswith("scenario_file:=")]
        assert files and all(Path(f).is_file() for f in files), files
    (handler,) = [a for a in actions if type(a).__name__ == "RegisterEventHandler"]
    (on_exit,) = handler.args
    assert on_exit.kwargs["target_action"] is nodes[-1]          # sim_clock, or the process holding it
    (emit,) = on_exit.kwargs["on_exit"]
    assert type(emit.kwargs["event"]).__name__ == "Shutdown"
    assert (out / "stats").is_dir()


@pytest.mark.parametrize("name, value, why", [
    ("composition", "threads", "must be one of processes, single"),
    ("external_controller", "yes", "must be true or false"),
    ("compression", "gzip", "must be one of none, zstd, lz4"),
    ("scenario", "nope.yaml", "no such file"),
    ("namespace", "/car1/", "not a valid ROS namespace: namespace must not end with a '/'"),
    ("namespace", "car-1", "not a valid ROS namespace: namespace must not contain characters other than"),
])
def test_a_bad_launch_argument_is_one_error_naming_it(monkeypatch, tmp_path, name, value, why):
    with pytest.raises(launching.LaunchArgumentError, match=f"launch argument '{name}' = '{value}': {why}"):
        launched(monkeypatch, out=str(tmp_path / "out"), **{name: value})
    assert not (tmp_path / "out").exists()


def test_the_namespace_argument_puts_every_node_in_it(monkeypatch, tmp_path):
    _, actions = launched(monkeypatch, out=str(tmp_path / "out"), composition="processes", namespace="car1")
    nodes = [a for a in actions if type(a).__name__ == "Node"]
    assert len(nodes) == 6
    for node in nodes:
        arguments = node.kwargs["arguments"]
        assert arguments[arguments.index("-r") + 1] == "__ns:=/car1", arguments
    _, actions = launched(monkeypatch, out=str(tmp_path / "root"))
    assert all("__ns:=" not in " ".join(a.kwargs["arguments"]) for a in actions if type(a).__name__ == "Node")


def test_the_launch_refuses_a_previous_runs_outputs_unless_overwrite(monkeypatch, tmp_path):
    out = tmp_path / "out"
    launched(monkeypatch, out=str(out))
    (out / "sim_clock_stats.json").write_text("{}")
    with pytest.raises(launching.LaunchArgumentError, match="launch argument 'out': .*holds a previous run"):
        launched(monkeypatch, out=str(out))
    launched(monkeypatch, out=str(out), overwrite="true")
    assert not (out / "sim_clock_stats.json").exists()


def test_the_launch_file_is_installed_where_ros2_launch_finds_it():
    text = (REPO / "src/eps_sim/setup.py").read_text()
    assert '("share/" + PACKAGE + "/launch", sorted(glob("launch/*.launch.py")))' in text
    assert LAUNCH_FILE.is_file()


@pytest.mark.ros
@pytest.mark.slow
def test_what_the_launch_starts_runs_the_scenario_and_ends_by_itself(monkeypatch, tmp_path):
    """The launch's processes started as `ros2 launch` would (each executable with its arguments
    and environment): every one exits by itself with 0, and the bag is `eps-sim run`'s."""
    from eps_sim.runner import run_scenario
    out = tmp_path / "launch"
    _, actions = launched(monkeypatch, out=str(out), scenario=str(DATA / "short_step.yaml"), composition="processes")
    env = isolated_env()
    procs = [subprocess.Popen(executable(a.kwargs["executable"]) + a.kwargs["arguments"],
                              env=dict(env, **a.kwargs["additional_env"]), stdout=subprocess.DEVNULL,
                              stderr=subprocess.STDOUT)
             for a in actions if type(a).__name__ == "Node"]
    try:
        assert [p.wait(timeout=120) for p in procs] == [0] * len(procs)
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    result = run_scenario(load_scenario(DATA / "short_step.yaml"), tmp_path / "run", env=isolated_env(),
                          wall_timeout_s=120)
    assert result.returncode == 0, result.message
    assert by_topic(out / "bag") == by_topic(tmp_path / "run" / "bag")
