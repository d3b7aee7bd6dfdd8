"""EPS faults: the scenario's ``faults:`` section.

A fault acts where its signal or part is owned, so that a user's external controller meets it exactly
as the built-in one does. Every fault site is in a part that the batch engine and the nodes step alike
(eps_sim.parts), so a faulted ROS run and a faulted batch run give the same trajectory:

* the **bus** that carries the motor command to the plant and the **power stage** that turns it into
  motor current (or voltage), in :class:`eps_sim.parts.PlantPart`;
* the **torque sensor**, whose reading the plant publishes as the column's torque
  (/steering/joint_states ``effort_column``, which every controller reads), in the plant;
* the **column's parameters** (the motor's torque constant, friction, the torsion bar), in the plant;
* the **tyres'** cornering stiffness on one axle, in :class:`eps_sim.parts.VehiclePart`.

Each fault has a ``type``, a ``start`` (``{time: s}``: sim time; or a condition, :class:`Condition`)
and a ``duration`` (s; omitted: permanent). It is active in step k, the step over [t_(k-1), t_k], when
start <= t_(k-1) < start + duration. In the plant's step k (in this order):

1. the bus: ``command_delay`` (``steps`` n >= 1): the command received n steps before;
   ``command_drop`` (``probability`` p, ``seed``): with probability p the step's frame is lost and
   the power stage keeps the last command it got (one seeded draw per step from step 1, active
   or not, so the draws do not depend on when a fault starts);
2. the power stage: ``assist_loss`` (0), ``assist_ramp_down`` (``ramp_time`` T: the command times
   max(0, 1 - (t_(k-1) - start) / T)), ``assist_limit`` (``fraction`` f in [0, 1]: f times the
   command), ``assist_wrong_sign`` (minus the command: a runaway), ``motor_current_limit``
   (``limit`` A: the current command clipped to +-limit; current-output controllers only),
   ``thermal_derating`` (the power stage's own thermal protection: the command times the derating
   scale of the winding-temperature model of eps_sim.models.steering.thermal, with the fault's
   parameters, heated by the motor current from the fault's start at ``initial_temperature``);
3. the column's step with its parameters changed by the active ones of: ``motor_open_phase``
   (``torque_fraction`` f: the motor's torque and back-EMF constants times f, the mean torque of a
   motor with a phase open), ``column_friction_increase`` (``friction`` N*m: added to the column's
   Coulomb friction), ``motor_friction_increase`` (``friction`` N*m at the motor shaft: G_a times it
   added to the column's), ``torsion_bar_stiffness_change`` (``fraction`` f: K_s times f); the state
   goes on unchanged from the step before;
4. the torque sensor's two channels' readings of the step's torsion-bar torque K_s (theta_h -
   theta_c), each fault on the ``channel`` it names (1, 2 or both: the default), in the order
   listed: ``torque_sensor_offset`` (``offset`` N*m added), ``torque_sensor_gain`` (``gain``
   times), ``torque_sensor_noise`` (``std`` N*m times a seeded standard normal, one draw per step
   from step 1 as for the drops), ``torque_sensor_stuck`` (the reading of the step before the fault
   started, held), ``torque_sensor_dropout`` (0 N*m: the signal lost). Each is an affine map of the
   torque (offset: T + o; gain: g T; noise: T + std n_k; stuck: held; dropout: 0), so a channel's faults
   compose into one, reading = G T + C + the sum of w_j n_j,k, which the plant evaluates in one call
   (:func:`sensor_reading`).

The vehicle's step k uses ``cornering_stiffness_drop`` (``axle`` front | rear, ``fraction`` f in (0,
1]: that axle's cornering stiffness times f, a tyre losing pressure; the friction limit unchanged),
and reports the **vehicle-speed signal** (the speed the EPS reads, as on the car's bus; the body's own
speed and the driver's view of it are not faulted): ``vehicle_speed_lost`` (0 m/s), ``vehicle_speed_frozen``
(the signal of the step before the fault, held).

With a voltage-output controller the power-stage faults act on the voltage the bridge applies
(0 V for ``assist_loss``: windings shorted through the bridge; opening the motor relay is not
modelled). ``active_faults`` of :class:`PlantFaults` is the bit mask of the section's EPS faults (all
but the vehicle's) active in the last step (bit i: the i-th fault), that of :class:`VehicleFaults` the
mask of its tyre and speed-signal faults (the same bits): the steering_plant publishes the first on
/eps/faults, the vehicle_body the second on /vehicle/faults. docs/MODEL.md §10a.

A fault's numbers are parameters named by its place in the list (:func:`parameter_sets`):
``faults.<i>.<parameter>``, ``faults.<i>.duration`` and ``faults.<i>.start.time`` (a conditional
start's ``faults.<i>.start.after``), overridden as a file's values are (eps_sim.scenario.load_scenario:
written into the entry, which :func:`load_faults` checks again).
"""
from __future__ import annotations

import dataclasses
import functools
import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Collection, Optional, Sequence

import numpy as np

from .params.errors import ParameterError
from .models.steering.thermal import ThermalParams, WindingTemperature
from .params.vehicle import SteeringParams
from .params.schema import choice, load_section, quantity

