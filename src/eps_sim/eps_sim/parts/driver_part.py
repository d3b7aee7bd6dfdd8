"""The driver as a lockstep part: manoeuvre or path-following driver -> handwheel command."""
from __future__ import annotations

from ..driver import Driver, DriverObservation, make_driver_config
from ..scenario import Scenario


class DriverPart:
    """Inputs (step k-1): vehicle pose/velocities and the measured handwheel angle/rate.

    Outputs: ``handwheel_angle`` [rad], ``handwheel_rate`` [rad/s], ``handwheel_torque``
    [N*m], ``speed`` [m/s], ``speed_rate`` [m/s^2] and ``mode`` ('angle' | 'torque').
    """

    OUTPUTS = ("handwheel_angle", "handwheel_rate", "handwheel_torque", "speed", "speed_rate")

    def __init__(self, scenario: Scenario) -> None:
        config = make_driver_config(scenario.driver, str(scenario.path))
        self.mode = config.mode
        self.driver = Driver(config, scenario.vehicle.steering.steering_ratio, scenario.timing.dt)
        self.obs = DriverObservation()  # input slots, filled by the gather phase
        self._take(self.driver.step(0, self.obs))

    def _take(self, cmd) -> None:
        self.handwheel_angle = cmd.handwheel_angle
        self.handwheel_rate = cmd.handwheel_rate
        self.handwheel_torque = cmd.handwheel_torque
        self.speed = cmd.speed
        self.speed_rate = cmd.speed_rate

    def step(self, k: int) -> None:
        self._take(self.driver.step(k, self.obs))
