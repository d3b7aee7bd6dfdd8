"""The driver: the scenario's ``driver:`` mapping -> one handwheel and speed command per step.

A scenario's driver is open loop (a ``manoeuvre:``, eps_sim.driver.manoeuvres) or closed loop
(a ``path:``, the ISO 3888-1 double lane change, eps_sim.driver.lane_change), in one of two
handwheel modes: ``angle`` (a steering robot prescribes the handwheel angle and rate; the
column model computes the reaction torque) or ``torque`` (the driver applies a handwheel
torque; the column model computes the angle). Format::

    driver:
      mode: angle                    # angle | torque
      input: handwheel               # handwheel (default) | road_wheel: see below
      rate_limit: {value: 6.98, unit: rad/s}   # optional, angle mode: a steering robot's top rate
      speed: {type: constant, value: {value: 22.222, unit: m/s}}   # eps_sim.driver.speed
      longitudinal: {input: force, type: constant, value: -2000.0}  # optional: eps_sim.driver.longitudinal
      manoeuvre: {type: step, amplitude: {value: 0.5236, unit: rad}, start_time: 1.0}
      # or, instead of manoeuvre:
      # path: {type: double_lane_change, vehicle_width: 1.8, wheelbase: 2.6, start_x: 30.0}

``input: road_wheel`` (angle mode only) tests the vehicle alone: the manoeuvre's angles are
road-wheel angles, the driver commands the handwheel angle G_b delta (and its rate), and the
steering is rigid (eps_sim.models.steering.SteeringColumn ``rigid``: no torsion bar, no assist), so
the vehicle is steered with exactly the manoeuvre's road-wheel angle, one step later (the exchange).

``rate_limit`` (angle mode, a manoeuvre) is the top rate of the commanded angle (the manoeuvre's
angle: the handwheel's, or the road wheels' with ``input: road_wheel``), as a steering robot's:
theta_k+1 = theta_k + clip(theta_manoeuvre(t_k+1) - theta_k, -R dt, R dt), commanded at step k with
the rate (theta_k+1 - theta_k)/dt, so the column ends step k+1 at theta_k+1 exactly.

Lockstep contract (eps_sim.parts): ``Driver.step(k, obs)`` computes the step-k command from
the step-(k-1) observation; time is ``t = k * dt`` from the integer step, never accumulated.
It is a pure function of (k, obs, internal state): the open-loop driver has no state and
ignores ``obs``; the path driver's only state is its rate-limited handwheel angle. Same
inputs, same floats, bit for bit, in the batch engine and the ROS nodes.

Command fields a mode does not command are NaN, never a plausible-looking 0: the torque in
angle mode, the angle and rate in open-loop torque mode. In closed-loop torque mode the
angle and rate are the driver's intended (desired, rate-limited) handwheel angle and rate.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Callable

from ..models.ops import SCALAR
from ..params.errors import ParameterError
from ..params.schema import load_section, quantity
from ..params.yamlfile import memoised_build
from .lane_change import DoubleLaneChangeCourse, DoubleLaneChangeParams, PathFollowingDriver, make_path_params
from .manoeuvres import MODE_UNITS, Manoeuvre, make_manoeuvre
from .longitudinal import LongitudinalCommand, make_longitudinal_command
from .speed import ConstantSpeed, ConstantSpeedParams, SpeedProfile, make_speed_profile

MODES = ("angle", "torque")
#: where the manoeuvre's angle applies (``driver.input``): the handwheel, or the road wheels (rigid steering)
INPUTS = ("handwheel", "road_wheel")
DRIVER_KEYS = ("input", "longitudinal", "manoeuvre", "mode", "path", "rate_limit", "speed")


@dataclass(frozen=True, kw_only=True)
class RateLimitParams:
    """``driver.rate_limit``: the top rate of the commanded angle (angle mode, a manoeuvre)."""

    value: float = quantity("rad/s", "top rate of the manoeuvre's angle (a steering robot's)", gt=0)


@dataclass(frozen=True)
class DriverConfig:
    """A validated ``driver:`` mapping: the mode, the speed profile and one steering source."""

    mode: str
    speed: SpeedProfile
    manoeuvre: Manoeuvre | None = None
    path: DoubleLaneChangeParams | None = None
    input: str = "handwheel"
    rate_limit: RateLimitParams | None = None
    #: the longitudinal DOF's command (eps_sim.driver.longitudinal); None: the speed profile is the speed
    longitudinal: LongitudinalCommand | None = None

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {MODES} (got {self.mode!r})")
        if self.input not in INPUTS:
            raise ValueError(f"input must be one of {INPUTS} (got {self.input!r})")
        if self.input == "road_wheel" and self.mode != "angle":
            raise ValueError("input road_wheel needs mode angle (the road-wheel angle is prescribed)")
        if self.rate_limit is not None and (self.mode != "angle" or self.manoeuvre is None):
            raise ValueError("rate_limit needs mode angle and a manoeuvre")
        if (self.manoeuvre is None) == (self.path is None):
            raise ValueError("give exactly one of manoeuvre (open loop) and path (closed loop)")

    @property
    def closed_loop(self) -> bool:
        return self.path is not None


@memoised_build
def make_driver_config(mapping: Mapping[str, Any], file: str = "<mapping>", *,
                       prefix: str = "driver.") -> DriverConfig:
    """Validate a scenario's ``driver:`` mapping; :class:`ParameterError` names file, key and reason."""
    where = prefix.rstrip(".") or "<driver>"
    if not isinstance(mapping, Mapping):
        raise ParameterError(file, where, f"expected a mapping, got {type(mapping).__name__}")
    unknown = sorted(set(mapping) - set(DRIVER_KEYS))
    if unknown:
        raise ParameterError(file, f"{prefix}{unknown[0]}", f"unknown key; known keys: {', '.join(DRIVER_KEYS)}")
    for key in ("mode", "speed"):
        if key not in mapping:
            raise ParameterError(file, f"{prefix}{key}", "missing")
    mode = mapping["mode"]
    if mode not in MODES:
        raise ParameterError(file, f"{prefix}mode", f"must be one of {list(MODES)} (got {mode!r})")
    steering_input = mapping.get("input", "handwheel")
    if steering_input not in INPUTS:
        raise ParameterError(file, f"{prefix}input", f"must be one of {list(INPUTS)} (got {steering_input!r})")
    if steering_input == "road_wheel" and mode != "angle":
        raise ParameterError(file, f"{prefix}input", f"road_wheel needs mode angle (got mode {mode!r}): the "
                                                     "road-wheel angle is prescribed, the steering rigid")
    has_manoeuvre = mapping.get("manoeuvre") is not None
    has_path = mapping.get("path") is not None
    if has_manoeuvre == has_path:
        raise ParameterError(file, where, "give exactly one of 'manoeuvre' (open loop) and 'path' (closed loop)")
    speed = make_speed_profile(mapping["speed"], file, prefix=f"{prefix}speed.")
    longitudinal = None
    if mapping.get("longitudinal") is not None:
        longitudinal = make_longitudinal_command(mapping["longitudinal"], file, prefix=f"{prefix}longitudinal.")
    rate_limit = None
    if mapping.get("rate_limit") is not None:
        if mode != "angle" or not has_manoeuvre:
            raise ParameterError(file, f"{prefix}rate_limit", "needs mode angle and a manoeuvre (a path driver "
                                                              "has its own path.max_handwheel_rate)")
        # one entry ({value, unit, source} or a bare number in rad/s): the parameter driver.rate_limit.value
        rate_limit = load_section(RateLimitParams, {"value": mapping["rate_limit"]}, file, f"{prefix}rate_limit.")
    if has_manoeuvre:
        manoeuvre = make_manoeuvre(mapping["manoeuvre"], file, mode, prefix=f"{prefix}manoeuvre.")
        return DriverConfig(mode=mode, speed=speed, manoeuvre=manoeuvre, input=steering_input, rate_limit=rate_limit,
                            longitudinal=longitudinal)
    path = make_path_params(mapping["path"], file, prefix=f"{prefix}path.")
    return DriverConfig(mode=mode, speed=speed, path=path, input=steering_input, longitudinal=longitudinal)


