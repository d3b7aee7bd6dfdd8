"""Lookup tables of the assist law: the boost curve (2-D) and speed schedules (1-D).

The scalar parameters of a controller go through :mod:`eps_sim.params.schema`; that schema
knows numbers, not tables, so the table entries are parsed and validated here with the
same conventions: SI units, an entry is either a bare list or a mapping
``{value: [...], unit: ..., source: ..., note: ..., chosen: ...}`` whose ``unit`` must equal
the expected unit exactly, and every error is a :class:`ParameterError` naming file, key
and reason.

The lookups run every controller step (1 ms, and far more often in batch runs), so the
breakpoints and values are stored as tuples, the interval is found with :mod:`bisect` (through
eps_sim.models.ops, so that the same lookup runs on arrays of variants), and no lookup allocates
a container. The boost curve also keeps the differences between
neighbouring breakpoints and table values (the same floats the interpolation formulas
subtract) and the speed half of its bilinear lookup for the last speed it saw.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

from ..models.ops import SCALAR
from ..models.inline import scalar_inlined
from ..params.errors import ParameterError
from ..params.schema import Bounds, entry_value, parse_quantity

#: Units of the table axes and values.
TORQUE_UNIT = "N*m"
SPEED_UNIT = "m/s"


class TableError(ValueError):
    """A table is inconsistent; ``key`` is the offending entry relative to the table."""

    def __init__(self, key: str, reason: str) -> None:
        self.key = key
        self.reason = reason
        super().__init__(f"{key}: {reason}")


def _check_breakpoints(values: Sequence[float], key: str, unit: str, minimum_count: int) -> None:
    """Breakpoints: enough of them, finite, >= 0, strictly increasing."""
    if len(values) < minimum_count:
        raise TableError(key, f"needs at least {minimum_count} breakpoint(s) (got {len(values)})")
    for index, value in enumerate(values):
        if not math.isfinite(value):
            raise TableError(key, f"entry {index} is not finite ({value!r})")
        if value < 0.0:
            raise TableError(key, f"entry {index} must be >= 0 {unit} (got {value:g})")
        if index and value <= values[index - 1]:
            raise TableError(key, f"breakpoints must be strictly increasing: entry {index} "
                                  f"({value:g} {unit}) <= entry {index - 1} ({values[index - 1]:g} {unit})")


@dataclass(frozen=True)
class BoostCurve:
    """Speed-sensitive boost curve: assist torque at the column from torsion-bar torque and speed.

    ``assist[i][j]`` is the assist torque (N*m, at the column, >= 0) for vehicle speed
    ``speed_breakpoints[i]`` and torsion-bar torque ``torque_breakpoints[j]``; rows are speeds,
    columns are torques. Between breakpoints the curve is bilinear; beyond the ends it is
    clamped (held at the edge value). It is applied odd-symmetrically: a torque to the right
    (negative) gets the mirrored, negative assist.

    The deadband acts as an implicit breakpoint ``(deadband, 0)`` that replaces the table below
    it: no assist for ``|torque| <= deadband``, then a straight ramp from zero at the deadband
    to the next torque breakpoint, so the curve stays continuous whatever the deadband. Table
    values at breakpoints inside the deadband would be ignored, so they must be zero.
    Along each row the assist must not decrease with torque: a falling boost curve would
    make more driver effort give less help (a reversal of the steering feel).
    """

    torque_breakpoints: tuple[float, ...]
    speed_breakpoints: tuple[float, ...]
    assist: tuple[tuple[float, ...], ...]
    deadband: float = 0.0
    #: The table the lookup uses: the deadband prepended as (deadband, 0), breakpoints inside it dropped.
    _torques: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _rows: tuple[tuple[float, ...], ...] = field(init=False, repr=False, compare=False)
    #: ``_torques[j + 1] - _torques[j]`` and, per row, ``row[j + 1] - row[j]``: the differences the
    #: interpolation takes, computed once (the very same floats).
    _torque_spans: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _row_steps: tuple[tuple[float, ...], ...] = field(init=False, repr=False, compare=False)
    #: The speed half of the lookup for the last speed seen (see :meth:`_select_speed`); NaN: none yet.
    _speed_selection: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "torque_breakpoints", tuple(float(x) for x in self.torque_breakpoints))
        object.__setattr__(self, "speed_breakpoints", tuple(float(x) for x in self.speed_breakpoints))
        object.__setattr__(self, "assist", tuple(tuple(float(x) for x in row) for row in self.assist))
        object.__setattr__(self, "deadband", float(self.deadband))
        self._validate()
        keep = [j for j, t in enumerate(self.torque_breakpoints) if t > self.deadband]
        torques = (self.deadband,) + tuple(self.torque_breakpoints[j] for j in keep)
        rows = tuple((0.0,) + tuple(row[j] for j in keep) for row in self.assist)
        object.__setattr__(self, "_torques", torques)
        object.__setattr__(self, "_rows", rows)
        object.__setattr__(self, "_torque_spans", tuple(high - low for low, high in zip(torques, torques[1:])))
        object.__setattr__(self, "_row_steps", tuple(tuple(high - low for low, high in zip(row, row[1:]))
                                                     for row in rows))
        object.__setattr__(self, "_speed_selection", (math.nan, rows[0], self._row_steps[0]))

    def _validate(self) -> None:
        torques, speeds = self.torque_breakpoints, self.speed_breakpoints
        _check_breakpoints(torques, "torque_breakpoints", TORQUE_UNIT, 2)
        _check_breakpoints(speeds, "speed_breakpoints", SPEED_UNIT, 1)
        if len(self.assist) != len(speeds):
            raise TableError("assist_torque", f"has {len(self.assist)} row(s); needs one per speed breakpoint "
                                              f"({len(speeds)}): rows = speeds, columns = torques")
        for i, row in enumerate(self.assist):
            where = f"row {i} (speed {speeds[i]:g} m/s)"
            if len(row) != len(torques):
                raise TableError("assist_torque", f"{where} has {len(row)} value(s); needs one per torque "
                                                  f"breakpoint ({len(torques)})")
            for j, value in enumerate(row):
                if not math.isfinite(value):
                    raise TableError("assist_torque", f"{where}, column {j}: not finite ({value!r})")
                if value < 0.0:
                    raise TableError("assist_torque", f"{where}, column {j} (torque {torques[j]:g} N*m): "
                                                      f"assist must be >= 0 N*m (got {value:g}); the curve is "
                                                      "applied odd-symmetrically")
                if j and value < row[j - 1]:
                    raise TableError("assist_torque", f"{where}: assist decreases with torque between columns "
                                                      f"{j - 1} and {j} ({row[j - 1]:g} -> {value:g} N*m)")
        if not math.isfinite(self.deadband) or self.deadband < 0.0:
            raise TableError("deadband", f"must be a finite number >= 0 N*m (got {self.deadband!r})")
        if self.deadband >= torques[-1]:
            raise TableError("deadband", f"({self.deadband:g} N*m) must be below the last torque breakpoint "
                                         f"({torques[-1]:g} N*m)")
        for i, row in enumerate(self.assist):
            for j, (t, value) in enumerate(zip(torques, row)):
                if t <= self.deadband and value != 0.0:
                    raise TableError("assist_torque", f"row {i} (speed {speeds[i]:g} m/s), column {j} (torque "
                                                      f"{t:g} N*m): inside the deadband ({self.deadband:g} N*m) the "
                                                      f"assist must be 0 (got {value:g}); it would be ignored")

    @scalar_inlined
    def assist_torque(self, torque: Any, speed: Any, ops: Any = SCALAR) -> Any:
        """Assist torque at the column (N*m) for a torsion-bar torque (N*m) and a speed (m/s).

        Bilinear between breakpoints, clamped beyond them, odd in ``torque``; ``speed`` below
        the first breakpoint (e.g. negative) is clamped to it, so pass ``|speed|``. ``ops``
        (eps_sim.models.ops) is the caller's: floats, or arrays of variants.

        The speed axis first: the curve at this speed (:meth:`_select_speed`, kept for the last
        speed value: the speed changes far more slowly than the torque, and is often constant),
        then along the torque axis ``curve[j] + wt * (curve[j + 1] - curve[j])``.
        """
        magnitude = abs(torque)
        torques = self._torques
        j = ops.segment(torques, magnitude)
        # clamped beyond the last breakpoint (wt = 1); below the first the deadband zeroes it
        wt = ops.clip((magnitude - ops.take(torques, j)) / ops.take(self._torque_spans, j), 0.0, 1.0)
        selection = self._speed_selection
        if ops.changed(speed, selection[0]):  # exact key: any other speed (and NaN, never equal) selects anew
            selection = self._select_speed(speed, ops)
        _, curve, curve_steps = selection
        value = ops.take(curve, j) + wt * ops.take(curve_steps, j)
        return ops.where(magnitude <= torques[0], 0.0,   # inside the deadband (torques[0] is the deadband)
                         ops.where(torque >= 0.0, value, -value))

    def _select_speed(self, speed: Any, ops: Any) -> tuple:
        """``(speed, curve, curve_steps)`` for :meth:`assist_torque`, and keep it: the assist over
        the torque breakpoints at this speed, ``low + ws * (high - low)`` of the table rows of the
        speed breakpoints around it (``ws = (speed - speeds[i]) / (speeds[i + 1] - speeds[i])``; at or
        beyond the first or last breakpoint, that row), and its differences likewise. Replacing
        one tuple keeps the kept selection consistent.
        """
        speeds = self.speed_breakpoints
        rows, steps = self._rows, self._row_steps
        if len(speeds) == 1:
            selection = (speed, rows[0], steps[0])
        else:
            i = ops.segment(speeds, speed)
            beyond = (speed <= speeds[0]) | (speed >= speeds[-1])
            low = ops.where(speed >= speeds[-1], len(speeds) - 1, i)
            high = ops.where(beyond, low, i + 1)
            span = ops.take(speeds, i + 1) - ops.take(speeds, i)
            ws = ops.where(beyond, 0.0, (speed - ops.take(speeds, i)) / span)
            selection = (speed, ops.blend(rows, low, high, ws), ops.blend(steps, low, high, ws))
        object.__setattr__(self, "_speed_selection", selection)
        return selection


@dataclass(frozen=True)
class SpeedSchedule:
    """A gain scheduled on vehicle speed: piecewise linear between breakpoints, clamped beyond."""

    speed_breakpoints: tuple[float, ...]
    values: tuple[float, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "speed_breakpoints", tuple(float(x) for x in self.speed_breakpoints))
        object.__setattr__(self, "values", tuple(float(x) for x in self.values))
        _check_breakpoints(self.speed_breakpoints, "speed_breakpoints", SPEED_UNIT, 1)
        if len(self.values) != len(self.speed_breakpoints):
            raise TableError("gain", f"has {len(self.values)} value(s); needs one per speed breakpoint "
                                     f"({len(self.speed_breakpoints)})")
        for index, value in enumerate(self.values):
            if not math.isfinite(value):
                raise TableError("gain", f"entry {index} is not finite ({value!r})")

    @scalar_inlined
    def value(self, speed: Any, ops: Any = SCALAR) -> Any:
        """The scheduled value at ``speed`` (m/s); below the first breakpoint it is clamped.
        ``ops`` (eps_sim.models.ops) is the caller's: floats, or arrays of variants."""
        speeds = self.speed_breakpoints
        values = self.values
        if len(speeds) == 1:
            return values[0]
        i = ops.segment(speeds, speed)
        low = ops.take(values, i)
        weight = ops.clip((speed - ops.take(speeds, i)) / (ops.take(speeds, i + 1) - ops.take(speeds, i)), 0.0, 1.0)
        return ops.where(speed >= speeds[-1], values[-1], low + weight * (ops.take(values, i + 1) - low))


