"""Single-track ("bicycle") lateral/yaw model, linear and nonlinear (seed 000 eq. 7–17; 001 eq. 1.1–1.2).

State layout (ISO 8855 body axes, SI units)::

    x = [v, r]      v  lateral velocity of the CG (m/s, +left)
                    r  yaw rate (rad/s, +counter-clockwise seen from above)
    u = [delta, speed]
                    delta  front road-wheel angle (rad, +left)
                    speed  longitudinal velocity u of the CG (m/s, > 0), a prescribed input

Axle quantities throughout: ``C_F``/``C_R`` are the cornering stiffnesses of the whole front /
rear axle (000 eq. 11–12, 19), ``a``/``b`` the CG-to-front / CG-to-rear axle distances.
Tyre aligning moments act on the steering, not on the body's yaw balance (000 eq. 10).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ...params.vehicle import AxleTyreParams, BodyParams
from ..ops import DUAL, SCALAR, jacobian
from ..tyres.base import AxleTyre  # lateral(alpha, F_z, gamma) -> (F_y, M_z); cornering_stiffness(F_z)
from .longitudinal import LongitudinalModel, combined_axle, longitudinal_loads, speed_rate


def require_positive_speed(speed: float) -> None:
    """The lateral models divide by the longitudinal speed u: refuse u <= 0 (and NaN)."""
    if not speed > 0.0:
        raise ValueError(f"longitudinal speed must be > 0 m/s for the lateral vehicle models "
                         f"(slip angles divide by u); got {speed!r}")


#: The outputs of :func:`bicycle_rates` after the two rates, in its order.
BICYCLE_OUTPUTS = ("a_y", "alpha_f", "alpha_r", "F_yf", "M_zf", "F_yr", "M_zr")


def linear_axle_tyres(tyres: AxleTyreParams) -> tuple[AxleTyre, AxleTyre]:
    """(front, rear) linear axle tyres of the vehicle file's stiffnesses and trail (000 eq. 11–12, 24, 29)."""
    from ..tyres.linear import LinearAxleTyre
    return (LinearAxleTyre(tyres.front_cornering_stiffness, tyres.front_camber_stiffness, tyres.pneumatic_trail),
            LinearAxleTyre(tyres.rear_cornering_stiffness, tyres.rear_camber_stiffness, tyres.pneumatic_trail))


#: The rows of the linearisations (:func:`bicycle_linearisation`, :func:`bicycle_jacobian`)
BICYCLE_LINEAR_ROWS = ("v_dot", "r_dot") + BICYCLE_OUTPUTS


def bicycle_linearisation(body: BodyParams, tyres: AxleTyreParams, speed: float) -> tuple[np.ndarray, tuple[str, ...]]:
    """The linear bicycle at ``speed``: the exact derivatives of :func:`bicycle_rates` with the
    linear axle tyres (000 eq. 11–12) at straight running (v = r = delta = 0).

    Returns (J, names): rows ``v', r'`` then :data:`BICYCLE_OUTPUTS`, columns ``v, r, delta``;
    e.g. J[0] = [-(C_F + C_R)/(u M), -((a C_F - b C_R)/(u M) + u), C_F/M] (000 eq. 15).
    """
    require_positive_speed(speed)
    return bicycle_jacobian(NonlinearBicycle.from_body(body, *linear_axle_tyres(tyres)), speed), BICYCLE_LINEAR_ROWS


def bicycle_jacobian(p: "NonlinearBicycle", speed: Any, ops: Any = DUAL) -> np.ndarray:
    """J of :func:`bicycle_linearisation` for the constants ``p`` (linear axle tyres); with ``ops``
    ARRAY_DUAL (eps_sim.models.ops), ``p`` and ``speed`` may hold arrays over variants: J[row, column, variant]."""
    return jacobian(lambda z: bicycle_rates(z[0], z[1], z[2], speed, p, ops), (0.0, 0.0, 0.0))


