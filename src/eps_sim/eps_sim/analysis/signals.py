"""A recorded run as named float64 arrays on the lockstep step time base.

:func:`load_signals` reads either a bag the recorder wrote (a rosbag2 MCAP directory, or its
``.mcap`` file) or a batch ``trajectory.npz``, and returns a :class:`RunSignals` whose signal
names are those of the batch :class:`~eps_sim.batch.engine.Trajectory` (``'vehicle.r'``,
``'plant.theta_h'``, ``'controller.assist_torque'``, ...), so every metric runs unchanged on
both. Which message field carries which quantity is the nodes' one table
(:data:`eps_sim.nodes.topics.CARRIERS`), read through each topic's layout
(:func:`eps_sim.nodes.codecs.topic_layouts`); :data:`SIGNAL_SOURCES` says it per signal name.

Sample k of every signal is step k (time k·dt, from the bag's ``dt_ns`` custom data). A
lockstep recording has exactly one message per topic per step; a topic with missing steps is
linearly interpolated onto the grid and counted in :attr:`RunSignals.interpolated`.
ROS-free: the bag is read with :mod:`eps_sim.bag` (rosbags), never rclpy.
"""
from __future__ import annotations

import json
import math
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Optional

import numpy as np
import yaml

from ..bag import BagError, bag_summary, read_messages
from ..nodes import topics
from ..nodes.cdr import JointStateLayout
from ..nodes.codecs import topic_layouts
from ..params.yamlfile import parse_yaml, yaml_error_text
from ..parts.frames import roll_from_quaternion, yaw_from_quaternion
from .errors import AnalysisError

#: Fields no part output carries (the nodes compute them), and the names the analysis gives them.
NODE_FIELDS: tuple[tuple[str, str, str], ...] = (
    ("plant.steering_axis_moment_input", topics.STEERING_JOINTS, "effort_road_wheel"),
    ("vehicle.F_zf", topics.FRONT_AXLE_WRENCH, "force_z"),
    ("vehicle.F_zr", topics.REAR_AXLE_WRENCH, "force_z"),
    ("vehicle.kinematic_steer", topics.UNDERSTEER, "position_kinematic_steer_angle"),
    ("plant.active_faults", topics.FAULTS, "position_active_faults"),
    ("vehicle.active_faults", topics.VEHICLE_FAULTS, "position_active_faults"),
)
#: Signals computed from several fields: name -> (topic, fields, function of them); the yaw is unwrapped.
CONVERSIONS: dict[str, tuple[str, tuple[str, ...], Callable[..., float]]] = {
    "vehicle.phi": (topics.ODOM, topics.ORIENTATION_FIELDS, roll_from_quaternion),
    "vehicle.psi": (topics.ODOM, topics.ORIENTATION_FIELDS, yaw_from_quaternion),
}


def _readings() -> dict[str, list[tuple[str, str]]]:
    """topic -> [(signal name, layout field)]: each part output from the first topic that carries it
    (eps_sim.nodes.topics.CARRIERS: /vehicle/odom before /vehicle/imu), then :data:`NODE_FIELDS`."""
    out: dict[str, list[tuple[str, str]]] = {}
    seen: set[str] = set()
    for part, output, topic, field_name in topics.CARRIERS:
        name = f"{part}.{output}"
        if name not in seen:
            seen.add(name)
            out.setdefault(topic, []).append((name, field_name))
    for name, topic, field_name in NODE_FIELDS:
        out.setdefault(topic, []).append((name, field_name))
    return out


#: topic -> [(signal name, field of the topic's layout, eps_sim.nodes.codecs.topic_layouts)].
READINGS = _readings()
KNOWN_TOPICS = tuple(t for t, _, _ in topics.EVERY_TOPIC if t in READINGS)


def _signal_sources() -> dict[str, str]:
    out: dict[str, str] = {}
    for mode in ("torque", "angle"):
        layouts = topic_layouts(mode)
        for topic, readings in READINGS.items():
            layout = layouts[topic]
            for name, field_name in readings:
                if field_name in layout.fields:
                    path = layout.paths[layout.fields.index(field_name)]
                    if isinstance(layout, JointStateLayout):
                        out[name] = f"{topic} joint '{layout.names[path[1]]}' {path[0]}"
                    else:
                        out[name] = f"{topic} {'.'.join(path)}"
    for name, (topic, _, convert) in CONVERSIONS.items():
        out[name] = f"{topic} pose.pose.orientation ({convert.__name__})"
    return out


