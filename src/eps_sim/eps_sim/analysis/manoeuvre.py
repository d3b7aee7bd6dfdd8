"""What a run is: the driver's manoeuvre from the scenario the run carries (or an override).

The recorder stores the scenario YAML text in the bag's custom_data ('scenario'); its
``driver.manoeuvre.type`` selects the metrics (``step`` -> ISO 7401 step, ``chirp``/``sine`` ->
ISO 7401 frequency response, ``slowly_increasing``/``ramp`` -> ISO 4138, ``weave`` ->
ISO 13674-1, ``sine_with_dwell`` -> FMVSS 126). The manoeuvre object itself
(:func:`eps_sim.driver.make_manoeuvre`) gives start and completion times; a ``table`` speed
profile gives the plateaus of a constant-steer speed sweep (ISO 4138 constant steer angle).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Optional

from ..driver.manoeuvres import MANOEUVRE_TYPES, Manoeuvre
from .errors import AnalysisError

if TYPE_CHECKING:          # (signals imports numpy and the bag reader: not for eps-sim's argument parser)
    from .signals import RunSignals

#: manoeuvre type -> the metric family (section name in metrics.json) and its standard.
METRIC_FAMILY: dict[str, tuple[str, str]] = {
    "step": ("step_steer", "ISO 7401:2011 step input"),
    "chirp": ("frequency_response", "ISO 7401:2011 frequency response (swept sine)"),
    "sine": ("frequency_response", "ISO 7401:2011 continuous sinusoidal input"),
    "slowly_increasing": ("steady_state", "ISO 4138:2021 steer-angle ramp (quasi-steady)"),
    "ramp": ("steady_state", "ISO 4138:2021 steer-angle ramp (quasi-steady)"),
    "weave": ("weave", "ISO 13674-1:2010 on-centre weave"),
    "sine_with_dwell": ("sine_with_dwell", "FMVSS 126 sine with dwell (49 CFR 571.126 S5.2)"),
    "constant": ("steady_state_point", "ISO 4138:2021 constant steer angle"),
    "none": ("none", "-"),
    "path_following": ("lane_change", "ISO 3888 severe lane change (closed loop)"),
}
MANOEUVRE_CHOICES = tuple(MANOEUVRE_TYPES)


@dataclass(frozen=True)
class ManoeuvreInfo:
    """The run's manoeuvre: type, handwheel mode, timing, and speed plateaus (if a table)."""

    type: str
    mode: str = "angle"
    shape: Optional[Manoeuvre] = None
    start_time: Optional[float] = None
    completion_time: Optional[float] = None
    speed_plateaus: tuple[tuple[float, float, float], ...] = field(default=())   # (t_begin, t_end, speed)
    source: str = "scenario"
    #: a path driver's parameters (eps_sim.driver.lane_change: its course and standard), else None
    path: Optional[Any] = None

    @property
    def family(self) -> str:
        if self.path is not None:     # a course: the cones of a lane change, or the constant-radius circle
            from ..driver.lane_change import ConstantRadiusParams
            return "constant_radius" if isinstance(self.path, ConstantRadiusParams) else "lane_change"
        return METRIC_FAMILY.get(self.type, ("none", "-"))[0]

    @property
    def standard(self) -> str:
        if self.path is not None:
            return f"{self.path.STANDARD} (closed loop, eps_sim's path-following driver)"
        return METRIC_FAMILY.get(self.type, ("none", "-"))[1]

    def param(self, name: str, default: Any = None) -> Any:
        return getattr(getattr(self.shape, "params", None), name, default)


def manoeuvre_info(run: RunSignals, override: Optional[str] = None) -> ManoeuvreInfo:
    """The manoeuvre of ``run``; ``override`` (a manoeuvre type) wins over the scenario's."""
    if override is not None and override not in MANOEUVRE_TYPES:
        raise AnalysisError(f"unknown manoeuvre {override!r}; known: {', '.join(MANOEUVRE_TYPES)}")
    driver = (run.scenario or {}).get("driver")
    config = None
    if isinstance(driver, dict):
        from ..driver import make_driver_config
        from ..params.errors import ParameterError
        try:
            config = make_driver_config(driver, run.scenario_path or run.source)
        except (ParameterError, ValueError) as exc:
            if override is None:
                raise AnalysisError(f"{run.source}: the run's scenario has an invalid driver section ({exc}); "
                                    f"give --manoeuvre") from None
    plateaus = _plateaus(config.speed) if config is not None else ()
    shape = config.manoeuvre if config is not None else None
    if override is not None:
        same = shape is not None and shape.type_name == override
        return ManoeuvreInfo(type=override, mode=config.mode if config else "angle", shape=shape if same else None,
                             start_time=_start(shape) if same else None,
                             completion_time=shape.completion_time if same else None,
                             speed_plateaus=plateaus, source="--manoeuvre")
    if config is None:
        raise AnalysisError(f"{run.source}: the run carries no scenario, so its manoeuvre is unknown; "
                            f"give --manoeuvre ({', '.join(MANOEUVRE_TYPES)})")
    if shape is None:           # closed-loop path following (driver.path): no open-loop metric family
        return ManoeuvreInfo(type="path_following", mode=config.mode, speed_plateaus=plateaus, path=config.path)
    return ManoeuvreInfo(type=shape.type_name, mode=config.mode, shape=shape, start_time=_start(shape),
                         completion_time=shape.completion_time, speed_plateaus=plateaus)


def _start(shape: Optional[Manoeuvre]) -> Optional[float]:
    value = getattr(getattr(shape, "params", None), "start_time", None)
    return float(value) if value is not None else None


def _plateaus(speed: Any) -> tuple[tuple[float, float, float], ...]:
    """Constant-speed segments (t_begin, t_end, u) of a table speed profile."""
    times = getattr(speed, "times", None)
    speeds = getattr(speed, "speeds", None)
    if times is None or speeds is None:
        return ()
    out = []
    for i in range(len(times) - 1):
        if speeds[i] == speeds[i + 1] and times[i + 1] > times[i]:
            out.append((float(times[i]), float(times[i + 1]), float(speeds[i])))
    return tuple(out)