#: Where each fault type acts.
BUS_FAULTS = ("command_delay", "command_drop")
POWER_STAGE_FAULTS = ("assist_loss", "assist_ramp_down", "assist_limit", "assist_wrong_sign", "motor_current_limit",
                      "thermal_derating")
COLUMN_FAULTS = ("motor_open_phase", "column_friction_increase", "motor_friction_increase",
                 "torsion_bar_stiffness_change")
SENSOR_FAULTS = ("torque_sensor_offset", "torque_sensor_gain", "torque_sensor_noise", "torque_sensor_stuck",
                 "torque_sensor_dropout")
PLANT_FAULTS = BUS_FAULTS + POWER_STAGE_FAULTS + COLUMN_FAULTS + SENSOR_FAULTS
TYRE_FAULTS = ("cornering_stiffness_drop",)
SPEED_SIGNAL_FAULTS = ("vehicle_speed_lost", "vehicle_speed_frozen")
VEHICLE_FAULTS = TYRE_FAULTS + SPEED_SIGNAL_FAULTS
FAULT_TYPES = PLANT_FAULTS + VEHICLE_FAULTS
#: Most faults of one scenario (the bit mask of ``active_faults`` is exact in a float64 up to 2^53).
MOST_FAULTS = 32


@dataclass(frozen=True, kw_only=True)
class NoParameters:
    """A fault without parameters."""


@dataclass(frozen=True, kw_only=True)
class RampDownParams:
    ramp_time: float = quantity("s", "time for the assist to ramp from full to none", gt=0)


@dataclass(frozen=True, kw_only=True)
class LimitParams:
    fraction: float = quantity("1", "fraction of the command the power stage delivers", ge=0, le=1)


@dataclass(frozen=True, kw_only=True)
class CurrentLimitParams:
    limit: float = quantity("A", "largest current command magnitude the power stage delivers", gt=0)


@dataclass(frozen=True, kw_only=True)
class DelayParams:
    steps: float = quantity("1", "lockstep steps the command arrives late", ge=1, le=10000)


@dataclass(frozen=True, kw_only=True)
class DropParams:
    probability: float = quantity("1", "probability that a step's command frame is lost", ge=0, le=1)
    seed: float = quantity("1", "seed of the loss draws (numpy PCG64)", ge=0, le=2 ** 63 - 1)


@dataclass(frozen=True, kw_only=True)
class OpenPhaseParams:
    torque_fraction: float = quantity("1", "the motor's torque (and back-EMF) constant as a fraction of its own",
                                      gt=0, lt=1)


@dataclass(frozen=True, kw_only=True)
class FrictionParams:
    friction: float = quantity("N*m", "Coulomb friction torque added", gt=0, le=1000)


@dataclass(frozen=True, kw_only=True)
class StiffnessParams:
    fraction: float = quantity("1", "the torsion bar's stiffness as a fraction of its own", gt=0, le=10)


#: The torque sensor's channels a sensor fault acts on (``channel``): the first (the one the assist law
#: reads, /steering/joint_states), the second (/steering/torque_sensor_2), or both.
CHANNELS = ("1", "2", "both")


def _channel():
    return choice(CHANNELS, "the sensor channel the fault acts on", default="both")


@dataclass(frozen=True, kw_only=True)
class SensorParams:
    channel: str = _channel()


@dataclass(frozen=True, kw_only=True)
class SensorOffsetParams:
    offset: float = quantity("N*m", "added to the sensor's reading", ge=-1000, le=1000)
    channel: str = _channel()


@dataclass(frozen=True, kw_only=True)
class SensorGainParams:
    gain: float = quantity("1", "the sensor's reading as a multiple of the torque", ge=-100, le=100)
    channel: str = _channel()


@dataclass(frozen=True, kw_only=True)
class SensorNoiseParams:
    std: float = quantity("N*m", "standard deviation of the white noise added to the reading", gt=0, le=1000)
    seed: float = quantity("1", "seed of the noise draws (numpy PCG64)", ge=0, le=2 ** 63 - 1)
    channel: str = _channel()


@dataclass(frozen=True, kw_only=True)
class CorneringStiffnessParams:
    axle: str = choice(("front", "rear"), "the axle whose tyres lose stiffness")
    fraction: float = quantity("1", "that axle's cornering stiffness as a fraction of its own", gt=0, le=1)


PARAMETERS = {"assist_loss": NoParameters, "assist_ramp_down": RampDownParams, "assist_limit": LimitParams,
              "assist_wrong_sign": NoParameters, "motor_current_limit": CurrentLimitParams,
              "command_delay": DelayParams, "command_drop": DropParams,
              "motor_open_phase": OpenPhaseParams, "column_friction_increase": FrictionParams,
              "motor_friction_increase": FrictionParams, "torsion_bar_stiffness_change": StiffnessParams,
              "torque_sensor_offset": SensorOffsetParams, "torque_sensor_gain": SensorGainParams,
              "torque_sensor_noise": SensorNoiseParams, "torque_sensor_stuck": SensorParams,
              "torque_sensor_dropout": SensorParams, "cornering_stiffness_drop": CorneringStiffnessParams,
              "vehicle_speed_lost": NoParameters, "vehicle_speed_frozen": NoParameters,
              "thermal_derating": ThermalParams}
