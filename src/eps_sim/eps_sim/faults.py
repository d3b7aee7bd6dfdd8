"""EPS faults between the controller and the column: the scenario's ``faults:`` section.

A fault acts where its signal is owned, so that a user's external controller meets it exactly as
the built-in one does: the **bus** that carries the motor command to the plant (a delay of n steps,
dropped frames) and the **power stage** that turns the command into motor current (or voltage)
(assist lost, ramped out, limited to a fraction, of the wrong sign, current-limited). Both live in
the plant part (:class:`eps_sim.parts.PlantPart`), which the batch engine and the steering_plant
node step alike, so a faulted ROS run and a faulted batch run give the same trajectory.

Each fault has a ``type``, a ``start`` (``{time: s}``: sim time) and a ``duration`` (s; omitted:
permanent). It is active in the plant's step k, the step over [t_(k-1), t_k], when
start <= t_(k-1) < start + duration. The command the plant uses in step k is (in this order):

1. the bus: ``command_delay`` (``steps`` n >= 1): the command received n steps before;
   ``command_drop`` (``probability`` p, ``seed``): with probability p the step's frame is lost and
   the power stage keeps the last command it got (one seeded draw per step from step 1, active
   or not, so the draws do not depend on when a fault starts);
2. the power stage: ``assist_loss`` (0), ``assist_ramp_down`` (``ramp_time`` T: the command times
   max(0, 1 - (t_(k-1) - start) / T)), ``assist_limit`` (``fraction`` f in [0, 1]: f times the
   command), ``assist_wrong_sign`` (minus the command: a runaway), ``motor_current_limit``
   (``limit`` A: the current command clipped to +-limit; current-output controllers only).

With a voltage-output controller the power-stage faults act on the voltage the bridge applies
(0 V for ``assist_loss``: windings shorted through the bridge; opening the motor relay is not
modelled). :attr:`FaultedCommand.active_faults` is the bit mask of the faults active in the last
step (bit i: the i-th fault of the section). docs/MODEL.md §10a.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence

import numpy as np

from .params.errors import ParameterError
from .params.schema import load_section, quantity

#: Where each fault type acts.
BUS_FAULTS = ("command_delay", "command_drop")
POWER_STAGE_FAULTS = ("assist_loss", "assist_ramp_down", "assist_limit", "assist_wrong_sign", "motor_current_limit")
FAULT_TYPES = BUS_FAULTS + POWER_STAGE_FAULTS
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


PARAMETERS = {"assist_loss": NoParameters, "assist_ramp_down": RampDownParams, "assist_limit": LimitParams,
              "assist_wrong_sign": NoParameters, "motor_current_limit": CurrentLimitParams,
              "command_delay": DelayParams, "command_drop": DropParams}
COMMON_KEYS = ("type", "start", "duration")


@dataclass(frozen=True)
class Fault:
    """One fault of the section: its type, when it acts [s] and its parameters."""

    type: str
    start: float
    end: float                 # start + duration; inf: permanent
    params: Any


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
        start_entry = entry.get("start")
        if not isinstance(start_entry, Mapping) or set(start_entry) != {"time"}:
            raise ParameterError(path, f"{where}.start", "expected {time: s} (sim time the fault starts)")
        start = _seconds(start_entry["time"], path, f"{where}.start.time", low=0.0)
        if start >= duration:
            raise ParameterError(path, f"{where}.start.time", f"{start:g} s is not before the end of the run "
                                                              f"({duration:g} s)")
        end = math.inf
        if entry.get("duration") is not None:
            end = start + _seconds(entry["duration"], path, f"{where}.duration", low=0.0, strict=True)
        parameters = {k: v for k, v in entry.items() if k not in COMMON_KEYS}
        params = load_section(PARAMETERS[kind], parameters, path, f"{where}.")
        if kind == "command_delay" and params.steps != int(params.steps):
            raise ParameterError(path, f"{where}.steps", f"must be a whole number of steps (got {params.steps:g})")
        if kind == "command_drop" and params.seed != int(params.seed):
            raise ParameterError(path, f"{where}.seed", f"must be a whole number (got {params.seed:g})")
        faults.append(Fault(kind, start, end, params))
    return tuple(faults)


def make_fault(kind: str, start: float, duration: Optional[float] = None, **parameters: float) -> Fault:
    """One fault from plain values (the Python API: checked as a scenario's entry is), e.g.
    ``make_fault("assist_limit", 2.0, fraction=0.5)``; ``duration`` None: permanent."""
    entry: dict[str, Any] = {"type": kind, "start": {"time": start}, **parameters}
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


class FaultedCommand:
    """The bus and the power stage of one run: the command the plant uses in each step, and which
    faults act in it (see the module docstring). The set of active faults changes only at a fault's
    first and last step (found once, from the same t_(k-1) = (k - 1) dt as the definition), so a step
    does only the work of the faults active in it; the loss draws are made in blocks, one per step
    (the same stream as one draw a step)."""

    DRAW_BLOCK = 4096

    def __init__(self, faults: Sequence[Fault], dt: float) -> None:
        self.faults = tuple(faults)
        self.dt = dt
        self._spans = [(_first_step(f.start, dt), _first_step(f.end, dt)) for f in self.faults]
        delays = [int(f.params.steps) for f in self.faults if f.type == "command_delay"]
        self._history = deque([0.0] * (max(delays) + 1), maxlen=max(delays) + 1) if delays else None
        self._generators = {i: np.random.Generator(np.random.PCG64(int(f.params.seed)))
                            for i, f in enumerate(self.faults) if f.type == "command_drop"}
        self._draws: dict[int, list[float]] = {i: [] for i in self._generators}
        self._delivered = 0.0
        self._next_change = 1           # the next step whose active set is to be found
        self._delay: Optional[int] = None
        self._drops: tuple = ()
        self._stages: tuple = ()
        self.active_faults = 0.0

    def command(self, k: int, received: float) -> float:
        """The command the plant's step k uses, the bus's received one being ``received``."""
        history = self._history
        if history is not None:
            history.append(received)
        if k >= self._next_change:
            self._enter(k)
        value = received
        if self._delay is not None:
            value = history[-1 - self._delay]
        for i, probability in self._drops:
            if self._draw(i, k) < probability:
                value = self._delivered          # the frame is lost: the power stage keeps the last one
        self._delivered = value
        for stage in self._stages:
            value = stage(value, k)
        return value

    def _enter(self, k: int) -> None:
        """The faults active from step k, until the next step at which one starts or ends: the bus's
        delay (the last delay fault listed wins) and loss draws, and the power stage's transforms."""
        active = [(i, f) for i, (f, (first, end)) in enumerate(zip(self.faults, self._spans)) if first <= k < end]
        self._next_change = min([b for span in self._spans for b in span if b > k], default=math.inf)
        self.active_faults = float(sum(1 << i for i, _ in active))
        delays = [int(f.params.steps) for _, f in active if f.type == "command_delay"]
        self._delay = delays[-1] if delays else None
        self._drops = tuple((i, f.params.probability) for i, f in active if f.type == "command_drop")
        self._stages = tuple(_stage(f, self.dt) for _, f in active if f.type in POWER_STAGE_FAULTS)

    def _draw(self, i: int, k: int) -> float:
        """The loss draw of step k of the i-th fault (its stream's k-th number)."""
        draws = self._draws[i]
        while len(draws) < k:
            draws.extend(self._generators[i].random(self.DRAW_BLOCK).tolist())
        return draws[k - 1]


def _stage(fault: Fault, dt: float):
    """The power-stage transform ``(value, k) -> value`` of one fault (module docstring)."""
    kind, params = fault.type, fault.params
    if kind == "assist_loss":
        return lambda value, k: 0.0
    if kind == "assist_ramp_down":
        start, ramp = fault.start, params.ramp_time
        return lambda value, k: value * max(0.0, 1.0 - ((k - 1) * dt - start) / ramp)
    if kind == "assist_limit":
        fraction = params.fraction
        return lambda value, k: value * fraction
    if kind == "assist_wrong_sign":
        return lambda value, k: -value
    limit = params.limit      # motor_current_limit
    return lambda value, k: -limit if value < -limit else (limit if value > limit else value)


def _first_step(t: float, dt: float) -> float:
    """The first step k whose start t_(k-1) = (k - 1) dt is at or after ``t`` (inf for inf)."""
    if math.isinf(t):
        return math.inf
    k = max(1, int(t / dt) + 1)
    while k > 1 and (k - 2) * dt >= t:
        k -= 1
    while (k - 1) * dt < t:
        k += 1
    return k


def faulted_command(faults: Sequence[Fault], dt: float) -> Optional[FaultedCommand]:
    """The run's :class:`FaultedCommand`, or None without faults (the plant then uses the command as sent)."""
    return FaultedCommand(faults, dt) if faults else None


__all__ = ["BUS_FAULTS", "FAULT_TYPES", "Fault", "FaultedCommand", "POWER_STAGE_FAULTS", "faulted_command",
           "load_faults", "make_fault"]
