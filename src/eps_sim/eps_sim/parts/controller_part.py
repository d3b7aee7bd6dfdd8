"""The EPS controller as a lockstep part: sensors -> motor current (or voltage) command."""
from __future__ import annotations

from ..control import AssistController
from ..scenario import Scenario


class ControllerPart:
    """Inputs (step k-1): torsion-bar torque, vehicle speed, column angle/rate, motor current.

    Outputs: ``motor_command`` (A, or V when the controller outputs voltage) and the assist
    telemetry of the controller (``assist_torque``, its components, ``saturated``).
    """

    OUTPUTS = ("motor_command", "assist_torque", "boost_component", "damping_component", "return_component",
               "inertia_component")

    def __init__(self, scenario: Scenario) -> None:
        params = scenario.controller_params()
        self.output_mode = params.output
        self.controller = AssistController(params, scenario.vehicle.steering, scenario.timing.dt)
        self._controller_step = self.controller.step
        # input slots
        self.torsion_bar_torque = 0.0
        self.vehicle_speed = 0.0
        self.column_angle = 0.0
        self.column_rate = 0.0
        self.motor_current = 0.0
        self.motor_command = 0.0
        self._copy_telemetry()

    def step(self, k: int) -> None:
        """Step k: the assist law on the inputs of step k-1, then its telemetry."""
        self.motor_command = self._controller_step(self.torsion_bar_torque, self.vehicle_speed, self.column_angle,
                                                   self.column_rate, self.motor_current)
        self._copy_telemetry()

    def _copy_telemetry(self) -> None:
        """The assist law's telemetry of its last step, as the part's outputs."""
        law = self.controller
        self.assist_torque = law.assist_torque_column
        self.boost_component = law.boost_component
        self.damping_component = law.damping_component
        self.return_component = law.return_component
        self.inertia_component = law.inertia_component
        self.saturated = law.saturated
