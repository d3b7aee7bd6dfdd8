"""The steering column / assist motor plant as a lockstep part."""
from __future__ import annotations

from ..driver import make_driver_config
from ..faults import faulted_command
from ..models.steering import SteeringColumn
from ..scenario import Scenario


class PlantPart:
    """Inputs (step k-1): handwheel command (torque, or angle and rate), motor command,
    steering-axis moment from the vehicle. With the driver's ``input: road_wheel`` the steering is
    rigid (SteeringColumn ``rigid``): the road-wheel angle is the driver's.

    Outputs: the column's angles, rates and torques (attributes of ``column``).
    """

    OUTPUTS = ("theta_h", "omega_h", "theta_c", "omega_c", "theta_m", "omega_m", "road_wheel_angle",
               "road_wheel_rate", "torsion_bar_torque", "handwheel_torque", "motor_current", "motor_voltage",
               "motor_torque", "assist_torque_column")

    def __init__(self, scenario: Scenario, handwheel_mode: str, motor_mode: str) -> None:
        rigid = make_driver_config(scenario.driver, str(scenario.path)).input == "road_wheel"
        self.column = SteeringColumn(scenario.vehicle.steering, scenario.timing.dt,
                                     handwheel_mode=handwheel_mode, motor_mode=motor_mode, rigid=rigid)
        self._column_step = self.column.stepper  # the column's bound step variant
        # the bus and power stage between the controller and the motor, with the scenario's faults
        # (eps_sim.faults); None without faults: the command as sent
        self.faults = faulted_command(scenario.faults, scenario.timing.dt)
        # input slots
        self.handwheel_input = 0.0
        self.handwheel_rate = 0.0
        self.motor_input = 0.0
        self.steering_axis_moment = 0.0

    @property
    def unread_inputs(self) -> tuple[str, ...]:
        """Input slots ``step`` never reads: the handwheel rate in torque mode (the handwheel is
        then a state of the column). The gather leaves these out (see DriverPart.unread_inputs)."""
        return ("handwheel_rate",) if self.column.handwheel_mode == "torque" else ()

    def step(self, k: int) -> None:
        """Step k: the column over [t_k-1, t_k] with the inputs of step k-1 held (the motor command
        as the faulted bus and power stage deliver it, if the scenario has faults)."""
        command = self.motor_input if self.faults is None else self.faults.command(k, self.motor_input)
        self._column_step(self.handwheel_input, self.handwheel_rate, command, self.steering_axis_moment)