# --------------------------------------------------------------------------------------------
# YAML parsing
# --------------------------------------------------------------------------------------------

def _entry_value(raw: Any, unit: str, file: Path | str, key: str) -> Any:
    """The ``value`` of a table entry, after checking its documentation keys and unit."""
    return entry_value(raw, unit, file, key)


def _number(raw: Any, file: Path | str, key: str, where: str) -> float:
    if isinstance(raw, bool) or not isinstance(raw, (int, float)):
        raise ParameterError(file, key, f"{where}: not a number: {raw!r}")
    value = float(raw)
    if not math.isfinite(value):
        raise ParameterError(file, key, f"{where}: not finite: {value!r}")
    return value


def parse_number_list(raw: Any, unit: str, file: Path | str, key: str) -> tuple[float, ...]:
    """A YAML list of numbers in ``unit`` (bare, or as ``{value: [...], unit: ...}``)."""
    values = _entry_value(raw, unit, file, key)
    if not isinstance(values, list):
        raise ParameterError(file, key, f"expected a list of numbers in {unit}, got {type(values).__name__}")
    return tuple(_number(v, file, key, f"entry {index}") for index, v in enumerate(values))


def parse_number_rows(raw: Any, unit: str, file: Path | str, key: str) -> tuple[tuple[float, ...], ...]:
    """A YAML list of lists of numbers in ``unit`` (a 2-D table, one inner list per row)."""
    rows = _entry_value(raw, unit, file, key)
    if not isinstance(rows, list) or not all(isinstance(row, list) for row in rows):
        raise ParameterError(file, key, f"expected a list of rows (lists of numbers in {unit})")
    return tuple(tuple(_number(v, file, key, f"row {i}, column {j}") for j, v in enumerate(row))
                 for i, row in enumerate(rows))


