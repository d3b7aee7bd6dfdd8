"""The batch engine: the four parts with the lockstep's one-step exchange, in one process, no ROS.

Same models, same coupling (eps_sim.parts.wiring), same step arithmetic as the ROS lockstep,
so a batch trajectory equals the lockstep one. Used by `eps-sim batch`, by the quick start,
by the analysis and stability tools, and by tests.
"""
from __future__ import annotations

import json
import operator
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..parts import ControllerPart, DriverPart, PlantPart, VehiclePart
from ..parts.wiring import compile_gather
from ..scenario import Scenario

PARTS = ("driver", "controller", "plant", "vehicle")


@dataclass
class Trajectory:
    """Every part's outputs at steps 0..N: ``signals['vehicle.r']`` etc., with ``time`` in s."""

    scenario: str
    dt: float
    time: np.ndarray
    signals: dict[str, np.ndarray]
    wall_time_s: float = 0.0

    def __getitem__(self, key: str) -> np.ndarray:
        return self.signals[key]

    @property
    def real_time_factor(self) -> float:
        return float(self.time[-1] / self.wall_time_s) if self.wall_time_s > 0 else float("inf")

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        np.savez_compressed(path, time=self.time, **{k.replace(".", "__"): v for k, v in self.signals.items()})
        return path

    @classmethod
    def load(cls, path: str | Path) -> "Trajectory":
        with np.load(path) as data:
            signals = {k.replace("__", "."): data[k] for k in data.files if k != "time"}
            t = data["time"]
        return cls(scenario=str(path), dt=float(t[1] - t[0]) if len(t) > 1 else 0.0, time=t, signals=signals)


class BatchEngine:
    """Build the four parts of a scenario and step them in lockstep."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.driver = DriverPart(scenario)
        self.controller = ControllerPart(scenario)
        self.plant = PlantPart(scenario, handwheel_mode=self.driver.mode, motor_mode=self.controller.output_mode)
        self.vehicle = VehiclePart(scenario, initial_speed=self.driver.speed)
        self._gather = compile_gather(self.driver.mode)
        self._getters = (
            ("driver", DriverPart.OUTPUTS, operator.attrgetter(*DriverPart.OUTPUTS), self.driver),
            ("controller", ControllerPart.OUTPUTS, operator.attrgetter(*ControllerPart.OUTPUTS), self.controller),
            ("plant", PlantPart.OUTPUTS, operator.attrgetter(*PlantPart.OUTPUTS), self.plant.column),
            ("vehicle", VehiclePart.OUTPUTS, operator.attrgetter(*VehiclePart.OUTPUTS), self.vehicle.body),
        )

    def run(self, steps: int | None = None) -> Trajectory:
        """Run ``steps`` steps (default: the scenario's duration) and return steps 0..N."""
        n = self.scenario.timing.steps if steps is None else steps
        gather = self._gather
        d, c, p, v = self.driver, self.controller, self.plant, self.vehicle
        (_, _, get_d, src_d), (_, _, get_c, src_c), (_, _, get_p, src_p), (_, _, get_v, src_v) = self._getters
        log_d, log_c, log_p, log_v = [get_d(src_d)], [get_c(src_c)], [get_p(src_p)], [get_v(src_v)]
        add_d, add_c, add_p, add_v = log_d.append, log_c.append, log_p.append, log_v.append
        step_d, step_c, step_p, step_v = d.step, c.step, p.step, v.step
        t0 = time.perf_counter()
        for k in range(1, n + 1):
            gather(d, c, p, v)
            step_d(k)
            step_c(k)
            step_p(k)
            step_v(k)
            add_d(get_d(src_d))
            add_c(get_c(src_c))
            add_p(get_p(src_p))
            add_v(get_v(src_v))
        wall = time.perf_counter() - t0
        signals: dict[str, np.ndarray] = {}
        for (part, names, _, _), log in zip(self._getters, (log_d, log_c, log_p, log_v)):
            table = np.asarray(log, dtype=float)
            for j, name in enumerate(names):
                signals[f"{part}.{name}"] = table[:, j]
        dt_ns = self.scenario.timing.dt_ns
        t = np.arange(n + 1, dtype=np.int64) * dt_ns * 1e-9
        return Trajectory(self.scenario.name, self.scenario.timing.dt, t, signals, wall)


def run_batch(scenario: Scenario, out: str | Path | None = None) -> Trajectory:
    """Run a scenario in the batch engine; with ``out``, write trajectory.npz and summary.json there."""
    traj = BatchEngine(scenario).run()
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        traj.save(out / "trajectory.npz")
        (out / "run.json").write_text(json.dumps({
            "scenario": scenario.name, "scenario_file": str(scenario.path), "steps": len(traj.time) - 1,
            "dt_s": scenario.timing.dt, "wall_time_s": traj.wall_time_s,
            "real_time_factor": traj.real_time_factor}, indent=2))
    return traj
