"""The optional longitudinal degree of freedom: speed as a state, driven by a longitudinal force.

With it (a scenario's ``driver.longitudinal``) the speed u is a state of the body instead of the
driver's prescribed input, and the driver commands the total longitudinal tyre force F_x (N, +
drive, - brake; an acceleration command a is F_x = M a). Equations (ISO 8855 body axes, docs/MODEL.md
§3.5)::

    F_xf,cmd = s F_x,   F_xr,cmd = (1 - s) F_x          s = drive (F_x >= 0) or brake (F_x < 0) front fraction
    F_res = f_r M g + 0.5 rho C_d A u^2                   rolling resistance and aerodynamic drag
    dF_z = h clip(F_x - f_r M g, -F_max, F_max) / l       quasi-static pitch balance (drag at the CG height h)
    F_zf = M g b / l - dF_z,   F_zr = M g a / l + dF_z    (Gillespie 1992, ch. 2 "loads on axles")
    F_xi = clip(F_xi,cmd, -mu_i(F_zi) F_zi, +mu_i(F_zi) F_zi)         an axle passes at most its friction limit
    F_yi = xi_i F_yi,pure(alpha_i, F_zi, gamma_i),  xi_i = sqrt(1 - (F_xi / (mu_i F_zi))^2)   friction ellipse
    M (u' - v r) = F_xf cos(delta_f) - F_yf sin(delta_f) + F_xr cos(delta_r) - F_yr sin(delta_r) - F_res

The friction ellipse (Wong, "Theory of Ground Vehicles", ch. 1; as the derating xi of Hindiyeh &
Gerdes 2014 for the brush tyre): a tyre carrying F_x keeps the share sqrt(1 - (F_x/F_x,max)^2) of its
pure lateral force (and of its aligning moment). The axle's friction limit mu F_z is the tyre model's
``friction_limit`` (brush: mu F_z; Magic Formula: the lateral peak D_y at zero camber; the linear tyre
has none, so it is neither clipped nor derated). A Magic Formula file (5.2 or 6.1) with
[LONGITUDINAL_COEFFICIENTS] (and the combined-slip RBY..RVY of its lateral section) has its own
combined slip instead: each tyre runs at the longitudinal slip kappa that gives its share of F_x,
F_x = G_xa F_x0(kappa), and F_y = G_yk F_y0 + S_Vyk (Pacejka 2012, 4.E50-4.E67;
eps_sim.models.tyres.combined_slip).

The load transfer uses the commanded ground force (F_x - f_r M g), held to what the tyres can pass at
all, F_max = the sum of the axles' friction limits at their static loads (mu M g for a
load-independent mu; a command beyond it transfers as much load as the car can brake or drive with,
not more), not the axles' clipped forces or the drag components F_y sin(delta) (second order in the
steer angle), so the loads need no iteration.

``LongitudinalModel`` holds the constants; :func:`longitudinal_loads` and :func:`combined_axle` are
the steps every consumer uses (eps_sim.models.vehicle.bicycle, roll3dof, body).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ...params.vehicle import BodyParams, LongitudinalParams
from ..ops import SCALAR


@dataclass(frozen=True, slots=True)
class LongitudinalModel:
    """Constants of the longitudinal DOF (module docstring)."""

    mass: float
    front_static_load: float          # M g b / l
    rear_static_load: float           # M g a / l
    transfer_per_force: float         # h / l
    rolling_resistance: float         # f_r M g (N)
    drag_per_speed_squared: float     # 0.5 rho C_d A (N s^2/m^2)
    drive_front_fraction: float
    brake_front_fraction: float
    transfer_force_limit: float = math.inf   # F_max: the axles' friction limits at the static loads, summed

    @classmethod
    def from_params(cls, body: BodyParams, longitudinal: LongitudinalParams | None,
                    front_tyre: Any = None, rear_tyre: Any = None) -> "LongitudinalModel":
        """The constants of the car; with its axle tyres (``friction_limit``) the load transfer is held
        to what they can pass (module docstring), without them (or with linear tyres) it is not."""
        given = longitudinal if longitudinal is not None else LongitudinalParams()
        front_load, rear_load = body.static_axle_loads()
        limit = math.inf if front_tyre is None or rear_tyre is None else \
            float(front_tyre.friction_limit(front_load)) + float(rear_tyre.friction_limit(rear_load))
        return cls(body.mass, front_load, rear_load, body.cg_height / body.wheelbase,
                   given.rolling_resistance_coefficient * body.mass * body.gravity,
                   0.5 * given.air_density * given.drag_area,
                   given.drive_front_fraction, given.brake_front_fraction, limit)


def longitudinal_loads(force: Any, speed: Any, p: LongitudinalModel, ops: Any = SCALAR
                       ) -> tuple[Any, Any, Any, Any, Any]:
    """(F_zf, F_zr, F_xf,cmd, F_xr,cmd, F_res) of a commanded total longitudinal force ``force`` (N) at
    ``speed`` (m/s): the axle split, the load transfer and the resistances of the module docstring."""
    front_fraction = ops.where(force >= 0.0, p.drive_front_fraction, p.brake_front_fraction)
    front_force = front_fraction * force
    ground_force = ops.clip(force - p.rolling_resistance, -p.transfer_force_limit, p.transfer_force_limit)
    transfer = p.transfer_per_force * ground_force                        # dF_z = h (F_x - f_r M g) / l
    return (p.front_static_load - transfer, p.rear_static_load + transfer, front_force, force - front_force,
            driving_resistance(speed, p))


def driving_resistance(speed: Any, p: LongitudinalModel) -> Any:
    """F_res = f_r M g + 0.5 rho C_d A u^2 (N), against the motion."""
    return p.rolling_resistance + p.drag_per_speed_squared * speed * speed


def combined_axle(tyre: Any, slip_angle: Any, vertical_load: Any, camber: Any, force_command: Any,
                  ops: Any = SCALAR) -> tuple[Any, Any, Any]:
    """(F_y, M_z, F_x) of an axle carrying the longitudinal ``force_command``: the tyre's own combined slip
    where it has one (a Magic Formula file with its longitudinal coefficients: ``tyre.combined``), else F_x held
    to the axle's friction limit and F_y, M_z the pure-slip ones times the friction ellipse's share."""
    if getattr(tyre, "has_combined_slip", False):
        return tyre.combined(slip_angle, vertical_load, camber, force_command)
    lateral_force, aligning_moment = tyre.lateral(slip_angle, vertical_load, camber)
    limit = tyre.friction_limit(vertical_load)
    if limit is math.inf:        # the linear tyre: no friction limit, no derating
        return lateral_force, aligning_moment, force_command
    longitudinal_force = ops.clip(force_command, -limit, limit)
    used = ops.quotient_or_zero(longitudinal_force, limit)               # F_x / (mu F_z), 0 on a lifted axle
    share = ops.sqrt(1.0 - used * used)                                  # the friction ellipse
    return share * lateral_force, share * aligning_moment, longitudinal_force


def speed_rate(longitudinal_body_force: Any, resistance: Any, v: Any, r: Any, p: LongitudinalModel) -> tuple[Any, Any]:
    """(u', a_x): M (u' - v r) = (the tyres' force along the body x axis) - F_res; a_x = u' - v r."""
    longitudinal_acceleration = (longitudinal_body_force - resistance) / p.mass
    return longitudinal_acceleration + v * r, longitudinal_acceleration


__all__ = ["LongitudinalModel", "combined_axle", "driving_resistance", "longitudinal_loads", "speed_rate"]