def _check_keys(raw: Any, required: set[str], optional: set[str], file: Path | str, key: str) -> Mapping[str, Any]:
    if not isinstance(raw, Mapping):
        raise ParameterError(file, key, f"expected a mapping, got {type(raw).__name__}")
    unknown = sorted(set(raw) - required - optional)
    if unknown:
        raise ParameterError(file, f"{key}.{unknown[0]}",
                             f"unknown key; known keys: {', '.join(sorted(required | optional))}")
    for name in sorted(required):
        if name not in raw:
            raise ParameterError(file, f"{key}.{name}", "missing")
    return raw


def parse_boost_curve(raw: Any, file: Path | str, key: str = "boost_curve") -> BoostCurve:
    """Parse and validate a boost-curve section::

        boost_curve:
          torque_breakpoints: {value: [0.0, 0.3, 1.0, ...], unit: "N*m", source: ...}
          speed_breakpoints:  {value: [0, 5, 10, ...], unit: m/s, source: ...}
          assist_torque:      {value: [[...], [...], ...], unit: "N*m", source: ...}  # rows = speeds
          deadband:           {value: 0.3, unit: "N*m", source: ...}                 # optional, 0
    """
    data = _check_keys(raw, {"torque_breakpoints", "speed_breakpoints", "assist_torque"}, {"deadband"}, file, key)
    torques = parse_number_list(data["torque_breakpoints"], TORQUE_UNIT, file, f"{key}.torque_breakpoints")
    speeds = parse_number_list(data["speed_breakpoints"], SPEED_UNIT, file, f"{key}.speed_breakpoints")
    assist = parse_number_rows(data["assist_torque"], TORQUE_UNIT, file, f"{key}.assist_torque")
    deadband = 0.0
    if "deadband" in data:
        deadband = parse_quantity(data["deadband"], TORQUE_UNIT, Bounds(low=0.0), file, f"{key}.deadband")
    try:
        return BoostCurve(torques, speeds, assist, deadband)
    except TableError as exc:
        raise ParameterError(file, f"{key}.{exc.key}", exc.reason) from None