COMMON_KEYS = ("type", "start", "duration")
#: Parameters that are whole numbers.
WHOLE_NUMBERS = {"command_delay": ("steps",), "command_drop": ("seed",), "torque_sensor_noise": ("seed",)}


@dataclass(frozen=True, kw_only=True)
class TimeStart:
    """A fault's start ``{time: s}``: the parameter ``faults.<i>.start.time``."""
    time: float = quantity("s", "sim time the fault starts", ge=0)


@dataclass(frozen=True, kw_only=True)
class ConditionalStart:
    """A conditional start's earliest time ``{when: ..., after: s}``: the parameter ``faults.<i>.start.after``
    (the level is no parameter: change it in the file)."""
    after: float = quantity("s", "sim time from which the start condition is tested", ge=0)


@functools.cache
def numbers_class(kind: str) -> type:
    """The parameter set ``faults.<i>`` of a fault of type ``kind``: its parameters (PARAMETERS) and
    its ``duration`` (inf: permanent)."""
    return dataclasses.make_dataclass(
        f"{PARAMETERS[kind].__name__}AndDuration",
        [("duration", float, quantity("s", "how long the fault acts (inf: permanent)", gt=0, default=math.inf))],
        bases=(PARAMETERS[kind],), frozen=True, kw_only=True)


def parameter_classes(faults: Sequence["Fault"]) -> dict[str, type]:
    """The parameter-set class of each fault's numbers by name prefix (``faults.0.``, ``faults.0.start.``):
    what a ``faults.<i>.<name>`` override may name (eps_sim.params.overrides.check_names)."""
    classes: dict[str, type] = {}
    for i, fault in enumerate(faults):
        classes[f"faults.{i}."] = numbers_class(fault.type)
        classes[f"faults.{i}.start."] = TimeStart if fault.condition is None else ConditionalStart
    return classes


def parameter_sets(faults: Sequence["Fault"]) -> dict[str, Any]:
    """Each fault's numbers as parameter sets by prefix (``faults.0``: its parameters and duration,
    ``faults.0.start``: its start time, or a conditional start's ``after``), as Scenario.parameter_sets."""
    sets: dict[str, Any] = {}
    for i, fault in enumerate(faults):
        values = {f.name: getattr(fault.params, f.name) for f in dataclasses.fields(fault.params)}
        sets[f"faults.{i}"] = numbers_class(fault.type)(**values, duration=fault.duration)
        sets[f"faults.{i}.start"] = (TimeStart(time=fault.start) if fault.condition is None
                                     else ConditionalStart(after=fault.start))
    return sets


def owned_prefixes(faults: Sequence["Fault"], owned: Collection[str]) -> tuple[str, ...]:
    """The parameter-set prefixes (``faults.<i>``) of the faults of types ``owned``: those the node that
    applies them declares as its parameters."""
    return tuple(f"faults.{i}" for i, fault in enumerate(faults) if fault.type in owned)


