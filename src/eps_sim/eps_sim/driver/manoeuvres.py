"""Open-loop handwheel manoeuvres as data: typed parameter sets and their time shapes.

Each manoeuvre type is a frozen parameter dataclass (loaded and unit-checked like every other
parameter set, :mod:`eps_sim.params.schema`) and a small shape class with

* ``value(t)``: the handwheel command at time ``t`` [s];
* ``rate(t)``: its analytic time derivative (a steering robot needs the rate as well as the
  angle; the angle-mode column model takes both);
* ``completion_time``: when the defining input is complete, or None (see :class:`Manoeuvre`).

**One shape, two modes.** The same shapes drive the handwheel *angle* (``mode: angle``, a
steering robot; command in rad, rates in rad/s) or the handwheel *torque* (``mode: torque``,
command in N*m, rates in N*m/s). Command-valued fields are therefore declared with the unit
placeholder :data:`COMMAND_UNIT` (``"rad|N*m"``) or :data:`COMMAND_RATE_UNIT`
(``"rad/s|N*m/s"``); :func:`make_manoeuvre` resolves the placeholder to the mode's unit and
rejects an entry written in the other mode's unit, e.g. ``amplitude: {value: 2, unit: N*m}``
in angle mode. A bare number is taken in the mode's SI unit, as everywhere in eps_sim.
Angles are radians (ISO 8855: positive = handwheel turned to the left, counter-clockwise
seen by the driver); times are seconds; frequencies Hz.

YAML (``type:`` selects the manoeuvre, the other keys are the fields of its parameter set)::

    manoeuvre:
      type: sine_with_dwell
      amplitude: {value: 1.5708, unit: rad, note: "90 deg = 1.5 A for A = 60 deg (FMVSS 126 first run)"}
      direction: left
      start_time: 1.0

Types: ``step`` (ISO 7401 step input), ``ramp``, ``sine``, ``chirp`` (ISO 7401 frequency
response, swept sine), ``sine_with_dwell`` (FMVSS 126 sine with dwell), ``slowly_increasing``
(FMVSS 126 slowly increasing steer; also the ISO 4138 steer-angle ramp method),
``weave`` (ISO 13674-1 on-centre weave), ``constant``, ``none``, and ``table``: a recorded or
tabulated command, piecewise linear through breakpoints (the rate is the segment's slope), held
before the first and after the last::

    manoeuvre: {type: table, time: {value: [0.0, 1.0, 1.5], unit: s}, value: {value: [0.0, 0.0, 0.4], unit: rad}}

(a bare list is in SI units: s, and rad or N*m by mode). ``eps-sim fit`` / ``validate`` replay a
recording's handwheel angle or torque this way, one breakpoint per step (eps_sim.fit.replay).

All shapes are zero before their ``start_time`` (except ``constant``). They are evaluated once
per lockstep step, so the hot path is plain ``math`` on precomputed constants.
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any, ClassVar

from ..params.errors import ParameterError
from ..params.schema import Bounds, choice, load_section, parse_quantity, quantity
from .speed import PiecewiseLinear, parse_breakpoints

#: Unit placeholder of a command-valued field: rad in angle mode, N*m in torque mode.
COMMAND_UNIT = "rad|N*m"
#: Unit placeholder of a command-rate field: rad/s in angle mode, N*m/s in torque mode.
COMMAND_RATE_UNIT = "rad/s|N*m/s"
#: (command unit, command-rate unit) of each handwheel mode.
MODE_UNITS: dict[str, tuple[str, str]] = {"angle": ("rad", "rad/s"), "torque": ("N*m", "N*m/s")}
#: What the command is in each mode (for error messages).
MODE_MEANING = {"angle": "a handwheel angle", "torque": "a handwheel torque"}

TWO_PI = 2.0 * math.pi
DIRECTIONS = ("left", "right")
#: FMVSS 126 slowly increasing steer rate, 13.5 deg/s, in rad/s (angle mode only).
SIS_STEER_RATE = math.radians(13.5)


def command_quantity(doc: str, **bounds: Any) -> Any:
    """A field holding a handwheel command (rad or N*m by mode)."""
    return quantity(COMMAND_UNIT, doc, **bounds)


def command_rate_quantity(doc: str, **bounds: Any) -> Any:
    """A field holding a handwheel command rate (rad/s or N*m/s by mode)."""
    return quantity(COMMAND_RATE_UNIT, doc, **bounds)


def direction_sign(direction: str) -> float:
    """+1 for 'left' (ISO 8855 positive, counter-clockwise handwheel), -1 for 'right'."""
    return 1.0 if direction == "left" else -1.0


# --------------------------------------------------------------------------- parameter sets
@dataclass(frozen=True, kw_only=True)
class StepParams:
    """ISO 7401 step input: from ``start_time`` the command rises over ``rise_time`` to ``amplitude``.

    ISO 7401 asks for the steering-wheel angle to be applied as fast as possible; the usual
    criterion is a 10 %–90 % rise of at most 0.15 s. ``rise_time`` here is the full 0–100 %
    duration: the 10–90 % time is 0.80·rise_time for the linear profile and 0.59·rise_time
    for the cosine profile (so the default 0.15 s gives 0.12 s / 0.089 s).
    """

    amplitude: float = command_quantity("final value of the step (signed; + = left)")
    start_time: float = quantity("s", "time the rise begins", ge=0, default=0.0)
    rise_time: float = quantity("s", "0-100 % rise duration (ISO 7401: as fast as possible, "
                                     "10-90 % <= 0.15 s)", gt=0, le=2.0, default=0.15)
    profile: str = choice(("cosine", "linear"), "rise shape: half-cosine (rate continuous, no "
                                                "infinite handwheel acceleration) or linear", default="cosine")


@dataclass(frozen=True, kw_only=True)
class RampParams:
    """A constant-rate ramp from ``start_time`` up to ``max_amplitude``, held, then ramped back to zero."""

    rate: float = command_rate_quantity("ramp rate (signed: + ramps to the left)")
    max_amplitude: float = command_quantity("magnitude at which the ramp stops and holds", gt=0)
    start_time: float = quantity("s", "time the ramp begins", ge=0, default=0.0)
    hold_time: float = quantity("s", "hold at max_amplitude before ramping back to zero at the same "
                                     "rate (default: hold for ever)", ge=0, default=math.inf)

    def validate(self) -> None:
        if self.rate == 0.0:
            raise ValueError("rate must be non-zero (its sign gives the direction)")


@dataclass(frozen=True, kw_only=True)
class SlowlyIncreasingSteerParams:
    """FMVSS 126 slowly increasing steer (SIS): a 13.5 deg/s ramp at 80 km/h to ~0.5 g.

    FMVSS 126 stops at a lateral acceleration of about 0.5 g; open loop that becomes
    ``max_amplitude``. The ISO 4138 steer-angle (ramp) method of steady-state cornering uses
    the same shape at a slow rate. ``rate`` defaults to 13.5 deg/s in angle mode; in torque
    mode it must be given (N*m/s).
    """

    ANGLE_MODE_DEFAULTS: ClassVar[dict[str, float]] = {"rate": SIS_STEER_RATE}

    max_amplitude: float = command_quantity("magnitude at which the ramp stops (FMVSS 126: ~0.5 g)", gt=0)
    rate: float = command_rate_quantity("ramp rate magnitude (FMVSS 126: 13.5 deg/s = 0.2356 rad/s)", gt=0)
    direction: str = choice(DIRECTIONS, "left (counter-clockwise, +) or right (clockwise)", default="left")
    start_time: float = quantity("s", "time the ramp begins", ge=0, default=0.0)
    hold_time: float = quantity("s", "hold at max_amplitude, then ramp back to zero (default: hold for ever)",
                                ge=0, default=math.inf)


@dataclass(frozen=True, kw_only=True)
class SineParams:
    """A sine ``amplitude * sin(2 pi f (t - start_time))`` for ``cycles`` periods (default: for ever).

    ISO 7401 continuous sinusoidal input (one frequency per run).
    """

    amplitude: float = command_quantity("peak value (signed: + starts to the left)")
    frequency: float = quantity("Hz", "frequency f", gt=0, le=100.0)
    start_time: float = quantity("s", "time the sine begins (at zero, rising)", ge=0, default=0.0)
    cycles: float = quantity("1", "number of periods, then zero (default: continuous)", gt=0, default=math.inf)


@dataclass(frozen=True, kw_only=True)
class WeaveParams:
    """ISO 13674-1 on-centre weave test: a sine at 0.2 Hz (default).

    ISO 13674-1 sets the amplitude by the peak lateral acceleration it produces (a small
    value, typically 2 m/s² at 100 km/h); open loop the amplitude is given directly.
    """

    amplitude: float = command_quantity("peak value (chosen for the standard's lateral acceleration)")
    frequency: float = quantity("Hz", "weave frequency (ISO 13674-1: 0.2 Hz)", gt=0, le=100.0, default=0.2)
    start_time: float = quantity("s", "time the weave begins", ge=0, default=0.0)
    cycles: float = quantity("1", "number of periods (default: continuous)", gt=0, default=math.inf)


@dataclass(frozen=True, kw_only=True)
class ChirpParams:
    """A swept sine (ISO 7401 frequency-response input): ``start_frequency`` to ``end_frequency``.

    The sweep lasts ``sweep_duration``; the command then continues at ``end_frequency`` to
    its next zero crossing, so it returns to zero without a jump (``completion_time``).
    Linear sweep: f(tau) = f0 + (f1 - f0) tau / T. Logarithmic: f(tau) = f0 (f1/f0)^(tau/T).
    """

    amplitude: float = command_quantity("peak value (signed)")
    start_frequency: float = quantity("Hz", "instantaneous frequency at the sweep start", gt=0, le=100.0)
    end_frequency: float = quantity("Hz", "instantaneous frequency at the sweep end", gt=0, le=100.0)
    sweep_duration: float = quantity("s", "duration T of the frequency sweep", gt=0)
    start_time: float = quantity("s", "time the sweep begins (at zero, rising)", ge=0, default=0.0)
    sweep: str = choice(("linear", "logarithmic"), "frequency law of the sweep", default="linear")


@dataclass(frozen=True, kw_only=True)
class SineWithDwellParams:
    """FMVSS 126 sine with dwell: a 0.7 Hz sine with a 500 ms dwell at its second peak.

    First half-cycle towards ``direction`` to +amplitude, back through zero to -amplitude (the
    second peak, 3/(4 f) = 1.071 s after the start), hold 0.5 s, then the last quarter-cycle
    back to zero: completion of steer (COS) at 1/f + dwell = 1.929 s after the start. FMVSS 126
    evaluates the yaw-rate ratios 1.000 s and 1.750 s after COS (S5.2.1, S5.2.2) and the lateral
    displacement 1.07 s after the beginning of steer (S5.2.3). Amplitudes run from 1.5 A in
    0.5 A steps, A being the SIS handwheel angle at 0.3 g.
    """

    amplitude: float = command_quantity("peak value (FMVSS 126: 1.5 A, 2 A, ... up to 6.5 A or 270 deg)", gt=0)
    direction: str = choice(DIRECTIONS, "first half-cycle to the left (counter-clockwise, +) or right",
                            default="left")
    start_time: float = quantity("s", "time the first half-cycle begins", ge=0, default=0.0)
    frequency: float = quantity("Hz", "sine frequency (FMVSS 126: 0.7 Hz)", gt=0, le=100.0, default=0.7)
    dwell_time: float = quantity("s", "dwell at the second peak (FMVSS 126: 0.5 s)", ge=0, default=0.5)


@dataclass(frozen=True, kw_only=True)
class ConstantParams:
    """A constant command for the whole run (e.g. an ISO 4138 constant steer-angle run)."""

    value: float = command_quantity("the command")


@dataclass(frozen=True, kw_only=True)
class NoSteerParams:
    """No input: the command is zero (straight running, free-control runs in torque mode)."""


# --------------------------------------------------------------------------- shapes
class Manoeuvre(ABC):
    """A handwheel command as a function of time: ``value(t)``, ``rate(t)``, ``completion_time``.

    ``completion_time`` is when the manoeuvre's defining input is complete: the end of a step's
    rise, a ramp reaching its maximum, the end of a finite sine or of a sweep, FMVSS 126's
    completion of steer. It is None for an input without an end (constant, continuous sine,
    none). The shape is a pure function of t.
    """

    #: The YAML ``type`` of the manoeuvre.
    type_name: ClassVar[str]
    params: Any

    @abstractmethod
    def value(self, t: float) -> float:
        """The command at time ``t`` [s] (rad or N*m by mode)."""

    @abstractmethod
    def rate(self, t: float) -> float:
        """d value / dt at time ``t`` (rad/s or N*m/s by mode)."""

    @property
    def completion_time(self) -> float | None:
        return None

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.params!r})"


class Step(Manoeuvre):
    """ISO 7401 step: 0 before start, a cosine or linear rise over rise_time, amplitude after."""

    type_name = "step"

    def __init__(self, params: StepParams) -> None:
        self.params = params
        self._amplitude = params.amplitude
        self._start = params.start_time
        self._end = params.start_time + params.rise_time  # absolute: value(start + rise) is the amplitude
        self._linear = params.profile == "linear"
        self._omega = math.pi / params.rise_time
        self._half_amplitude = 0.5 * params.amplitude
        self._linear_rate = params.amplitude / params.rise_time
        self._peak_cosine_rate = self._half_amplitude * self._omega

    def value(self, t: float) -> float:
        if t <= self._start:
            return 0.0
        if t >= self._end:
            return self._amplitude
        tau = t - self._start
        if self._linear:
            return self._linear_rate * tau
        return self._half_amplitude * (1.0 - math.cos(self._omega * tau))

    def rate(self, t: float) -> float:
        if t < self._start or t >= self._end:
            return 0.0
        if self._linear:
            return self._linear_rate
        return self._peak_cosine_rate * math.sin(self._omega * (t - self._start))

    @property
    def completion_time(self) -> float:
        return self._end


class Ramp(Manoeuvre):
    """Constant-rate ramp to a signed limit, hold, ramp back to zero (a trapezoid)."""

    type_name = "ramp"

    def __init__(self, params: RampParams) -> None:
        self.params = params
        self._setup(params.rate, params.max_amplitude, params.start_time, params.hold_time)

    def _setup(self, rate: float, max_amplitude: float, start_time: float, hold_time: float) -> None:
        ramp_duration = max_amplitude / abs(rate)
        self._rate = rate
        self._start = start_time
        self._limit = math.copysign(max_amplitude, rate)
        # absolute times, so that value(completion_time) is exactly the limit
        self._top = start_time + ramp_duration
        self._down = self._top + hold_time  # inf when holding for ever
        self._end = self._down + ramp_duration

    def value(self, t: float) -> float:
        if t <= self._start:
            return 0.0
        if t < self._top:
            return self._rate * (t - self._start)
        if t < self._down:
            return self._limit
        if t < self._end:
            return self._limit - self._rate * (t - self._down)
        return 0.0

    def rate(self, t: float) -> float:
        if t < self._start:
            return 0.0
        if t < self._top:
            return self._rate
        if t < self._down:
            return 0.0
        if t < self._end:
            return -self._rate
        return 0.0

    @property
    def completion_time(self) -> float:
        """When the ramp reaches its maximum."""
        return self._top


class SlowlyIncreasingSteer(Ramp):
    """FMVSS 126 slowly increasing steer: a Ramp at 13.5 deg/s towards ``direction``."""

    type_name = "slowly_increasing"

    def __init__(self, params: SlowlyIncreasingSteerParams) -> None:
        # Ramp.__init__ takes RampParams; build the same trapezoid from rate magnitude and direction
        self.params = params
        self._setup(direction_sign(params.direction) * params.rate, params.max_amplitude,
                    params.start_time, params.hold_time)


class Sine(Manoeuvre):
    """``A sin(2 pi f tau)`` for 0 <= tau <= cycles / f, zero otherwise."""

    type_name = "sine"

    def __init__(self, params: SineParams | WeaveParams) -> None:
        self.params = params
        self._amplitude = params.amplitude
        self._omega = TWO_PI * params.frequency
        self._peak_rate = params.amplitude * self._omega
        self._start = params.start_time
        self._duration = params.cycles / params.frequency  # inf when continuous

    def value(self, t: float) -> float:
        tau = t - self._start
        if tau <= 0.0 or tau > self._duration:
            return 0.0
        return self._amplitude * math.sin(self._omega * tau)

    def rate(self, t: float) -> float:
        tau = t - self._start
        if tau < 0.0 or tau > self._duration:
            return 0.0
        return self._peak_rate * math.cos(self._omega * tau)

    @property
    def completion_time(self) -> float | None:
        return None if math.isinf(self._duration) else self._start + self._duration


class Weave(Sine):
    """ISO 13674-1 weave: a Sine, 0.2 Hz by default."""

    type_name = "weave"


class Chirp(Manoeuvre):
    """Swept sine ``A sin(phi(tau))``, phi' = 2 pi f(tau); ends at the first zero after the sweep."""

    type_name = "chirp"

    def __init__(self, params: ChirpParams) -> None:
        self.params = params
        f0, f1, duration = params.start_frequency, params.end_frequency, params.sweep_duration
        self._amplitude = params.amplitude
        self._start = params.start_time
        self._duration = duration
        self._f0 = f0
        self._f1 = f1
        self._logarithmic = params.sweep == "logarithmic" and f1 != f0
        if self._logarithmic:
            ratio = f1 / f0
            self._growth = math.log(ratio) / duration  # f = f0 exp(growth tau)
            self._phase_scale = TWO_PI * f0 / self._growth
        else:
            self._slope = (f1 - f0) / duration  # df/dtau
        phase_at_sweep_end = self._sweep_phase(duration)
        self._phase_at_sweep_end = phase_at_sweep_end
        # continue at f1 to the next zero crossing (phase a multiple of pi)
        final_phase = math.pi * math.ceil(phase_at_sweep_end / math.pi - 1e-9)
        self._end = duration + (final_phase - phase_at_sweep_end) / (TWO_PI * f1)
        self._omega1 = TWO_PI * f1

    def _sweep_phase(self, tau: float) -> float:
        if self._logarithmic:
            return self._phase_scale * math.expm1(self._growth * tau)
        return TWO_PI * tau * (self._f0 + 0.5 * self._slope * tau)

    def instantaneous_frequency(self, t: float) -> float:
        """f(t) [Hz] of the sweep law (f_start before the start, f_end after the sweep)."""
        tau = t - self._start
        if tau <= 0.0:
            return self._f0
        if tau >= self._duration:
            return self._f1
        if self._logarithmic:
            return self._f0 * math.exp(self._growth * tau)
        return self._f0 + self._slope * tau

    def _phase(self, tau: float) -> float:
        if tau < self._duration:
            return self._sweep_phase(tau)
        return self._phase_at_sweep_end + self._omega1 * (tau - self._duration)

    def value(self, t: float) -> float:
        tau = t - self._start
        if tau <= 0.0 or tau >= self._end:
            return 0.0
        return self._amplitude * math.sin(self._phase(tau))

    def rate(self, t: float) -> float:
        tau = t - self._start
        if tau < 0.0 or tau >= self._end:
            return 0.0
        return self._amplitude * TWO_PI * self.instantaneous_frequency(t) * math.cos(self._phase(tau))

    @property
    def completion_time(self) -> float:
        """The first zero crossing at or after the end of the sweep."""
        return self._start + self._end


