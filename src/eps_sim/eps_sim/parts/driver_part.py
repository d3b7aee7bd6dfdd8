"""The driver as a lockstep part: manoeuvre or path-following driver -> handwheel command."""
from __future__ import annotations

import math

from ..driver import Driver, DriverObservation, make_driver_config
from ..scenario import Scenario


class DriverPart:
    """Inputs (step k-1): vehicle pose/velocities and the measured handwheel angle/rate.

    Outputs: ``handwheel_angle`` [rad], ``handwheel_rate`` [rad/s], ``handwheel_torque``
    [N*m], ``speed`` [m/s], ``speed_rate`` [m/s^2], ``longitudinal_force`` [N] (the longitudinal DOF's
    command, eps_sim.driver.longitudinal; NaN without it) and ``mode`` ('angle' | 'torque').
    """

    OUTPUTS = ("handwheel_angle", "handwheel_rate", "handwheel_torque", "speed", "speed_rate", "longitudinal_force")

    def __init__(self, scenario: Scenario) -> None:
        config = make_driver_config(scenario.driver, str(scenario.path))
        self.mode = config.mode
        self.driver = Driver(config, scenario.vehicle.steering.steering_ratio, scenario.timing.dt)
        self.obs = DriverObservation()  # input slots, filled by the gather phase
        # the part is its own command: Driver.step_into writes the five OUTPUTS onto it
        self._step_into = self.driver.step_into
        self.longitudinal = config.longitudinal
        self.longitudinal_force = math.nan
        self._dt = scenario.timing.dt
        if self.longitudinal is not None:   # F_x = scale * command (the mass for an acceleration command)
            self._force_scale = self.longitudinal.force_scale(scenario.vehicle.body.mass)
            self.step = self._step_with_longitudinal    # type: ignore[method-assign]
        self.step(0)

    @property
    def unread_inputs(self) -> tuple[str, ...]:
        """Input slots (on ``obs``) ``step`` never reads: all of them for an open-loop manoeuvre,
        which ignores the observation (its ROS node subscribes to no input either); none for a
        path-following driver. The batch engine's gather leaves these rows out."""
        return () if self.driver.config.closed_loop else DriverObservation.__slots__

    def step(self, k: int) -> None:
        """Step k: the driver's command from the observation of step k-1 (written onto the part)."""
        self._step_into(k, self.obs, self)

    def _step_with_longitudinal(self, k: int) -> None:
        """:meth:`step` and the longitudinal command of t = k dt, as a force."""
        self._step_into(k, self.obs, self)
        self.longitudinal_force = self._force_scale * self.longitudinal.value(k * self._dt)
