"""The steering column / assist motor plant as a lockstep part."""
from __future__ import annotations

from ..models.steering import SteeringColumn
from ..scenario import Scenario
from .stepcode import step_from_code


@step_from_code
class PlantPart:
    """Inputs (step k-1): handwheel command (torque, or angle and rate), motor command,
    steering-axis moment from the vehicle.

    Outputs: the column's angles, rates and torques (attributes of ``column``).
    """

    OUTPUTS = ("theta_h", "omega_h", "theta_c", "omega_c", "theta_m", "omega_m", "road_wheel_angle",
               "road_wheel_rate", "torsion_bar_torque", "handwheel_torque", "motor_current", "motor_voltage",
               "motor_torque", "assist_torque_column")

    def __init__(self, scenario: Scenario, handwheel_mode: str, motor_mode: str) -> None:
        self.column = SteeringColumn(scenario.vehicle.steering, scenario.timing.dt,
                                     handwheel_mode=handwheel_mode, motor_mode=motor_mode)
        self._column_step = self.column.stepper  # the column's bound step variant
        # input slots
        self.handwheel_input = 0.0
        self.handwheel_rate = 0.0
        self.motor_input = 0.0
        self.steering_axis_moment = 0.0

    @staticmethod
    def step_code(name: str) -> tuple[dict[str, str], list[str]]:
        """``step(k)`` as source, for the part bound to ``name`` (see :mod:`eps_sim.parts`)."""
        column_step = f"{name}_column_step"
        return ({column_step: f"{name}._column_step"},
                [f"{column_step}({name}.handwheel_input, {name}.handwheel_rate, {name}.motor_input, "
                 f"{name}.steering_axis_moment)"])
