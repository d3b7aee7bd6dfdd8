"""The EPS controller as a lockstep part: sensors -> motor current (or voltage) command."""
from __future__ import annotations

from ..control import AssistController
from ..scenario import Scenario
from .stepcode import step_from_code


@step_from_code
class ControllerPart:
    """Inputs (step k-1): torsion-bar torque, vehicle speed, column angle/rate, motor current.

    Outputs: ``motor_command`` (A, or V when the controller outputs voltage) and the assist
    telemetry of the controller (``assist_torque``, its components, ``saturated``).
    """

    OUTPUTS = ("motor_command", "assist_torque", "boost_component", "damping_component", "return_component",
               "inertia_component")
    #: (part attribute, AssistController attribute) of the telemetry copied after each step.
    TELEMETRY = (("assist_torque", "assist_torque_column"), ("boost_component", "boost_component"),
                 ("damping_component", "damping_component"), ("return_component", "return_component"),
                 ("inertia_component", "inertia_component"), ("saturated", "saturated"))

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
        self._telemetry()

    def _telemetry(self) -> None:
        for attribute, source in self.TELEMETRY:
            setattr(self, attribute, getattr(self.controller, source))

    @classmethod
    def step_code(cls, name: str) -> tuple[dict[str, str], list[str]]:
        """``step(k)`` as source, for the part bound to ``name`` (see :mod:`eps_sim.parts`): the
        assist law's step, then the TELEMETRY copied from the law (as :meth:`_telemetry`, inline)."""
        law_step, law = f"{name}_law_step", f"{name}_law"
        statements = [f"{name}.motor_command = {law_step}({name}.torsion_bar_torque, {name}.vehicle_speed, "
                      f"{name}.column_angle, {name}.column_rate, {name}.motor_current)"]
        statements += [f"{name}.{attribute} = {law}.{source}" for attribute, source in cls.TELEMETRY]
        return {law_step: f"{name}._controller_step", law: f"{name}.controller"}, statements
