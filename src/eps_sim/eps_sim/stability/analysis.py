"""Eigenvalues versus speed, the critical speed, stability maps and the full report.

* :func:`linear_model` builds the linearised car at one speed (analytic or numerical continuous
  A, optionally with a Padé delay, or the sampled lockstep map).
* :func:`spectral_abscissa` is max Re(s); the car is asymptotically stable iff it is < 0.
* :func:`critical_speed` brackets a sign change of the spectral abscissa on a speed grid and
  refines it with :func:`scipy.optimize.brentq` (the abscissa is continuous in the speed, though
  not smooth where two branches cross, which brentq does not need); the mode that crosses the
  imaginary axis is returned with its shape.
* :func:`stability_map` evaluates the abscissa over speed x one parameter (assist gain, handwheel
  damping B_h or torsion-bar stiffness K_s), the parameter value on the stability boundary at
  each speed and the critical speed(s) at each parameter value (both refined with brentq).
* :func:`analyse_stability` puts it all together with both Lyapunov tests (lyapunov.py).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
from scipy.optimize import brentq

from ..control import AssistParams
from ..params.vehicle import VehicleParams
from .assemble import assemble_analytic
from .discrete import assemble_discrete
from .errors import StabilityError
from .gains import ControllerGains, resolve_gains
from .jacobian import assemble_numerical
from .lyapunov import ExactLyapunovResult, SeedLyapunovResult, exact_lyapunov_test, seed_lyapunov_test
from .model import LinearModel, check_speed
from .modes import Mode, least_damped, modes_of
from .options import MAP_PARAMETERS, StabilityOptions

Controller = AssistParams | ControllerGains | None


#: |spectral abscissa| below this (1/s) counts as on the margin (e.g. a free-rotation zero eigenvalue).
MARGIN_TOLERANCE = 1e-9


def linear_model(vehicle: VehicleParams, controller: Controller, speed: float,
                 options: StabilityOptions | None = None) -> LinearModel:
    """The linearised car at ``speed`` (m/s) per ``options``; StabilityError for unusable input."""
    options = options or StabilityOptions()
    speed = check_speed(speed)
    try:
        if options.delay == "discrete":
            gains = resolve_gains(controller, speed, options.operating_torque, options.boost_gain)
            return assemble_discrete(vehicle, gains, speed, options)
        if options.method == "numerical":
            return assemble_numerical(vehicle, controller, speed, options)
        gains = resolve_gains(controller, speed, options.operating_torque, options.boost_gain)
        return assemble_analytic(vehicle, gains, speed, options)
    except StabilityError:
        raise
    except (ValueError, ZeroDivisionError, FloatingPointError, np.linalg.LinAlgError, OverflowError) as exc:
        raise StabilityError(f"cannot linearise the model at {speed:g} m/s: {exc}") from None


def spectral_abscissa(vehicle: VehicleParams, controller: Controller, speed: float,
                      options: StabilityOptions | None = None) -> float:
    """max Re(s) of the linearised car at ``speed`` (1/s)."""
    return linear_model(vehicle, controller, speed, options).spectral_abscissa()


@dataclass(frozen=True)
class CriticalSpeed:
    """Where the spectral abscissa crosses zero, and the mode that crosses."""

    speed: float                        #: m/s
    bracket: tuple[float, float]        #: grid speeds around it
    loses_stability_with_speed: bool    #: stable below, unstable above
    mode: Mode                          #: the crossing mode at the critical speed

    def to_dict(self) -> dict[str, object]:
        return {"speed": self.speed, "bracket": list(self.bracket),
                "loses_stability_with_speed": self.loses_stability_with_speed, "mode": self.mode.to_dict()}


def _sign_changes(xs: Sequence[float], ys: Sequence[float]) -> list[tuple[int, int]]:
    """Index pairs (i, i+1) where ys changes sign, ignoring values within MARGIN_TOLERANCE of 0."""
    pairs = []
    for i in range(len(xs) - 1):
        y0, y1 = ys[i], ys[i + 1]
        if abs(y0) > MARGIN_TOLERANCE and abs(y1) > MARGIN_TOLERANCE and (y0 < 0.0) != (y1 < 0.0):
            pairs.append((i, i + 1))
    return pairs


def _refine(function: Callable[[float], float], low: float, high: float) -> float:
    return float(brentq(function, low, high, xtol=1e-13, rtol=4.0 * np.finfo(float).eps, maxiter=200))


def critical_speeds(vehicle: VehicleParams, controller: Controller, options: StabilityOptions | None = None,
                    speed_range: tuple[float, float] = (1.0, 80.0), samples: int = 160,
                    grid: Sequence[float] | None = None) -> list[CriticalSpeed]:
    """Every crossing of the spectral abscissa through zero in ``speed_range`` (or on ``grid``)."""
    options = options or StabilityOptions()
    if grid is None:
        low, high = (check_speed(s) for s in speed_range)
        if not high > low:
            raise StabilityError(f"speed range must have low < high (got {speed_range!r})")
        if samples < 2:
            raise StabilityError(f"samples must be >= 2 (got {samples!r})")
        grid = list(np.linspace(low, high, samples))
    speeds = sorted(check_speed(s) for s in grid)

    def abscissa(speed: float) -> float:
        return spectral_abscissa(vehicle, controller, speed, options)

    values = [abscissa(s) for s in speeds]
    found = []
    for i, j in _sign_changes(speeds, values):
        speed = _refine(abscissa, speeds[i], speeds[j])
        model = linear_model(vehicle, controller, speed, options)
        crossing = min(modes_of(model), key=lambda m: abs(m.eigenvalue.real))
        found.append(CriticalSpeed(speed, (speeds[i], speeds[j]), values[i] < 0.0, crossing))
    return found


def critical_speed(vehicle: VehicleParams, controller: Controller, options: StabilityOptions | None = None,
                   speed_range: tuple[float, float] = (1.0, 80.0), samples: int = 160) -> CriticalSpeed | None:
    """The lowest speed in ``speed_range`` where the car loses (or regains) stability; None if none.

    The spectral abscissa is sampled at ``samples`` speeds and each sign change refined with brentq.
    """
    found = critical_speeds(vehicle, controller, options, speed_range, samples)
    return found[0] if found else None


# ---------------------------------------------------------------------------------------- maps
@dataclass(frozen=True)
class StabilityMap:
    """Spectral abscissa over speed x one parameter, and the boundary value at each speed."""

    parameter: str                       #: 'assist' | 'damping' | 'stiffness'
    symbol: str
    unit: str
    speeds: tuple[float, ...]
    values: tuple[float, ...]
    abscissa: np.ndarray                 #: shape (len(values), len(speeds)), 1/s
    damping: np.ndarray                  #: least damping ratio, same shape
    boundary: tuple[tuple[float, tuple[float, ...]], ...]  #: (speed, parameter values where abscissa = 0)
    critical: tuple[tuple[float, tuple[float, ...]], ...]  #: (parameter value, critical speeds along speed)
    nominal: float | None                #: the parameter's value in the analysed set (None: no nominal)

    def to_dict(self) -> dict[str, object]:
        return {"parameter": self.parameter, "symbol": self.symbol, "unit": self.unit, "speeds": list(self.speeds),
                "values": list(self.values), "spectral_abscissa": self.abscissa.tolist(),
                "least_damping_ratio": self.damping.tolist(),
                "boundary": [{"speed": s, "values": list(v)} for s, v in self.boundary],
                "critical_speeds": [{"value": p, "speeds": list(v)} for p, v in self.critical], "nominal": self.nominal}


def _with_parameter(vehicle: VehicleParams, controller: Controller, options: StabilityOptions, parameter: str,
                    value: float) -> tuple[VehicleParams, Controller, StabilityOptions]:
    steering = vehicle.steering
    if parameter == "damping":
        return dataclasses.replace(vehicle, steering=dataclasses.replace(steering, handwheel_damping=value)), \
            controller, options
    if parameter == "stiffness":
        return dataclasses.replace(vehicle, steering=dataclasses.replace(steering, torsion_bar_stiffness=value)), \
            controller, options
    if parameter == "assist":
        if controller is None or (isinstance(controller, AssistParams) and controller.mode == "none"):
            return vehicle, ControllerGains.linear_boost(value), options
        return vehicle, controller, dataclasses.replace(options, boost_gain=value)
    raise StabilityError(f"map parameter must be one of {', '.join(MAP_PARAMETERS)} (got {parameter!r})")


def nominal_value(vehicle: VehicleParams, controller: Controller, options: StabilityOptions, parameter: str,
                  speed: float) -> float | None:
    """The parameter's value in the analysed configuration (assist: the boost slope at ``speed``)."""
    if parameter == "damping":
        return vehicle.steering.handwheel_damping
    if parameter == "stiffness":
        return vehicle.steering.torsion_bar_stiffness
    gains = resolve_gains(controller, speed, options.operating_torque, options.boost_gain)
    return gains.boost if gains is not None else None


