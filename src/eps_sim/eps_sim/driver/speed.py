"""The driver's speed profile: the longitudinal speed u(t) the vehicle models are given.

The lateral models divide by u (slip angles), so every speed must be at least the models'
minimum (eps_sim.models.MINIMUM_SPEED, 0.1 m/s); the loader rejects a slower one instead of
letting a run fail at its first step. Two forms::

    speed: {type: constant, value: {value: 22.222, unit: m/s, note: "80 km/h"}}

    speed:                       # piecewise linear between breakpoints, held before and after
      type: table
      time:  {value: [0.0, 2.0, 10.0], unit: s}      # or a bare list, in s
      speed: {value: [15.0, 22.222, 22.222], unit: m/s}

``acceleration(t)`` is the exact derivative of ``speed(t)``: the segment slope (right-continuous
at a breakpoint) and zero outside the table.
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod
from bisect import bisect_right
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ..models import MINIMUM_SPEED
from ..params.errors import ParameterError
from ..params.schema import Bounds, load_section, quantity

SPEED_TYPES = ("constant", "table")
_DRIVABLE = Bounds(low=MINIMUM_SPEED)
_NON_NEGATIVE = Bounds(low=0.0)


@dataclass(frozen=True, kw_only=True)
class ConstantSpeedParams:
    """A constant longitudinal speed."""

    value: float = quantity("m/s", "longitudinal speed u (the lateral models divide by it)", ge=MINIMUM_SPEED)


class SpeedProfile(ABC):
    """u(t) [m/s] and du/dt [m/s^2]; a pure function of t."""

    @abstractmethod
    def speed(self, t: float) -> float:
        """Speed at time ``t`` [s], > 0."""

    @abstractmethod
    def acceleration(self, t: float) -> float:
        """d speed / dt at ``t``."""


class ConstantSpeed(SpeedProfile):
    """u(t) = value."""

    def __init__(self, value: float) -> None:
        if not value > 0.0:
            raise ValueError(f"speed must be > 0 m/s (got {value!r})")
        self.value = float(value)

    def speed(self, t: float) -> float:
        return self.value

    def acceleration(self, t: float) -> float:
        return 0.0

    def __repr__(self) -> str:
        return f"ConstantSpeed({self.value!r})"


class PiecewiseLinear:
    """f(t) through (time, value) breakpoints, linear between them, held before the first and after
    the last; ``slope(t)`` is its exact derivative (the segment's slope, right-continuous at a
    breakpoint, zero outside). At a breakpoint time f is the breakpoint's value exactly. Shared by
    the speed table and the manoeuvre table (eps_sim.driver.manoeuvres)."""

    def __init__(self, times: Sequence[float], values: Sequence[float]) -> None:
        t = np.asarray(times, dtype=float)
        v = np.asarray(values, dtype=float)
        if t.ndim != 1 or t.shape != v.shape or len(t) < 2:
            raise ValueError("need at least two (time, value) breakpoints of equal count")
        if not np.all(np.diff(t) > 0.0):
            raise ValueError("breakpoint times must increase strictly")
        self.times = tuple(t.tolist())
        self.values = tuple(v.tolist())
        # (v1 - v0) / (t1 - t0) per segment: element-wise IEEE operations, as the scalar expression
        self._slopes = tuple((np.diff(v) / np.diff(t)).tolist())
        self._last = len(t) - 1

    def value(self, t: float) -> float:
        i = bisect_right(self.times, t) - 1        # the segment [t_i, t_i+1) holding t
        if i < 0:
            return self.values[0]
        if i >= self._last:
            return self.values[-1]
        return self.values[i] + self._slopes[i] * (t - self.times[i])

    def slope(self, t: float) -> float:
        i = bisect_right(self.times, t) - 1
        if i < 0 or i >= self._last:
            return 0.0
        return self._slopes[i]


class SpeedTable(SpeedProfile):
    """Piecewise-linear u(t) through (time, speed) breakpoints, held before the first and after the last."""

    def __init__(self, times: Sequence[float], speeds: Sequence[float]) -> None:
        if not all(v > 0.0 for v in speeds):
            raise ValueError("every speed must be > 0 m/s")
        self._table = PiecewiseLinear(times, speeds)
        self.times = self._table.times
        self.speeds = self._table.values

    def speed(self, t: float) -> float:
        return self._table.value(t)

    def acceleration(self, t: float) -> float:
        return self._table.slope(t)

    def __repr__(self) -> str:
        return f"SpeedTable(times={self.times!r}, speeds={self.speeds!r})"


def make_speed_profile(mapping: Any, file: str, *, prefix: str = "") -> SpeedProfile:
    """Build a speed profile from its YAML mapping; errors are :class:`ParameterError` naming the key."""
    where = prefix.rstrip(".") or "<speed>"
    if not isinstance(mapping, Mapping):
        raise ParameterError(file, where, f"expected a mapping with 'type: constant' or 'type: table', "
                                          f"got {type(mapping).__name__}")
    kind = mapping.get("type")
    if kind not in SPEED_TYPES:
        reason = "missing" if kind is None else f"unknown speed profile type {kind!r}"
        raise ParameterError(file, f"{prefix}type", f"{reason}; known: {', '.join(SPEED_TYPES)}")
    data = {key: value for key, value in mapping.items() if key != "type"}
    if kind == "constant":
        return ConstantSpeed(load_section(ConstantSpeedParams, data, file, prefix).value)
    times, speeds = parse_breakpoints(data, "speed", "m/s", _DRIVABLE, file, prefix)
    return SpeedTable(times, speeds)


def parse_breakpoints(data: Mapping[str, Any], value_key: str, unit: str, bounds: Bounds, file: str,
                      prefix: str) -> tuple[list[float], list[float]]:
    """The ``time`` list [s] and the ``value_key`` list [``unit``] of a table (``type`` left out of
    ``data``): equal lengths, at least two breakpoints, strictly increasing times."""
    unknown = sorted(set(data) - {"time", value_key})
    if unknown:
        known = ", ".join(sorted(("time", "type", value_key)))
        raise ParameterError(file, f"{prefix}{unknown[0]}", f"unknown key; known keys: {known}")
    for key in ("time", value_key):
        if key not in data:
            raise ParameterError(file, f"{prefix}{key}", "missing")
    times = parse_quantity_list(data["time"], "s", _NON_NEGATIVE, file, f"{prefix}time")
    values = parse_quantity_list(data[value_key], unit, bounds, file, f"{prefix}{value_key}")
    if len(times) != len(values):
        raise ParameterError(file, f"{prefix}{value_key}", f"has {len(values)} entries, time has {len(times)}")
    if len(times) < 2:
        raise ParameterError(file, f"{prefix}time", "needs at least two breakpoints (use type: constant)")
    if not np.all(np.diff(times) > 0.0):       # (a recorded table has one breakpoint a step: checked at once)
        i = 1 + int(np.flatnonzero(np.diff(times) <= 0.0)[0])
        raise ParameterError(file, f"{prefix}time[{i}]",
                             f"must be > the previous breakpoint {times[i - 1]:g} s (got {times[i]:g})")
    return times, values


def parse_quantity_list(raw: Any, unit: str, bounds: Bounds, file: str, key: str) -> list[float]:
    """A YAML list of numbers in ``unit``: a bare list (SI) or ``{value: [...], unit: ...}``."""
    if isinstance(raw, Mapping):
        extra = set(raw) - {"value", "unit", "source", "note", "chosen"}
        if extra:
            raise ParameterError(file, key, f"unknown entry field(s) {sorted(extra)}")
        if "value" not in raw:
            raise ParameterError(file, key, "mapping entry has no 'value'")
        given_unit = str(raw.get("unit", unit))
        if given_unit != unit:
            raise ParameterError(file, key, f"unit is {given_unit!r}, expected {unit!r}")
        raw = raw["value"]
    if not isinstance(raw, (list, tuple)):
        raise ParameterError(file, key, f"expected a list of numbers, got {type(raw).__name__}")
    if all(type(item) is float or type(item) is int for item in raw):   # the usual list: checked as an array
        array = np.asarray(raw, dtype=float)
        if np.all(np.isfinite(array)) and np.all(bounds.admits(array)):
            return array.tolist()
    values: list[float] = []
    for i, item in enumerate(raw):
        if isinstance(item, bool) or not isinstance(item, (int, float)) or not math.isfinite(item):
            raise ParameterError(file, f"{key}[{i}]", f"not a finite number: {item!r}")
        why = bounds.violation(float(item))
        if why:
            raise ParameterError(file, f"{key}[{i}]", f"{why} {unit} (got {item:g})")
        values.append(float(item))
    return values


__all__ = ["ConstantSpeed", "ConstantSpeedParams", "PiecewiseLinear", "SPEED_TYPES", "SpeedProfile", "SpeedTable",
           "make_speed_profile", "parse_breakpoints", "parse_quantity_list"]
