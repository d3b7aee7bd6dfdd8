"""The batch engine: the four parts with the lockstep's one-step exchange, in one process, no ROS.

Same models, same coupling (eps_sim.parts.wiring), same step arithmetic as the ROS lockstep,
so a batch trajectory equals the lockstep one. Used by `eps-sim batch`, by the quick start,
by the analysis and stability tools, and by tests.

A step is what the lockstep does (eps_sim.parts): the gather of the wiring table, every part's
``step(k)``, then the log row (:class:`BatchEngine.run`, plain Python). The row is every part's
OUTPUTS packed as native float64 into one preallocated buffer: logging keeps no Python float
alive (no memory growth, nothing for the garbage collector) and the trajectory is a zero-copy
view of it.
"""
from __future__ import annotations

import json
import math
import struct
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Optional

import numpy as np

from ..parts import ControllerPart, DriverPart, PlantPart, VehiclePart
from ..parts.wiring import OUTPUT_HOLDER, compile_gather
from ..params.errors import ParameterError
from ..scenario import Scenario
from .errors import Diverged

PARTS = ("driver", "controller", "plant", "vehicle")
PART_CLASSES = (DriverPart, ControllerPart, PlantPart, VehiclePart)


def output_holder(part: Any, name: str) -> Any:
    """The object holding the outputs of ``part`` (named ``name`` in PARTS): the part, or its model."""
    for attribute in filter(None, OUTPUT_HOLDER[name].split(".")):
        part = getattr(part, attribute)
    return part


#: Values per generated ``pack_into`` call: with at most 30 arguments CPython compiles a plain
#: call; beyond that it builds the arguments as a list first (compile.c, STACK_USE_GUIDELINE).
RECORD_CHUNK = 28


def row_recorder(parts: tuple) -> tuple[int, Callable[[bytearray, int], None]]:
    """(row size in bytes, ``record(log, offset)``): pack every part's OUTPUTS (in the order of
    :func:`signal_names`) as native float64 into ``log`` at byte ``offset``.

    ``record`` is generated from the OUTPUTS tuples (the one list of each part's outputs): with
    the output holders bound as ``driver``, ``controller``, ``plant``, ``vehicle``, it is::

        def record(log, offset):
            pack_0(log, offset, driver.handwheel_angle, ..., plant.theta_h, ...)   # 28 values
            pack_1(log, offset + 224, ...)                                        # the rest

    (an ``attrgetter`` per part and one ``pack_into(*values)`` take about twice as long).
    """
    namespace: dict[str, Any] = {name: output_holder(part, name) for name, part in zip(PARTS, parts)}
    values = [f"{name}.{output}" for name, cls in zip(PARTS, PART_CLASSES) for output in cls.OUTPUTS]
    size = struct.calcsize("d")
    lines = []
    for index, start in enumerate(range(0, len(values), RECORD_CHUNK)):
        chunk = values[start:start + RECORD_CHUNK]
        namespace[f"pack_{index}"] = struct.Struct(f"{len(chunk)}d").pack_into
        lines.append(f"    pack_{index}(log, offset + {size * start}, {', '.join(chunk)})\n")
    bound = ", ".join(f"{name}={name}" for name in namespace)   # locals: one lookup each, not a global's
    exec(compile(f"def record(log, offset, {bound}):\n" + "".join(lines), "<eps_sim.batch.engine.record>", "exec"),
         namespace)  # noqa: S102 - generated from the OUTPUTS tuples
    return size * len(values), namespace["record"]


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


def first_divergence(trajectory: Trajectory) -> tuple[str, int] | None:
    """(signal, step) of the first value that is not finite in a signal that was finite at step 0
    (signals with nothing to say, such as the handwheel torque of an angle-mode driver, are NaN
    throughout), the first such signal in log order at that step; None if there is none."""
    first: tuple[int, str] | None = None
    for name, values in trajectory.signals.items():
        if not math.isfinite(values[0]):
            continue
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size and (first is None or bad[0] < first[0]):
            first = (int(bad[0]), name)
    return None if first is None else (first[1], first[0])


def check_finite(trajectory: Trajectory, states: Any, scenario_path: Path | str = "<scenario>") -> Trajectory:
    """``trajectory``, or :class:`Diverged` if a value of the final ``states`` is not finite."""
    if all(math.isfinite(x) for x in states):
        return trajectory
    signal, step = first_divergence(trajectory) or ("the state", len(trajectory.time) - 1)
    raise Diverged(signal, step, float(trajectory.time[step]), trajectory, scenario_path)