#: signal name -> where a bag carries it ("topic field").
SIGNAL_SOURCES: dict[str, str] = _signal_sources()


@dataclass
class RunSignals:
    """One run: ``time`` [s] and ``signals`` (name -> float64 array, one value per step).

    ``scenario`` is the parsed scenario YAML the run was made from (None if unknown),
    ``scenario_text`` its text, ``vehicle`` the vehicle parameters as plain SI numbers.
    """

    source: str
    kind: str                                  # 'bag' or 'trajectory'
    time: np.ndarray
    signals: dict[str, np.ndarray]
    dt: float
    scenario: Optional[dict[str, Any]] = None
    scenario_text: Optional[str] = None
    scenario_path: Optional[str] = None
    vehicle: Optional[dict[str, Any]] = None
    topics: tuple[str, ...] = ()
    interpolated: dict[str, int] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.require(name)[0]

    def __contains__(self, name: object) -> bool:
        return name in self.signals

    @property
    def name(self) -> str:
        return str((self.scenario or {}).get("name", Path(self.source).name))

    def first(self, *names: str) -> Optional[str]:
        """The first of ``names`` this run has (None if none)."""
        return next((n for n in names if n in self.signals), None)

    def require(self, *names: str, purpose: str = "the analysis") -> list[np.ndarray]:
        """The arrays of ``names``; AnalysisError naming the first missing one and its topic."""
        missing = [n for n in names if n not in self.signals]
        if missing:
            n = missing[0]
            where = SIGNAL_SOURCES.get(n, "no bag topic")
            has = f"its topics: {', '.join(self.topics) or 'none'}" if self.kind == "bag" else \
                f"it has {len(self.signals)} signals"
            raise AnalysisError(f"{self.source}: {purpose} needs '{n}' ({where}), which this {self.kind} "
                                f"does not have ({has})")
        return [self.signals[n] for n in names]

    def vehicle_value(self, section: str, key: str, purpose: str) -> float:
        """A vehicle parameter (plain SI number); AnalysisError if the run does not carry the vehicle."""
        try:
            return float((self.vehicle or {})[section][key])
        except (KeyError, TypeError, ValueError):
            raise AnalysisError(f"{self.source}: {purpose} needs the vehicle parameter {section}.{key}; "
                                f"the run does not carry the vehicle (pass --scenario)") from None

    @property
    def wheelbase(self) -> float:
        return (self.vehicle_value("body", "cg_to_front_axle", "the wheelbase")
                + self.vehicle_value("body", "cg_to_rear_axle", "the wheelbase"))


def load_signals(path: str | Path, scenario: str | Path | None = None) -> RunSignals:
    """The run at ``path``: a bag directory, a bag's ``.mcap`` file, or a ``trajectory.npz``.

    ``scenario``: a scenario YAML to use instead of the one the bag carries (a trajectory.npz
    carries none; its run.json next to it names the scenario file, which is used if present).
    Raises :class:`AnalysisError` or :class:`eps_sim.bag.BagError` with one-line messages.
    """
    p = Path(path)
    if p.suffix == ".npz":
        return signals_from_trajectory(p, scenario)
    if p.is_file() and p.suffix != ".mcap":
        raise AnalysisError(f"{p}: not a bag (a rosbag2 bag directory or .mcap file) and not a trajectory.npz")
    return signals_from_bag(p, scenario)


def _scenario_from_file(path: str | Path) -> tuple[str, dict[str, Any], str]:
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise AnalysisError(f"{p}: cannot read the scenario file ({exc.strerror or exc})") from None
    return text, _parse_scenario(text, str(p)), str(p)


def _parse_scenario(text: str, where: str) -> dict[str, Any]:
    try:
        data = parse_yaml(text)  # 1e9 is a number, as in every config file
    except yaml.YAMLError as exc:
        raise AnalysisError(f"{where}: the scenario is not valid YAML ({yaml_error_text(exc)})") from None
    if not isinstance(data, dict):
        raise AnalysisError(f"{where}: the scenario is not a YAML mapping")
    return data


