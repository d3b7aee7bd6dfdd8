"""What ``ros2 launch eps_sim sim.launch.py`` starts, in plain Python.

``launch/sim.launch.py`` is a thin adapter: it declares :data:`LAUNCH_ARGUMENTS` and starts, as
``launch_ros`` Nodes, the processes :func:`launch_processes` returns -- the same plan as ``eps-sim
run`` (:func:`eps_sim.runner.run_plan`), the same placement (:func:`eps_sim.runner.placement`) --
and shuts the whole launch down when the last of them (sim_clock, or the composed process that holds
it) exits. The launch package is not needed to read or test this module.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

from .bag import CHUNK_COMPRESSIONS
from .nodes.topics import MOTOR_COMMAND
from .outdir import OutputDirError, prepare_run_dir
from .params.errors import ParameterError
from .runner import COMPOSITIONS, OUTPUTS, PARTICIPANTS, PlannedProcess, RunError, check_namespace, placement, run_plan

#: (name, default, description) of every launch argument
LAUNCH_ARGUMENTS = (
    ("scenario", "scenarios/step_steer.yaml", "scenario YAML file (a path, or one under the package's config/)"),
    ("out", "out/launch", "output directory (bag, node statistics); created if missing"),
    ("overwrite", "false", "replace a previous run's outputs in `out`"),
    ("composition", "single", f"the built-in nodes in one process or each in its own: {' | '.join(COMPOSITIONS)}"),
    ("external_controller", "false", "true: no built-in eps_controller; sim_clock waits for your node's "
                                     f"{MOTOR_COMMAND} (start it yourself)"),
    ("record", "true", "start the recorder (out/bag)"),
    ("compression", "none", f"the bag's MCAP chunk compression: {' | '.join(CHUNK_COMPRESSIONS)}"),
    ("namespace", "/", "the ROS namespace of every node and so of every topic (e.g. /car1)"),
)


class LaunchArgumentError(ValueError):
    """A launch argument with a value that cannot be used; the message names it."""


@dataclass(frozen=True)
class LaunchProcess:
    """A process to launch: the plan's entry and the environment it adds (its CPU placement)."""
    process: PlannedProcess
    env: dict[str, str]


def _flag(values: Mapping[str, str], name: str) -> bool:
    value = values[name].strip().lower()
    if value not in ("true", "false"):
        raise LaunchArgumentError(f"launch argument '{name}' = {values[name]!r}: must be true or false")
    return value == "true"


def _choice(values: Mapping[str, str], name: str, allowed) -> str:
    if values[name] not in allowed:
        raise LaunchArgumentError(f"launch argument '{name}' = {values[name]!r}: must be one of {', '.join(allowed)}")
    return values[name]


def launch_processes(values: Mapping[str, str]) -> list[LaunchProcess]:
    """The processes for the launch arguments ``values`` (every name of :data:`LAUNCH_ARGUMENTS`),
    the last one ending the run. Checks every value and prepares ``out`` first (a previous run's
    outputs are refused unless ``overwrite``): a bad one raises :class:`LaunchArgumentError`."""
    from . import paths
    from .scenario import load_scenario
    unknown = set(values) - {name for name, _, _ in LAUNCH_ARGUMENTS}
    if unknown:
        raise LaunchArgumentError(f"unknown launch argument(s): {', '.join(sorted(unknown))}")
    values = {name: values.get(name, default) for name, default, _ in LAUNCH_ARGUMENTS}
    composition = _choice(values, "composition", COMPOSITIONS)
    compression = _choice(values, "compression", tuple(CHUNK_COMPRESSIONS))
    external, record, overwrite = (_flag(values, n) for n in ("external_controller", "record", "overwrite"))
    try:
        namespace = check_namespace(values["namespace"], what="launch argument 'namespace' =")
    except RunError as exc:
        raise LaunchArgumentError(str(exc)) from None
    scenario_file = Path(values["scenario"])
    if not scenario_file.exists():
        scenario_file = paths.config_dir() / values["scenario"]
    if not scenario_file.is_file():
        raise LaunchArgumentError(f"launch argument 'scenario' = {values['scenario']!r}: no such file")
    try:
        scenario = load_scenario(scenario_file)
    except ParameterError as exc:
        raise LaunchArgumentError(f"launch argument 'scenario': {exc}") from None
    out = Path(values["out"])
    try:
        prepare_run_dir(out, OUTPUTS, overwrite)
        (out / "stats").mkdir()
    except OutputDirError as exc:
        raise LaunchArgumentError(f"launch argument 'out': {exc}") from None
    participants = tuple(p for p in PARTICIPANTS if not (external and p == "eps_controller"))
    plan = run_plan(scenario, out, participants=participants, extra_required=[MOTOR_COMMAND] if external else [],
                    record=record, compression=compression, composition=composition, namespace=namespace)
    cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    return [LaunchProcess(p, placement(p.name, scenario, cpus, os.environ)) for p in plan.processes]