def parse_speed_schedule(raw: Any, file: Path | str, key: str, value_unit: str,
                         minimum: float = -math.inf) -> SpeedSchedule:
    """Parse a speed-scheduled gain::

        damping:
          speed_breakpoints: {value: [0, 10, 20], unit: m/s, source: ...}
          gain:              {value: [0.1, 0.2, 0.4], unit: "N*m*s/rad", source: ...}

    ``minimum`` is the smallest admissible gain (0 for a damping that must not go negative).
    """
    data = _check_keys(raw, {"speed_breakpoints", "gain"}, set(), file, key)
    speeds = parse_number_list(data["speed_breakpoints"], SPEED_UNIT, file, f"{key}.speed_breakpoints")
    gains = parse_number_list(data["gain"], value_unit, file, f"{key}.gain")
    for index, gain in enumerate(gains):
        if gain < minimum:
            raise ParameterError(file, f"{key}.gain", f"entry {index} must be >= {minimum:g} {value_unit} "
                                                      f"(got {gain:g})")
    try:
        return SpeedSchedule(speeds, gains)
    except TableError as exc:
        raise ParameterError(file, f"{key}.{exc.key}", exc.reason) from None


__all__ = ["BoostCurve", "SpeedSchedule", "TableError", "parse_boost_curve", "parse_number_list",
           "parse_number_rows", "parse_speed_schedule"]
