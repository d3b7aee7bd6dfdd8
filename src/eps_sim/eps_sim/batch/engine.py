"""The batch engine: the four parts with the lockstep's one-step exchange, in one process, no ROS.

Same models, same coupling (eps_sim.parts.wiring), same step arithmetic as the ROS lockstep,
so a batch trajectory equals the lockstep one. Used by `eps-sim batch`, by the quick start,
by the analysis and stability tools, and by tests.

The step loop is generated code (:func:`compile_steps`): the gather of the wiring table, the
parts' ``step`` bodies (their ``step_code``) and the logging, inline in one function, so that a
step makes no Python call but the models' own steppers and the packing of the log row.
"""
from __future__ import annotations

import json
import struct
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Collection, Mapping

import numpy as np

from ..parts import ControllerPart, DriverPart, PlantPart, VehiclePart
from ..parts.frames import yaw_through_quaternion
from ..parts.wiring import OUTPUT_HOLDER, gather_code, holder_local
from ..scenario import Scenario

PARTS = ("driver", "controller", "plant", "vehicle")
PART_CLASSES = (DriverPart, ControllerPart, PlantPart, VehiclePart)


#: Values per generated ``pack_into`` call: with at most 30 arguments CPython compiles a plain
#: call; beyond that it builds the arguments as a list first (compile.c, STACK_USE_GUIDELINE).
RECORD_CHUNK = 28
#: Bytes per logged value (native float64).
ITEM_SIZE = struct.calcsize("d")


def record_code(outputs: tuple[tuple[str, ...], ...]) -> tuple[int, list[str], dict[str, object]]:
    """(row size in bytes, statements, namespace) that log one step's row of every part's OUTPUTS.

    ``outputs[i]`` are the OUTPUTS of ``PARTS[i]``, read from its holder (local name
    :func:`~eps_sim.parts.wiring.holder_local`: ``driver``, ``plant_column`` ...). The statements
    pack them, all parts in one row, as native float64 into the buffer ``log`` at byte
    ``offset``: ``pack_0(log, offset, driver.handwheel_angle, ...)``, ``pack_1(log, offset + 224,
    ...)`` for the next :data:`RECORD_CHUNK` values, and so on; ``namespace`` holds the
    ``pack_*`` functions. The log is one preallocated buffer, so logging keeps no Python float
    alive (no memory growth, nothing for the garbage collector) and the trajectory is a
    zero-copy view of it.
    """
    holders = [holder_local(name, OUTPUT_HOLDER[name]) for name in PARTS]
    values = [f"{holder}.{output}" for holder, names in zip(holders, outputs) for output in names]
    namespace: dict[str, object] = {}
    statements = []
    for index, start in enumerate(range(0, len(values), RECORD_CHUNK)):
        chunk = values[start:start + RECORD_CHUNK]
        namespace[f"pack_{index}"] = struct.Struct(f"{len(chunk)}d").pack_into
        where = f"offset + {ITEM_SIZE * start}" if start else "offset"
        statements.append(f"pack_{index}(log, {where}, {', '.join(chunk)})")
    return ITEM_SIZE * len(values), statements, namespace


