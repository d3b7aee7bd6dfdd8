"""What to linearise and how: the options of the stability analysis.

The analysis linearises the coupled car (vehicle body + tyres + column/motor + EPS controller)
about straight-line driving at a constant speed with the handwheel released (hands off,
``T_h = 0``, the case of seed 001 §2 eq. 2.2) or held fixed. :class:`StabilityOptions` selects
the vehicle model, the delay model of the controller, which assembly builds the matrix and which
subsystem is analysed. Invalid choices raise :class:`~.errors.StabilityError`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..params.vehicle import TYRE_MODELS as VEHICLE_TYRE_MODELS
from .errors import StabilityError

DOFS = ("bicycle", "roll3dof")
#: free: hands off, torque mode with T_h = 0 (seed 001 eq. 2.2); held: theta_h = 0 prescribed (angle mode).
HANDWHEEL = ("free", "held")
#: none: the continuous model; pade: the motor command delayed by a Padé approximant of exp(-s tau);
#: discrete: the exact sampled lockstep (ZOH parts, one-step exchange, the discrete controller).
DELAYS = ("none", "pade", "discrete")
#: analytic: bicycle_matrices/roll3dof_matrices + continuous_matrices + controller gains;
#: numerical: central-difference Jacobian of the model derivative functions.
METHODS = ("analytic", "numerical")
#: coupled: the whole car; vehicle: steering locked (delta = 0); steering: column + controller, no road load.
SUBSYSTEMS = ("coupled", "vehicle", "steering")
#: tyres the numerical Jacobian evaluates (the analytic assembly always uses the vehicle file's
#: cornering stiffness and pneumatic trail); 'vehicle' = the vehicle file's tyre model.
TYRE_MODELS = (*VEHICLE_TYRE_MODELS, "vehicle")


@dataclass(frozen=True)
class StabilityOptions:
    """Options of :func:`~eps_sim.stability.analyse_stability` (all have defaults).

    * ``dof``: vehicle model, ``'bicycle'`` [v, r] (000 eq. 17, 001 eq. 1.1–1.2) or ``'roll3dof'``
      [v, r, phi, phi_dot] (000 eq. 39–51).
    * ``handwheel``: ``'free'`` (hands off, T_h = 0) or ``'held'`` (theta_h = 0 prescribed).
    * ``delay``: ``'none'``, ``'pade'`` (motor command delayed by ``delay_steps`` controller
      periods through a Padé approximant of order ``pade_order``) or ``'discrete'`` (the
      sampled lockstep with period ``controller_dt``).
    * ``controller_dt``: controller period = lockstep step (s); also sets the discrete filter gains.
    * ``delay_steps``: effective delay of the motor command in periods for ``'pade'``; the lockstep
      applies a command computed from the samples of step k-1 over step k+1, i.e. 1 period of
      transport plus half a period of zero-order hold: 1.5 (docs/STABILITY.md).
    * ``operating_torque``: filtered torsion-bar torque (N*m) at which the boost curve is
      linearised; 0 = straight-line driving, inside any deadband.
    * ``boost_gain``: if given, replaces the boost-curve slope dT_assist/dT_sensor (1).
    * ``method``: ``'analytic'`` or ``'numerical'`` assembly of the continuous A matrix.
    * ``tyre_model``: tyres of the numerical Jacobian (``'linear'``, ``'brush'``, ``'magic_formula'``,
      ``'vehicle'``).
    * ``subsystem``: ``'coupled'``, ``'vehicle'`` (steering locked) or ``'steering'`` (no road load).
    """

    dof: str = "bicycle"
    handwheel: str = "free"
    delay: str = "none"
    controller_dt: float = 0.001
    delay_steps: float = 1.5
    pade_order: int = 2
    operating_torque: float = 0.0
    boost_gain: float | None = None
    method: str = "analytic"
    tyre_model: str = "linear"
    subsystem: str = "coupled"

    def __post_init__(self) -> None:
        for name, allowed in (("dof", DOFS), ("handwheel", HANDWHEEL), ("delay", DELAYS), ("method", METHODS),
                              ("subsystem", SUBSYSTEMS), ("tyre_model", TYRE_MODELS)):
            value = getattr(self, name)
            if value not in allowed:
                raise StabilityError(f"option {name} must be one of {', '.join(allowed)} (got {value!r})")
        if not (isinstance(self.controller_dt, (int, float)) and math.isfinite(self.controller_dt)
                and self.controller_dt > 0.0):
            raise StabilityError(f"option controller_dt must be a finite time > 0 s (got {self.controller_dt!r})")
        if not (math.isfinite(self.delay_steps) and self.delay_steps >= 0.0):
            raise StabilityError(f"option delay_steps must be a finite number >= 0 (got {self.delay_steps!r})")
        if not (isinstance(self.pade_order, int) and 1 <= self.pade_order <= 6):
            raise StabilityError(f"option pade_order must be an integer 1..6 (got {self.pade_order!r})")
        if not math.isfinite(self.operating_torque):
            raise StabilityError(f"option operating_torque must be finite (got {self.operating_torque!r})")
        if self.boost_gain is not None and not (math.isfinite(self.boost_gain) and self.boost_gain >= 0.0):
            raise StabilityError(f"option boost_gain must be a finite number >= 0 (got {self.boost_gain!r})")
        if self.delay == "discrete" and self.method == "numerical":
            raise StabilityError("delay 'discrete' builds the sampled lockstep map from the ZOH parts; "
                                 "method 'numerical' applies to the continuous model only")

    @property
    def delay_time(self) -> float:
        """tau = delay_steps * controller_dt (s), the delay the Padé block approximates."""
        return self.delay_steps * self.controller_dt


__all__ = ["DELAYS", "DOFS", "HANDWHEEL", "METHODS", "SUBSYSTEMS", "StabilityOptions", "TYRE_MODELS"]


#: Map parameters: (symbol, unit, default range (low, high, count)).
MAP_PARAMETERS: dict[str, tuple[str, str, tuple[float, float, int]]] = {
    "assist": ("k_b (boost slope dT_a/dT_s)", "1", (0.0, 40.0, 41)),
    "damping": ("B_h (handwheel damping)", "N*m*s/rad", (0.0, 0.5, 41)),
    "stiffness": ("K_s (torsion-bar stiffness)", "N*m/rad", (20.0, 500.0, 41)),
}
