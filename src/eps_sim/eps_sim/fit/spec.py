"""A fit specification: the recordings, what is replayed and what compared, the parameters and the solver.

    format: eps_sim/fit/1
    name: known_answer
    vehicle: ../vehicles/seed000_luo2020.yaml        # the starting files (relative to this file or config/)
    controller: ../controllers/column_eps_default.yaml   # or none
    model: {dof: roll3dof, linear: true}             # as a scenario's
    dt: 0.001                                        # optional: the replay's step (default: the bags' own, else 1 ms)
    bag_dir: .                                       # where relative bag paths start (default: this file's directory)
    recordings:
      - name: step
        bag: step                                    # a rosbag2 directory (mcap or sqlite3) or .mcap file
        train: [[0.0, 12.0]]                         # s from the recording's start; default: all but test ([]: none)
        test: [[12.0, 15.0]]                         # optional
        skip: [[4.0, 4.5]]                           # optional: left out of both
        map:                                         # optional: a foreign bag's topics (else the simulator's own)
          handwheel_angle: {topic: /steering/wheel, field: position[0], unit: deg}
          yaw_rate: {topic: /imu/data, field: angular_velocity.z, unit: rad/s, scale: -1.0, stamp: log}
    inputs: [handwheel_angle, speed]                 # replayed (eps_sim.fit.signals.INPUTS)
    outputs:                                         # compared
      torsion_bar_torque: {weight: 1.0, offset: fit} # offset: fit (a sensor offset fitted too) or a number
      yaw_rate: {}
    parameters:                                      # any numeric value of the files (tyre.*: the MF file's), with bounds
      vehicle.steering.torsion_bar_stiffness: {low: 50.0, high: 400.0}
      vehicle.tyres.front_cornering_stiffness: {low: 2.0e4, high: 1.2e5, start: 4.0e4}
    initial: steady_state                            # each segment starts in the steady state of its inputs (or rest)
    transient: 0.0                                   # s at each segment's start left out of the cost
    speed_resolution: 0.01                           # m/s: the replayed speed rounded to it (0: as recorded)
    solver: {loss: linear, f_scale: 1.0, starts: 1, seed: 0, max_evaluations: 60, tolerance: 1e-8}

A bad spec is one :class:`~eps_sim.params.errors.ParameterError` naming the file, the key and the reason.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

from .. import paths
from ..params.errors import ParameterError
from ..params.yamlfile import read_mapping, whole_number
from .signals import HANDWHEEL_INPUTS, INPUTS, QUANTITIES, parse_field, unit_factor, units_of

FORMAT = "eps_sim/fit/1"
KEYS = {"format", "name", "description", "vehicle", "controller", "model", "dt", "bag_dir", "recordings",
        "inputs", "outputs", "parameters", "initial", "transient", "speed_resolution", "solver"}
#: The replayed speed's default resolution [m/s] (``speed_resolution``): finer than wheel-speed sensors
#: resolve; a linear body's exact discretisation takes one matrix exponential per distinct speed.
DEFAULT_SPEED_RESOLUTION = 0.01
#: Parameter names of the vehicle's Magic Formula file (``tyre.lateral.PKY1``, ``tyre.scaling.LKY``).
TYRE_PREFIX = "tyre."
LOSSES = ("linear", "soft_l1", "huber", "cauchy", "arctan")
INITIAL = ("steady_state", "rest")
STAMPS = ("header", "log")
DEFAULT_DT = 0.001


@dataclass(frozen=True)
class FieldMap:
    """Where a foreign bag carries a quantity: topic, field path, unit (its factor to SI), scale, stamp."""

    quantity: str
    topic: str
    field: str
    steps: tuple
    unit: str
    factor: float
    stamp: str = "header"


@dataclass(frozen=True)
class RecordingSpec:
    name: str
    bag: Path
    map: Optional[dict[str, FieldMap]]        # None: one of the simulator's own bags
    train: Optional[tuple[tuple[float, float], ...]]   # None: the whole recording
    test: tuple[tuple[float, float], ...] = ()
    skip: tuple[tuple[float, float], ...] = ()


@dataclass(frozen=True)
class OutputSpec:
    name: str
    weight: float = 1.0
    offset: Optional[float] = 0.0            # None: fitted
    scale: Optional[float] = None            # None: the measured signal's standard deviation (train)


@dataclass(frozen=True)
class ParameterSpec:
    name: str
    low: float
    high: float
    start: Optional[float] = None            # None: the file's value


@dataclass(frozen=True)
class SolverSpec:
    loss: str = "linear"
    f_scale: float = 1.0
    starts: int = 1
    seed: int = 0
    max_evaluations: int = 60
    tolerance: float = 1e-8


@dataclass(frozen=True)
class FitSpec:
    path: Path
    name: str
    vehicle: Path
    controller: Optional[Path]
    model: dict
    dt: Optional[float]
    recordings: tuple[RecordingSpec, ...]
    inputs: tuple[str, ...]
    outputs: tuple[OutputSpec, ...]
    parameters: tuple[ParameterSpec, ...]
    initial: str = "steady_state"
    transient: float = 0.0
    solver: SolverSpec = field(default_factory=SolverSpec)
    speed_resolution: float = DEFAULT_SPEED_RESOLUTION

    @property
    def mode(self) -> str:
        """The driver's handwheel mode: that of the handwheel input."""
        return next(INPUTS[name] for name in self.inputs if name in HANDWHEEL_INPUTS)