#: The steady-state initialiser (scenario ``initial: {steady_state: true}``): sim time it may take at
#: most [s], and when a step counts as steady: no state moved by more than SETTLED_TOLERANCE relative
#: (absolute below 1) for SETTLED_STEPS steps in a row -- a few ulps: a slow mode that still moves by
#: 1e-13 a step may be 1e-10 from its end.
SETTLE_LIMIT_S = 120.0
SETTLED_TOLERANCE = 1e-15
SETTLED_STEPS = 10


def unread_inputs(driver: DriverPart, controller: ControllerPart, plant: PlantPart,
                  vehicle: VehiclePart) -> dict[str, tuple[str, ...]]:
    """The input slots each part's step never reads (the gather leaves them out: eps_sim.parts.wiring)."""
    return {"driver": driver.unread_inputs, "controller": controller.unread_inputs, "plant": plant.unread_inputs,
            "vehicle": vehicle.unread_inputs}


def build_parts(scenario: Scenario, controller_part: Callable[[Scenario], ControllerPart] = ControllerPart,
                upto: str = PARTS[-1]) -> tuple[DriverPart, Optional[ControllerPart], Optional[PlantPart],
                                                Optional[VehiclePart]]:
    """The four parts of a scenario at step 0, in the order of PARTS, in the scenario's initial
    state (eps_sim.scenario ``initial``): every node and the batch engine start from these.
    ``controller_part``: what builds the controller (eps_sim.fit.replay: a recording's motor current).
    ``upto``: only the parts up to this one (a node's own), None for the others: a part's construction
    and initial state use only the parts before it in PARTS, except a steady state, for which all four
    are built (they settle together). The driver's and controller's nodes then build no ZOH matrices
    and import no scipy, at the start of a run in which every node competes for the CPUs (README
    "Speed")."""
    built = len(PARTS) if scenario.initial.steady_state else PARTS.index(upto) + 1
    driver = DriverPart(scenario)
    controller = controller_part(scenario) if built > 1 else None
    plant = PlantPart(scenario, handwheel_mode=driver.mode, motor_mode=controller.output_mode) if built > 2 else None
    vehicle = VehiclePart(scenario, initial_speed=driver.speed,
                          speed_forecast=driver.driver.commanded_speeds) if built > 3 else None
    initial = scenario.initial
    if initial.steering and plant is not None:
        _start_column_in(plant, driver, initial.steering)
    if initial.vehicle and vehicle is not None:
        body = vehicle.body
        given = initial.vehicle
        body.reset([given.get(name, 0.0) for name in body.state_names],
                   x=given.get("x", 0.0), y=given.get("y", 0.0), psi=given.get("psi", 0.0))
        body.derive_outputs(plant.column.road_wheel_angle, driver.speed)
    if initial.steady_state:
        kept = plant.faults, vehicle.faults, controller.supervisor
        plant.faults = vehicle.faults = controller.supervisor = None   # the steady state of the fault-free car
        settle(scenario, driver, controller, plant, vehicle)
        plant.faults, vehicle.faults, controller.supervisor = kept
    if controller is not None:
        controller.start_supervision()
    return driver, controller, plant, vehicle


def _start_column_in(plant: PlantPart, driver: DriverPart, given) -> None:
    """The column in the given states; the handwheel of angle mode at the driver's step-0 command."""
    column = plant.column
    state = dict(theta_h=driver.handwheel_angle, omega_h=driver.handwheel_rate) if driver.mode == "angle" else {}
    state.update(given)
    column.reset(**state, handwheel_torque=driver.handwheel_torque if driver.mode == "torque" else 0.0)


def settle(scenario: Scenario, driver: DriverPart, controller: ControllerPart, plant: PlantPart,
           vehicle: VehiclePart) -> int:
    """Step the controller, plant and vehicle with the driver's step-0 command held until no state
    moves any more, then put the car back at the origin (x = y = psi = 0): the steady state of the
    inputs of t = 0, as the fixed point of the run's own step (docs/MODEL.md §8.4). The parts' outputs
    are then those of that state, the step-0 outputs of the run. Returns the steps it took; a model
    that does not settle within SETTLE_LIMIT_S is a ParameterError of ``initial.steady_state``."""
    gather = compile_gather(driver.mode, unread=unread_inputs(driver, controller, plant, vehicle))
    column, body = plant.column, vehicle.body
    held_speed = body.speed    # the longitudinal DOF: the steady turn is that of the initial speed, held
    limit = int(round(SETTLE_LIMIT_S / scenario.timing.dt))
    previous = (*column.state, *body.state)
    calm = 0
    for k in range(1, limit + 1):
        gather(driver, controller, plant, vehicle)
        controller.step(0)     # step 0 again and again: the inputs of t = 0 held (no fault, no schedule acts)
        plant.step(0)
        vehicle.step(0)
        if vehicle.longitudinal is not None:
            body.speed = body.speed_signal = held_speed
        state = (*column.state, *body.state)
        moved = max((abs(a - b) / max(1.0, abs(a)) for a, b in zip(state, previous)), default=0.0)
        if not math.isfinite(moved):
            break
        calm = calm + 1 if moved <= SETTLED_TOLERANCE else 0
        previous = state
        if calm >= SETTLED_STEPS:
            body.x = body.y = body.psi = 0.0
            if vehicle.longitudinal is not None:      # the outputs of that state at the held speed
                body.derive_outputs(body.road_wheel_angle, held_speed)
            return k
    raise ParameterError(scenario.path, "initial.steady_state",
                         f"the model does not settle with the inputs of t = 0 held (within {SETTLE_LIMIT_S:g} s "
                         f"of sim time): is it unstable at this speed?")