def bicycle_matrices(body: BodyParams, tyres: AxleTyreParams, speed: float) -> tuple[np.ndarray, np.ndarray]:
    """Linear bicycle ``x' = A x + B delta`` with x = [v, r] (000 eq. 17).

    Rows are 000 eq. (15) and (16), here read off the one statement of the model
    (:func:`bicycle_linearisation` of :func:`bicycle_rates`): from M (v' + u r) = F_yF + F_yR
    (eq. 9), I_z r' = a F_yF - b F_yR (eq. 10), F_y = C alpha (eq. 11–12) and the slips of
    eq. (13–14) to first order. Returns A (2×2) and B (length 2).
    """
    jacobian_matrix, _ = bicycle_linearisation(body, tyres, speed)
    return jacobian_matrix[:2, :2].copy(), jacobian_matrix[:2, 2].copy()


def bicycle_matrices_beta(body: BodyParams, tyres: AxleTyreParams, speed: float) -> tuple[np.ndarray, np.ndarray]:
    """The same model in 001's form, state [beta, r] with beta = v / u (001 eq. 1.1–1.2).

    001 eq. 1.1:  m u (beta' + r) + (K_f + K_r) beta + (L1 K_f - L2 K_r) r / u = K_f delta
    001 eq. 1.2:  I_z r' + (L1² K_f + L2² K_r) r / u + (L1 K_f - L2 K_r) beta = L1 K_f delta
    (L1 = a, L2 = b, K = C; 001 writes v for the speed and omega for the yaw rate).
    """
    require_positive_speed(speed)
    m, iz = body.mass, body.yaw_inertia
    a, b = body.cg_to_front_axle, body.cg_to_rear_axle
    kf, kr = tyres.front_cornering_stiffness, tyres.rear_cornering_stiffness
    u = speed
    yaw_coupling = a * kf - b * kr
    a_matrix = np.array([
        [-(kf + kr) / (m * u), -(1.0 + yaw_coupling / (m * u * u))],        # 001 eq. 1.1
        [-yaw_coupling / iz, -(a * a * kf + b * b * kr) / (iz * u)],        # 001 eq. 1.2
    ])
    b_vector = np.array([kf / (m * u), a * kf / iz])
    return a_matrix, b_vector


def bicycle_linear_dynamics(x: Sequence[float], u: Sequence[float], body: BodyParams,
                            tyres: AxleTyreParams) -> np.ndarray:
    """f(x, u) = A(speed) x + B(speed) delta of 000 eq. (17); x = [v, r], u = [delta, speed]."""
    a_matrix, b_vector = bicycle_matrices(body, tyres, float(u[1]))
    return a_matrix @ np.asarray(x, dtype=float) + b_vector * float(u[0])


@dataclass(frozen=True, slots=True)
class NonlinearBicycle:
    """Constants of the nonlinear bicycle: the ``p`` of :func:`bicycle_nonlinear_dynamics`.

    Vertical axle loads are the static ones while the speed is prescribed; with the longitudinal DOF
    (``longitudinal``) they carry its load transfer.
    """

    mass: float
    yaw_inertia: float
    cg_to_front_axle: float
    cg_to_rear_axle: float
    front_tyre: AxleTyre
    rear_tyre: AxleTyre
    front_axle_load: float
    rear_axle_load: float
    #: the longitudinal DOF's constants (eps_sim.models.vehicle.longitudinal), for a ``force`` of :func:`bicycle_rates`
    longitudinal: LongitudinalModel | None = None

    @classmethod
    def from_body(cls, body: BodyParams, front_tyre: AxleTyre, rear_tyre: AxleTyre,
                  longitudinal: LongitudinalModel | None = None) -> "NonlinearBicycle":
        front_load, rear_load = body.static_axle_loads()
        return cls(body.mass, body.yaw_inertia, body.cg_to_front_axle, body.cg_to_rear_axle,
                   front_tyre, rear_tyre, front_load, rear_load, longitudinal)


