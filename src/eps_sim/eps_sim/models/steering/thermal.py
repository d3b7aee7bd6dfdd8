"""The assist motor's winding temperature, a first-order thermal model, and the derating it asks for.

    C_th dT/dt = R i^2 - (T - T_amb) / R_th

stepped exactly for the current i held over the step (dt):
T_k = T_amb + (T_(k-1) - T_amb) e^(-dt/tau) + R i^2 R_th (1 - e^(-dt/tau)), tau = R_th C_th, from
``initial_temperature`` (absent: T_amb).
The derating scale is 1 up to ``derating_start``, falls linearly to ``minimum_fraction`` at
``derating_end`` and stays there above. Used by the EPS supervision's estimate (eps_sim.control.supervision)
and by the power stage's thermal-derating fault (eps_sim.faults). docs/MODEL.md §10b.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ...params.schema import quantity


@dataclass(frozen=True, kw_only=True)
class ThermalParams:
    thermal_resistance: float = quantity("K/W", "R_th winding to ambient", gt=0)
    thermal_capacitance: float = quantity("J/K", "C_th of the winding", gt=0)
    ambient_temperature: float = quantity("degC", "T_amb the winding cools towards", ge=-60, le=150)
    initial_temperature: float = quantity("degC", "the winding's temperature when the model starts (absent: T_amb)",
                                          ge=-60, le=250, default=math.nan)
    derating_start: float = quantity("degC", "winding temperature from which the assist is derated", gt=-60)
    derating_end: float = quantity("degC", "winding temperature of the deepest derating", gt=-60)
    minimum_fraction: float = quantity("1", "assist scale at derating_end and beyond", ge=0, le=1)

    def validate(self) -> None:
        if not self.derating_end > self.derating_start:
            raise ValueError(f"derating_end ({self.derating_end:g} degC) must be above derating_start "
                             f"({self.derating_start:g} degC)")


class WindingTemperature:
    """The model of the module docstring for one motor: :meth:`step` takes the current of a step and
    returns the derating scale after it; ``temperature`` is the winding temperature [degC]."""

    def __init__(self, params: ThermalParams, motor_resistance: float, dt: float) -> None:
        tau = params.thermal_resistance * params.thermal_capacitance
        self._decay = math.exp(-dt / tau)
        self._heating = motor_resistance * params.thermal_resistance * (1.0 - self._decay)   # per A^2
        self._ambient = params.ambient_temperature
        self._derating_start = params.derating_start
        self._derating_span = params.derating_end - params.derating_start
        self._derating_depth = 1.0 - params.minimum_fraction
        self.temperature = params.ambient_temperature if math.isnan(params.initial_temperature) \
            else params.initial_temperature

    def step(self, current: float) -> float:
        """The temperature after a step with ``current`` [A] held over it, and the derating scale there."""
        ambient = self._ambient
        temperature = ambient + (self.temperature - ambient) * self._decay + self._heating * current * current
        self.temperature = temperature
        if temperature <= self._derating_start:
            return 1.0
        return 1.0 - min(1.0, (temperature - self._derating_start) / self._derating_span) * self._derating_depth


__all__ = ["ThermalParams", "WindingTemperature"]
