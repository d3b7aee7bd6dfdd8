"""Known-answer recordings: a car with known, changed parameters, logged as a data logger would.

A known-answer file (``config/fit/known_answer_recordings.yaml``) names the manoeuvre scenarios, the
recorded car (the nominal files with some values changed: the answer a fit must find), and the
logger: which quantity it writes to which topic, field and unit, with what seeded white noise
(1 sigma, in the logged unit) and offset. :func:`record` runs each manoeuvre in the batch engine
(whose trajectories equal the ROS lockstep's, bit for bit) and writes one rosbag2 bag per
manoeuvre with rosbags, not with the simulator's recorder: other topic names, other units, header
stamps from an arbitrary epoch, mcap or sqlite3 storage. ``scripts/record_known_answer.py`` is
its command line.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import paths
from ..params.errors import ParameterError
from ..params.yamlfile import finite_number, optional_mapping, read_mapping, whole_number
from .signals import QUANTITIES, parse_field, unit_factor

FORMAT = "eps_sim/known_answer/1"
KEYS = {"format", "description", "seed", "storage", "epoch", "car", "manoeuvres", "topics", "logger"}
STORAGES = ("mcap", "sqlite3")


@dataclass(frozen=True)
class LoggedQuantity:
    quantity: str
    topic: str
    field: str
    steps: tuple
    unit: str
    factor: float            # SI -> logged unit: logged = si / factor
    noise: float
    offset: float


@dataclass(frozen=True)
class KnownAnswer:
    path: Path
    seed: int
    storage: str
    epoch_ns: int
    car: dict[str, float]
    manoeuvres: dict[str, Path]
    topics: dict[str, str]
    logger: tuple[LoggedQuantity, ...]


def _whole(value: Any, path: Path, key: str) -> int:
    whole = whole_number(value)
    if whole is None or not 0 <= whole < 2 ** 63 // 1_000_000_000:
        raise ParameterError(path, key, f"must be a whole number >= 0 (got {value!r})")
    return whole


def load_known_answer(path: str | Path) -> KnownAnswer:
    path = Path(path)
    data = read_mapping(path, KEYS)
    if data.get("format") != FORMAT:
        raise ParameterError(path, "format", f"must be {FORMAT} (got {data.get('format')!r})")
    storage = data.get("storage", "mcap")
    if storage not in STORAGES:
        raise ParameterError(path, "storage", f"must be one of {', '.join(STORAGES)} (got {storage!r})")
    car = optional_mapping(data, "car", path)
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in car.values()):
        raise ParameterError(path, "car", "must map parameter names to numbers (SI)")
    manoeuvres = {}
    for name, file in optional_mapping(data, "manoeuvres", path).items():
        resolved = paths.resolve(str(file), path)
        if not resolved.is_file():
            raise ParameterError(path, f"manoeuvres.{name}", f"no such file: {file}")
        manoeuvres[str(name)] = resolved
    if not manoeuvres:
        raise ParameterError(path, "manoeuvres", "must name at least one scenario")
    topics = dict(optional_mapping(data, "topics", path))
    if not all(isinstance(k, str) and isinstance(v, str) for k, v in topics.items()):
        raise ParameterError(path, "topics", "must map topic names to message type names")
    logger = []
    for name, entry in optional_mapping(data, "logger", path).items():
        key = f"logger.{name}"
        if name not in QUANTITIES or not isinstance(entry, dict):
            raise ParameterError(path, key, "must be a quantity mapped to {topic, field, unit[, noise, offset]}")
        if not isinstance(entry.get("topic"), str) or entry["topic"] not in topics:
            raise ParameterError(path, f"{key}.topic", f"{entry.get('topic')!r} is not one of topics: {', '.join(topics)}")
        steps, why = parse_field(str(entry.get("field", "")))
        if why:
            raise ParameterError(path, f"{key}.field", why)
        factor = unit_factor(str(entry.get("unit")), QUANTITIES[name])
        if factor is None:
            raise ParameterError(path, f"{key}.unit", f"{entry.get('unit')!r} does not convert to {QUANTITIES[name].unit}")
        noise = finite_number(entry.get("noise", 0.0), path, f"{key}.noise", low=0.0)
        offset = finite_number(entry.get("offset", 0.0), path, f"{key}.offset")
        logger.append(LoggedQuantity(name, entry["topic"], entry["field"], steps, entry["unit"], factor, noise, offset))
    seed = _whole(data.get("seed", 0), path, "seed")
    epoch = _whole(data.get("epoch", 1_700_000_000), path, "epoch")
    return KnownAnswer(path, seed, storage, epoch * 1_000_000_000,
                       {k: float(v) for k, v in car.items()}, manoeuvres, topics, tuple(logger))


def _blank(store: Any, msgtype: str) -> Any:
    """A message of ``msgtype`` with every field zero / empty (rosbags' message classes need them all)."""
    from rosbags.typesys.base import Nodetype
    fields = store.fielddefs[msgtype][1]
    values = []
    for _, (kind, detail) in fields:
        if kind == Nodetype.NAME:
            values.append(_blank(store, detail))
        elif kind == Nodetype.BASE:
            base = detail[0]
            values.append("" if base == "string" else False if base == "bool" else
                          0.0 if base.startswith("float") else 0)
        elif kind == Nodetype.ARRAY:
            values.append(np.zeros(detail[1]))
        else:
            values.append(np.zeros(0) if detail[0][0] == Nodetype.BASE and detail[0][1][0].startswith("float") else [])
    return store.types[msgtype](*values)


def _set(message: Any, steps: tuple, value: float) -> None:
    *heads, leaf = steps
    target = message
    for i, step in enumerate(heads):
        if isinstance(leaf, int) and i == len(heads) - 1:
            array = getattr(target, step)
            if len(array) <= leaf:
                grown = np.zeros(leaf + 1)
                grown[:len(array)] = array
                setattr(target, step, grown)
            getattr(target, step)[leaf] = value
            return
        target = target[step] if isinstance(step, int) else getattr(target, step)
    setattr(target, leaf, value)


def write_logger_bag(known: KnownAnswer, signals: dict[str, np.ndarray], dt: float, out: Path,
                     rng: np.random.Generator) -> Path:
    """One manoeuvre's bag: every logged quantity (SI, one value per step) with its noise and offset."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    steps = len(next(iter(signals.values())))
    logged = {q.quantity: signals[QUANTITIES[q.quantity].simulated] / q.factor + q.offset
              + (rng.normal(0.0, q.noise, steps) if q.noise > 0 else 0.0) for q in known.logger}
    plugin = StoragePlugin.MCAP if known.storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(out, version=8, storage_plugin=plugin) as writer:
        connections = {topic: writer.add_connection(topic, msgtype, typestore=store)
                       for topic, msgtype in known.topics.items()}
        header_type = store.types["std_msgs/msg/Header"]
        time_type = store.types["builtin_interfaces/msg/Time"]
        # one message per topic, its stamp and logged fields set anew each step (and serialized at once)
        messages = {topic: _blank(store, msgtype) for topic, msgtype in known.topics.items()}
        for topic, msgtype in known.topics.items():
            if msgtype == "sensor_msgs/msg/JointState":
                messages[topic].name = ["steering_wheel"]
        fields = {topic: [(q.steps, logged[q.quantity]) for q in known.logger if q.topic == topic]
                  for topic in known.topics}
        for k in range(steps):
            stamp = known.epoch_ns + int(round(k * dt * 1e9))
            for topic, msgtype in known.topics.items():
                message = messages[topic]
                if hasattr(message, "header"):
                    message.header = header_type(stamp=time_type(sec=stamp // 1_000_000_000,
                                                                  nanosec=stamp % 1_000_000_000), frame_id="logger")
                for steps_of_field, values in fields[topic]:
                    _set(message, steps_of_field, float(values[k]))
                writer.write(connections[topic], stamp, store.serialize_cdr(message, msgtype))
    return out


def record(known: KnownAnswer, out: Path) -> dict[str, Path]:
    """Every manoeuvre of ``known`` as a logger bag in ``out`` (named after the manoeuvre)."""
    from ..batch.engine import BatchEngine
    from ..scenario import load_scenario
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(known.seed)
    written = {}
    for name, scenario_path in known.manoeuvres.items():
        scenario = load_scenario(scenario_path, known.car)
        trajectory = BatchEngine(scenario).run()
        target = out / name
        if target.exists():
            import shutil
            shutil.rmtree(target)
        written[name] = write_logger_bag(known, trajectory.signals, scenario.timing.dt, target, rng)
    return written


__all__ = ["KnownAnswer", "LoggedQuantity", "load_known_answer", "record", "write_logger_bag"]