def stability_map(vehicle: VehicleParams, controller: Controller, options: StabilityOptions | None,
                  speeds: Sequence[float], parameter: str, values: Sequence[float] | None = None) -> StabilityMap:
    """Spectral abscissa on the grid speeds x ``values`` of ``parameter`` (MAP_PARAMETERS gives defaults)."""
    options = options or StabilityOptions()
    if parameter not in MAP_PARAMETERS:
        raise StabilityError(f"map parameter must be one of {', '.join(MAP_PARAMETERS)} (got {parameter!r})")
    symbol, unit, (low, high, count) = MAP_PARAMETERS[parameter]
    grid = [float(v) for v in (values if values is not None else np.linspace(low, high, count))]
    if not grid or not all(math.isfinite(v) for v in grid):
        raise StabilityError(f"map values of {parameter} must be finite numbers")
    speeds_checked = [check_speed(s) for s in speeds]
    table = np.empty((len(grid), len(speeds_checked)))
    damping = np.empty_like(table)
    for i, value in enumerate(grid):
        v, c, o = _with_parameter(vehicle, controller, options, parameter, value)
        for j, speed in enumerate(speeds_checked):
            model = linear_model(v, c, speed, o)
            table[i, j] = model.spectral_abscissa()
            damping[i, j] = least_damped(modes_of(model)).damping_ratio
    boundary = []
    for j, speed in enumerate(speeds_checked):
        def along(value: float, speed: float = speed) -> float:
            v, c, o = _with_parameter(vehicle, controller, options, parameter, value)
            return spectral_abscissa(v, c, speed, o)
        crossings = tuple(_refine(along, grid[a], grid[b]) for a, b in _sign_changes(grid, list(table[:, j])))
        boundary.append((speed, crossings))
    critical = []
    for i, value in enumerate(grid):
        v, c, o = _with_parameter(vehicle, controller, options, parameter, value)

        def along_speed(speed: float, v: VehicleParams = v, c: Controller = c, o: StabilityOptions = o) -> float:
            return spectral_abscissa(v, c, speed, o)
        crossings = tuple(_refine(along_speed, speeds_checked[a], speeds_checked[b])
                          for a, b in _sign_changes(speeds_checked, list(table[i, :])))
        critical.append((value, crossings))
    nominal = nominal_value(vehicle, controller, options, parameter, speeds_checked[0])
    return StabilityMap(parameter, symbol, unit, tuple(speeds_checked), tuple(grid), table, damping, tuple(boundary),
                        tuple(critical), nominal)