class SineWithDwell(Manoeuvre):
    """FMVSS 126 sine with dwell (see :class:`SineWithDwellParams` for the timing)."""

    type_name = "sine_with_dwell"

    def __init__(self, params: SineWithDwellParams) -> None:
        self.params = params
        quarter = 0.25 / params.frequency
        self._signed_amplitude = direction_sign(params.direction) * params.amplitude
        self._omega = TWO_PI * params.frequency
        self._peak_rate = self._signed_amplitude * self._omega
        self._start = params.start_time
        self._dwell = params.dwell_time
        self._dwell_begins = 3.0 * quarter  # the second peak
        self._dwell_ends = 3.0 * quarter + params.dwell_time
        self._end = 4.0 * quarter + params.dwell_time

    def value(self, t: float) -> float:
        tau = t - self._start
        if tau <= 0.0 or tau >= self._end:
            return 0.0
        if tau < self._dwell_begins:
            return self._signed_amplitude * math.sin(self._omega * tau)
        if tau < self._dwell_ends:
            return -self._signed_amplitude
        return self._signed_amplitude * math.sin(self._omega * (tau - self._dwell))

    def rate(self, t: float) -> float:
        tau = t - self._start
        if tau < 0.0 or tau >= self._end:
            return 0.0
        if tau < self._dwell_begins:
            return self._peak_rate * math.cos(self._omega * tau)
        if tau < self._dwell_ends:
            return 0.0
        return self._peak_rate * math.cos(self._omega * (tau - self._dwell))

    @property
    def second_peak_time(self) -> float:
        """Start of the dwell: 3 / (4 f) after the start (1.071 s at 0.7 Hz)."""
        return self._start + self._dwell_begins

    @property
    def completion_time(self) -> float:
        """FMVSS 126 completion of steer (COS): start + 1/f + dwell (1.929 s at 0.7 Hz, 0.5 s)."""
        return self._start + self._end