def _number(path: Path, key: str, value: Any, *, positive: bool = False, non_negative: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ParameterError(path, key, f"must be a finite number (got {value!r})")
    if positive and not value > 0:
        raise ParameterError(path, key, f"must be > 0 (got {value!r})")
    if non_negative and value < 0:
        raise ParameterError(path, key, f"must be >= 0 (got {value!r})")
    return float(value)


def _integer(path: Path, key: str, value: Any, low: int) -> int:
    whole = whole_number(value)
    if whole is None or whole < low:
        raise ParameterError(path, key, f"must be an integer >= {low} (got {value!r})")
    return whole


def _mapping(path: Path, key: str, value: Any, allowed: set[str]) -> dict:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ParameterError(path, key, f"expected a mapping, got {type(value).__name__}")
    unknown = sorted(set(value) - allowed)
    if unknown:
        raise ParameterError(path, f"{key}.{unknown[0]}", f"unknown key; known keys: {', '.join(sorted(allowed))}")
    return value


def _intervals(path: Path, key: str, value: Any) -> tuple[tuple[float, float], ...]:
    if value == [] and key.endswith(".train"):
        return ()                                  # a recording only tested on
    if not isinstance(value, list) or not value:
        raise ParameterError(path, key, "must be a list of [start, end] intervals in s (e.g. [[0.0, 10.0]])")
    out = []
    for i, item in enumerate(value):
        if not isinstance(item, list) or len(item) != 2:
            raise ParameterError(path, f"{key}[{i}]", f"must be [start, end] in s (got {item!r})")
        start = _number(path, f"{key}[{i}]", item[0], non_negative=True)
        end = _number(path, f"{key}[{i}]", item[1])
        if not end > start:
            raise ParameterError(path, f"{key}[{i}]", f"end ({end:g} s) must be after start ({start:g} s)")
        out.append((start, end))
    return tuple(out)


def _field_map(path: Path, key: str, body: Any) -> dict[str, FieldMap]:
    if not isinstance(body, dict) or not body:
        raise ParameterError(path, key, "must map quantities to {topic, field, unit}")
    out = {}
    for name, entry in body.items():
        where = f"{key}.{name}"
        if name not in QUANTITIES:
            raise ParameterError(path, where, f"not a quantity; known: {', '.join(QUANTITIES)}")
        entry = _mapping(path, where, entry, {"topic", "field", "unit", "scale", "stamp"})
        for required in ("topic", "field", "unit"):
            if not isinstance(entry.get(required), str) or not entry[required]:
                raise ParameterError(path, f"{where}.{required}", "missing (a non-empty string)")
        quantity = QUANTITIES[name]
        factor = unit_factor(entry["unit"], quantity)
        if factor is None:
            raise ParameterError(path, f"{where}.unit", f"{entry['unit']!r} does not convert to {quantity.unit} "
                                                        f"(units of {name}: {', '.join(units_of(quantity))})")
        steps, why = parse_field(entry["field"])
        if why:
            raise ParameterError(path, f"{where}.field", why)
        scale = _number(path, f"{where}.scale", entry.get("scale", 1.0))
        if scale == 0.0:
            raise ParameterError(path, f"{where}.scale", "must not be 0")
        stamp = entry.get("stamp", "header")
        if stamp not in STAMPS:
            raise ParameterError(path, f"{where}.stamp", f"must be one of {', '.join(STAMPS)} (got {stamp!r})")
        out[name] = FieldMap(name, entry["topic"], entry["field"], steps, entry["unit"], factor * scale, stamp)
    return out


def _recording(path: Path, key: str, body: Any, bag_dir: Path) -> RecordingSpec:
    body = _mapping(path, key, body, {"name", "bag", "map", "train", "test", "skip"})
    if not isinstance(body.get("bag"), str) or not body["bag"]:
        raise ParameterError(path, f"{key}.bag", "missing: the bag (a rosbag2 directory or .mcap file)")
    bag = Path(body["bag"])
    bag = bag if bag.is_absolute() else bag_dir / bag
    name = body.get("name", bag.name)
    if not isinstance(name, str) or not name:
        raise ParameterError(path, f"{key}.name", "must be a non-empty string")
    field_map = _field_map(path, f"{key}.map", body["map"]) if body.get("map") is not None else None
    train = _intervals(path, f"{key}.train", body["train"]) if body.get("train") is not None else None
    test = _intervals(path, f"{key}.test", body["test"]) if body.get("test") is not None else ()
    skip = _intervals(path, f"{key}.skip", body["skip"]) if body.get("skip") is not None else ()
    return RecordingSpec(name, bag, field_map, train, test, skip)


def _outputs(path: Path, body: Any, inputs: tuple[str, ...]) -> tuple[OutputSpec, ...]:
    if isinstance(body, list):
        body = {name: {} for name in body}
    if not isinstance(body, dict) or not body:
        raise ParameterError(path, "outputs", "must name at least one quantity to compare (a list or a mapping)")
    out = []
    for name, entry in body.items():
        key = f"outputs.{name}"
        if name not in QUANTITIES:
            raise ParameterError(path, key, f"not a quantity; known: {', '.join(QUANTITIES)}")
        if name in inputs:
            raise ParameterError(path, key, "is an input (replayed), so it cannot be compared")
        entry = _mapping(path, key, entry, {"weight", "offset", "scale"})
        weight = _number(path, f"{key}.weight", entry.get("weight", 1.0), positive=True)
        offset = entry.get("offset", 0.0)
        offset = None if offset == "fit" else _number(path, f"{key}.offset", offset)
        scale = entry.get("scale")
        scale = None if scale is None else _number(path, f"{key}.scale", scale, positive=True)
        out.append(OutputSpec(name, weight, offset, scale))
    return tuple(out)


def _inputs(path: Path, body: Any) -> tuple[str, ...]:
    if not isinstance(body, list) or not all(isinstance(n, str) for n in body):
        raise ParameterError(path, "inputs", "must be a list of quantities to replay")
    for name in body:
        if name not in INPUTS:
            raise ParameterError(path, "inputs", f"{name!r} cannot be replayed; inputs: {', '.join(INPUTS)}")
    handwheel = [n for n in body if n in HANDWHEEL_INPUTS]
    if len(handwheel) != 1:
        raise ParameterError(path, "inputs", f"must hold exactly one of {' and '.join(HANDWHEEL_INPUTS)} "
                                             f"(it sets the driver's mode; got {handwheel or 'none'})")
    if len(set(body)) != len(body):
        raise ParameterError(path, "inputs", "names a quantity twice")
    if "speed" not in body:
        raise ParameterError(path, "inputs", "must hold speed (the replay drives the car at the recorded speed)")
    return tuple(body)


def _parameters(path: Path, body: Any) -> tuple[ParameterSpec, ...]:
    if not isinstance(body, dict) or not body:
        raise ParameterError(path, "parameters", "must map at least one parameter to {low, high}")
    out = []
    for name, entry in body.items():
        key = f"parameters.{name}"
        if not isinstance(name, str) or not name.startswith(("vehicle.", "controller.", TYRE_PREFIX)):
            raise ParameterError(path, key, "must name a numeric value of the vehicle, controller or Magic Formula "
                                            "file (vehicle.*, controller.*, tyre.*)")
        entry = _mapping(path, key, entry, {"low", "high", "start"})
        if "low" not in entry or "high" not in entry:
            raise ParameterError(path, key, "needs bounds: {low: L, high: H}")
        low, high = _number(path, f"{key}.low", entry["low"]), _number(path, f"{key}.high", entry["high"])
        if not low < high:
            raise ParameterError(path, key, f"low ({low:g}) must be below high ({high:g})")
        start = entry.get("start")
        start = None if start is None else _number(path, f"{key}.start", start)
        out.append(ParameterSpec(name, low, high, start))
    return tuple(out)


def _solver(path: Path, body: Any) -> SolverSpec:
    body = _mapping(path, "solver", body, {"loss", "f_scale", "starts", "seed", "max_evaluations", "tolerance"})
    loss = body.get("loss", "linear")
    if loss not in LOSSES:
        raise ParameterError(path, "solver.loss", f"must be one of {', '.join(LOSSES)} (got {loss!r})")
    return SolverSpec(loss=loss,
                      f_scale=_number(path, "solver.f_scale", body.get("f_scale", 1.0), positive=True),
                      starts=_integer(path, "solver.starts", body.get("starts", 1), 1),
                      seed=_integer(path, "solver.seed", body.get("seed", 0), 0),
                      max_evaluations=_integer(path, "solver.max_evaluations", body.get("max_evaluations", 60), 2),
                      tolerance=_number(path, "solver.tolerance", body.get("tolerance", 1e-8), positive=True))


def _file(path: Path, key: str, value: Any) -> Path:
    if not isinstance(value, str) or not value:
        raise ParameterError(path, key, "missing: a file name")
    resolved = paths.resolve(value, path)
    if not resolved.is_file():
        raise ParameterError(path, key, f"no such file: {value}")
    return resolved.resolve()


def load_spec(path: str | Path, bag_dir: str | Path | None = None, *, fitting: bool = True) -> FitSpec:
    """Read and check a fit spec (the parameters' names against the files: eps_sim.fit.problem).
    ``bag_dir`` (``eps-sim fit --bag-dir``) replaces the spec's ``bag_dir``; ``fitting`` False
    (``eps-sim validate --spec``): the ``parameters`` are not needed and not read."""
    path = Path(path)
    data = read_mapping(path, KEYS)
    if data.get("format") != FORMAT:
        raise ParameterError(path, "format", f"must be {FORMAT} (got {data.get('format')!r})")
    name = data.get("name", path.stem)
    if not isinstance(name, str) or not name:
        raise ParameterError(path, "name", "must be a non-empty string")
    vehicle = _file(path, "vehicle", data.get("vehicle"))
    controller = None if data.get("controller") in (None, "none") else _file(path, "controller", data["controller"])
    model = _mapping(path, "model", data.get("model"), {"dof", "linear", "tyre_model"})
    dt = data.get("dt")
    dt = None if dt is None else _number(path, "dt", dt, positive=True)
    if bag_dir is None:
        given = data.get("bag_dir", ".")
        if not isinstance(given, str):
            raise ParameterError(path, "bag_dir", "must be a directory name")
        bag_dir = Path(given) if Path(given).is_absolute() else path.parent / given
    recordings = data.get("recordings")
    if not isinstance(recordings, list) or not recordings:
        raise ParameterError(path, "recordings", "must list at least one recording ({bag: ...})")
    recs = tuple(_recording(path, f"recordings[{i}]", body, Path(bag_dir)) for i, body in enumerate(recordings))
    names = [r.name for r in recs]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ParameterError(path, "recordings", f"two recordings are named {twice[0]!r} (give each a name)")
    inputs = _inputs(path, data.get("inputs"))
    outputs = _outputs(path, data.get("outputs"), inputs)
    initial = data.get("initial", "steady_state")
    if initial not in INITIAL:
        raise ParameterError(path, "initial", f"must be one of {', '.join(INITIAL)} (got {initial!r})")
    transient = _number(path, "transient", data.get("transient", 0.0), non_negative=True)
    speed_resolution = _number(path, "speed_resolution", data.get("speed_resolution", DEFAULT_SPEED_RESOLUTION),
                               non_negative=True)
    parameters = _parameters(path, data.get("parameters")) if fitting else ()
    for rec_index, rec in enumerate(recs):
        if rec.map is not None:
            missing = [q for q in (*inputs, *(o.name for o in outputs)) if q not in rec.map]
            if missing:
                raise ParameterError(path, f"recordings[{rec_index}].map",
                                     f"does not map {missing[0]}, which the fit {'replays' if missing[0] in inputs else 'compares'}")
    return FitSpec(path=path, name=name, vehicle=vehicle, controller=controller, model=model, dt=dt,
                   recordings=recs, inputs=inputs, outputs=outputs, parameters=parameters, initial=initial,
                   transient=transient, solver=_solver(path, data.get("solver")), speed_resolution=speed_resolution)


__all__ = ["DEFAULT_DT", "DEFAULT_SPEED_RESOLUTION", "FORMAT", "FieldMap", "FitSpec", "OutputSpec", "ParameterSpec", "RecordingSpec",
           "SolverSpec", "load_spec"]