# -------------------------------------------------------------------------------------- report
@dataclass(frozen=True)
class SpeedPoint:
    """The analysis at one speed."""

    speed: float
    spectral_abscissa: float
    stable: bool
    modes: list[Mode]
    seed_lyapunov: SeedLyapunovResult | None
    exact_lyapunov: ExactLyapunovResult | None

    @property
    def least_damped(self) -> Mode:
        return least_damped(self.modes)

    def to_dict(self) -> dict[str, object]:
        return {"speed": self.speed, "spectral_abscissa": self.spectral_abscissa, "stable": self.stable,
                "least_damped_mode": self.least_damped.name, "least_damping_ratio": self.least_damped.damping_ratio,
                "modes": [m.to_dict() for m in self.modes],
                "lyapunov_seed": self.seed_lyapunov.to_dict() if self.seed_lyapunov else None,
                "lyapunov_exact": self.exact_lyapunov.to_dict() if self.exact_lyapunov else None}


def speed_intervals(speeds: Sequence[float], flags: Sequence[bool]) -> list[tuple[float, float]]:
    """Maximal runs of grid speeds where ``flags`` holds, as (first, last) speed pairs."""
    runs: list[tuple[float, float]] = []
    start = None
    for i, (speed, flag) in enumerate(zip(speeds, flags)):
        if flag and start is None:
            start = speed
        if start is not None and (not flag or i == len(speeds) - 1):
            runs.append((start, speed if flag else speeds[i - 1]))
            start = None
    return runs