class Constant(Manoeuvre):
    """The same command at every t."""

    type_name = "constant"

    def __init__(self, params: ConstantParams) -> None:
        self.params = params
        self._value = params.value

    def value(self, t: float) -> float:
        return self._value

    def rate(self, t: float) -> float:
        return 0.0


class NoSteer(Manoeuvre):
    """Zero command."""

    type_name = "none"

    def __init__(self, params: NoSteerParams | None = None) -> None:
        self.params = params if params is not None else NoSteerParams()

    def value(self, t: float) -> float:
        return 0.0

    def rate(self, t: float) -> float:
        return 0.0


@dataclass(frozen=True)
class TableParams:
    """A tabulated command: breakpoint times [s] and commands (rad or N*m by mode). No quantity a
    parameter override can change (``driver.manoeuvre.*``): the lists are data."""

    time: tuple[float, ...]
    value: tuple[float, ...]


class Table(Manoeuvre):
    """Piecewise linear through (time, value) breakpoints (eps_sim.driver.speed.PiecewiseLinear)."""

    type_name = "table"

    def __init__(self, params: TableParams) -> None:
        self.params = params
        self._table = PiecewiseLinear(params.time, params.value)
        self.value = self._table.value          # type: ignore[method-assign]  (the per-step call, bound once)
        self.rate = self._table.slope           # type: ignore[method-assign]

    def value(self, t: float) -> float:
        return self._table.value(t)

    def rate(self, t: float) -> float:
        return self._table.slope(t)

    @property
    def completion_time(self) -> float | None:
        return self.params.time[-1]

    def __repr__(self) -> str:
        return f"Table({len(self.params.time)} breakpoints, {self.params.time[0]:g}..{self.params.time[-1]:g} s)"


