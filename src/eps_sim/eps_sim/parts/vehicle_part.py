"""The vehicle body as a lockstep part: road-wheel angle and speed -> body motion and tyre loads."""
from __future__ import annotations

from .. import paths
from ..models.tyres import LinearAxleTyre, make_axle_tyres
from ..models.vehicle import VehicleBody
from ..params.vehicle import VehicleParams
from ..scenario import Scenario


def build_tyres(vehicle: VehicleParams, tyre_model: str):
    """(front, rear) axle tyres for ``tyre_model`` (one of eps_sim.params.vehicle.TYRE_MODELS)."""
    if tyre_model == "linear":
        t = vehicle.tyres
        return (LinearAxleTyre(t.front_cornering_stiffness, t.front_camber_stiffness, t.pneumatic_trail),
                LinearAxleTyre(t.rear_cornering_stiffness, t.rear_camber_stiffness, t.pneumatic_trail))
    import dataclasses
    chosen = dataclasses.replace(vehicle, tyres=dataclasses.replace(vehicle.tyres, model=tyre_model))
    return make_axle_tyres(chosen, paths.config_dir())


class VehiclePart:
    """Inputs (step k-1): road-wheel angle (plant) and speed (driver). Outputs: attributes of ``body``."""

    OUTPUTS = ("x", "y", "psi", "speed", "v", "r", "phi", "phi_dot", "beta", "a_y", "alpha_f", "alpha_r", "F_yf",
               "F_yr", "M_zf", "M_zr", "steering_axis_moment", "understeer_angle")

    def __init__(self, scenario: Scenario, initial_speed: float) -> None:
        front, rear = build_tyres(scenario.vehicle, scenario.tyre_model)
        self.body = VehicleBody(scenario.vehicle, scenario.model.dof, scenario.model.linear, front, rear,
                                scenario.timing.dt)
        self.road_wheel_angle = 0.0
        self.speed = initial_speed
        self.body.reset()
        self.body.speed = initial_speed  # step-0 output: the driver's initial speed
        self._body_step = self.body.stepper  # the body's bound step variant
        self.body.prepare(initial_speed)  # the first step's set-up (discretisation at this speed), done now

    def step(self, k: int) -> None:
        """Step k: the body over [t_k-1, t_k] with the road-wheel angle and speed of step k-1 held."""
        self._body_step(self.road_wheel_angle, self.speed)