def analyse_stability(vehicle: VehicleParams, controller_params: Controller, speeds: Sequence[float],
                      options: StabilityOptions | None = None, *, maps: Sequence[str] = (),
                      map_values: dict[str, Sequence[float]] | None = None, lyapunov: bool = True,
                      reference_critical_speed: float | None = None) -> "StabilityReport":
    """Eigenvalues, critical speed(s), Lyapunov tests and maps of the linearised car over ``speeds``.

    ``controller_params``: a controller file (:class:`AssistParams`), gains
    (:class:`ControllerGains`) or None for manual steering. ``maps``: any of 'assist', 'damping',
    'stiffness'. ``reference_critical_speed``: a published value to print next to ours (e.g. 33.14
    m/s for seed 001).
    """
    from .report import StabilityReport  # report imports this module's dataclasses

    options = options or StabilityOptions()
    grid = sorted(check_speed(s) for s in speeds)
    if len(grid) < 1:
        raise StabilityError("speeds must hold at least one speed")
    points = []
    for speed in grid:
        model = linear_model(vehicle, controller_params, speed, options)
        abscissa = model.spectral_abscissa()
        points.append(SpeedPoint(
            speed=speed, spectral_abscissa=abscissa, stable=abscissa < -MARGIN_TOLERANCE, modes=modes_of(model),
            seed_lyapunov=seed_lyapunov_test(model) if lyapunov else None,
            exact_lyapunov=exact_lyapunov_test(model) if lyapunov else None))
        state_names = model.state_names
    crossings = critical_speeds(vehicle, controller_params, options, grid=grid) if len(grid) > 1 else []
    built_maps = [stability_map(vehicle, controller_params, options, grid, name,
                                (map_values or {}).get(name)) for name in maps]
    gains = resolve_gains(controller_params, grid[0], options.operating_torque, options.boost_gain)
    controller_name = ("manual" if gains is None else gains.name)
    return StabilityReport(vehicle_name=vehicle.name, controller_name=controller_name, options=options,
                           state_names=state_names, points=points, critical_speeds=crossings, maps=built_maps,
                           reference_critical_speed=reference_critical_speed)


__all__ = ["CriticalSpeed", "MAP_PARAMETERS", "MARGIN_TOLERANCE", "SpeedPoint", "StabilityMap", "analyse_stability",
           "critical_speed", "critical_speeds", "linear_model", "nominal_value", "spectral_abscissa",
           "speed_intervals", "stability_map"]
