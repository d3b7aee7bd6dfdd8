"""Lateral/yaw/roll ("3-DOF") model with roll steer and roll camber, linear and nonlinear (000 eq. 21–51).

State layout (ISO 8855, SI)::

    x = [v, r, phi, phi_dot]
        v        lateral velocity of the CG (m/s, +left)
        r        yaw rate (rad/s, +left turn)
        phi      sprung-mass roll angle about the roll axis (rad, ISO: + = right side down,
                 which is the roll of a LEFT turn)
        phi_dot  roll rate (rad/s)
    u = [delta, speed]   front road-wheel angle (rad, +left), longitudinal speed (m/s, > 0)

Equations as implemented (ISO phi; the seed's phi_s = -phi, see below)::

    M (v' + u r)      = F_yf + F_yr                                       (000 eq. 21, 36)
    I_z r'            = a F_yf - b F_yr                                   (000 eq. 22, 37)
    I_sx phi'' + C_t phi' + (K_t - m_s g h') phi = + m_s h' (v' + u r)    (000 eq. 23, 38)
    delta_f,total = delta - K_SBR,f phi,  delta_r,total = -K_SBR,r phi    (000 eq. 26, 31)
    gamma_f = -K_CBR,f phi,  gamma_r = -K_CBR,r phi                       (000 eq. 27, 32)
    alpha_f = delta_f,total - (v + a r - K_SCBR,f phi') / u               (000 eq. 25)
    alpha_r = delta_r,total - (v - b r - K_SCBR,r phi') / u               (000 eq. 30)
    F_yf = C_F alpha_f + C_gF gamma_f,  F_yr = C_R alpha_r + C_gR gamma_r (000 eq. 24, 29)

with AXLE stiffnesses C_F = 2 C_af of the seed's per-tyre eq. 36–51 (NOTES.md). The seed's
coefficients keep their meaning: positive K_SBR / K_CBR / K_SCBR reduce that axle's lateral
force in a turn. Eq. 25 prints phi where eq. 30, 36–37, 43, 47 use phi_dot; a length
K_SCBR (m/rad) times phi_dot is a velocity, so phi_dot is used.

As in the seed, the lateral equation (21) omits the sprung-mass term -m_s h' phi'' (the CG
above the roll axis accelerates by -h' phi'' relative to the axis) and the roll/yaw product
of inertia: they change transients only, not any steady state.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ...params.vehicle import AxleTyreParams, BodyParams, RollKinematicsParams, RollParams
from ..ops import DUAL, SCALAR, jacobian
from .bicycle import AxleTyre, linear_axle_tyres, require_positive_speed
from .longitudinal import LongitudinalModel, combined_axle, longitudinal_loads, speed_rate


#: The outputs of :func:`roll3dof_rates` after the four rates, in its order.
ROLL3DOF_OUTPUTS = ("a_y", "alpha_f", "alpha_r", "F_yf", "M_zf", "F_yr", "M_zr", "front_steer")


#: The rows of the linearisations (:func:`roll3dof_linearisation`, :func:`roll3dof_jacobian`)
ROLL3DOF_LINEAR_ROWS = ("v_dot", "r_dot", "phi_dot", "phi_ddot") + ROLL3DOF_OUTPUTS


def roll3dof_linearisation(body: BodyParams, tyres: AxleTyreParams, kinematics: RollKinematicsParams,
                           roll: RollParams, speed: float) -> tuple[np.ndarray, tuple[str, ...]]:
    """The linear 3-DOF model at ``speed``: the exact derivatives of :func:`roll3dof_rates` with the
    linear axle tyres (000 eq. 24, 29) at straight running (x = 0, delta = 0).

    Returns (J, names): rows ``v', r', phi', phi''`` then :data:`ROLL3DOF_OUTPUTS`, columns
    ``v, r, phi, phi_dot, delta``.
    """
    require_positive_speed(speed)
    return roll3dof_jacobian(roll3dof_linear_constants(body, tyres, kinematics, roll), speed), ROLL3DOF_LINEAR_ROWS


def roll3dof_linear_constants(body: BodyParams, tyres: AxleTyreParams, kinematics: RollKinematicsParams,
                              roll: RollParams) -> "NonlinearRoll3dof":
    """The constants of :func:`roll3dof_rates` with the linear axle tyres of the vehicle file."""
    return NonlinearRoll3dof.from_parts(body, kinematics, roll, *linear_axle_tyres(tyres))


def roll3dof_jacobian(p: "NonlinearRoll3dof", speed: Any, ops: Any = DUAL) -> np.ndarray:
    """J of :func:`roll3dof_linearisation` for the constants ``p``; with ``ops`` ARRAY_DUAL
    (eps_sim.models.ops), ``p`` and ``speed`` may hold arrays over variants: J[row, column, variant]."""
    return jacobian(lambda z: roll3dof_rates(z[0], z[1], z[2], z[3], z[4], speed, p, ops), (0.0,) * 5)


def roll3dof_matrices(body: BodyParams, tyres: AxleTyreParams, kinematics: RollKinematicsParams,
                      roll: RollParams, speed: float) -> tuple[np.ndarray, np.ndarray]:
    """Linear 3-DOF ``x' = A x + B delta``, x = [v, r, phi, phi_dot], ISO phi (000 eq. 39–51).

    Read off the one statement of the model (:func:`roll3dof_linearisation` of
    :func:`roll3dof_rates`). In the seed's terms: the total lateral force is Y = Y_v v + Y_r r +
    Y_phi phi + Y_phid phi' + C_F delta and the yaw moment N likewise; then v' = Y/M - u r,
    r' = N/I_z and phi'' = (m_s h' Y/M - C_t phi' - (K_t - m_s g h') phi)/I_sx. Compared with the
    printed eq. 40–51, rows/columns of phi and phi' change sign (A = S A_seed S, B = S B_seed with
    S = diag(1, 1, -1, -1)) and 2 C_af -> C_F.
    """
    jacobian_matrix, _ = roll3dof_linearisation(body, tyres, kinematics, roll, speed)
    return jacobian_matrix[:4, :4].copy(), jacobian_matrix[:4, 4].copy()


def roll3dof_linear_dynamics(x: Sequence[float], u: Sequence[float], body: BodyParams, tyres: AxleTyreParams,
                             kinematics: RollKinematicsParams, roll: RollParams) -> np.ndarray:
    """f(x, u) = A(speed) x + B(speed) delta; x = [v, r, phi, phi_dot], u = [delta, speed]."""
    a_matrix, b_vector = roll3dof_matrices(body, tyres, kinematics, roll, float(u[1]))
    return a_matrix @ np.asarray(x, dtype=float) + b_vector * float(u[0])


def steady_roll_angle(body: BodyParams, roll: RollParams, lateral_acceleration: float) -> float:
    """phi_ss = m_s h' a_y / (K_t - m_s g h') (000 eq. 23 with phi'' = phi' = 0, ISO sign)."""
    return body.sprung_mass * body.roll_arm * lateral_acceleration / (
        roll.roll_stiffness - body.sprung_mass * body.gravity * body.roll_arm)


@dataclass(frozen=True, slots=True)
class NonlinearRoll3dof:
    """Constants of the nonlinear 3-DOF model: the ``p`` of :func:`roll3dof_nonlinear_dynamics`."""

    mass: float
    yaw_inertia: float
    cg_to_front_axle: float
    cg_to_rear_axle: float
    sprung_mass_roll_arm: float          # m_s h'
    overturning_stiffness: float         # m_s g h'
    roll_inertia: float
    roll_stiffness: float
    roll_damping: float
    roll_steer_front: float
    roll_steer_rear: float
    roll_camber_front: float
    roll_camber_rear: float
    roll_lateral_front: float
    roll_lateral_rear: float
    front_tyre: AxleTyre
    rear_tyre: AxleTyre
    front_axle_load: float
    rear_axle_load: float
    #: the longitudinal DOF's constants (eps_sim.models.vehicle.longitudinal), for a ``force`` of :func:`roll3dof_rates`
    longitudinal: LongitudinalModel | None = None
    # derived, for roll3dof_rates: the negated coefficients of 000 eq. 27, 31, 32 (negation is exact)
    rear_steer_per_roll: float = field(init=False, repr=False, compare=False)     # -K_SBR,r
    front_camber_per_roll: float = field(init=False, repr=False, compare=False)   # -K_CBR,f
    rear_camber_per_roll: float = field(init=False, repr=False, compare=False)    # -K_CBR,r

    def __post_init__(self) -> None:
        object.__setattr__(self, "rear_steer_per_roll", -self.roll_steer_rear)
        object.__setattr__(self, "front_camber_per_roll", -self.roll_camber_front)
        object.__setattr__(self, "rear_camber_per_roll", -self.roll_camber_rear)

    @classmethod
    def from_parts(cls, body: BodyParams, kinematics: RollKinematicsParams, roll: RollParams,
                   front_tyre: AxleTyre, rear_tyre: AxleTyre,
                   longitudinal: LongitudinalModel | None = None) -> "NonlinearRoll3dof":
        front_load, rear_load = body.static_axle_loads()
        k = kinematics
        return cls(body.mass, body.yaw_inertia, body.cg_to_front_axle, body.cg_to_rear_axle,
                   body.sprung_mass * body.roll_arm, body.sprung_mass * body.gravity * body.roll_arm,
                   body.roll_inertia, roll.roll_stiffness, roll.roll_damping,
                   k.roll_steer_front, k.roll_steer_rear, k.roll_camber_front, k.roll_camber_rear,
                   k.roll_lateral_front, k.roll_lateral_rear, front_tyre, rear_tyre, front_load, rear_load,
                   longitudinal)


def roll3dof_rates(v: float, r: float, phi: float, phi_dot: float, delta: float, speed: float,
                   p: NonlinearRoll3dof, ops: Any = SCALAR, force: Any = None) -> tuple[float, ...]:
    """Nonlinear 3-DOF, plain floats.

    Returns (v', r', phi', phi'', a_y, alpha_f, alpha_r, F_yf, M_zf, F_yr, M_zr, delta_f,total).
    Slips use atan2 of the contact-patch velocities; the axle forces act along the (roll-)steered
    wheels, F_y cos(delta_total) on the body; the roll balance keeps the pendulum geometry,
    I_sx phi'' + C_t phi' + K_t phi - m_s g h' sin(phi) = m_s h' a_y cos(phi), which is
    000 eq. 23 (ISO sign) for small phi. ``ops`` (eps_sim.models.ops): floats, arrays of
    variants, or Duals (:func:`roll3dof_linearisation`).

    ``force``: the longitudinal DOF's commanded force, as for eps_sim.models.vehicle.bicycle_rates
    (F_x sin(delta_total) of each axle on the body too); six more entries (u', a_x, F_xf, F_xr, F_zf, F_zr).
    """
    front_steer = delta - p.roll_steer_front * phi                                     # 000 eq. 26
    rear_steer = p.rear_steer_per_roll * phi                                           # 000 eq. 31
    alpha_f = front_steer - ops.atan2(v + p.cg_to_front_axle * r - p.roll_lateral_front * phi_dot, speed)  # eq. 25
    alpha_r = rear_steer - ops.atan2(v - p.cg_to_rear_axle * r - p.roll_lateral_rear * phi_dot, speed)    # eq. 30
    front_camber, rear_camber = p.front_camber_per_roll * phi, p.rear_camber_per_roll * phi             # eq. 27, 32
    if force is None:          # prescribed speed: static axle loads, no longitudinal force
        fyf, mzf = p.front_tyre.lateral(alpha_f, p.front_axle_load, front_camber)  # eq. 24
        fyr, mzr = p.rear_tyre.lateral(alpha_r, p.rear_axle_load, rear_camber)     # eq. 29
        fyf_body = fyf * ops.cos(front_steer)
        fyr_body = fyr * ops.cos(rear_steer)
    else:
        lon = p.longitudinal
        fzf, fzr, fxf_command, fxr_command, resistance = longitudinal_loads(force, speed, lon, ops)
        fyf, mzf, fxf = combined_axle(p.front_tyre, alpha_f, fzf, front_camber, fxf_command, ops)
        fyr, mzr, fxr = combined_axle(p.rear_tyre, alpha_r, fzr, rear_camber, fxr_command, ops)
        cos_front, sin_front = ops.cos(front_steer), ops.sin(front_steer)
        cos_rear, sin_rear = ops.cos(rear_steer), ops.sin(rear_steer)
        fyf_body = fyf * cos_front + fxf * sin_front
        fyr_body = fyr * cos_rear + fxr * sin_rear
    lateral_acceleration = (fyf_body + fyr_body) / p.mass                              # 000 eq. 21
    r_dot = (p.cg_to_front_axle * fyf_body - p.cg_to_rear_axle * fyr_body) / p.yaw_inertia  # 000 eq. 22
    phi_ddot = (p.sprung_mass_roll_arm * lateral_acceleration * ops.cos(phi)
                + p.overturning_stiffness * ops.sin(phi)
                - p.roll_stiffness * phi - p.roll_damping * phi_dot) / p.roll_inertia  # 000 eq. 23
    if force is None:
        return (lateral_acceleration - speed * r, r_dot, phi_dot, phi_ddot, lateral_acceleration,
                alpha_f, alpha_r, fyf, mzf, fyr, mzr, front_steer)
    u_dot, a_x = speed_rate(fxf * cos_front - fyf * sin_front + fxr * cos_rear - fyr * sin_rear,
                            resistance, v, r, lon)
    return (lateral_acceleration - speed * r, r_dot, phi_dot, phi_ddot, lateral_acceleration,
            alpha_f, alpha_r, fyf, mzf, fyr, mzr, front_steer, u_dot, a_x, fxf, fxr, fzf, fzr)


def roll3dof_nonlinear_dynamics(x: Sequence[float], u: Sequence[float], p: NonlinearRoll3dof) -> np.ndarray:
    """f(x, u, p); x = [v, r, phi, phi_dot], u = [delta, speed]; returns [v', r', phi', phi'']."""
    speed = float(u[1])
    require_positive_speed(speed)
    rates = roll3dof_rates(float(x[0]), float(x[1]), float(x[2]), float(x[3]), float(u[0]), speed, p)
    return np.array(rates[:4])


__all__ = [
    "NonlinearRoll3dof", "ROLL3DOF_LINEAR_ROWS", "ROLL3DOF_OUTPUTS", "roll3dof_jacobian", "roll3dof_linear_constants",
    "roll3dof_linear_dynamics", "roll3dof_linearisation", "roll3dof_matrices", "roll3dof_nonlinear_dynamics",
    "roll3dof_rates", "steady_roll_angle",
]