def bicycle_rates(v: float, r: float, delta: float, speed: float, p: NonlinearBicycle, ops: Any = SCALAR,
                  force: Any = None) -> tuple[float, ...]:
    """Nonlinear bicycle, plain floats: (v', r', a_y, alpha_f, alpha_r, F_yf, M_zf, F_yr, M_zr).

    alpha_f = delta - atan2(v + a r, u), alpha_r = -atan2(v - b r, u) (000 eq. 13–14 without the
    small-angle step); the front force acts along the steered wheel's lateral axis, so the body
    sees F_yf cos(delta) laterally and a F_yf cos(delta) in yaw (000 eq. 9–10). Its longitudinal
    component F_yf sin(delta) is absorbed by the prescribed speed. a_y = v' + u r. ``ops``
    (eps_sim.models.ops): floats, arrays of variants, or Duals (:func:`bicycle_linearisation`).

    ``force`` (the longitudinal DOF, eps_sim.models.vehicle.longitudinal; needs ``p.longitudinal``):
    the commanded total longitudinal force F_x (N). The axle loads then carry its load transfer, the
    tyres its share by the friction ellipse, the body F_xf sin(delta) laterally and in yaw as well,
    and the result has six more entries: (u', a_x, F_xf, F_xr, F_zf, F_zr).
    """
    alpha_f = delta - ops.atan2(v + p.cg_to_front_axle * r, speed)
    alpha_r = -ops.atan2(v - p.cg_to_rear_axle * r, speed)
    if force is None:          # prescribed speed: static axle loads, no longitudinal force
        fyf, mzf = p.front_tyre.lateral(alpha_f, p.front_axle_load, 0.0)
        fyr, mzr = p.rear_tyre.lateral(alpha_r, p.rear_axle_load, 0.0)
        fyf_body = fyf * ops.cos(delta)
    else:
        lon = p.longitudinal
        fzf, fzr, fxf_command, fxr_command, resistance = longitudinal_loads(force, speed, lon, ops)
        fyf, mzf, fxf = combined_axle(p.front_tyre, alpha_f, fzf, 0.0, fxf_command, ops)
        fyr, mzr, fxr = combined_axle(p.rear_tyre, alpha_r, fzr, 0.0, fxr_command, ops)
        cos_delta, sin_delta = ops.cos(delta), ops.sin(delta)
        fyf_body = fyf * cos_delta + fxf * sin_delta
    lateral_acceleration = (fyf_body + fyr) / p.mass                               # 000 eq. 9
    r_dot = (p.cg_to_front_axle * fyf_body - p.cg_to_rear_axle * fyr) / p.yaw_inertia  # 000 eq. 10
    if force is None:
        return (lateral_acceleration - speed * r, r_dot, lateral_acceleration,
                alpha_f, alpha_r, fyf, mzf, fyr, mzr)
    u_dot, a_x = speed_rate(fxf * cos_delta - fyf * sin_delta + fxr, resistance, v, r, lon)
    return (lateral_acceleration - speed * r, r_dot, lateral_acceleration,
            alpha_f, alpha_r, fyf, mzf, fyr, mzr, u_dot, a_x, fxf, fxr, fzf, fzr)


def bicycle_nonlinear_dynamics(x: Sequence[float], u: Sequence[float], p: NonlinearBicycle) -> np.ndarray:
    """f(x, u, p) of the nonlinear bicycle; x = [v, r], u = [delta, speed]; returns [v', r']."""
    speed = float(u[1])
    require_positive_speed(speed)
    rates = bicycle_rates(float(x[0]), float(x[1]), float(u[0]), speed, p)
    return np.array(rates[:2])


__all__ = [
    "AxleTyre", "BICYCLE_LINEAR_ROWS", "BICYCLE_OUTPUTS", "NonlinearBicycle", "bicycle_jacobian", "bicycle_linear_dynamics",
    "bicycle_linearisation",
    "bicycle_matrices", "linear_axle_tyres", "bicycle_matrices_beta",
    "bicycle_nonlinear_dynamics", "bicycle_rates", "require_positive_speed",
]