def _vehicle_of(scenario_path: str) -> Optional[dict[str, Any]]:
    from ..params.errors import ParameterError
    from ..params.schema import to_plain
    from ..scenario import load_scenario
    try:
        return to_plain(load_scenario(scenario_path).vehicle)
    except (ParameterError, OSError) as exc:
        raise AnalysisError(f"{scenario_path}: cannot load the scenario's vehicle ({exc})") from None


def signals_from_trajectory(path: Path, scenario: str | Path | None = None) -> RunSignals:
    """A batch ``trajectory.npz`` (:meth:`Trajectory.save`) as a RunSignals."""
    if not path.is_file():
        raise AnalysisError(f"{path}: no such trajectory file")
    try:
        with np.load(path) as data:
            arrays = {k: np.asarray(data[k], dtype=float) for k in data.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as exc:
        raise AnalysisError(f"{path}: not a readable trajectory.npz ({type(exc).__name__}: {exc})") from None
    if "time" not in arrays:
        raise AnalysisError(f"{path}: not a trajectory.npz (no 'time' array)")
    t = arrays.pop("time")
    if t.size < 2:
        raise AnalysisError(f"{path}: the trajectory holds {t.size} sample(s); nothing to analyse")
    signals = {k.replace("__", "."): v for k, v in arrays.items()}
    if scenario is None:
        run_json = path.parent / "run.json"
        try:
            scenario = json.loads(run_json.read_text()).get("scenario_file") if run_json.is_file() else None
        except (OSError, ValueError):
            scenario = None
    text = parsed = spath = vehicle = None
    if scenario is not None and Path(scenario).is_file():
        text, parsed, spath = _scenario_from_file(scenario)
        vehicle = _vehicle_of(spath)
    return RunSignals(source=str(path), kind="trajectory", time=t, signals=signals, dt=float(t[1] - t[0]),
                      scenario=parsed, scenario_text=text, scenario_path=spath, vehicle=vehicle)


def from_trajectory(traj: Any, scenario_path: str | Path | None = None, *, scenario: Any = None) -> RunSignals:
    """An in-memory batch :class:`~eps_sim.batch.engine.Trajectory` as a RunSignals; ``scenario`` (a
    loaded :class:`~eps_sim.scenario.Scenario`, in place of ``scenario_path``): the run's own, its
    parameter overrides included (the driver and vehicle the analysis reads are the overridden ones)."""
    text = parsed = spath = vehicle = None
    if scenario is not None:
        from ..params.schema import to_plain
        text, parsed, spath = _scenario_from_file(scenario.path)
        parsed = dict(parsed, driver=scenario.driver)
        vehicle = to_plain(scenario.vehicle)
    elif scenario_path is not None:
        text, parsed, spath = _scenario_from_file(scenario_path)
        vehicle = _vehicle_of(spath)
    return RunSignals(source=f"batch:{traj.scenario}", kind="trajectory", time=np.asarray(traj.time, dtype=float),
                      signals={k: np.asarray(v, dtype=float) for k, v in traj.signals.items()}, dt=float(traj.dt),
                      scenario=parsed, scenario_text=text, scenario_path=spath, vehicle=vehicle)


def signals_from_bag(path: Path, scenario: str | Path | None = None) -> RunSignals:
    """A recorder bag as a RunSignals (every known topic the bag has)."""
    summary = bag_summary(path)                       # BagError: missing, not a bag, truncated
    bag_topics = tuple(t.name for t in summary.topics)
    custom = summary.custom_data
    if scenario is not None:
        text, parsed, spath = _scenario_from_file(scenario)
        vehicle = _vehicle_of(spath)
    else:
        text = custom.get("scenario")
        parsed = _parse_scenario(text, f"{path}: custom_data 'scenario'") if text else None
        spath = custom.get("scenario_file")
        vehicle = None
        if custom.get("vehicle"):
            try:
                vehicle = json.loads(custom["vehicle"])
            except ValueError:
                vehicle = None
    wanted = [t for t in KNOWN_TOPICS if t in bag_topics]
    if not wanted:
        raise AnalysisError(f"{path}: the bag has none of the simulator's topics (it has: "
                            f"{', '.join(bag_topics) or 'no topics'})")
    mode = ((parsed or {}).get("driver") or {}).get("mode") if isinstance(parsed, dict) else None
    stamps = _collect(path, wanted, mode if isinstance(mode, str) else None)
    dt_ns = _dt_ns(custom, parsed) or _infer_dt_ns(stamps, path)
    samples = {name: (_steps(t_ns, dt_ns), v) for name, (t_ns, v) in stamps.items()}
    n = max((int(k.max()) for k, _ in samples.values() if k.size), default=-1) + 1
    if n < 2:
        raise AnalysisError(f"{path}: the bag holds {max(n, 0)} step(s) of the simulator's topics; "
                            f"nothing to analyse")
    t = np.arange(n, dtype=np.int64) * dt_ns * 1e-9
    signals: dict[str, np.ndarray] = {}
    interpolated: dict[str, int] = {}
    for name, (steps, values) in samples.items():
        if steps.size == 0:
            continue
        arr = np.full(n, np.nan)
        arr[steps] = values
        missing = int(np.isnan(arr).sum())
        if missing:
            ok = ~np.isnan(arr)
            arr = np.interp(t, t[ok], arr[ok])
            interpolated[name] = missing
        signals[name] = arr
    if "vehicle.psi" in signals:
        signals["vehicle.psi"] = np.unwrap(signals["vehicle.psi"])
    return RunSignals(source=str(path), kind="bag", time=t, signals=signals, dt=dt_ns * 1e-9, scenario=parsed,
                      scenario_text=text, scenario_path=spath, vehicle=vehicle, topics=bag_topics,
                      interpolated=interpolated)


def _dt_ns(custom: Mapping[str, str], scenario: Optional[dict[str, Any]]) -> Optional[int]:
    if custom.get("dt_ns"):
        try:
            return int(custom["dt_ns"])
        except ValueError:
            pass
    timing = (scenario or {}).get("timing") or {}
    dt = timing.get("dt") if isinstance(timing, dict) else None
    if isinstance(dt, dict):
        dt = dt.get("value")
    return round(float(dt) * 1e9) if isinstance(dt, (int, float)) and dt > 0 else None


def _infer_dt_ns(stamps: Mapping[str, tuple[np.ndarray, np.ndarray]], path: Path) -> int:
    """The step length from the stamps themselves (a bag without dt_ns custom data)."""
    for t_ns, _ in stamps.values():
        d = np.diff(np.unique(t_ns))
        if d.size:
            return int(np.median(d))
    raise AnalysisError(f"{path}: cannot tell the step length (no 'dt_ns' custom data, no scenario "
                        f"timing, fewer than two distinct stamps)")


def _steps(t_ns: np.ndarray, dt_ns: int) -> np.ndarray:
    """Step index of each stamp (nearest step)."""
    return (t_ns + dt_ns // 2) // dt_ns


def _collect(path: Path, wanted: Iterable[str], mode: Optional[str]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """signal name -> (log times [ns], values) of every mapped field of the ``wanted`` topics, each
    message read through its topic's layout (the handwheel command's depends on the driver's
    ``mode``; unknown: whichever of the two the message has)."""
    modes = (mode,) if mode in ("angle", "torque") else ("angle", "torque")
    candidates = {t: [topic_layouts(m)[t] for m in modes] for t in wanted}
    times: dict[str, list[int]] = {}
    values: dict[str, list[float]] = {}
    try:
        for topic, t_ns, msg in read_messages(path, wanted):
            for layout in candidates[topic]:
                decoded = layout.extract(msg)
                if decoded is not None:
                    break
            else:
                raise AnalysisError(f"{path}: a message on {topic} does not have the simulator's layout "
                                    f"(joint names, array lengths)")
            fields = layout.fields
            k = int(t_ns)
            for name, field_name in READINGS[topic]:
                if field_name in fields:
                    times.setdefault(name, []).append(k)
                    values.setdefault(name, []).append(float(decoded[fields.index(field_name)]))
            for name, (carrier, parts, convert) in CONVERSIONS.items():
                if carrier == topic:
                    times.setdefault(name, []).append(k)
                    values.setdefault(name, []).append(convert(*(decoded[fields.index(f)] for f in parts)))
    except (BagError, AnalysisError):
        raise
    except (AttributeError, IndexError, TypeError, ValueError, KeyError) as exc:
        raise AnalysisError(f"{path}: a message does not have the simulator's layout ({type(exc).__name__}: "
                            f"{exc})") from None
    return {name: (np.asarray(times[name], dtype=np.int64), np.asarray(values[name], dtype=float))
            for name in times}
