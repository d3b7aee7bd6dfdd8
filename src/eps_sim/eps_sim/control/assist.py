"""Assist law of a column EPS controller: boost curve plus damping, active-return and inertia terms.

What it computes, every controller step (1 ms), from the torsion-bar torque, vehicle speed,
column angle and column rate::

    T_f    = low-pass(T_s)                                   torque-sensor filter, exact for dt
    boost  = BoostCurve(T_f, |v|)                            odd, speed-sensitive, deadband
    damp   = -B(|v|) * w_c                                   damping compensation
    ret    = -K_r * theta_c * fade_v(|v|) * fade_T(|T_f|)    active return, clamped to +-limit
    inert  = +J_comp * a_c                                   a_c: filtered difference of w_c
    T_a    = clamp(boost + damp + ret + inert, +-assist_torque_limit)      at the column
    i_cmd  = clamp(T_a / (G_a * K_a), +-current_limit)
    output: current -> i_cmd;  voltage -> clamp(R * i_cmd + K_e * G_a * w_c, +-voltage_limit)

Frame and signs (docs/MODEL.md, "motor coupling"; ISO 8855): positive angles and torques turn
to the left; the motor turns at theta_m = G_a * theta_c and a motor current i puts
G_a * K_a * i on the column. A positive torsion-bar torque K_s (theta_h - theta_c) is the
driver twisting the wheel to the left, and the boost acts in the same direction.

Why inertia compensation uses the column acceleration (and not the torque derivative): its
job is to hide part of the inertia the driver feels at every reversal, which with the seed-001
hardware is dominated by the motor rotor reflected through the gear (G_a^2 J_m = 0.045 kg m^2,
ten times J_c). A term J_comp * a_c removes exactly J_comp of that inertia, whatever the boost
gain and also hands-off (no torque to differentiate). A torque-derivative term is a phase lead
around the boost loop: a stability compensator, a different function. The acceleration term is
positive feedback, so J_comp must stay well below J_c + G_a^2 J_m; the constructor enforces
J_comp < J_c + G_a^2 J_m and the stability test checks the margins of the default gains.

The core is ROS-free: a node wraps :class:`AssistController`, the batch engine calls it directly.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from ..models.ops import SCALAR
from ..models.inline import scalar_inlined
from ..params.errors import ParameterError
from ..params.schema import choice, load_section, quantity, section, text
from ..params.vehicle import SteeringParams
from ..params.yamlfile import memoised_build, read_yaml
from .supervision import SupervisionParams
from .tables import BoostCurve, SpeedSchedule, parse_boost_curve, parse_speed_schedule

#: Value of the optional ``format`` key of a controller file.
CONTROLLER_FORMAT = "eps_sim/controller/1"

#: Unit of the damping-compensation gain (on the column rate).
DAMPING_UNIT = "N*m*s/rad"


@dataclass(frozen=True, kw_only=True)
class ActiveReturnParams:
    """Active return: a centring torque on the column angle for low speeds, when the tyres' own
    aligning torque is too weak to bring the wheel back; off when the driver holds the wheel."""

    gain: float = quantity("N*m/rad", "K_r: centring torque per column angle", ge=0)
    fade_in_start_speed: float = quantity("m/s", "speed below which active return is off", ge=0)
    fade_in_full_speed: float = quantity("m/s", "speed from which active return is fully on", gt=0)
    torque_threshold: float = quantity("N*m", "|filtered torsion-bar torque| up to which return is fully on",
                                       ge=0)
    torque_fade_width: float = quantity("N*m", "torque band over which return fades out above the threshold",
                                        gt=0)
    torque_limit: float = quantity("N*m", "largest |active-return torque| at the column", gt=0)

    def validate(self) -> None:
        if self.fade_in_full_speed <= self.fade_in_start_speed:
            raise ValueError(f"active_return.fade_in_full_speed ({self.fade_in_full_speed:g} m/s) must exceed "
                             f"fade_in_start_speed ({self.fade_in_start_speed:g} m/s)")


@dataclass(frozen=True, kw_only=True)
class InertiaCompensationParams:
    """Inertia compensation: J_comp times the estimated column acceleration, added to the assist."""

    gain: float = quantity("kg*m^2", "J_comp: column-referred inertia cancelled", ge=0)
    acceleration_filter_cutoff: float = quantity("Hz", "first-order low-pass on the differenced column rate",
                                                 gt=0)


@dataclass(frozen=True, kw_only=True)
class AssistSettings:
    """The scalar part of a controller file (everything but the tables), read by the schema loader."""

    name: str = text("short identifier of this controller")
    description: str = text("what the controller is and where its numbers come from", default="-")
    mode: str = choice(("assist", "none"), "assist: the assist law; none: manual steering, zero motor current")
    output: str = choice(("current", "voltage"), "motor command: current (A) or voltage (V, feed-forward)",
                         default="current")
    torque_sensor_cutoff_frequency: float = quantity(
        "Hz", "first-order low-pass on the torsion-bar torque (required in mode assist)", gt=0, default=math.nan)
    assist_torque_limit: float = quantity(
        "N*m", "largest |assist torque| requested at the column (required in mode assist)", gt=0,
        default=math.nan)
    current_limit: float = quantity("A", "largest |motor current command| (required in mode assist)", gt=0,
                                    default=math.nan)
    voltage_limit: float = quantity("V", "largest |motor voltage command| (output voltage); absent: none",
                                    gt=0, default=math.inf)
    active_return: ActiveReturnParams | None = section(ActiveReturnParams, "active return; absent: off",
                                                       optional=True)
    inertia_compensation: InertiaCompensationParams | None = section(
        InertiaCompensationParams, "inertia compensation; absent: off", optional=True)
    supervision: SupervisionParams | None = section(
        SupervisionParams, "monitors, derating and safe state (eps_sim.control.supervision); absent: off",
        optional=True)


class _MissingForAssist(ValueError):
    """A field that mode ``assist`` needs is absent; ``key`` names it."""

    def __init__(self, key: str) -> None:
        self.key = key
        super().__init__(f"{key}: missing (required when mode is 'assist')")


#: The scalar fields mode ``assist`` needs (they default to NaN meaning "not given").
_REQUIRED_FOR_ASSIST = ("torque_sensor_cutoff_frequency", "assist_torque_limit", "current_limit")


@dataclass(frozen=True, kw_only=True)
class AssistParams(AssistSettings):
    """A whole controller: the scalar settings plus the boost curve and the damping schedule.

    The table fields carry ``kind: table`` metadata, which :func:`~eps_sim.params.schema.iter_quantities`
    skips, so a ROS node can still declare every scalar quantity of this class.
    """

    boost_curve: BoostCurve | None = field(default=None, metadata={
        "kind": "table", "doc": "boost curve: torsion-bar torque x speed -> assist torque (required in mode assist)"})
    damping: SpeedSchedule | None = field(default=None, metadata={
        "kind": "table", "doc": "damping-compensation gain (N*m*s/rad) versus speed; absent: off"})

    def __post_init__(self) -> None:
        if self.mode != "assist":
            return
        if self.boost_curve is None:
            raise _MissingForAssist("boost_curve")
        for name in _REQUIRED_FOR_ASSIST:
            if math.isnan(getattr(self, name)):
                raise _MissingForAssist(name)


def assist_params_from_mapping(data: Any, origin: Path | str = "<mapping>") -> AssistParams:
    """Build and validate a controller from a YAML-like mapping; errors name ``origin`` and the key.

    ``extends: FILE`` (next to ``origin``, then under config/) takes every key of that controller
    file that this one does not give (a top-level key given here replaces the base's whole entry,
    e.g. the default controller with a ``supervision`` section); one level: the base extends none."""
    if isinstance(data, Mapping) and "extends" in data:
        data = _with_base(data, origin)
    return _assist_params(data, origin)


def _with_base(data: Mapping[str, Any], origin: Path | str) -> dict[str, Any]:
    from .. import paths
    name = data["extends"]
    if not isinstance(name, str) or not name:
        raise ParameterError(origin, "extends", f"expected a controller file name (got {name!r})")
    base_path = paths.resolve(name, origin if Path(str(origin)).exists() else None)
    base = read_yaml(base_path)
    if not isinstance(base, Mapping):
        raise ParameterError(base_path, "<top level>", f"expected a mapping, got {type(base).__name__}")
    if "extends" in base:
        raise ParameterError(origin, "extends", f"{base_path} extends another file (one level only)")
    return {**base, **{key: value for key, value in data.items() if key != "extends"}}


@memoised_build
def _assist_params(data: Any, origin: Path | str = "<mapping>") -> AssistParams:
    if not isinstance(data, Mapping):
        raise ParameterError(origin, "<top level>", f"expected a mapping, got {type(data).__name__}")
    scalars = dict(data)
    file_format = scalars.pop("format", CONTROLLER_FORMAT)
    if file_format != CONTROLLER_FORMAT:
        raise ParameterError(origin, "format", f"must be {CONTROLLER_FORMAT!r} (got {file_format!r})")
    known = {f.name for f in fields(AssistParams)}
    unknown = sorted(set(scalars) - known)
    if unknown:
        raise ParameterError(origin, unknown[0], f"unknown key; known keys: format, {', '.join(sorted(known))}")
    tables: dict[str, Any] = {}
    if "boost_curve" in scalars:
        tables["boost_curve"] = parse_boost_curve(scalars.pop("boost_curve"), origin, "boost_curve")
    if "damping" in scalars:
        tables["damping"] = parse_speed_schedule(scalars.pop("damping"), origin, "damping", DAMPING_UNIT,
                                                 minimum=0.0)
    settings = load_section(AssistSettings, scalars, origin)
    if settings.supervision is not None and (settings.mode != "assist" or settings.output != "current"):
        raise ParameterError(origin, "supervision", "needs mode: assist and output: current (the monitors and "
                                                    "the safe state act on the current command)")
    try:
        return AssistParams(**{f.name: getattr(settings, f.name) for f in fields(AssistSettings)}, **tables)
    except _MissingForAssist as exc:
        raise ParameterError(origin, exc.key, "missing (required when mode is 'assist')") from None


def load_assist_params(path: str | Path) -> AssistParams:
    """Read and validate a controller file (config/controllers/*.yaml)."""
    return assist_params_from_mapping(read_yaml(path), path)


#: The controller key :func:`inertia_compensation_violation` is about.
INERTIA_GAIN_KEY = "inertia_compensation.gain"


def inertia_compensation_violation(params: AssistParams, steering: SteeringParams) -> str | None:
    """Why the inertia-compensation gain does not suit the steering column, or None.

    J_comp must stay below the column's inertia J_c + G_a^2 J_m: positive acceleration feedback
    beyond it is unstable. A cross-check of the controller file against the vehicle's.
    """
    inertia = params.inertia_compensation
    if params.mode != "assist" or inertia is None or not inertia.gain > 0.0:
        return None
    reflected = steering.column_inertia + steering.motor_gear_ratio * steering.motor_gear_ratio * steering.motor_inertia
    if inertia.gain < reflected:
        return None
    return (f"{inertia.gain:g} kg*m^2 must be below the column's inertia J_c + G_a^2 J_m ({reflected:g} kg*m^2): "
            "positive acceleration feedback beyond it is unstable")


def first_order_gain(cutoff_frequency: float, dt: float) -> float:
    """Gain a of ``y += a (u - y)``: the exact (zero-order-hold) discretisation of a first-order
    low-pass with corner ``cutoff_frequency`` (Hz) for the step ``dt`` (s): a = 1 - exp(-2 pi f dt).

    An infinite cut-off gives a = 1 (no filtering)."""
    return 1.0 - math.exp(-2.0 * math.pi * cutoff_frequency * dt)


class AssistController:
    """The assist law, stepped once per controller period ``dt``.

    After each :meth:`step` the attributes below hold that step's values (telemetry); all
    torques are at the column, in N*m:

    * ``assist_torque_column`` — the assist requested after the torque and current limits
      (= ``current_command * G_a * K_a``);
    * ``boost_component``, ``damping_component``, ``return_component``, ``inertia_component``
      — the terms before the limits;
    * ``current_command`` (A), ``voltage_command`` (V; 0 with current output);
    * ``filtered_torque`` (torque-sensor filter output), ``column_acceleration`` (its estimate);
    * ``saturated`` — True when a torque, current or voltage limit clipped the command.
    """

    __slots__ = (
        "params", "dt", "_manual", "_voltage_output", "_boost", "_damping", "_torque_filter_gain",
        "_has_return", "_return_gain", "_return_speed_start", "_return_speed_inverse_span",
        "_return_torque_threshold", "_return_torque_inverse_width", "_return_limit",
        "_has_inertia", "_inertia_gain", "_acceleration_filter_gain", "_inverse_dt",
        "_assist_limit", "_current_limit", "_voltage_limit", "_torque_per_amp", "_amps_per_torque",
        "_resistance", "_back_emf_per_column_rate",
        "_filtered_torque", "_previous_column_rate", "_acceleration", "_primed",
        "_has_damping", "_scheduled_speed", "_negative_damping_gain", "_return_speed_fade",
        "_negative_return_gain", "_negative_return_limit", "_negative_assist_limit", "_negative_current_limit",
        "assist_torque_column", "boost_component", "damping_component", "return_component",
        "inertia_component", "current_command", "voltage_command", "filtered_torque",
        "column_acceleration", "saturated", "_ops",
    )

    def __init__(self, params: AssistParams, steering: SteeringParams, dt: float) -> None:
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be a finite number > 0 s (got {dt!r})")
        self.params = params
        self.dt = dt
        self._ops = SCALAR  # floats; eps_sim.batch.variants gives an array copy ARRAY
        self._manual = params.mode == "none"
        self._voltage_output = params.output == "voltage"
        self._torque_per_amp = steering.motor_gear_ratio * steering.motor_torque_constant
        self._amps_per_torque = 1.0 / self._torque_per_amp
        self._resistance = steering.motor_resistance
        self._back_emf_per_column_rate = steering.motor_back_emf_constant * steering.motor_gear_ratio
        self._voltage_limit = params.voltage_limit
        self._inverse_dt = 1.0 / dt
        # Mode "none" needs nothing else; neutral values keep the attributes defined.
        self._boost = params.boost_curve
        self._damping = params.damping
        self._has_damping = params.damping is not None
        self._torque_filter_gain = 1.0
        self._assist_limit = math.inf
        self._current_limit = math.inf
        self._has_return = False
        self._return_gain = self._return_speed_start = self._return_speed_inverse_span = 0.0
        self._negative_return_gain = -0.0
        self._return_torque_threshold = self._return_torque_inverse_width = self._return_limit = 0.0
        self._has_inertia = False
        self._inertia_gain = 0.0
        self._acceleration_filter_gain = 1.0
        if not self._manual:
            self._torque_filter_gain = first_order_gain(params.torque_sensor_cutoff_frequency, dt)
            self._assist_limit = params.assist_torque_limit
            self._current_limit = params.current_limit
            ret = params.active_return
            if ret is not None and ret.gain > 0.0:
                self._has_return = True
                self._return_gain = ret.gain
                self._negative_return_gain = -ret.gain
                self._return_speed_start = ret.fade_in_start_speed
                self._return_speed_inverse_span = 1.0 / (ret.fade_in_full_speed - ret.fade_in_start_speed)
                self._return_torque_threshold = ret.torque_threshold
                self._return_torque_inverse_width = 1.0 / ret.torque_fade_width
                self._return_limit = ret.torque_limit
            inertia = params.inertia_compensation
            if inertia is not None and inertia.gain > 0.0:
                why = inertia_compensation_violation(params, steering)
                if why:
                    raise ValueError(f"{INERTIA_GAIN_KEY}: {why}")
                self._has_inertia = True
                self._inertia_gain = inertia.gain
                self._acceleration_filter_gain = first_order_gain(inertia.acceleration_filter_cutoff, dt)
        # the lower clamps, -limit (negation is exact: the same floats as negating in each step)
        self._negative_return_limit = -self._return_limit
        self._negative_assist_limit = -self._assist_limit
        self._negative_current_limit = -self._current_limit
        self.reset()

    def reset(self) -> None:
        """Forget the filter states and zero the telemetry (controller power-up)."""
        self._filtered_torque = 0.0
        self._previous_column_rate = 0.0
        self._acceleration = 0.0
        self._primed = False
        self._scheduled_speed = math.nan  # the speed _negative_damping_gain and _return_speed_fade are for
        self._negative_damping_gain = 0.0
        self._return_speed_fade = 0.0
        self.assist_torque_column = 0.0
        self.boost_component = 0.0
        self.damping_component = 0.0
        self.return_component = 0.0
        self.inertia_component = 0.0
        self.current_command = 0.0
        self.voltage_command = 0.0
        self.filtered_torque = 0.0
        self.column_acceleration = 0.0
        self.saturated = False

    @scalar_inlined
    def step(self, torsion_bar_torque: float, vehicle_speed: float, column_angle: float,
             column_rate: float, motor_current: float) -> float:
        """One controller period: the motor command, current (A) or voltage (V) per ``output``.

        ``torsion_bar_torque`` N*m (positive = driver twists left), ``vehicle_speed`` m/s (its
        magnitude schedules the gains), ``column_angle`` rad, ``column_rate`` rad/s.
        ``motor_current`` (A) is the measured current; the feed-forward law does not use it
        (it is part of the interface for a current loop and for diagnostics).
        """
        if self._manual:
            return self._zero_current_command(column_rate)
        ops = self._ops
        speed = abs(vehicle_speed)
        if ops.changed(speed, self._scheduled_speed):  # the speed-scheduled terms change with the speed only
            self._schedule(speed)

        filtered = self._filtered_torque
        torque = filtered + self._torque_filter_gain * (torsion_bar_torque - filtered)
        self._filtered_torque = torque
        boost = self._boost.assist_torque(torque, speed, ops)  # type: ignore[union-attr]

        damping = 0.0
        if self._has_damping:
            damping = self._negative_damping_gain * column_rate  # -B(|u|) * column rate

        centring = 0.0
        if self._has_return:
            torque_fade = ops.clip(1.0 - (abs(torque) - self._return_torque_threshold)
                                   * self._return_torque_inverse_width, 0.0, 1.0)
            centring = ops.clip(self._negative_return_gain * column_angle * self._return_speed_fade * torque_fade,
                                self._negative_return_limit, self._return_limit)

        inertia = 0.0
        acceleration = self._acceleration
        if self._has_inertia:
            if self._primed:
                raw = (column_rate - self._previous_column_rate) * self._inverse_dt
                acceleration = acceleration + self._acceleration_filter_gain * (raw - acceleration)
                self._acceleration = acceleration
            else:
                self._primed = True
            self._previous_column_rate = column_rate
            inertia = self._inertia_gain * acceleration

        requested = boost + damping + centring + inertia
        limit = self._assist_limit
        low = self._negative_assist_limit
        saturated = (requested > limit) | (requested < low)
        current = ops.clip(requested, low, limit) * self._amps_per_torque
        limit = self._current_limit
        low = self._negative_current_limit
        saturated = saturated | (current > limit) | (current < low)
        current = ops.clip(current, low, limit)

        self.filtered_torque = torque
        self.column_acceleration = acceleration
        self.boost_component = boost
        self.damping_component = damping
        self.return_component = centring
        self.inertia_component = inertia
        self.current_command = current
        self.assist_torque_column = current * self._torque_per_amp
        self.saturated = saturated
        if self._voltage_output:
            return self._voltage_command(current, column_rate)
        return current

    @scalar_inlined
    def _schedule(self, speed: float) -> None:
        """The terms that depend on |speed| alone: the damping gain and the return's speed fade."""
        ops = self._ops
        if self._has_damping:
            self._negative_damping_gain = -self._damping.value(speed, ops)  # type: ignore[union-attr]
        self._return_speed_fade = ops.clip((speed - self._return_speed_start) * self._return_speed_inverse_span,
                                           0.0, 1.0)
        # NaN (never equal to itself) marks "not cached": a NaN speed is rescheduled every step, and
        # so is a zero speed, whose sign can matter (-0.0 == 0.0) to the speed fade
        self._scheduled_speed = ops.where(speed != 0.0, speed, math.nan)

    @scalar_inlined
    def _voltage_command(self, current: float, column_rate: float) -> float:
        """U = R i_cmd + K_e G_a w_c (inductance-free motor, 001 §1.3), clamped to the voltage limit."""
        ops = self._ops
        voltage = self._resistance * current + self._back_emf_per_column_rate * column_rate
        limit = self._voltage_limit
        self.saturated = self.saturated | (voltage > limit) | (voltage < -limit)
        voltage = ops.clip(voltage, -limit, limit)
        self.voltage_command = voltage
        return voltage

    def _zero_current_command(self, column_rate: float) -> float:
        """Manual steering: zero current; with voltage output the back-EMF is cancelled (open bridge)."""
        self.saturated = False
        if self._voltage_output:
            return self._voltage_command(0.0, column_rate)
        return 0.0


__all__ = ["ActiveReturnParams", "AssistController", "AssistParams", "AssistSettings", "CONTROLLER_FORMAT",
           "INERTIA_GAIN_KEY", "InertiaCompensationParams", "assist_params_from_mapping", "first_order_gain",
           "inertia_compensation_violation", "load_assist_params"]
