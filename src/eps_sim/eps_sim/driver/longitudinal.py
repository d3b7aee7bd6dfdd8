"""The driver's longitudinal command: the input of the longitudinal DOF (eps_sim.models.vehicle.longitudinal).

A scenario whose driver has ``longitudinal:`` makes the speed a state of the vehicle body; the
driver's ``speed`` profile then gives only the speed at the start (its value at t = 0). The
command is the total longitudinal tyre force F_x (N, + drive, - brake) or an acceleration a
(m/s^2), which the driver sends as the force M a (so without resistances and in straight running
the car accelerates at a exactly). Two forms, as the speed profile (eps_sim.driver.speed)::

    longitudinal: {input: force, type: constant, value: {value: -2000.0, unit: N}}

    longitudinal:                        # piecewise linear between breakpoints, held before and after
      input: acceleration
      type: table
      time: {value: [0.0, 1.0, 1.2, 4.0], unit: s}
      acceleration: {value: [0.0, 0.0, -5.0, -5.0], unit: m/s^2}
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ..params.errors import ParameterError
from ..params.schema import Bounds, load_section, quantity
from .speed import PiecewiseLinear, parse_breakpoints

#: ``input`` -> the unit of its values
LONGITUDINAL_INPUTS = {"force": "N", "acceleration": "m/s^2"}
LONGITUDINAL_TYPES = ("constant", "table")
_ANY = Bounds()


@dataclass(frozen=True, kw_only=True)
class ConstantForceParams:
    """A constant longitudinal force command."""

    value: float = quantity("N", "total longitudinal tyre force F_x (+ drive, - brake)")


@dataclass(frozen=True, kw_only=True)
class ConstantAccelerationParams:
    """A constant longitudinal acceleration command."""

    value: float = quantity("m/s^2", "acceleration a: the force M a (+ accelerating, - braking)")


_CONSTANT = {"force": ConstantForceParams, "acceleration": ConstantAccelerationParams}


class LongitudinalCommand:
    """The command of ``input`` ('force' or 'acceleration') at time t: a constant or a table."""

    def __init__(self, input: str, constant: Any = None, table: PiecewiseLinear | None = None) -> None:
        if input not in LONGITUDINAL_INPUTS:
            raise ValueError(f"input must be one of {tuple(LONGITUDINAL_INPUTS)} (got {input!r})")
        if (constant is None) == (table is None):
            raise ValueError("give exactly one of constant and table")
        self.input = input
        self.params = constant          # the parameter set of a constant command; None for a table
        self.table = table

    def value(self, t: float) -> float:
        """The command at ``t`` [s], in the input's unit (N or m/s^2)."""
        return self.params.value if self.table is None else self.table.value(t)

    def force_scale(self, mass: float) -> float:
        """Newtons per unit of the command: 1 for a force, the car's mass for an acceleration."""
        return 1.0 if self.input == "force" else float(mass)

    def __repr__(self) -> str:
        source = self.params if self.table is None else self.table.values
        return f"LongitudinalCommand({self.input!r}, {source!r})"


def make_longitudinal_command(mapping: Any, file: str, *, prefix: str = "driver.longitudinal.") -> LongitudinalCommand:
    """Build the command from its YAML mapping; errors are :class:`ParameterError` naming the key."""
    where = prefix.rstrip(".")
    if not isinstance(mapping, Mapping):
        raise ParameterError(file, where, f"expected a mapping with 'input' and 'type', got {type(mapping).__name__}")
    kind, given = mapping.get("type"), mapping.get("input")
    if given not in LONGITUDINAL_INPUTS:
        reason = "missing" if given is None else f"unknown longitudinal input {given!r}"
        raise ParameterError(file, f"{prefix}input", f"{reason}; known: {', '.join(LONGITUDINAL_INPUTS)}")
    if kind not in LONGITUDINAL_TYPES:
        reason = "missing" if kind is None else f"unknown longitudinal command type {kind!r}"
        raise ParameterError(file, f"{prefix}type", f"{reason}; known: {', '.join(LONGITUDINAL_TYPES)}")
    data = {key: value for key, value in mapping.items() if key not in ("type", "input")}
    if kind == "constant":
        return LongitudinalCommand(given, constant=load_section(_CONSTANT[given], data, file, prefix))
    times, values = parse_breakpoints(data, given, LONGITUDINAL_INPUTS[given], _ANY, file, prefix)
    return LongitudinalCommand(given, table=PiecewiseLinear(times, values))


__all__ = ["ConstantAccelerationParams", "ConstantForceParams", "LONGITUDINAL_INPUTS", "LongitudinalCommand",
           "make_longitudinal_command"]