def parameter_sets(config: DriverConfig) -> dict[str, Any]:
    """The driver's numeric parameter sets by section (``manoeuvre``, ``speed``, ``path``; those it has).

    A speed table has none (its breakpoints are lists); a constant speed is its ``value``.
    """
    sets: dict[str, Any] = {}
    if config.manoeuvre is not None:
        sets["manoeuvre"] = config.manoeuvre.params
    if isinstance(config.speed, ConstantSpeed):
        sets["speed"] = ConstantSpeedParams(value=config.speed.value)
    if config.path is not None:
        sets["path"] = config.path
    if config.rate_limit is not None:
        sets["rate_limit"] = config.rate_limit
    if config.longitudinal is not None and config.longitudinal.params is not None:
        sets["longitudinal"] = config.longitudinal.params
    return sets


class DriverObservation:
    """What the driver sees: step k-1 values, filled by the lockstep gather (ISO 8855, SI).

    x, y [m], psi [rad]: earth-fixed position of the vehicle reference point (CG) and yaw
    angle; v [m/s] lateral velocity, r [rad/s] yaw rate, speed [m/s] longitudinal speed u;
    handwheel_angle [rad], handwheel_rate [rad/s]: measured at the handwheel.
    """

    __slots__ = ("x", "y", "psi", "v", "r", "speed", "handwheel_angle", "handwheel_rate")

    def __init__(self, x: float = 0.0, y: float = 0.0, psi: float = 0.0, v: float = 0.0, r: float = 0.0,
                 speed: float = 0.0, handwheel_angle: float = 0.0, handwheel_rate: float = 0.0) -> None:
        self.x = x
        self.y = y
        self.psi = psi
        self.v = v
        self.r = r
        self.speed = speed
        self.handwheel_angle = handwheel_angle
        self.handwheel_rate = handwheel_rate

    def __repr__(self) -> str:
        return "DriverObservation(" + ", ".join(f"{n}={getattr(self, n)!r}" for n in self.__slots__) + ")"


