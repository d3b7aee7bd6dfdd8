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

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ...params.vehicle import AxleTyreParams, BodyParams
from ..tyres.base import AxleTyre  # lateral(alpha, F_z, gamma) -> (F_y, M_z); cornering_stiffness(F_z)


def require_positive_speed(speed: float) -> None:
    """The lateral models divide by the longitudinal speed u: refuse u <= 0 (and NaN)."""
    if not speed > 0.0:
        raise ValueError(f"longitudinal speed must be > 0 m/s for the lateral vehicle models "
                         f"(slip angles divide by u); got {speed!r}")


def bicycle_matrices(body: BodyParams, tyres: AxleTyreParams, speed: float) -> tuple[np.ndarray, np.ndarray]:
    """Linear bicycle ``x' = A x + B delta`` with x = [v, r] (000 eq. 17).

    Rows are 000 eq. (15) and (16): from M (v' + u r) = F_yF + F_yR (eq. 9),
    I_z r' = a F_yF - b F_yR (eq. 10), F_y = C alpha (eq. 11–12) and the slips of eq. (13–14).
    Returns A (2×2) and B (length 2).
    """
    require_positive_speed(speed)
    m, iz = body.mass, body.yaw_inertia
    a, b = body.cg_to_front_axle, body.cg_to_rear_axle
    cf, cr = tyres.front_cornering_stiffness, tyres.rear_cornering_stiffness
    u = speed
    a_matrix = np.array([
        [-(cf + cr) / (u * m), -((a * cf - b * cr) / (u * m) + u)],          # 000 eq. 15
        [-(a * cf - b * cr) / (u * iz), -(a * a * cf + b * b * cr) / (u * iz)],  # 000 eq. 16
    ])
    b_vector = np.array([cf / m, a * cf / iz])
    return a_matrix, b_vector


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

    Vertical axle loads are the static ones (no longitudinal load transfer; speed is prescribed).
    """

    mass: float
    yaw_inertia: float
    cg_to_front_axle: float
    cg_to_rear_axle: float
    front_tyre: AxleTyre
    rear_tyre: AxleTyre
    front_axle_load: float
    rear_axle_load: float

    @classmethod
    def from_body(cls, body: BodyParams, front_tyre: AxleTyre, rear_tyre: AxleTyre) -> "NonlinearBicycle":
        front_load, rear_load = body.static_axle_loads()
        return cls(body.mass, body.yaw_inertia, body.cg_to_front_axle, body.cg_to_rear_axle,
                   front_tyre, rear_tyre, front_load, rear_load)


def bicycle_rates(v: float, r: float, delta: float, speed: float, p: NonlinearBicycle
                  ) -> tuple[float, float, float, float, float, float, float, float, float]:
    """Nonlinear bicycle, plain floats: (v', r', a_y, alpha_f, alpha_r, F_yf, M_zf, F_yr, M_zr).

    alpha_f = delta - atan2(v + a r, u), alpha_r = -atan2(v - b r, u) (000 eq. 13–14 without the
    small-angle step); the front force acts along the steered wheel's lateral axis, so the body
    sees F_yf cos(delta) laterally and a F_yf cos(delta) in yaw (000 eq. 9–10). Its longitudinal
    component F_yf sin(delta) is absorbed by the prescribed speed. a_y = v' + u r.
    """
    alpha_f = delta - math.atan2(v + p.cg_to_front_axle * r, speed)
    alpha_r = -math.atan2(v - p.cg_to_rear_axle * r, speed)
    fyf, mzf = p.front_tyre.lateral(alpha_f, p.front_axle_load, 0.0)
    fyr, mzr = p.rear_tyre.lateral(alpha_r, p.rear_axle_load, 0.0)
    fyf_body = fyf * math.cos(delta)
    lateral_acceleration = (fyf_body + fyr) / p.mass                               # 000 eq. 9
    r_dot = (p.cg_to_front_axle * fyf_body - p.cg_to_rear_axle * fyr) / p.yaw_inertia  # 000 eq. 10
    return (lateral_acceleration - speed * r, r_dot, lateral_acceleration,
            alpha_f, alpha_r, fyf, mzf, fyr, mzr)


def bicycle_nonlinear_dynamics(x: Sequence[float], u: Sequence[float], p: NonlinearBicycle) -> np.ndarray:
    """f(x, u, p) of the nonlinear bicycle; x = [v, r], u = [delta, speed]; returns [v', r']."""
    speed = float(u[1])
    require_positive_speed(speed)
    rates = bicycle_rates(float(x[0]), float(x[1]), float(u[0]), speed, p)
    return np.array(rates[:2])


__all__ = [
    "AxleTyre", "NonlinearBicycle", "bicycle_linear_dynamics", "bicycle_matrices", "bicycle_matrices_beta",
    "bicycle_nonlinear_dynamics", "bicycle_rates", "require_positive_speed",
]