def compile_steps(handwheel_mode: str, unread: Mapping[str, Collection[str]] | None = None,
                  ) -> tuple[int, Callable[..., None], Callable[..., None]]:
    """(row size in bytes, ``record``, ``steps``): the batch engine's generated step loop.

    ``record(driver, controller, plant, vehicle, log, offset)`` logs the parts' outputs as one
    row at byte ``offset`` of ``log`` (:func:`record_code`); ``steps(driver, controller, plant,
    vehicle, log, first, last)`` runs steps ``first..last``, each one the gather of
    :func:`~eps_sim.parts.wiring.gather_code` (``handwheel_mode``, ``unread`` as there), the four
    parts' ``step(k)`` in the order of PARTS, as their ``step_code`` (eps_sim.parts), and the
    record of row ``k``; e.g. in angle mode with an open-loop driver::

        for k in range(first, last + 1):
            controller.torsion_bar_torque = plant_column.torsion_bar_torque   # ... every row of WIRING
            ...
            driver_step_into(k, driver_obs, driver)                           # driver.step(k)
            controller.motor_command = controller_law_step(...)               # controller.step(k) ...
            ...
            pack_0(log, offset, driver.handwheel_angle, ...)                  # row k
            ...
            offset += 344

    One function with everything inline: per step, Python calls only the models' steppers and
    the packing, and the holders (``plant.column`` ...) and bound steppers are looked up once
    per run, not per step (a part keeps its models).
    """
    gather_holders, gather = gather_code(handwheel_mode, unread)
    row_size, record, namespace = record_code(tuple(cls.OUTPUTS for cls in PART_CLASSES))
    holders = dict(gather_holders)  # local name -> expression, bound once per call of record or steps
    for name in PARTS:
        if OUTPUT_HOLDER[name]:
            holders[holder_local(name, OUTPUT_HOLDER[name])] = f"{name}{OUTPUT_HOLDER[name]}"
    bindings = dict(holders)
    compute: list[str] = []
    for name, cls in zip(PARTS, PART_CLASSES):
        part_bindings, statements = cls.step_code(name)
        for local, expression in part_bindings.items():
            if bindings.setdefault(local, expression) != expression:
                raise ValueError(f"{cls.__name__}.step_code binds {local!r}, which is already {bindings[local]!r}")
        compute += statements
    parts = ", ".join(PARTS)
    code = (f"def record({parts}, log, offset):\n"
            + "".join(f"    {local} = {expression}\n" for local, expression in holders.items())
            + "".join(f"    {line}\n" for line in record)
            + f"\n\ndef steps({parts}, log, first, last):\n"
            + "".join(f"    {local} = {expression}\n" for local, expression in bindings.items())
            + f"    offset = first * {row_size}\n"
            + "    for k in range(first, last + 1):\n"
            + "".join(f"        {line}\n" for line in gather + compute + record + [f"offset += {row_size}"]))
    namespace["yaw_through_quaternion"] = yaw_through_quaternion
    exec(compile(code, "<eps_sim.batch.engine.steps>", "exec"), namespace)  # noqa: S102 - from WIRING and the parts
    return row_size, namespace["record"], namespace["steps"]  # type: ignore[return-value]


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


def build_parts(scenario: Scenario) -> tuple[DriverPart, ControllerPart, PlantPart, VehiclePart]:
    """The four parts of a scenario at step 0, in the order of PARTS."""
    driver = DriverPart(scenario)
    controller = ControllerPart(scenario)
    plant = PlantPart(scenario, handwheel_mode=driver.mode, motor_mode=controller.output_mode)
    vehicle = VehiclePart(scenario, initial_speed=driver.speed)
    return driver, controller, plant, vehicle


def signal_names() -> list[str]:
    """``part.output`` of every logged signal, in the order of a log row."""
    return [f"{part}.{name}" for part, cls in zip(PARTS, PART_CLASSES) for name in cls.OUTPUTS]


class BatchEngine:
    """Build the four parts of a scenario and step them in lockstep."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.driver, self.controller, self.plant, self.vehicle = build_parts(scenario)
        self._row_size, self._record, self._steps = compile_steps(
            self.driver.mode, unread={"driver": self.driver.unread_inputs})

    def run(self, steps: int | None = None) -> Trajectory:
        """Run ``steps`` steps (default: the scenario's duration) and return steps 0..N."""
        n = self.scenario.timing.steps if steps is None else steps
        parts = (self.driver, self.controller, self.plant, self.vehicle)
        log = bytearray(self._row_size * (n + 1))  # rows 0..n, allocated (and zeroed) before the clock starts
        self._record(*parts, log, 0)
        run_steps = self._steps
        t0 = time.perf_counter()
        run_steps(*parts, log, 1, n)
        wall = time.perf_counter() - t0
        table = np.frombuffer(log, dtype=np.float64).reshape(n + 1, -1)
        signals = {name: table[:, column] for column, name in enumerate(signal_names())}
        return Trajectory(self.scenario.name, self.scenario.timing.dt, step_times(self.scenario, n), signals, wall)


def step_times(scenario: Scenario, steps: int) -> np.ndarray:
    """The stamps of steps 0..steps in s (k * dt_ns, as the lockstep stamps them)."""
    return np.arange(steps + 1, dtype=np.int64) * scenario.timing.dt_ns * 1e-9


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