class DriverCommand:
    """The driver's step-k output: handwheel angle [rad], rate [rad/s], torque [N*m]; speed [m/s], dspeed/dt [m/s^2].

    Fields a mode does not command are NaN (see the module docstring).
    """

    __slots__ = ("handwheel_angle", "handwheel_rate", "handwheel_torque", "speed", "speed_rate")

    def __init__(self, handwheel_angle: float = math.nan, handwheel_rate: float = math.nan,
                 handwheel_torque: float = math.nan, speed: float = math.nan, speed_rate: float = math.nan) -> None:
        self.handwheel_angle = handwheel_angle
        self.handwheel_rate = handwheel_rate
        self.handwheel_torque = handwheel_torque
        self.speed = speed
        self.speed_rate = speed_rate

    def as_tuple(self) -> tuple[float, float, float, float, float]:
        return (self.handwheel_angle, self.handwheel_rate, self.handwheel_torque, self.speed, self.speed_rate)

    def __repr__(self) -> str:
        return "DriverCommand(" + ", ".join(f"{n}={getattr(self, n)!r}" for n in self.__slots__) + ")"


class Driver:
    """Steps a :class:`DriverConfig`: ``step(k, obs) -> DriverCommand`` at t = k * dt.

    ``steering_ratio`` is the vehicle's G_b (column angle per road-wheel angle); the path driver
    turns its road-wheel angle into a handwheel angle with it. ``dt`` is the lockstep step [s].

    ``step_into(k, obs, out)`` is ``step`` writing the five command fields into ``out`` (any
    object with those attributes, e.g. eps_sim.parts.DriverPart) instead of a new
    :class:`DriverCommand`: the per-step form, bound to the variant of the configuration.
    """

    def __init__(self, config: DriverConfig, steering_ratio: float, dt: float) -> None:
        if not dt > 0.0:
            raise ValueError(f"dt must be > 0 s (got {dt!r})")
        if not steering_ratio > 0.0:
            raise ValueError(f"steering_ratio must be > 0 (got {steering_ratio!r})")
        self.config = config
        self.mode = config.mode
        self.units = MODE_UNITS[config.mode]
        self.dt = dt
        self.steering_ratio = steering_ratio
        self._speed = config.speed.speed
        self._acceleration = config.speed.acceleration
        # a constant speed (the common case) is written directly, without the two calls
        self._speed_is_constant = type(config.speed) is ConstantSpeed
        self._constant_speed = config.speed.value if self._speed_is_constant else math.nan  # type: ignore[attr-defined]
        self.path_driver: PathFollowingDriver | None = None
        self.step_into: Callable[[int, DriverObservation, Any], None]
        if config.path is not None:
            self.path_driver = PathFollowingDriver(config.path, steering_ratio, dt, config.mode)
            self._path_steer = self.path_driver.steer
            self.step_into = self._step_closed_loop
        else:
            assert config.manoeuvre is not None
            self._value = config.manoeuvre.value
            self._rate = config.manoeuvre.rate
            # the handwheel angle per manoeuvre angle: G_b for road-wheel angles (x 1.0 is exact)
            self._angle_scale = steering_ratio if config.input == "road_wheel" else 1.0
            self.step_into = self._step_angle if config.mode == "angle" else self._step_torque
            if config.rate_limit is not None:
                self._ops = SCALAR                                  # (an array copy: ARRAY)
                self._max_angle_step = config.rate_limit.value * self._angle_scale * dt
                self._inv_dt = 1.0 / dt
                self._next_angle = math.nan                         # the angle commanded for step k+1
                self.step_into = self._step_angle_rate_limited

    def commanded_speeds(self, first: int, count: int) -> list[float] | None:
        """The ``speed`` this driver commands at steps ``first`` .. ``first + count - 1`` (from step 0), known
        in advance (the speed is prescribed, u(t = k dt) as every step computes it); None for a
        constant speed (nothing to foresee). A vehicle body prepares its per-speed set-up for them
        ahead (eps_sim.parts.VehiclePart)."""
        if self._speed_is_constant:
            return None
        return [self._speed(k * self.dt) for k in range(max(first, 0), first + count)]

    @property
    def manoeuvre(self) -> Manoeuvre | None:
        return self.config.manoeuvre

    @property
    def course(self) -> DoubleLaneChangeCourse | None:
        """The double lane change course of a closed-loop driver (None for a manoeuvre)."""
        return self.path_driver.course if self.path_driver is not None else None

    @property
    def completion_time(self) -> float | None:
        """The manoeuvre's completion time [s] (None for a path or an endless input)."""
        return self.config.manoeuvre.completion_time if self.config.manoeuvre is not None else None

    def reset(self) -> None:
        """Back to the state before step 0 (the path driver's command history, the rate limiter's)."""
        if self.path_driver is not None:
            self.path_driver.reset()
        if self.config.rate_limit is not None:
            self._next_angle = math.nan

    def step(self, k: int, obs: DriverObservation) -> DriverCommand:
        """The step-k command from the step-(k-1) observation ``obs``."""
        command = DriverCommand()
        self.step_into(k, obs, command)
        return command

    # step_into variants: every one writes all five fields (NaN where the mode does not command)
    def _step_angle(self, k: int, obs: DriverObservation, out: Any) -> None:
        t = k * self.dt
        out.handwheel_angle = self._value(t) * self._angle_scale
        out.handwheel_rate = self._rate(t) * self._angle_scale
        out.handwheel_torque = math.nan
        if self._speed_is_constant:  # ConstantSpeed: speed(t) = value, acceleration(t) = 0.0
            out.speed = self._constant_speed
            out.speed_rate = 0.0
        else:
            out.speed = self._speed(t)
            out.speed_rate = self._acceleration(t)

    def _step_angle_rate_limited(self, k: int, obs: DriverObservation, out: Any) -> None:
        """_step_angle through the rate limit (module docstring): the angle of step k is the one
        step k-1 commanded for it (the manoeuvre's own at step 0), the rate leads to step k+1's."""
        dt = self.dt
        scale = self._angle_scale
        angle = self._value(0.0) * scale if k == 0 else self._next_angle
        wanted = self._value((k + 1) * dt) * scale - angle
        following = angle + self._ops.clip(wanted, -self._max_angle_step, self._max_angle_step)
        self._next_angle = following
        out.handwheel_angle = angle
        out.handwheel_rate = (following - angle) * self._inv_dt
        out.handwheel_torque = math.nan
        if self._speed_is_constant:
            out.speed = self._constant_speed
            out.speed_rate = 0.0
        else:
            out.speed = self._speed(k * dt)
            out.speed_rate = self._acceleration(k * dt)

    def _step_torque(self, k: int, obs: DriverObservation, out: Any) -> None:
        t = k * self.dt
        out.handwheel_angle = math.nan
        out.handwheel_rate = math.nan
        out.handwheel_torque = self._value(t)
        if self._speed_is_constant:
            out.speed = self._constant_speed
            out.speed_rate = 0.0
        else:
            out.speed = self._speed(t)
            out.speed_rate = self._acceleration(t)

    def _step_closed_loop(self, k: int, obs: DriverObservation, out: Any) -> None:
        t = k * self.dt
        if self._speed_is_constant:
            out.speed = self._constant_speed
            out.speed_rate = 0.0
        else:
            out.speed = self._speed(t)
            out.speed_rate = self._acceleration(t)
        self._path_steer(k, obs, out)  # writes handwheel_angle, handwheel_rate, handwheel_torque


__all__ = ["DRIVER_KEYS", "INPUTS", "MODES", "RateLimitParams", "Driver", "DriverCommand", "DriverConfig", "DriverObservation",
           "make_driver_config", "parameter_sets"]
