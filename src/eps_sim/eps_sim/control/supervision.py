"""EPS supervision of the built-in controller: its monitors, the winding-temperature derating and the
safe state (the controller file's ``supervision:`` section; docs/MODEL.md §10b).

Every controller step k, on the step's inputs (the plant's outputs of step k - 1):

* **current tracking**: the measured motor current i_(k-1) is the one the plant delivered in its step
  k - 1, for the command this controller sent in step k - 2; |c_(k-2) - i_(k-1)| > ``error_limit``
  for ``debounce_time`` (a whole number of steps, at least one) trips it (a lost, delayed or limited
  power stage; an open motor circuit);
* **torque sensor**: the reading out of ``range`` (|T| > range), changing faster than a driver can
  twist a torsion bar (|T_(k-1) - T_(k-2)| / dt > ``rate_limit``) or, with ``channel_mismatch``, its
  two channels apart by more than that (|T_(k-1) - T2_(k-1)|) for ``debounce_time`` trips it (a
  lost signal's jump to 0, a gross offset or noise; with two channels also a stuck, drifting or lost
  one); one channel alone cannot tell a stuck or slowly drifting reading from the driver;
* **winding temperature**: the motor's first-order thermal model (eps_sim.models.steering.thermal),
  estimated from the measured current (as an EPS ECU does: no sensor); above ``derating_start`` the
  assist is scaled down linearly, to ``minimum_fraction`` at ``derating_end`` and beyond (derating,
  not a fault).

A tripped monitor starts the **safe state**: the assist scale falls by dt / ``ramp_time`` a step
(from the step it tripped) to 0 and stays there (latched for the rest of the run). The command sent
is the assist law's times the scale, min(thermal, safe-state). The states (``state``):
0 normal, 1 derating, 2 ramping out, 3 safe state (no assist); ``tripped`` names the monitor
(0 none, 1 current tracking, 2 torque-sensor range, 3 torque-sensor rate, 4 the channels apart).
Both travel on /eps/status.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..models.steering.thermal import ThermalParams, WindingTemperature
from ..params.schema import quantity, section

#: ``state`` values.
NORMAL, DERATING, RAMPING_OUT, SAFE_STATE = 0.0, 1.0, 2.0, 3.0
STATE_NAMES = ("normal", "derating", "ramping_out", "safe_state")
#: ``tripped`` values.
NONE, CURRENT_TRACKING, TORQUE_SENSOR_RANGE, TORQUE_SENSOR_RATE, TORQUE_SENSOR_MISMATCH = 0.0, 1.0, 2.0, 3.0, 4.0
MONITOR_NAMES = ("none", "current_tracking", "torque_sensor_range", "torque_sensor_rate", "torque_sensor_mismatch")


def checks_two_channels(supervision: "SupervisionParams | None") -> bool:
    """Whether a supervision compares the torque sensor's two channels (the controller then reads the
    second, which the plant publishes on /steering/torque_sensor_2)."""
    return supervision is not None and supervision.torque_sensor is not None \
        and math.isfinite(supervision.torque_sensor.channel_mismatch)


@dataclass(frozen=True, kw_only=True)
class CurrentTrackingParams:
    error_limit: float = quantity("A", "largest |commanded - measured current| that is normal", gt=0)
    debounce_time: float = quantity("s", "how long the error must last to trip the monitor", ge=0, le=10)


@dataclass(frozen=True, kw_only=True)
class TorqueSensorCheckParams:
    range: float = quantity("N*m", "largest plausible |torsion-bar torque reading|", gt=0)
    rate_limit: float = quantity("N*m/s", "largest plausible |rate of the reading|", gt=0)
    debounce_time: float = quantity("s", "how long an implausible reading must last to trip the monitor",
                                    ge=0, le=10)
    channel_mismatch: float = quantity("N*m", "largest plausible |difference between the sensor's two channels| "
                                              "(absent: one channel, no check)", gt=0, default=math.inf)


@dataclass(frozen=True, kw_only=True)
class SafeStateParams:
    ramp_time: float = quantity("s", "time the assist takes to ramp from full to none after a trip", gt=0)


@dataclass(frozen=True, kw_only=True)
class SupervisionParams:
    """The ``supervision:`` section of a controller file: each monitor optional (absent: off)."""

    current_tracking: CurrentTrackingParams | None = section(CurrentTrackingParams, "current-tracking monitor",
                                                             optional=True)
    torque_sensor: TorqueSensorCheckParams | None = section(TorqueSensorCheckParams,
                                                            "torque-sensor range and rate plausibility",
                                                            optional=True)
    thermal: ThermalParams | None = section(ThermalParams, "winding-temperature estimate and derating",
                                            optional=True)
    safe_state: SafeStateParams = section(SafeStateParams, "the safe state a tripped monitor starts")


def _debounce_steps(seconds: float, dt: float) -> int:
    """Steps a condition must hold: round(seconds / dt), at least one."""
    return max(1, int(round(seconds / dt)))


class Supervisor:
    """The supervision of one controller (module docstring): :meth:`step` scales the assist law's
    command; ``state``, ``tripped``, ``assist_scale`` and ``winding_temperature`` are its telemetry."""

    def __init__(self, params: SupervisionParams, motor_resistance: float, dt: float) -> None:
        self.params = params
        self.dt = dt
        self._ramp_per_step = dt / params.safe_state.ramp_time
        tracking, sensor, thermal = params.current_tracking, params.torque_sensor, params.thermal
        # the monitors' limits as plain floats (an absent monitor: inf, which nothing exceeds)
        self._tracking_limit = tracking.error_limit if tracking else math.inf
        self._tracking_steps = _debounce_steps(tracking.debounce_time, dt) if tracking else 0
        self._has_sensor_check = sensor is not None
        self._range = sensor.range if sensor else math.inf
        self._rate_per_step = sensor.rate_limit * dt if sensor else math.inf
        self._mismatch = sensor.channel_mismatch if sensor else math.inf
        self._sensor_steps = _debounce_steps(sensor.debounce_time, dt) if sensor else 0
        self._thermal = WindingTemperature(thermal, motor_resistance, dt) if thermal is not None else None
        self.state = NORMAL
        self.tripped = NONE
        self.assist_scale = 1.0
        self.winding_temperature = self._thermal.temperature if self._thermal is not None else math.nan
        self._sent = (0.0, 0.0)          # the commands sent in steps k - 1 and k - 2
        self._previous_torque = math.nan
        self._tracking_count = 0
        self._sensor_count = 0
        self._safe_scale = 1.0

    def prime(self, command: float) -> None:
        """The command of step 0 (the run's start: the steady state's, or 0), taken as the one the
        steps before it sent too: what the current-tracking monitor of steps 1 and 2 compares with."""
        self._sent = (command, command)

    def step(self, command: float, torsion_bar_torque: float, motor_current: float,
             torsion_bar_torque_2: float = math.nan) -> float:
        """Step k: the command to send, the assist law's ``command`` scaled; the monitors on the step's
        inputs (the torque sensor's readings and the measured current of step k - 1)."""
        if self.tripped == NONE:
            self._check(torsion_bar_torque, motor_current, torsion_bar_torque_2)
        self._previous_torque = torsion_bar_torque
        thermal = self._thermal
        if thermal is None:
            thermal_scale = 1.0
        else:
            thermal_scale = thermal.step(motor_current)
            self.winding_temperature = thermal.temperature
        if self.tripped == NONE:
            scale = thermal_scale
            self.state = DERATING if thermal_scale < 1.0 else NORMAL
        else:
            safe = self._safe_scale = max(0.0, self._safe_scale - self._ramp_per_step)
            scale = min(thermal_scale, safe)
            self.state = SAFE_STATE if safe == 0.0 else RAMPING_OUT
        self.assist_scale = scale
        sent = command * scale
        sent_before = self._sent
        self._sent = (sent, sent_before[0])
        return sent

    def _check(self, torque: float, current: float, second: float) -> None:
        """The monitors of this step; the first to trip is named in ``tripped``."""
        if abs(self._sent[1] - current) > self._tracking_limit:
            self._tracking_count += 1
            if self._tracking_count >= self._tracking_steps:
                self.tripped = CURRENT_TRACKING
                return
        else:
            self._tracking_count = 0
        if self._has_sensor_check:
            out_of_range = abs(torque) > self._range
            too_fast = abs(torque - self._previous_torque) > self._rate_per_step   # False at step 1 (nan)
            mismatch = abs(torque - second) > self._mismatch                      # False without a check (nan)
            if out_of_range or too_fast or mismatch:
                self._sensor_count += 1
                if self._sensor_count >= self._sensor_steps:
                    self.tripped = TORQUE_SENSOR_RANGE if out_of_range else (TORQUE_SENSOR_RATE if too_fast
                                                                             else TORQUE_SENSOR_MISMATCH)
            else:
                self._sensor_count = 0


__all__ = ["CURRENT_TRACKING", "CurrentTrackingParams", "DERATING", "MONITOR_NAMES", "NONE", "NORMAL", "RAMPING_OUT",
           "SAFE_STATE", "STATE_NAMES", "SafeStateParams", "SupervisionParams", "Supervisor", "TORQUE_SENSOR_MISMATCH",
           "TORQUE_SENSOR_RANGE", "TORQUE_SENSOR_RATE", "ThermalParams", "TorqueSensorCheckParams",
           "checks_two_channels"]
