"""The vehicle body as a lockstep part: road-wheel angle and speed -> body motion and tyre loads."""
from __future__ import annotations

import dataclasses
from functools import partial
from typing import Callable, Optional

from .. import paths
from ..faults import vehicle_faults
from ..models.tyres import make_axle_tyres
from ..models.vehicle import VehicleBody
from ..models.vehicle.longitudinal import LongitudinalModel
from ..params.vehicle import VehicleParams
from ..scenario import Scenario


def build_tyres(vehicle: VehicleParams, tyre_model: str, stiffness_scale: tuple[float, float] = (1.0, 1.0)):
    """(front, rear) axle tyres for ``tyre_model`` (one of eps_sim.params.vehicle.TYRE_MODELS), their
    cornering stiffness times ``stiffness_scale`` (front, rear)."""
    chosen = vehicle if vehicle.tyres.model == tyre_model else \
        dataclasses.replace(vehicle, tyres=dataclasses.replace(vehicle.tyres, model=tyre_model))
    return make_axle_tyres(chosen, paths.config_dir(), stiffness_scale)


def longitudinal_model(scenario: Scenario, front_tyre=None, rear_tyre=None) -> LongitudinalModel | None:
    """The longitudinal DOF of ``scenario``: on when its driver has a ``longitudinal`` command, with the
    vehicle file's ``longitudinal`` section (its defaults without one) and the axle tyres of its
    nonlinear model (a linear model's tyres have no friction limit); None: the speed is prescribed."""
    from ..driver import make_driver_config
    if make_driver_config(scenario.driver, str(scenario.path)).longitudinal is None:
        return None
    tyres = (None, None) if scenario.model.linear else (front_tyre, rear_tyre)
    return LongitudinalModel.from_params(scenario.vehicle.body, scenario.vehicle.longitudinal, *tyres)


def with_stiffness_scaled(vehicle: VehicleParams, stiffness_scale: tuple[float, float]) -> VehicleParams:
    """``vehicle`` with its axle cornering stiffnesses (those the linear models use) times ``stiffness_scale``."""
    front, rear = stiffness_scale
    tyres = vehicle.tyres
    return dataclasses.replace(vehicle, tyres=dataclasses.replace(
        tyres, front_cornering_stiffness=tyres.front_cornering_stiffness * front,
        rear_cornering_stiffness=tyres.rear_cornering_stiffness * rear))


