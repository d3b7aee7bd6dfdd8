"""The batch engine: the four parts with the lockstep's one-step exchange, in one process, no ROS.

Same models, same coupling (eps_sim.parts.wiring), same step arithmetic as the ROS lockstep,
so a batch trajectory equals the lockstep one. Used by `eps-sim batch`, by the quick start,
by the analysis and stability tools, and by tests.
"""
from __future__ import annotations

import json
import operator
import struct
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from ..parts import ControllerPart, DriverPart, PlantPart, VehiclePart
from ..parts.wiring import OUTPUT_HOLDER, compile_gather
from ..scenario import Scenario

PARTS = ("driver", "controller", "plant", "vehicle")
PART_CLASSES = (DriverPart, ControllerPart, PlantPart, VehiclePart)


def output_holder(name: str, part: object) -> object:
    """The object holding the OUTPUTS of part ``name``: the part or its model (wiring.OUTPUT_HOLDER)."""
    path = OUTPUT_HOLDER[name].lstrip(".")
    return operator.attrgetter(path)(part) if path else part


def compile_recorder(outputs: tuple[tuple[str, ...], ...]) -> tuple[int, Callable[..., None]]:
    """(row size in bytes, ``record(buffer, offset, holder_0, holder_1, ...)``) for one step's log row.

    ``record`` packs ``outputs[i]`` read from ``holder_i``, all parts in one row, as native
    float64 into ``buffer`` at byte ``offset``: ``pack_into(buffer, offset, h0.handwheel_angle,
    ..., h3.understeer_angle)``. The log is one preallocated buffer, so logging keeps no Python
    float alive (no memory growth, nothing for the garbage collector) and the trajectory is a
    zero-copy view of it.
    """
    args = [f"h{i}" for i in range(len(outputs))]
    values = [f"{arg}.{name}" for arg, names in zip(args, outputs) for name in names]
    row = struct.Struct(f"{len(values)}d")
    code = f"def record(buffer, offset, {', '.join(args)}):\n    pack_into(buffer, offset, {', '.join(values)})\n"
    namespace: dict[str, object] = {"pack_into": row.pack_into}
    exec(compile(code, "<eps_sim.batch.engine.record>", "exec"), namespace)  # noqa: S102 - from the OUTPUTS
    return row.size, namespace["record"]  # type: ignore[return-value]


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
        self._gather = compile_gather(self.driver.mode, unread={"driver": self.driver.unread_inputs})
        parts = (self.driver, self.controller, self.plant, self.vehicle)
        self._holders = tuple(output_holder(name, part) for name, part in zip(PARTS, parts))
        self._row_size, self._record = compile_recorder(tuple(cls.OUTPUTS for cls in PART_CLASSES))

    def run(self, steps: int | None = None) -> Trajectory:
        """Run ``steps`` steps (default: the scenario's duration) and return steps 0..N."""
        n = self.scenario.timing.steps if steps is None else steps
        gather, record, row_size = self._gather, self._record, self._row_size
        d, c, p, v = self.driver, self.controller, self.plant, self.vehicle
        hd, hc, hp, hv = self._holders
        log = bytearray(row_size * (n + 1))  # rows 0..n, allocated (and zeroed) before the clock starts
        record(log, 0, hd, hc, hp, hv)
        offset = row_size
        step_d, step_c, step_p, step_v = d.step, c.step, p.step, v.step
        t0 = time.perf_counter()
        for k in range(1, n + 1):
            gather(d, c, p, v)
            step_d(k)
            step_c(k)
            step_p(k)
            step_v(k)
            record(log, offset, hd, hc, hp, hv)
            offset += row_size
        wall = time.perf_counter() - t0
        table = np.frombuffer(log, dtype=np.float64).reshape(n + 1, -1)
        signals: dict[str, np.ndarray] = {}
        column = 0
        for part, cls in zip(PARTS, PART_CLASSES):
            for name in cls.OUTPUTS:
                signals[f"{part}.{name}"] = table[:, column]
                column += 1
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