#: YAML ``type`` -> (parameter dataclass, shape class).
MANOEUVRE_TYPES: dict[str, tuple[type, type[Manoeuvre]]] = {
    "step": (StepParams, Step),
    "ramp": (RampParams, Ramp),
    "sine": (SineParams, Sine),
    "chirp": (ChirpParams, Chirp),
    "sine_with_dwell": (SineWithDwellParams, SineWithDwell),
    "slowly_increasing": (SlowlyIncreasingSteerParams, SlowlyIncreasingSteer),
    "weave": (WeaveParams, Weave),
    "constant": (ConstantParams, Constant),
    "none": (NoSteerParams, NoSteer),
    "table": (TableParams, Table),
}


def make_manoeuvre(mapping: Mapping[str, Any], file: str, mode: str, *, prefix: str = "") -> Manoeuvre:
    """Build the manoeuvre a YAML mapping describes, its command units checked against ``mode``.

    ``mode`` is 'angle' (commands in rad, rad/s) or 'torque' (N*m, N*m/s). ``prefix`` is put
    before key names in errors (``driver.manoeuvre.``). Raises :class:`ParameterError` naming
    the file, the key and the reason: unknown or missing ``type`` (listing the known types),
    missing or unknown keys, wrong units, out-of-range values.
    """
    if mode not in MODE_UNITS:
        raise ValueError(f"mode must be one of {sorted(MODE_UNITS)} (got {mode!r})")
    where = prefix.rstrip(".") or "<manoeuvre>"
    if not isinstance(mapping, Mapping):
        raise ParameterError(file, where, f"expected a mapping, got {type(mapping).__name__}")
    known = ", ".join(MANOEUVRE_TYPES)
    if "type" not in mapping:
        raise ParameterError(file, f"{prefix}type", f"missing; known manoeuvre types: {known}")
    kind = mapping["type"]
    if not isinstance(kind, str) or kind not in MANOEUVRE_TYPES:
        raise ParameterError(file, f"{prefix}type", f"unknown manoeuvre type {kind!r}; known: {known}")
    params_cls, shape_cls = MANOEUVRE_TYPES[kind]
    data = {key: value for key, value in mapping.items() if key != "type"}
    if shape_cls is Table:
        return Table(_table_params(data, file, mode, prefix))
    if mode == "angle":
        for key, default in getattr(params_cls, "ANGLE_MODE_DEFAULTS", {}).items():
            data.setdefault(key, default)
    _resolve_command_units(params_cls, data, file, mode, prefix)
    params = load_section(params_cls, data, file, prefix)
    return shape_cls(params)