class VehiclePart:
    """Inputs (step k-1): road-wheel angle (plant) and speed (driver), or with the longitudinal DOF (the
    driver's ``longitudinal``) the longitudinal force instead of the speed. Outputs: attributes of ``body``
    (its ``speed_signal``: the vehicle-speed signal the EPS reads, faulted by a speed-signal fault)."""

    OUTPUTS = ("x", "y", "psi", "speed", "speed_signal", "v", "r", "phi", "phi_dot", "beta", "a_y", "alpha_f",
               "alpha_r", "F_yf", "F_yr", "M_zf", "M_zr", "steering_axis_moment", "understeer_angle",
               "a_x", "F_xf", "F_xr", "F_zf", "F_zr")
    #: What a conditional start of a tyre fault can name: the vehicle's outputs.
    CONDITION_SIGNALS = tuple(f"vehicle.{output}" for output in OUTPUTS)
    #: Steps of a prescribed speed a linear body is prepared for at a time (:meth:`_step_prepared`)
    PREPARED_STEPS = 1024

    def __init__(self, scenario: Scenario, initial_speed: float,
                 speed_forecast: Optional[Callable[[int, int], Optional[list[float]]]] = None) -> None:
        """``speed_forecast(first, count)``: the driver's speed commands of those steps, or None
        (eps_sim.driver.Driver.commanded_speeds): a linear body then prepares the ZOH matrices of the
        coming steps' speeds ahead, many at a time (no effect on the results)."""
        self._vehicle, self._tyre_model = scenario.vehicle, scenario.tyre_model
        front, rear = build_tyres(scenario.vehicle, scenario.tyre_model)
        #: the longitudinal DOF (the driver commands a force; the speed is the body's state), or None
        self.longitudinal = longitudinal_model(scenario, front, rear)
        self.body = VehicleBody(scenario.vehicle, scenario.model.dof, scenario.model.linear, front, rear,
                                scenario.timing.dt, self.longitudinal)
        self.road_wheel_angle = 0.0
        self.speed = initial_speed
        self.longitudinal_force = 0.0
        self.body.reset()
        self.body.speed = self.body.speed_signal = initial_speed  # step-0 outputs: the driver's initial speed
        self._body_step = self.body.stepper  # the body's bound step variant
        self._second_input = "longitudinal_force" if self.longitudinal is not None else "speed"
        if self.longitudinal is not None:
            self.step = self._step_longitudinal     # type: ignore[method-assign]
        self.body.prepare(initial_speed)  # the first step's set-up (discretisation at this speed), done now
        # the scenario's tyre faults (eps_sim.faults); None without them
        self.faults = vehicle_faults(scenario.faults, scenario.timing.dt)
        if self.faults is not None:
            self.faults.schedule.read_conditions_with(self.condition_reader)
            self.step = self._step_faulted          # type: ignore[method-assign]  (the plain one has no checks)
        elif (self.body.linear and self.longitudinal is None and speed_forecast is not None
              and speed_forecast(0, 1) is not None):
            self._speed_forecast = speed_forecast
            self._prepared_until = 0
            self.step = self._step_prepared         # type: ignore[method-assign]

    @property
    def unread_inputs(self) -> tuple[str, ...]:
        """The input slot ``step`` never reads: the driver's speed with the longitudinal DOF (the speed is
        the body's), else the longitudinal force."""
        return ("speed",) if self.longitudinal is not None else ("longitudinal_force",)

    def step(self, k: int) -> None:
        """Step k: the body over [t_k-1, t_k] with the road-wheel angle and speed of step k-1 held (a
        scenario with vehicle faults steps :meth:`_step_faulted` instead)."""
        self._body_step(self.road_wheel_angle, self.speed)

    def _step_prepared(self, k: int) -> None:
        """:meth:`step` with a prescribed speed that changes: the body prepared ahead for the speeds of the
        next PREPARED_STEPS steps (one evaluation on arrays over them, VehicleBody.prepare_speeds), where
        a speed new at every step (a ramp, a recorded drive) cost a linearisation a step."""
        if k >= self._prepared_until:
            # the speed of step k is the driver's command of step k - 1
            self.body.prepare_speeds(self._speed_forecast(k - 1, self.PREPARED_STEPS))
            self._prepared_until = k + self.PREPARED_STEPS - 1
        self._body_step(self.road_wheel_angle, self.speed)

    def _step_longitudinal(self, k: int) -> None:
        """Step k with the longitudinal DOF: the road-wheel angle and longitudinal force of step k-1 held."""
        self._body_step(self.road_wheel_angle, self.longitudinal_force)

    def _step_faulted(self, k: int) -> None:
        """Step k with the active faults: the tyres' cornering stiffness they change and the speed signal
        they report (the faults are None while the start settles)."""
        faults = self.faults
        second = getattr(self, self._second_input)     # the speed, or the longitudinal DOF's force
        if faults is None:
            self._body_step(self.road_wheel_angle, second)
            return
        schedule = faults.schedule
        if schedule.watching:
            schedule.watch(k)
        if k >= schedule.next_change and faults.enter(k, self.body.speed_signal):
            scale = faults.stiffness_scale
            self.body.change_parameters(with_stiffness_scaled(self._vehicle, scale),
                                        *build_tyres(self._vehicle, self._tyre_model, scale))
            self._body_step = self.body.stepper
        self._body_step(self.road_wheel_angle, second)
        if faults.speed_signal is not None:
            self.body.speed_signal = faults.speed_signal

    def condition_reader(self, signal: str):
        """A function of no arguments giving the present value of a signal a conditional start names
        (CONDITION_SIGNALS): at step k's start, the body's output of step k - 1."""
        return partial(getattr, self.body, signal.split(".")[1])
