"""Scenario files: which car, which models, which controller, which manoeuvre, how long.

A scenario YAML (``config/scenarios/*.yaml``) names its vehicle and controller files and
carries the driver's manoeuvre; `eps-sim batch`, `eps-sim run` and the nodes all read the
same file, so a run is reproducible from it alone. Format::

    format: eps_sim/scenario/1
    name: step_steer
    vehicle: vehicles/seed000_luo2020.yaml       # relative to this file or to config/
    controller: controllers/column_eps_default.yaml
    model: {dof: roll3dof, linear: false, tyre_model: brush}   # tyre_model optional
    timing: {dt: 0.001, duration: 6.0}
    driver: {mode: angle, speed: {...}, manoeuvre: {...}}     # see eps_sim.driver
    lockstep: {timeout: 10.0, startup_timeout: 30.0, on_timeout: error,     # the defaults
               transport: best_effort, repair_after: 0.1, cpu: none, sched_batch: true,
               composition: single}
    initial: {steady_state: true}      # optional; or states: {vehicle: {r: 0.1}, steering: {theta_c: 0.2}}

``initial`` (default: at rest in straight running, every state zero): ``steady_state: true`` starts
in the steady state of the inputs of t = 0 held (the run's first steps are then already steady), or
``vehicle`` and ``steering`` give states by name, in SI units (rad, rad/s, m, A): the body's
(``v``, ``r``, and ``phi``, ``phi_dot`` for the 3-DOF body; the pose ``x``, ``y``, ``psi``) and the
column's (its state names for the driver's mode and the motor: ``theta_h``, ``omega_h`` in torque
mode, ``theta_c``, ``omega_c``, ``motor_current`` with a voltage-driven motor with inductance).
A state not given is zero. See :class:`InitialState`; eps_sim.batch.engine.build_parts applies it.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Callable, TypeVar

from . import paths
from .control.assist import (INERTIA_GAIN_KEY, AssistParams, assist_params_from_mapping,
                             inertia_compensation_violation, load_assist_params)
from .driver.driver import make_driver_config, parameter_sets as driver_parameter_sets
from .params import overrides
from .params.errors import ParameterError
from .params.references import referenced_file
from .params.schema import choice, flag, load_section, quantity
from .params.vehicle import TYRE_MODELS, VehicleParams, vehicle_from_mapping, with_magic_formula_file
from .params.yamlfile import optional_mapping, read_mapping, read_yaml

T = TypeVar("T")

SCENARIO_FORMAT = "eps_sim/scenario/1"
#: What ``controller: none`` means.
MANUAL_CONTROLLER = "controllers/manual.yaml"
#: The parameter-name prefixes of the files' values (see :func:`load_scenario`).
OVERRIDE_PREFIXES = ("vehicle.", "controller.", "driver.", "faults.")
TOP_LEVEL_KEYS = {"format", "name", "description", "vehicle", "controller", "model", "timing", "driver",
                  "lockstep", "record", "parameters", "initial", "faults"}


@dataclass(frozen=True, kw_only=True)
class ModelChoice:
    """Which vehicle model the body runs."""

    dof: str = choice(("bicycle", "roll3dof"), "2-DOF bicycle or 3-DOF lateral/yaw/roll", default="roll3dof")
    linear: bool = flag("linear model (exact discretisation, linear tyres) or nonlinear (RK4, any tyre)",
                        default=True)
    tyre_model: str = choice(("vehicle", *TYRE_MODELS),
                             "tyre model of the nonlinear body; 'vehicle' = the vehicle file's choice",
                             default="vehicle")


@dataclass(frozen=True, kw_only=True)
class Timing:
    """The lockstep clock."""

    dt: float = quantity("s", "lockstep step (sim time per /clock tick)", gt=0, le=0.1, default=0.001)
    duration: float = quantity("s", "simulated time to run", gt=0, le=3600.0)

    @property
    def dt_ns(self) -> int:
        """dt in integer nanoseconds; all step times are k * dt_ns, never accumulated floats."""
        return round(self.dt * 1e9)

    @property
    def steps(self) -> int:
        return int(round(self.duration / self.dt))


@dataclass(frozen=True, kw_only=True)
class LockstepOptions:
    """How sim_clock waits for the participants."""

    timeout: float = quantity("s", "wall time to wait for a participant's step output", gt=0, default=10.0)
    startup_timeout: float = quantity(
        "s", "wall time to wait for the step-0 handshake (it includes late DDS discovery between nodes that "
        "just started; the effective limit is the larger of this and timeout)", gt=0, default=30.0)
    on_timeout: str = choice(("error", "wait"), "stop with an error, or report and keep waiting", default="error")
    transport: str = choice(
        ("best_effort", "reliable"),
        "how lockstep samples reach participants and sim_clock: best_effort readers, a lost sample repaired by "
        "sim_clock repeating the stalled tick (every participant must answer a repeated tick by re-sending its "
        "last two steps' outputs; eps_sim's nodes do), or reliable readers everywhere (for participants that "
        "cannot answer repeated ticks; slower)", default="best_effort")
    repair_after: float = quantity(
        "s", "best_effort transport: wall time a step may stay incomplete before sim_clock repeats its tick "
        "(again every repair_after while it stays incomplete)", gt=0, default=0.1)
    cpu: str = choice(
        ("auto", "none"),
        "eps-sim run: 'none' leaves placement to the OS scheduler; 'auto' puts sim_clock and every participant "
        "on ONE CPU (the last one the launcher may use) and the recorder on the others, when there are at least "
        "two (composition single: the one process on that CPU). The environment variable EPS_SIM_CPUS (a CPU "
        "list), if set, wins", default="none")
    sched_batch: bool = flag(
        "eps-sim run: run sim_clock and the participants under SCHED_BATCH (no wake-up preemption: a publish "
        "is not interrupted by the reader it wakes). Faster on a machine the simulator has to itself, slower "
        "against other CPU-bound work on the same CPU", default=True)
    composition: str = choice(
        ("processes", "single"),
        "eps-sim run: 'single' starts the built-in nodes as separate nodes of ONE process "
        "(eps_sim.nodes.composed: one rclpy context, one wait-set loop, samples between its nodes handed over "
        "in-process; 3-5x faster); 'processes' starts every "
        "built-in node as its own OS process (to watch, profile, debug or pause one node alone); external "
        "participants join over DDS either way", default="single")


#: The pose entries ``initial.vehicle`` may give besides the body's dynamic state.
POSE_NAMES = ("x", "y", "psi")


@dataclass(frozen=True)
class InitialState:
    """Where a run starts (the scenario's ``initial``; see the module doc): in the steady state of
    the inputs of t = 0, or in the given states (names -> SI values; a state not given is zero)."""

    steady_state: bool = False
    vehicle: Mapping[str, float] = field(default_factory=dict)
    steering: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Scenario:
    """A loaded, validated scenario with its resolved files.

    ``overrides`` are the parameter overrides it was loaded with (full names, e.g.
    ``vehicle.body.mass``), already applied to ``vehicle`` and ``driver`` and applied to the
    controller file by :meth:`controller_params`.
    """

    path: Path
    name: str
    description: str
    vehicle_path: Path
    vehicle: VehicleParams
    controller_path: Path | None
    model: ModelChoice
    timing: Timing
    driver: dict[str, Any]
    lockstep: LockstepOptions
    record: dict[str, Any] = field(default_factory=dict)
    raw: dict[str, Any] = field(default_factory=dict)
    overrides: dict[str, Any] = field(default_factory=dict)
    initial: InitialState = field(default_factory=InitialState)
    faults: tuple = ()          # eps_sim.faults.Fault: the ``faults`` section

    @property
    def tyre_model(self) -> str:
        if self.model.linear:
            return "linear"
        return self.vehicle.tyres.model if self.model.tyre_model == "vehicle" else self.model.tyre_model

    @property
    def controller_file(self) -> Path:
        """The controller file the run uses (``controllers/manual.yaml`` for ``controller: none``)."""
        return self.controller_path or paths.config_dir() / MANUAL_CONTROLLER

    def controller_params(self) -> AssistParams:
        """The controller's parameter set: its file with the ``controller.*`` overrides."""
        return _load_overridden_file(assist_params_from_mapping, self.controller_file,
                                     overrides.under(self.overrides, "controller."), "controller.")

    def parameter_sets(self) -> dict[str, Any]:
        """Every numeric parameter set of the run by the prefix of its parameter names:
        ``vehicle.body`` ... ``vehicle.steering`` (the sections the car has), ``controller``,
        ``driver.manoeuvre`` / ``driver.speed`` / ``driver.path`` (those the driver has)."""
        sets: dict[str, Any] = {f"vehicle.{f.name}": getattr(self.vehicle, f.name) for f in fields(VehicleParams)
                                if f.metadata.get("kind") == "section" and getattr(self.vehicle, f.name) is not None}
        sets["controller"] = self.controller_params()
        config = make_driver_config(self.driver, str(self.path))
        sets.update({f"driver.{name}": params for name, params in driver_parameter_sets(config).items()})
        if self.faults:
            from .faults import parameter_sets as fault_parameter_sets
            sets.update(fault_parameter_sets(self.faults))
        return sets


def write_variant(path: str | Path, directory: str | Path, *, file_name: str | None = None,
                  **sections: dict[str, Any]) -> Path:
    """Write a copy of scenario ``path`` into ``directory`` with keys of some sections changed,
    e.g. ``write_variant(p, tmp, lockstep={"transport": "reliable"})``; the vehicle and controller
    it names are written as resolved paths, so the copy loads from anywhere. Returns its path
    (``file_name`` in ``directory``, else a name made of the changes)."""
    import yaml
    path = Path(path)
    data = read_yaml(path)
    for key in ("vehicle", "controller"):
        if isinstance(data.get(key), str) and data[key] != "none":
            data[key] = str(paths.resolve(data[key], path).resolve())
    tag = []
    for name, changes in sections.items():
        data.setdefault(name, {}).update(changes)
        tag += [f"{k}-{v}" for k, v in changes.items()]
    out = Path(directory) / (file_name or f"{path.stem}{''.join('_' + t for t in tag)}.yaml")
    out.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return out


def load_scenario(path: str | Path, parameter_overrides: Mapping[str, Any] | None = None) -> Scenario:
    """Read and validate a scenario file, the vehicle and controller files it names and its driver.

    ``parameter_overrides`` (full names under :data:`OVERRIDE_PREFIXES`, e.g. a node's
    ``vehicle.body.mass``) replace file values and go through the same loaders, cross-field
    checks included; a name that is no quantity of the run is refused. The scenario's own
    ``parameters`` (the same names, each a sourced entry as in the vehicle files: ``{value, unit,
    source, note}``) are applied the same way, under ``parameter_overrides``.
    """
    return ScenarioFile(path).load(parameter_overrides)


class ScenarioFile:
    """A scenario file read and checked once (with the files it names), and its scenario under any
    parameter overrides: ``ScenarioFile(path).load(overrides)`` is :func:`load_scenario`'s result, and
    a sweep's task loads its many variants from one (the files are not read and checked again)."""

    def __init__(self, path: str | Path) -> None:
        path = Path(path)
        data = read_mapping(path, TOP_LEVEL_KEYS)
        fmt = data.get("format", SCENARIO_FORMAT)
        if fmt != SCENARIO_FORMAT:
            raise ParameterError(path, "format", f"unsupported format {fmt!r}, expected {SCENARIO_FORMAT!r}")
        for key in ("name", "vehicle", "timing", "driver"):
            if key not in data:
                raise ParameterError(path, key, "missing")
        stated = _stated_parameters(data, path)
        vehicle_path = referenced_file(_text(data, "vehicle", path), path, "vehicle")
        controller_path = None
        if data.get("controller") not in (None, "none"):
            controller_path = referenced_file(_text(data, "controller", path), path, "controller")
        model = load_section(ModelChoice, optional_mapping(data, "model", path), path, "model.")
        timing = load_section(Timing, data["timing"], path, "timing.")
        if abs(timing.dt_ns - timing.dt * 1e9) > 1e-3:
            raise ParameterError(path, "timing.dt", "must be a whole number of nanoseconds")
        _check_whole_steps(timing, path)
        lockstep = load_section(LockstepOptions, optional_mapping(data, "lockstep", path), path, "lockstep.")
        driver = data["driver"]
        if not isinstance(driver, dict):
            raise ParameterError(path, "driver", "expected a mapping")
        record = optional_mapping(data, "record", path)

        initial = _load_initial(data.get("initial"), path)
        vehicle_data = read_yaml(vehicle_path)      # kept (only read): each variant's overrides apply to it
        vehicle = vehicle_from_mapping(vehicle_data, vehicle_path)
        scenario = Scenario(path=path, name=_text(data, "name", path), description=str(data.get("description", "")),
                            vehicle_path=vehicle_path, vehicle=vehicle, controller_path=controller_path, model=model,
                            timing=timing, driver=driver, lockstep=lockstep, record=record, raw=data, initial=initial)
        controller = load_assist_params(scenario.controller_file)
        plain_driver = make_driver_config(driver, str(path))
        parameter_sets = {"vehicle.": VehicleParams, "controller.": AssistParams,
                          **{f"driver.{name}.": type(params)
                             for name, params in driver_parameter_sets(plain_driver).items()}}
        plain_faults: tuple = ()
        if data.get("faults") is not None:        # the file's faults first: an error of the file names the file
            from .faults import load_faults, parameter_classes
            plain_faults = load_faults(data["faults"], path, timing.duration, controller.output)
            parameter_sets.update(parameter_classes(plain_faults))
        try:
            overrides.check_names(stated, parameter_sets)
        except ParameterError as exc:
            raise ParameterError(path, f"parameters.{exc.key}", exc.reason) from None
        self.path, self.data, self.stated, self.vehicle_data = path, data, stated, vehicle_data
        self.scenario, self.controller, self.plain_faults = scenario, controller, plain_faults
        self.parameter_sets = parameter_sets

    def load(self, parameter_overrides: Mapping[str, Any] | None = None) -> Scenario:
        """The scenario with ``parameter_overrides`` (see :func:`load_scenario`)."""
        scenario, controller, stated = self.scenario, self.controller, self.stated
        given = {**stated, **dict(parameter_overrides or {})}
        overrides.check_names(given, self.parameter_sets)
        if given:
            scenario, controller = _with_overrides(scenario, controller, self.vehicle_data, given, stated,
                                                   parameter_overrides or {})
        if scenario.tyre_model == "magic_formula":
            scenario = dataclasses.replace(scenario, vehicle=with_magic_formula_file(
                scenario.vehicle, scenario.vehicle_path, required=True))
        _check_controller_fits_steering(scenario, controller)
        _check_manoeuvre_starts_in_time(scenario)
        _check_initial_fits_the_model(scenario, controller)
        if self.plain_faults:
            faults = _faults_with_overrides(self.data["faults"], scenario, controller.output, given, stated,
                                            parameter_overrides or {})
            scenario = dataclasses.replace(scenario, faults=faults or self.plain_faults)
        return scenario


def _faults_with_overrides(section: list, scenario: Scenario, motor_mode: str, given: Mapping[str, Any],
                           stated: Mapping[str, Any], from_caller: Mapping[str, Any]) -> tuple | None:
    """The ``faults`` section loaded with the ``faults.<i>.<key>`` values of ``given`` (None: there are
    none); a refused value names the parameter (``faults.0.fraction``), and the scenario file for one
    the scenario's own ``parameters`` stated."""
    from .faults import load_faults, overridden_section
    updates = overrides.under(given, "faults.")
    if not updates:
        return None
    try:
        return load_faults(overridden_section(section, updates), scenario.path, scenario.timing.duration, motor_mode)
    except ParameterError as exc:
        key = exc.key.replace("[", ".").replace("]", "")          # faults[0].fraction -> faults.0.fraction
        if key in stated and key not in from_caller:
            raise ParameterError(scenario.path, f"parameters.{key}", exc.reason) from None
        reason = exc.reason
        if key not in given:    # a check across values (a start after the end): say which were given
            reason += " (given: " + ", ".join(f"faults.{k}:={v!r}" for k, v in sorted(updates.items())) + ")"
        raise ParameterError(f"{overrides.SOURCE} over {scenario.path}", key, reason) from None


def _load_initial(section: Any, path: Path) -> InitialState:
    """The ``initial`` section, its form checked (the names against the model: _check_initial_fits_the_model)."""
    if section is None:
        return InitialState()
    if not isinstance(section, Mapping):
        raise ParameterError(path, "initial", "expected a mapping: {steady_state: true} or {vehicle: {...}, "
                                              "steering: {...}}")
    unknown = sorted(set(section) - {"steady_state", "vehicle", "steering"})
    if unknown:
        raise ParameterError(path, f"initial.{unknown[0]}", "unknown key (known: steady_state, vehicle, steering)")
    steady = section.get("steady_state", False)
    if not isinstance(steady, bool):
        raise ParameterError(path, "initial.steady_state", f"must be true or false (got {steady!r})")
    states: dict[str, dict[str, float]] = {}
    for part in ("vehicle", "steering"):
        given = section.get(part)
        given = {} if given is None else given
        if not isinstance(given, Mapping):
            raise ParameterError(path, f"initial.{part}", "expected a mapping of state names to values (SI units)")
        states[part] = {}
        for name, value in given.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ParameterError(path, f"initial.{part}.{name}", f"must be a finite number in SI units "
                                                                     f"(got {value!r})")
            states[part][str(name)] = float(value)
    if steady and (states["vehicle"] or states["steering"]):
        raise ParameterError(path, "initial.steady_state", "give either steady_state or states, not both (the "
                                                           "steady state sets every state)")
    return InitialState(steady_state=steady, vehicle=states["vehicle"], steering=states["steering"])


def _check_initial_fits_the_model(scenario: Scenario, controller: AssistParams) -> None:
    """The ``initial`` states name states of the model the scenario runs, not inputs; a steady state
    needs inputs that can be held (an open-loop driver)."""
    initial, path = scenario.initial, scenario.path
    driver = make_driver_config(scenario.driver, str(path))
    if initial.steady_state and driver.closed_loop:
        raise ParameterError(path, "initial.steady_state", "the path-following driver's input depends on the "
                                                           "motion: there is no input of t = 0 to hold")
    from .models.vehicle.body import STATE_NAMES
    body_states = STATE_NAMES[scenario.model.dof]
    for name in initial.vehicle:
        if name == "speed":        # an input (prescribed), or with the longitudinal DOF a state started by driver.speed
            why = ("the longitudinal DOF starts at the driver's speed at t = 0: give it as driver.speed"
                   if driver.longitudinal is not None else
                   "the speed is the driver's input (driver.speed), not a state, without a driver.longitudinal command")
            raise ParameterError(path, "initial.vehicle.speed", why)
        if name not in body_states + POSE_NAMES:
            raise ParameterError(path, f"initial.vehicle.{name}", f"not a state of the {scenario.model.dof} body "
                                 f"(states: {', '.join(body_states + POSE_NAMES)})")
    if initial.steering:
        from .models.steering import SteeringColumn   # (the column's states depend on the driver's mode and the motor)
        rigid = driver.input == "road_wheel"
        column = SteeringColumn(scenario.vehicle.steering, scenario.timing.dt, handwheel_mode=driver.mode,
                                motor_mode=controller.output, rigid=rigid)
        names = () if rigid else column.state_names      # rigid: every angle is the driver's road-wheel angle
        for name in initial.steering:
            if name not in names:
                why = (" (in angle mode the handwheel is the driver's input)" if name in ("theta_h", "omega_h")
                       and driver.mode == "angle" else "")
                raise ParameterError(path, f"initial.steering.{name}", f"not a state of this column{why} (states: "
                                     f"{', '.join(names) or 'none: the steering is rigid'})")


def _load_overridden_file(build: Callable[[Any, Path], T], file: Path, updates: Mapping[str, Any],
                          name_prefix: str) -> T:
    """``build(data of file, file)``, then again with ``updates`` (keyed as in the file), if any.

    The plain build first, so that an error of the file itself names the file, not a parameter.
    """
    data = read_yaml(file)
    plain = build(data, file)
    if not updates:
        return plain
    return overrides.load_overridden(build, data, file, updates, name_prefix, name_prefix)


def _with_overrides(scenario: Scenario, controller: AssistParams, vehicle_data: Mapping[str, Any],
                    given: Mapping[str, Any], stated: Mapping[str, Any],
                    from_caller: Mapping[str, Any]) -> tuple[Scenario, AssistParams]:
    """The scenario with ``given`` applied, and its controller (see :func:`load_scenario`), from the
    file's ``scenario``, ``controller`` and the data of its vehicle file (only read); a value the
    scenario's own ``parameters`` stated (not the caller's) that a loader refuses names the scenario file."""
    vehicle_path, path, vehicle, driver = scenario.vehicle_path, scenario.path, scenario.vehicle, scenario.driver
    try:
        vehicle_updates = overrides.under(given, "vehicle.")
        if vehicle_updates:
            vehicle = overrides.load_overridden(vehicle_from_mapping, vehicle_data, vehicle_path,
                                                vehicle_updates, "vehicle.", "vehicle.")
        driver_updates = overrides.under(given, "driver.")
        overrides.load_overridden(lambda d, f: make_driver_config(d, str(f)), driver, path, driver_updates,
                                  "", "driver.")
        driver = overrides.apply(driver, driver_updates)
        scenario = dataclasses.replace(scenario, vehicle=vehicle, driver=driver, overrides=given)
        if overrides.under(given, "controller."):
            controller = scenario.controller_params()
    except ParameterError as exc:
        if exc.key in stated and exc.key not in from_caller:
            raise ParameterError(path, f"parameters.{exc.key}", exc.reason) from None
        raise
    return scenario, controller


def _stated_parameters(data: Mapping[str, Any], path: Path) -> dict[str, dict[str, Any]]:
    """The scenario's ``parameters``: dotted names under :data:`OVERRIDE_PREFIXES`, each a sourced
    entry ``{value, unit, source[, note]}`` that replaces the file's entry (its loader converts the
    unit and checks the value)."""
    stated = data.get("parameters")
    stated = {} if stated is None else stated
    if not isinstance(stated, Mapping):
        raise ParameterError(path, "parameters", "expected a mapping of parameter names to entries")
    for name, entry in stated.items():
        if not isinstance(name, str) or not name.startswith(OVERRIDE_PREFIXES):
            raise ParameterError(path, f"parameters.{name}",
                                 f"must start with one of {', '.join(OVERRIDE_PREFIXES)}")
        if not isinstance(entry, Mapping) or "value" not in entry:
            raise ParameterError(path, f"parameters.{name}", "expected an entry {value, unit, source}")
        if not entry.get("source"):
            raise ParameterError(path, f"parameters.{name}", "missing source (every value says where it comes from)")
    return dict(stated)


#: The most steps a run may have: an hour at 1 kHz (the longest duration at the default dt); a finer dt
#: then means a shorter run (the batch engine's log of the longest run is about 1.3 GB).
MOST_STEPS = 3_600_000


def _check_whole_steps(timing: Timing, path: Path) -> None:
    """The duration must be a whole number of steps (within 1e-9 relative): no silent rounding; and at
    most :data:`MOST_STEPS` of them."""
    steps = timing.duration / timing.dt
    if round(steps) < 1 or abs(steps - round(steps)) > 1e-9 * steps:
        raise ParameterError(path, "timing.duration", f"{timing.duration:g} s is not a whole number of steps of "
                                                      f"timing.dt = {timing.dt:g} s ({steps:.6g} steps)")
    if round(steps) > MOST_STEPS:
        raise ParameterError(path, "timing", f"{timing.duration:g} s in steps of {timing.dt:g} s is {steps:.6g} "
                                             f"steps; a run has at most {MOST_STEPS} (an hour at 1 kHz)")


def _refuse(scenario: Scenario, file: Path, key: str, reason: str, name: str, *prefixes: str) -> ParameterError:
    """A cross-check failure: of ``file`` and ``key``; or, when overrides under ``prefixes`` took
    part, of those parameters, keyed by the parameter ``name``."""
    given = {k: v for k, v in scenario.overrides.items() if k.startswith(prefixes)}
    if not given:
        return ParameterError(file, key, reason)
    if list(given) != [name]:
        reason += " (given: " + ", ".join(f"{k}:={v!r}" for k, v in sorted(given.items())) + ")"
    return ParameterError(f"{overrides.SOURCE} over {file}", name, reason)


def _check_controller_fits_steering(scenario: Scenario, controller: AssistParams) -> None:
    why = inertia_compensation_violation(controller, scenario.vehicle.steering)
    if why:
        raise _refuse(scenario, scenario.controller_file, INERTIA_GAIN_KEY,
                      f"{why} (steering of {scenario.vehicle_path})", f"controller.{INERTIA_GAIN_KEY}",
                      "controller.", "vehicle.steering.")


def _check_manoeuvre_starts_in_time(scenario: Scenario) -> None:
    manoeuvre = make_driver_config(scenario.driver, str(scenario.path)).manoeuvre
    start = getattr(manoeuvre.params, "start_time", None) if manoeuvre is not None else None
    if start is not None and start >= scenario.timing.duration:
        raise _refuse(scenario, scenario.path, "driver.manoeuvre.start_time",
                      f"{start:g} s is not before the end of the run (timing.duration = "
                      f"{scenario.timing.duration:g} s)", "driver.manoeuvre.start_time", "driver.manoeuvre.start_time")


def _text(data: dict[str, Any], key: str, path: Path) -> str:
    value = data[key]
    if not isinstance(value, str) or not value:
        raise ParameterError(path, key, f"must be a non-empty string (got {value!r})")
    return value