def _table_params(data: Mapping[str, Any], file: str, mode: str, prefix: str) -> TableParams:
    """The ``time`` and ``value`` lists of a table manoeuvre, checked as the speed table's."""
    times, values = parse_breakpoints(data, "value", MODE_UNITS[mode][0], Bounds(), file, prefix)
    return TableParams(time=tuple(times), value=tuple(values))


def _resolve_command_units(params_cls: type, data: dict[str, Any], file: str, mode: str, prefix: str) -> None:
    """Replace command-valued entries by bare SI numbers after checking them in the mode's unit."""
    command_unit, rate_unit = MODE_UNITS[mode]
    for f in fields(params_cls):
        unit = f.metadata.get("unit")
        if f.name not in data or unit not in (COMMAND_UNIT, COMMAND_RATE_UNIT):
            continue
        expected = command_unit if unit == COMMAND_UNIT else rate_unit
        try:
            data[f.name] = parse_quantity(data[f.name], expected, f.metadata["bounds"], file, f"{prefix}{f.name}")
        except ParameterError as exc:
            raise ParameterError(exc.file, exc.key,
                                 f"{exc.reason} (in {mode} mode the command is {MODE_MEANING[mode]})") from None


__all__ = [
    "COMMAND_RATE_UNIT", "COMMAND_UNIT", "Chirp", "ChirpParams", "Constant", "ConstantParams", "MANOEUVRE_TYPES",
    "MODE_UNITS", "Manoeuvre", "NoSteer", "NoSteerParams", "Ramp", "RampParams", "SIS_STEER_RATE", "Sine",
    "SineParams", "SineWithDwell", "SineWithDwellParams", "SlowlyIncreasingSteer", "SlowlyIncreasingSteerParams",
    "Step", "StepParams", "Table", "TableParams", "Weave", "WeaveParams", "make_manoeuvre",
]