def signal_names() -> list[str]:
    """``part.output`` of every logged signal, in the order of a log row."""
    return [f"{part}.{name}" for part, cls in zip(PARTS, PART_CLASSES) for name in cls.OUTPUTS]


class BatchEngine:
    """Build the four parts of a scenario and step them in lockstep."""

    def __init__(self, scenario: Scenario, controller_part: Callable[[Scenario], ControllerPart] = ControllerPart,
                 ) -> None:
        self.scenario = scenario
        self.driver, self.controller, self.plant, self.vehicle = build_parts(scenario, controller_part)
        parts = (self.driver, self.controller, self.plant, self.vehicle)
        self._gather = compile_gather(self.driver.mode, unread=unread_inputs(self.driver, self.controller, self.plant, self.vehicle))
        self._row_size, self._record = row_recorder(parts)

    def run(self, steps: int | None = None) -> Trajectory:
        """Run ``steps`` steps (default: the scenario's duration) and return steps 0..N."""
        n = self.scenario.timing.steps if steps is None else steps
        parts = (self.driver, self.controller, self.plant, self.vehicle)
        row_size = self._row_size
        try:
            log = bytearray(row_size * (n + 1))  # rows 0..n, allocated (and zeroed) before the clock starts
        except MemoryError:
            raise MemoryError(f"the run's log of {n + 1} steps x {row_size} bytes "
                              f"({row_size * (n + 1) / 2 ** 30:.1f} GiB) does not fit in memory") from None
        record = self._record
        gather = self._gather
        driver, controller, plant, vehicle = parts
        driver_step, controller_step, plant_step, vehicle_step = (part.step for part in parts)
        record(log, 0)
        t0 = time.perf_counter()
        offset = 0
        for k in range(1, n + 1):
            gather(driver, controller, plant, vehicle)   # inputs of step k: the outputs of step k-1
            driver_step(k)
            controller_step(k)
            plant_step(k)
            vehicle_step(k)
            offset += row_size
            record(log, offset)
        wall = time.perf_counter() - t0
        table = np.frombuffer(log, dtype=np.float64).reshape(n + 1, -1)
        signals = {name: table[:, column] for column, name in enumerate(signal_names())}
        trajectory = Trajectory(self.scenario.name, self.scenario.timing.dt, step_times(self.scenario, n), signals, wall)
        return check_finite(trajectory, (*plant.column.state, *vehicle.body.state), self.scenario.path)


def step_times(scenario: Scenario, steps: int) -> np.ndarray:
    """The stamps of steps 0..steps in s (k * dt_ns, as the lockstep stamps them)."""
    return np.arange(steps + 1, dtype=np.int64) * scenario.timing.dt_ns * 1e-9


def run_batch(scenario: Scenario, out: str | Path | None = None) -> Trajectory:
    """Run a scenario in the batch engine; with ``out``, write trajectory.npz and run.json there.
    A run that diverges writes them too (run.json's ``diverged`` says where), then raises :class:`Diverged`."""
    diverged = None
    try:
        traj = BatchEngine(scenario).run()
    except Diverged as exc:
        diverged, traj = exc, exc.trajectory
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        traj.save(out / "trajectory.npz")
        summary = {"scenario": scenario.name, "scenario_file": str(scenario.path), "steps": len(traj.time) - 1,
                   "dt_s": scenario.timing.dt, "wall_time_s": traj.wall_time_s,
                   "real_time_factor": traj.real_time_factor}
        if diverged is not None:
            summary["diverged"] = {"signal": diverged.signal, "step": diverged.step, "time_s": diverged.time_s}
        (out / "run.json").write_text(json.dumps(summary, indent=2))
    if diverged is not None:
        raise diverged
    return traj
