"""Replaying a recording's inputs into the batch engine (docs/MODEL.md §10e).

A segment is replayed as a scenario of its own: the spec's vehicle, controller and model, the step
``dt``, and a driver whose handwheel command (angle or torque, by the handwheel input) and speed
are tables with one breakpoint per step (eps_sim.driver ``type: table``); a recorded motor current
replaces the controller (eps_sim.parts.ReplayedCommand). Each input leads the recording by
:data:`~eps_sim.fit.signals.REPLAY_LEAD` steps, so that the simulated quantity of every step after
the first is the recorded one: the handwheel angle of step k is commanded at step k (with the rate
towards step k + 1, which the column ends the next step at); the speed, the handwheel torque and
the motor current of step k are commanded at step k - 1 (held over step k). The speed is rounded to
the spec's ``speed_resolution`` on a grid through its first sample (a recorded speed's noise would make every step a new speed, and a
linear body's exact discretisation one matrix exponential a step). The run starts in the steady
state of the segment's first commands (``initial: steady_state``) or at rest.
"""
from __future__ import annotations

import dataclasses
from functools import partial
from pathlib import Path
from typing import Mapping

import numpy as np
import yaml

from ..batch.engine import BatchEngine, Diverged, Trajectory
from ..models import MINIMUM_SPEED
from ..parts import ControllerPart, ReplayedCommand
from ..scenario import InitialState, Scenario, load_scenario
from .recordings import RecordingError, Segment
from .signals import INPUTS, REPLAY_LEAD

#: The driver section of the base scenario; every segment replaces it by its recorded tables.
_PLACEHOLDER_DRIVER = {"mode": "angle", "speed": {"type": "constant", "value": 20.0}, "manoeuvre": {"type": "none"}}


def write_base_scenario(directory: Path, name: str, vehicle: Path, controller: Path | None, model: dict,
                        dt: float) -> Path:
    """The scenario every replay starts from (its driver is replaced per segment): ``replay_base.yaml``
    in ``directory``, naming the files by absolute path."""
    data = {"format": "eps_sim/scenario/1", "name": f"{name}_replay",
            "description": "eps-sim fit/validate: the files and model of the replay (the driver is each segment's)",
            "vehicle": str(Path(vehicle).resolve()),
            "controller": str(Path(controller).resolve()) if controller is not None else "none",
            "model": dict(model), "timing": {"dt": dt, "duration": dt}, "driver": _PLACEHOLDER_DRIVER}
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / "replay_base.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


class SegmentReplay:
    """One segment's recorded inputs as a driver section, and its replay for given parameter values."""

    def __init__(self, segment: Segment, inputs: tuple[str, ...], mode: str, initial: str,
                 speed_resolution: float = 0.0) -> None:
        self.segment = segment
        n = segment.steps
        times = [k * segment.dt for k in range(n + 1)]        # t = k dt, as the driver computes it
        handwheel = next(name for name in inputs if INPUTS[name] == mode)
        commands = {name: _leading(segment.values[name], REPLAY_LEAD[name]) for name in inputs}
        speed = commands["speed"]
        if speed_resolution > 0.0:     # a linear body takes one matrix exponential per distinct speed
            first = speed[0]           # on a grid through the first sample: a constant speed stays exact
            speed = commands["speed"] = first + np.round((speed - first) / speed_resolution) * speed_resolution
        slow = np.flatnonzero(speed < MINIMUM_SPEED)
        if slow.size:
            raise RecordingError(f"{segment.label}: the speed is {speed[slow[0]]:.3g} m/s at "
                                 f"{segment.start + slow[0] * segment.dt:g} s, below the models' minimum "
                                 f"{MINIMUM_SPEED:g} m/s (skip standstill with skip:)")
        self.driver = {"mode": mode,
                       "speed": {"type": "table", "time": times, "speed": speed.tolist()},
                       "manoeuvre": {"type": "table", "time": times, "value": commands[handwheel].tolist()}}
        self.currents = commands.get("motor_current")
        self.initial = InitialState(steady_state=initial == "steady_state")

    def scenario(self, base: Scenario) -> Scenario:
        timing = dataclasses.replace(base.timing, duration=self.segment.steps * base.timing.dt)
        return dataclasses.replace(base, driver=self.driver, timing=timing, initial=self.initial)

    def run(self, base: Scenario) -> Trajectory:
        scenario = self.scenario(base)
        controller = ControllerPart if self.currents is None else partial(ReplayedCommand, currents=self.currents)
        try:
            return BatchEngine(scenario, controller_part=controller).run(self.segment.steps)
        except Diverged as exc:   # the fit's cost of a diverging candidate (solve.train_residuals)
            return exc.trajectory


def _leading(values: np.ndarray, lead: int) -> np.ndarray:
    """The command of each step: the recorded value ``lead`` steps later (the last one held)."""
    return values if lead == 0 else np.concatenate((values[lead:], np.repeat(values[-1:], lead)))


def base_with(base_path: Path, values: Mapping[str, float]) -> Scenario:
    """The base scenario with parameter values (dotted names, SI) in place of the files' values."""
    return load_scenario(base_path, dict(values))


__all__ = ["SegmentReplay", "base_with", "write_base_scenario"]