def overridden_section(section: Sequence[Mapping[str, Any]], updates: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The ``faults`` list with ``updates`` keyed ``<i>.<key>`` (``0.fraction``, ``0.start.time``) written
    into its entries (a ``{value, unit}`` entry keeps its unit), for :func:`load_faults` to check."""
    from .params import overrides
    by_index = overrides.apply({str(i): entry for i, entry in enumerate(section)}, updates)
    return [by_index[str(i)] for i in range(len(section))]


#: How a conditional start compares its signal's value of the step before, v_(k-1), with its level L.
CONDITION_KINDS = ("above", "below", "crosses")


@dataclass(frozen=True)
class Condition:
    """A conditional start, ``{when: SIGNAL, above|below|crosses: L, after: s}``: the fault starts at the
    first step k (with t_(k-1) >= ``after``) whose input, the signal's value of the step before v_(k-1),
    is above L (v_(k-1) > L), below L (v_(k-1) < L), or has crossed L since the step before that
    (v_(k-2) < L <= v_(k-1) or v_(k-2) > L >= v_(k-1)). SIGNAL is a trajectory signal name (a part's
    output, ``vehicle.a_y``, ``plant.theta_h``) the part that owns the fault sees (:func:`load_faults`)."""

    signal: str
    kind: str
    level: float

    def watcher(self, read: Callable[[], float], earliest: float) -> Callable[[int], bool]:
        """Step k's check, ``holds(k)``: whether the condition holds on v_(k-1), which ``read()`` gives at
        step k's start (called exactly once a step, from step 1 on: a crossing keeps v_(k-2), nan at step
        1), for a step k >= ``earliest``. :meth:`FaultSchedule.watch` runs it in every step until the
        start, :func:`first_started_step` on a recorded run."""
        level = self.level
        if self.kind == "above":
            return lambda k: read() > level and k >= earliest
        if self.kind == "below":
            return lambda k: read() < level and k >= earliest
        previous = math.nan

        def crossed(k: int) -> bool:
            nonlocal previous
            value = read()
            before, previous = previous, value
            return (before < level <= value or before > level >= value) and k >= earliest
        return crossed


@dataclass(frozen=True)
class Fault:
    """One fault of the section: its type, when it acts [s] and its parameters. A conditional start
    (``condition``) starts it at the first step its condition holds from ``start`` (the ``after`` time) on;
    it then lasts ``duration``."""

    type: str
    start: float
    end: float                 # start + duration; inf: permanent (a conditional start: inf until it starts)
    params: Any
    duration: float = math.inf
    condition: Optional[Condition] = None


def load_faults(section: Any, path: Path, duration: float, motor_mode: str) -> tuple[Fault, ...]:
    """The scenario's ``faults:`` list, checked: one :class:`ParameterError` naming ``path``, the key
    (``faults[i].key``) and the reason for an unknown type, a start at or after the run's end, a
    parameter out of range, an unknown key."""
    if section is None:
        return ()
    if not isinstance(section, list):
        raise ParameterError(path, "faults", "expected a list of faults (each {type, start, duration, ...})")
    if len(section) > MOST_FAULTS:
        raise ParameterError(path, "faults", f"at most {MOST_FAULTS} faults (got {len(section)})")
    faults = []
    for i, entry in enumerate(section):
        where = f"faults[{i}]"
        if not isinstance(entry, Mapping):
            raise ParameterError(path, where, "expected a mapping {type, start, duration, ...}")
        kind = entry.get("type")
        if kind not in FAULT_TYPES:
            raise ParameterError(path, f"{where}.type", f"unknown fault type {kind!r} (known: {', '.join(FAULT_TYPES)})")
        if kind == "motor_current_limit" and motor_mode != "current":
            raise ParameterError(path, f"{where}.type", "motor_current_limit needs a controller with current output "
                                                        f"(this one outputs {motor_mode})")
        start, condition = _start(entry.get("start"), kind, path, f"{where}.start")
        if start >= duration:
            key = f"{where}.start.time" if condition is None else f"{where}.start.after"
            raise ParameterError(path, key, f"{start:g} s is not before the end of the run ({duration:g} s)")
        length = math.inf
        if entry.get("duration") is not None:
            length = _seconds(entry["duration"], path, f"{where}.duration", low=0.0, strict=True)
        end = start + length if condition is None else math.inf
        parameters = {k: v for k, v in entry.items() if k not in COMMON_KEYS}
        if isinstance(parameters.get("channel"), int) and not isinstance(parameters["channel"], bool):
            parameters["channel"] = str(parameters["channel"])      # channel: 1 as written in YAML
        params = load_section(PARAMETERS[kind], parameters, path, f"{where}.")
        for name in WHOLE_NUMBERS.get(kind, ()):
            value = getattr(params, name)
            if value != int(value):
                raise ParameterError(path, f"{where}.{name}", f"must be a whole number (got {value:g})")
        faults.append(Fault(kind, start, end, params, length, condition))
    return tuple(faults)


def condition_signals(kind: str) -> tuple[str, ...]:
    """The signals a conditional start of a fault of type ``kind`` can name: those its part sees."""
    from .parts import PlantPart, VehiclePart
    return PlantPart.CONDITION_SIGNALS if kind in PLANT_FAULTS else VehiclePart.CONDITION_SIGNALS


def _start(entry: Any, kind: str, path: Path, where: str) -> tuple[float, Optional[Condition]]:
    """(start or earliest start [s], condition) of ``{time: s}`` or ``{when: SIGNAL, KIND: level, after: s}``."""
    if isinstance(entry, Mapping) and set(entry) == {"time"}:
        return _seconds(entry["time"], path, f"{where}.time", low=0.0), None
    if not isinstance(entry, Mapping) or "when" not in entry:
        raise ParameterError(path, where, "expected {time: s} (sim time the fault starts) or "
                                          "{when: SIGNAL, above|below|crosses: value, after: s} (a condition)")
    unknown = sorted(set(entry) - {"when", "after", *CONDITION_KINDS})
    if unknown:
        raise ParameterError(path, f"{where}.{unknown[0]}", f"unknown key (known: when, {', '.join(CONDITION_KINDS)}, "
                                                           "after)")
    signal = entry["when"]
    known = condition_signals(kind)
    if signal not in known:
        raise ParameterError(path, f"{where}.when", f"{signal!r} is not a signal a {kind} fault sees (one of: "
                                                   f"{', '.join(known)})")
    kinds = [k for k in CONDITION_KINDS if k in entry]
    if len(kinds) != 1:
        raise ParameterError(path, where, f"give exactly one of {', '.join(CONDITION_KINDS)} (got {len(kinds)})")
    level = entry[kinds[0]]
    if isinstance(level, bool) or not isinstance(level, (int, float)) or not math.isfinite(level):
        raise ParameterError(path, f"{where}.{kinds[0]}", f"must be a finite number in SI units (got {level!r})")
    after = _seconds(entry.get("after", 0.0), path, f"{where}.after", low=0.0)
    return after, Condition(signal, kinds[0], float(level))


def make_fault(kind: str, start: Any, duration: Optional[float] = None, **parameters: Any) -> Fault:
    """One fault from plain values (the Python API: checked as a scenario's entry is), e.g.
    ``make_fault("assist_limit", 2.0, fraction=0.5)`` or ``make_fault("assist_loss", {"when": "vehicle.a_y",
    "above": 3.0})``; ``duration`` None: permanent."""
    entry: dict[str, Any] = {"type": kind, "start": start if isinstance(start, Mapping) else {"time": start},
                             **parameters}
    if duration is not None:
        entry["duration"] = duration
    return load_faults([entry], Path("<make_fault>"), math.inf, "current")[0]


def _seconds(value: Any, path: Path, key: str, *, low: float, strict: bool = False) -> float:
    if isinstance(value, Mapping):
        unit = value.get("unit", "s")
        if unit != "s":
            raise ParameterError(path, key, f"unit must be s (got {unit!r})")
        value = value.get("value")
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or value < low or (strict and value <= low):
        raise ParameterError(path, key, f"must be a finite time {'>' if strict else '>='} {low:g} s (got {value!r})")
    return float(value)


class FaultSchedule:
    """When each fault of a section acts, in steps: the set of active faults changes only at a fault's
    first and last step (found once, from the same t_(k-1) = (k - 1) dt as the definition; for a
    conditional start, at the step its condition holds: :meth:`watch`), so a step does only the work of
    the faults active in it."""

    def __init__(self, faults: Sequence[Fault], dt: float, owned: Collection[str] = FAULT_TYPES) -> None:
        """``owned``: the fault types of the part keeping this schedule; the others never act here (their
        bits stay 0), so that bit i is still the section's i-th fault."""
        self.faults = tuple(faults)
        self.dt = dt
        mine = [f.type in owned for f in self.faults]
        #: each fault's start [s] (a conditional one's: nan until it starts; another part's: nan)
        self.starts = [f.start if m and f.condition is None else math.nan for f, m in zip(self.faults, mine)]
        self._spans = [(_first_step(f.start, dt), _first_step(f.end, dt)) if m and f.condition is None
                       else (math.inf, math.inf) for f, m in zip(self.faults, mine)]
        #: (index, condition, earliest step) of the conditional starts still to come
        self._conditional = [(i, f.condition, _first_step(f.start, dt))
                             for i, (f, m) in enumerate(zip(self.faults, mine)) if m and f.condition is not None]
        #: (index, holds(k)) of each conditional start still to come, once its signal is bound by the part
        #: (:meth:`read_conditions_with`)
        self._pending: list[tuple[int, Callable[[int], bool]]] = [(i, _unbound) for i, _, _ in self._conditional]
        #: whether :meth:`watch` is to be called (a conditional start is still to come)
        self.watching = bool(self._pending)
        #: the next step whose active set is to be found (:meth:`enter` is due at it)
        self.next_change: float = 1
        #: bit mask of the faults active in the steps from the last :meth:`enter` (bit i: the i-th fault)
        self.active_faults = 0.0

    def read_conditions_with(self, reader: Callable[[str], Callable[[], float]]) -> None:
        """Bind each pending condition's signal: ``reader(signal)`` gives a function of no arguments that
        returns the signal's present value on the part (at step k's start: its value of step k - 1)."""
        self._pending = [(i, condition.watcher(reader(condition.signal), earliest))
                         for i, condition, earliest in self._conditional]

    def watch(self, k: int) -> None:
        """Step k's check of the conditional starts still to come, on their signals' values of step k - 1
        (:meth:`read_conditions_with`). A start that holds makes k its first step."""
        started = []
        for entry in self._pending:
            if entry[1](k):
                i = entry[0]
                start = (k - 1) * self.dt
                self.starts[i] = start
                self._spans[i] = (k, _first_step(start + self.faults[i].duration, self.dt))
                self.next_change = min(self.next_change, k)
                started.append(entry)
        if started:
            self._pending = [entry for entry in self._pending if entry not in started]
            self.watching = bool(self._pending)

    def enter(self, k: int) -> list[tuple[int, Fault]]:
        """The faults (index, fault) active from step k until :attr:`next_change`, in the section's order."""
        active = [(i, f) for i, (f, (first, end)) in enumerate(zip(self.faults, self._spans)) if first <= k < end]
        self.next_change = min([b for span in self._spans for b in span if b > k], default=math.inf)
        self.active_faults = float(sum(1 << i for i, _ in active))
        return active


def _unbound() -> float:
    raise RuntimeError("a conditional start's signal is not bound (FaultSchedule.read_conditions_with)")


def first_started_step(fault: Fault, values: Sequence[float], dt: float) -> Optional[int]:
    """The first step of a conditionally started ``fault`` in a run whose signal of its condition had
    ``values`` at steps 0, 1, ... (a recorded run: the same rule as :meth:`FaultSchedule.watch`), or None."""
    condition = fault.condition
    assert condition is not None
    samples = iter(values)
    holds = condition.watcher(lambda: float(next(samples)), _first_step(fault.start, dt))
    return next((k for k in range(1, len(values)) if holds(k)), None)


class _Draws:
    """One seeded stream per fault (numpy PCG64), its k-th number used in step k whether the fault is
    active or not: ``values[k - 1]``, drawn ahead for the run's ``steps`` (the same stream as one
    draw a step); a step beyond them draws on in blocks (:meth:`__call__`)."""

    BLOCK = 4096

    def __init__(self, seed: float, normal: bool, steps: int) -> None:
        generator = np.random.Generator(np.random.PCG64(int(seed)))
        self._block = (lambda n: generator.standard_normal(n)) if normal else (lambda n: generator.random(n))
        #: the draws of steps 1, 2, ...: values[k - 1] is step k's
        self.values: list[float] = self._block(max(steps, 1)).tolist()

    def __call__(self, k: int) -> float:
        values = self.values
        while len(values) < k:
            values.extend(self._block(self.BLOCK).tolist())
        return values[k - 1]


class PlantFaults:
    """The faults of one run that act in the plant (module docstring, items 1–4): the command its step
    k uses (:meth:`command`, or the received one when :attr:`passthrough`), the column's parameters
    (:attr:`steering`, changed at :meth:`enter`, due at ``schedule.next_change``) and the torque sensor's
    two channels (:attr:`sensed`)."""

    def __init__(self, faults: Sequence[Fault], dt: float, steering: SteeringParams, steps: int = 0) -> None:
        """``steps``: the run's, for which the seeded draws are made ahead (more are drawn if needed)."""
        self.schedule = FaultSchedule(faults, dt, PLANT_FAULTS)
        self.faults = self.schedule.faults
        self.dt = dt
        self.nominal_steering = steering
        #: the column's parameters of the steps from the last :meth:`enter`
        self.steering = steering
        delays = [int(f.params.steps) for f in self.faults if f.type == "command_delay"]
        self._history = deque([0.0] * (max(delays) + 1), maxlen=max(delays) + 1) if delays else None
        self._draws = {i: _Draws(f.params.seed, f.type == "torque_sensor_noise", steps)
                       for i, f in enumerate(self.faults) if f.type in ("command_drop", "torque_sensor_noise")}
        #: the command the power stage got last (a lost frame keeps it); the plant sets it in the steps
        #: it passes the command through (:attr:`passthrough`)
        self.delivered = 0.0
        #: no bus or power-stage work this step: the command as received (and no delay to keep history for)
        self.passthrough = self._history is None
        #: the sensor channels' readings ``(torque, k) -> value`` (:func:`sensor_reading`) of the steps from
        #: the last :meth:`enter` (None: no sensor fault acts; a channel's None: it reads the torque)
        self.sensed: Optional[tuple] = None
        self._reading = (0.0, 0.0)          # the channels' readings of the step before the last enter
        self._held: dict[tuple[int, int], float] = {}   # a stuck channel's reading, by (fault, channel)
        self._delay: Optional[int] = None
        self._drops: tuple = ()
        self._stages: tuple = ()
        self._thermal_models: dict[int, WindingTemperature] = {}   # a thermal derating's winding, by fault
        #: the command the plant's step k uses, ``command(k, received, current)``: the bus's received one
        #: being ``received`` (the plant calls it unless :attr:`passthrough`), ``current`` the motor current
        #: of step k - 1 (what a thermal derating heats by); composed anew at each :meth:`enter`
        self.command = self._composed_command()

    @property
    def active_faults(self) -> float:
        """The bit mask of the section's faults active in the last step entered (bit i: the i-th fault)."""
        return self.schedule.active_faults

    def enter(self, k: int, reading: tuple[float, float]) -> bool:
        """Take the faults active from step k (call it at :attr:`next_change`; ``reading``: the sensor's
        two channels' readings of step k - 1): the bus's delay (the last delay fault listed wins) and loss draws, the
        power stage's and the sensor's transforms, the column's parameters. True when those parameters
        changed (the column is then to take them)."""
        self._reading = reading
        active = self.schedule.enter(k)
        delays = [int(f.params.steps) for _, f in active if f.type == "command_delay"]
        self._delay = delays[-1] if delays else None
        self._drops = tuple((self._draws[i], f.params.probability) for i, f in active if f.type == "command_drop")
        self._stages = tuple(self._power_stage(i, f) for i, f in active if f.type in POWER_STAGE_FAULTS)
        self.passthrough = self._history is None and not self._drops and not self._stages
        self.command = self._composed_command()
        for key in [key for key in self._held if key[0] not in dict(active)]:
            del self._held[key]                    # a stuck fault that ended: stuck anew if it comes again
        for i in [i for i in self._thermal_models if i not in dict(active)]:
            del self._thermal_models[i]            # (a derating that ended: its winding model starts anew)
        channels = tuple(sensor_reading([self._sensor_stage(i, f, channel) for i, f in active
                                         if f.type in SENSOR_FAULTS and f.params.channel in (str(channel + 1), "both")])
                         for channel in (0, 1))
        self.sensed = None if channels == (None, None) else channels
        steering = self.nominal_steering
        for _, fault in active:
            if fault.type in COLUMN_FAULTS:
                steering = _changed_column(steering, fault)
        changed = steering != self.steering
        self.steering = steering
        return changed

    def _composed_command(self) -> Callable[[int, float, float], float]:
        """:attr:`command` for the faults active from the last :meth:`enter`, as one closure: the bus's
        history kept (a delay fault in the section), the delayed command taken, each lost frame (its
        draw below its probability) keeping the last delivered command, then the power stage's
        transforms in order. Only the steps of the active faults are in it."""
        history, delay, stages, faults = self._history, self._delay, self._stages, self
        drops = tuple((draws.values, draws, probability) for draws, probability in self._drops)

        def command(k: int, received: float, current: float) -> float:
            if history is not None:
                history.append(received)
            value = received if delay is None else history[-1 - delay]
            for values, draws, probability in drops:
                if (values[k - 1] if k <= len(values) else draws(k)) < probability:
                    value = faults.delivered           # the frame is lost: the power stage keeps the last one
            faults.delivered = value
            for stage in stages:
                value = stage(value, k, current)
            return value
        return command

    def _power_stage(self, i: int, fault: Fault):
        """The power-stage transform ``(value, k, current) -> value`` of the i-th fault (module docstring,
        item 2); a thermal derating's winding model lives as long as the fault acts."""
        if fault.type == "thermal_derating":
            model = self._thermal_models.setdefault(
                i, WindingTemperature(fault.params, self.nominal_steering.motor_resistance, self.dt))
            return lambda value, k, current: value * model.step(current)
        return _power_stage(fault, self.schedule.starts[i], self.dt)

    def _sensor_stage(self, i: int, fault: Fault, channel: int) -> tuple:
        """The i-th fault on a channel (0, 1) as the affine map ``(gain, offset, noise)`` of the torque:
        reading = gain T + offset, plus the noise's std times its seeded draw of the step (noise: (std,
        its :class:`_Draws`) or None) (module docstring, item 4)."""
        kind, params = fault.type, fault.params
        if kind == "torque_sensor_offset":
            return 1.0, params.offset, None
        if kind == "torque_sensor_gain":
            return params.gain, 0.0, None
        if kind == "torque_sensor_noise":
            return 1.0, 0.0, (params.std, self._draws[i])
        if kind == "torque_sensor_stuck":
            return 0.0, self._held.setdefault((i, channel), self._reading[channel]), None
        return 0.0, 0.0, None                    # torque_sensor_dropout


def sensor_reading(stages: list):
    """One torque-sensor channel's faults, the stages ``(gain, offset, noise)`` in order, composed into one
    affine map (module docstring, item 4): a stage after the others maps what they give, g (G T + C + sum
    of w n) + o. Returns the channel's reading ``(torque, k) -> value`` as one closure of the few forms
    (a constant; G T + C; with one noise w n_k added), or None for no stage."""
    if not stages:
        return None
    gain, offset, noises = 1.0, 0.0, ()
    for stage_gain, stage_offset, noise in stages:
        gain, offset = stage_gain * gain, stage_gain * offset + stage_offset
        noises = tuple((stage_gain * weight, draws) for weight, draws in noises if stage_gain != 0.0)
        if noise is not None:
            noises += (noise,)
    if gain == 0.0:
        base = lambda torque, k: offset            # noqa: E731 - stuck or lost, perhaps with noise added
    elif gain == 1.0:
        base = (lambda torque, k: torque) if offset == 0.0 else (lambda torque, k: torque + offset)   # noqa: E731
    else:
        base = lambda torque, k: gain * torque + offset   # noqa: E731
    if not noises:
        return base
    if len(noises) == 1:                   # the usual case, one closure: T + w n_k, T + C + w n_k, ...
        (weight, draws), = noises
        values = draws.values              # extended in place when a run outlasts the draws made ahead
        if gain == 1.0 and offset == 0.0:
            return lambda torque, k: torque + weight * (values[k - 1] if k <= len(values) else draws(k))
        if gain == 1.0:
            return lambda torque, k: torque + offset + weight * (values[k - 1] if k <= len(values) else draws(k))
        return lambda torque, k: base(torque, k) + weight * (values[k - 1] if k <= len(values) else draws(k))

    def summed(torque: float, k: int) -> float:
        value = base(torque, k)
        for weight, draws in noises:
            value = value + weight * draws(k)
        return value
    return summed


def _power_stage(fault: Fault, start: float, dt: float):
    """The power-stage transform ``(value, k, current) -> value`` of one fault that started at ``start``
    [s] (module docstring, item 2); ``current`` (the motor current of step k - 1) is read by the thermal
    derating only (:meth:`PlantFaults._power_stage`)."""
    kind, params = fault.type, fault.params
    if kind == "assist_loss":
        return lambda value, k, current: 0.0
    if kind == "assist_ramp_down":
        ramp = params.ramp_time
        return lambda value, k, current: value * max(0.0, 1.0 - ((k - 1) * dt - start) / ramp)
    if kind == "assist_limit":
        fraction = params.fraction
        return lambda value, k, current: value * fraction
    if kind == "assist_wrong_sign":
        return lambda value, k, current: -value
    limit = params.limit      # motor_current_limit
    return lambda value, k, current: -limit if value < -limit else (limit if value > limit else value)


def _changed_column(steering: SteeringParams, fault: Fault) -> SteeringParams:
    """The column's parameters with one column fault applied (module docstring, item 3)."""
    kind, params = fault.type, fault.params
    if kind == "motor_open_phase":
        fraction = params.torque_fraction
        return dataclasses.replace(steering, motor_torque_constant=steering.motor_torque_constant * fraction,
                                   motor_back_emf_constant=steering.motor_back_emf_constant * fraction)
    if kind == "column_friction_increase":
        return dataclasses.replace(steering, column_coulomb_friction=steering.column_coulomb_friction + params.friction)
    if kind == "motor_friction_increase":      # reflected through the reduction gear: G_a T at the column
        return dataclasses.replace(steering, column_coulomb_friction=steering.column_coulomb_friction
                                   + steering.motor_gear_ratio * params.friction)
    return dataclasses.replace(steering, torsion_bar_stiffness=steering.torsion_bar_stiffness * params.fraction)


class VehicleFaults:
    """The faults of one run that act in the vehicle: the cornering stiffness scale of each axle
    (``cornering_stiffness_drop``) and the vehicle-speed signal (``vehicle_speed_lost``: 0 m/s;
    ``vehicle_speed_frozen``: the signal of the step before the fault, held; the last listed wins) in
    the steps from the last :meth:`enter`."""

    def __init__(self, faults: Sequence[Fault], dt: float) -> None:
        self.schedule = FaultSchedule(faults, dt, VEHICLE_FAULTS)
        #: (front, rear) cornering stiffness scale
        self.stiffness_scale = (1.0, 1.0)
        #: the vehicle-speed signal of the steps from the last :meth:`enter`: None, the speed as it is
        self.speed_signal: Optional[float] = None
        self._frozen: dict[int, float] = {}

    def enter(self, k: int, speed_signal: float) -> bool:
        """Take the faults active from step k (``speed_signal``: the signal of step k - 1); True when the
        stiffness scales changed."""
        scale = {"front": 1.0, "rear": 1.0}
        active = self.schedule.enter(k)
        self._frozen = {i: self._frozen.get(i, speed_signal) for i, f in active if f.type == "vehicle_speed_frozen"}
        self.speed_signal = None
        for i, fault in active:
            if fault.type == "cornering_stiffness_drop":
                scale[fault.params.axle] *= fault.params.fraction
            elif fault.type == "vehicle_speed_lost":
                self.speed_signal = 0.0
            elif fault.type == "vehicle_speed_frozen":
                self.speed_signal = self._frozen[i]
        changed = (scale["front"], scale["rear"]) != self.stiffness_scale
        self.stiffness_scale = (scale["front"], scale["rear"])
        return changed

    @property
    def active_faults(self) -> float:
        """The bit mask of the section's vehicle faults active in the last step entered (bit i: the i-th
        fault of the section, as in the plant's mask)."""
        return self.schedule.active_faults


def _first_step(t: float, dt: float) -> float:
    """The first step k whose start t_(k-1) = (k - 1) dt is at or after ``t`` (inf for inf, and for a
    time 2^52 steps or more away: never reached, and past where (k - 1) dt tells consecutive k apart)."""
    if not t / dt < 2.0 ** 52:
        return math.inf
    k = max(1, int(t / dt) + 1)
    while k > 1 and (k - 2) * dt >= t:
        k -= 1
    while (k - 1) * dt < t:
        k += 1
    return k


def has_eps_faults(faults: Sequence[Fault]) -> bool:
    """Whether a section has faults the plant owns (the EPS faults: all but the tyres'). The steering_plant
    then publishes /eps/faults, and the recorder records it (eps_sim.nodes.topics.FAULT_TOPICS)."""
    return any(f.type in PLANT_FAULTS for f in faults)


def plant_faults(faults: Sequence[Fault], dt: float, steering: SteeringParams, steps: int = 0
                 ) -> Optional[PlantFaults]:
    """The run's :class:`PlantFaults`, or None without faults the plant owns (it then steps as sent)."""
    return PlantFaults(faults, dt, steering, steps) if has_eps_faults(faults) else None


def vehicle_faults(faults: Sequence[Fault], dt: float) -> Optional[VehicleFaults]:
    """The run's :class:`VehicleFaults`, or None without tyre or speed-signal faults."""
    return VehicleFaults(faults, dt) if any(f.type in VEHICLE_FAULTS for f in faults) else None


def has_vehicle_faults(faults: Sequence[Fault]) -> bool:
    """Whether a section has faults the vehicle owns (tyres, the speed signal): the vehicle_body then
    publishes their mask on /vehicle/faults, and the recorder records it (eps_sim.nodes.topics)."""
    return any(f.type in VEHICLE_FAULTS for f in faults)


def has_speed_signal_faults(faults: Sequence[Fault]) -> bool:
    """Whether a section has vehicle-speed signal faults: the vehicle_body then publishes the signal
    (/vehicle/speed_signal) and the controller reads the speed from it (eps_sim.nodes.topics)."""
    return any(f.type in SPEED_SIGNAL_FAULTS for f in faults)


__all__ = ["BUS_FAULTS", "COLUMN_FAULTS", "CONDITION_KINDS", "Condition", "FAULT_TYPES", "Fault", "FaultSchedule",
           "first_started_step", "condition_signals", "has_eps_faults", "has_speed_signal_faults",
           "SPEED_SIGNAL_FAULTS", "VEHICLE_FAULTS", "PLANT_FAULTS", "POWER_STAGE_FAULTS",
           "PlantFaults", "SENSOR_FAULTS", "TYRE_FAULTS", "VehicleFaults", "load_faults", "make_fault", "plant_faults",
           "vehicle_faults"]
