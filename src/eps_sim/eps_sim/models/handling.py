"""Steady-state handling of the linear models: understeer, Routh stability, gains (000 §2.1.2–2.1.4).

Axle cornering stiffnesses C_F, C_R (000 eq. 19: C = 2 × the per-tyre value); ``a`` CG-to-front,
``b`` CG-to-rear, l = a + b. The understeer gradient is in rad/(m/s²) unless a name says
``deg_per_g``. Gains are per rad of front road-wheel angle.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

from ..params.vehicle import AxleTyreParams, BodyParams, RollKinematicsParams, RollParams
from .vehicle.bicycle import bicycle_matrices, require_positive_speed
from .vehicle.roll3dof import roll3dof_matrices

SpeedLike = TypeVar("SpeedLike", float, np.ndarray)


def understeer_gradient(body: BodyParams, tyres: AxleTyreParams) -> float:
    """k_us = m (b C_R - a C_F) / (l C_F C_R), rad/(m/s²) (000 eq. 18; > 0 understeer)."""
    cf, cr = tyres.front_cornering_stiffness, tyres.rear_cornering_stiffness
    return body.mass * (body.cg_to_rear_axle * cr - body.cg_to_front_axle * cf) / (body.wheelbase * cf * cr)


def to_deg_per_g(understeer_gradient_value: float, gravity: float) -> float:
    """rad/(m/s²) -> deg/g: k (180/pi) g (000 §2.1.2)."""
    return math.degrees(understeer_gradient_value) * gravity


def roll_understeer_gradient(body: BodyParams, tyres: AxleTyreParams, kinematics: RollKinematicsParams,
                             roll: RollParams) -> float:
    """Understeer added by roll steer and roll camber, rad/(m/s²) (steady state of 000 eq. 21–33).

    In a steady turn phi = G a_y with G = m_s h' / (K_t - m_s g h'); each axle then loses the
    steer-equivalent angle (K_SBR + C_g K_CBR / C) G a_y, so the front adds and the rear removes
    understeer: k_roll = G [(K_SBR,f + C_gF K_CBR,f / C_F) - (K_SBR,r + C_gR K_CBR,r / C_R)].
    """
    gain = body.sprung_mass * body.roll_arm / (
        roll.roll_stiffness - body.sprung_mass * body.gravity * body.roll_arm)
    front = kinematics.roll_steer_front + tyres.front_camber_stiffness * kinematics.roll_camber_front / \
        tyres.front_cornering_stiffness
    rear = kinematics.roll_steer_rear + tyres.rear_camber_stiffness * kinematics.roll_camber_rear / \
        tyres.rear_cornering_stiffness
    return gain * (front - rear)


def characteristic_speed(wheelbase: float, understeer_gradient_value: float) -> float:
    """sqrt(l / k_us) of an understeering car (m/s): where the yaw-rate gain peaks (000 Fig. 1)."""
    if not understeer_gradient_value > 0.0:
        raise ValueError(f"a characteristic speed needs understeer (k_us > 0); got {understeer_gradient_value!r}")
    return math.sqrt(wheelbase / understeer_gradient_value)


def critical_speed(wheelbase: float, understeer_gradient_value: float) -> float:
    """sqrt(-l / k_us) of an oversteering car (m/s): above it a0 < 0, unstable (000 §2.1.3)."""
    if not understeer_gradient_value < 0.0:
        raise ValueError(f"a critical speed needs oversteer (k_us < 0); got {understeer_gradient_value!r}")
    return math.sqrt(-wheelbase / understeer_gradient_value)


@dataclass(frozen=True)
class RouthCoefficients:
    """s² + a1 s + a0 = 0, the characteristic polynomial of the bicycle (000 §2.1.3)."""

    a1: float
    a0: float

    @property
    def stable(self) -> bool:
        """Routh–Hurwitz for a quadratic: both coefficients strictly positive."""
        return self.a1 > 0.0 and self.a0 > 0.0


def routh_coefficients(body: BodyParams, tyres: AxleTyreParams, speed: float) -> RouthCoefficients:
    """a1 = -trace(A), a0 = det(A) of 000 eq. (17), in closed form.

    a1 = [(a² C_F + b² C_R)/I_z + (C_F + C_R)/m] / u
    a0 = [l² C_F C_R / u² - m (a C_F - b C_R)] / (m I_z) = l C_F C_R (l + k_us u²) / (m I_z u²)
    The seed prints ``a C_af - b C_af`` in a0 (C_af twice); det(A) has b C_ar. Its stability
    condition "1 + k_us u² > 0" is l + k_us u² > 0.
    """
    require_positive_speed(speed)
    m, iz = body.mass, body.yaw_inertia
    a, b, l = body.cg_to_front_axle, body.cg_to_rear_axle, body.wheelbase
    cf, cr = tyres.front_cornering_stiffness, tyres.rear_cornering_stiffness
    a1 = ((a * a * cf + b * b * cr) / iz + (cf + cr) / m) / speed
    a0 = (l * l * cf * cr / (speed * speed) - m * (a * cf - b * cr)) / (m * iz)
    return RouthCoefficients(a1=a1, a0=a0)


def yaw_rate_gain(wheelbase: float, understeer_gradient_value: float, speed: SpeedLike) -> SpeedLike:
    """r_ss / delta = u / (l + k_us u²), 1/s (000 eq. 20); ``speed`` may be an array."""
    return speed / (wheelbase + understeer_gradient_value * speed * speed)


def lateral_acceleration_gain(wheelbase: float, understeer_gradient_value: float, speed: SpeedLike) -> SpeedLike:
    """a_y,ss / delta = u r_ss / delta = u² / (l + k_us u²), m/s² per rad."""
    return speed * speed / (wheelbase + understeer_gradient_value * speed * speed)


def sideslip_gain(body: BodyParams, tyres: AxleTyreParams, speed: SpeedLike) -> SpeedLike:
    """beta_ss / delta = (b - m a u² / (l C_R)) / (l + k_us u²) (steady state of 000 eq. 17).

    From the rear axle: C_R (b r / u - beta) = m a_y a / l with a_y = u r.
    """
    l = body.wheelbase
    k = understeer_gradient(body, tyres)
    u2 = speed * speed
    return (body.cg_to_rear_axle - body.mass * body.cg_to_front_axle * u2 / (l * tyres.rear_cornering_stiffness)
            ) / (l + k * u2)


def yaw_rate_gain_curve(wheelbase: float, understeer_gradient_value: float, speeds: np.ndarray) -> np.ndarray:
    """eq. (20) over an array of speeds (000 Fig. 1)."""
    speeds = np.asarray(speeds, dtype=float)
    return yaw_rate_gain(wheelbase, understeer_gradient_value, speeds)


def yaw_rate_gain_peak(wheelbase: float, understeer_gradient_value: float) -> tuple[float, float]:
    """(speed, gain) of the maximum of eq. (20): u* = sqrt(l/k_us), gain = 1 / (2 sqrt(l k_us))."""
    speed = characteristic_speed(wheelbase, understeer_gradient_value)
    return speed, 0.5 / math.sqrt(wheelbase * understeer_gradient_value)


@dataclass(frozen=True)
class SteadyStateGains:
    """Steady-state responses per rad of road-wheel angle at one speed."""

    speed: float
    yaw_rate: float               # r / delta, 1/s
    lateral_acceleration: float   # a_y / delta = u r / delta, m/s² per rad
    sideslip: float               # beta / delta = v / (u delta)
    roll_angle: float             # phi / delta (ISO, + in a left turn); 0 for the bicycle


def bicycle_steady_state_gains(body: BodyParams, tyres: AxleTyreParams, speed: float) -> SteadyStateGains:
    """Closed-form steady state of 000 eq. (17): eq. (20) and :func:`sideslip_gain`."""
    require_positive_speed(speed)
    k = understeer_gradient(body, tyres)
    l = body.wheelbase
    return SteadyStateGains(speed=speed, yaw_rate=yaw_rate_gain(l, k, speed),
                            lateral_acceleration=lateral_acceleration_gain(l, k, speed),
                            sideslip=sideslip_gain(body, tyres, speed), roll_angle=0.0)


def steady_state_of(a_matrix: np.ndarray, b_vector: np.ndarray) -> np.ndarray:
    """x_ss per unit input: the solution of A x = -B."""
    return np.linalg.solve(a_matrix, -np.asarray(b_vector, dtype=float))


def bicycle_steady_state_gains_numeric(body: BodyParams, tyres: AxleTyreParams, speed: float) -> SteadyStateGains:
    """The bicycle's steady state by solving A x = -B (cross-check of the closed forms)."""
    v, r = steady_state_of(*bicycle_matrices(body, tyres, speed))
    return SteadyStateGains(speed=speed, yaw_rate=float(r), lateral_acceleration=float(speed * r),
                            sideslip=float(v / speed), roll_angle=0.0)


def roll3dof_steady_state_gains(body: BodyParams, tyres: AxleTyreParams, kinematics: RollKinematicsParams,
                                roll: RollParams, speed: float) -> SteadyStateGains:
    """Steady state of the linear 3-DOF model (000 eq. 39) from A x = -B; at rest v' = 0, a_y = u r."""
    v, r, phi, _ = steady_state_of(*roll3dof_matrices(body, tyres, kinematics, roll, speed))
    return SteadyStateGains(speed=speed, yaw_rate=float(r), lateral_acceleration=float(speed * r),
                            sideslip=float(v / speed), roll_angle=float(phi))


__all__ = [
    "RouthCoefficients", "SteadyStateGains", "bicycle_steady_state_gains", "bicycle_steady_state_gains_numeric",
    "characteristic_speed", "critical_speed", "lateral_acceleration_gain", "roll3dof_steady_state_gains",
    "roll_understeer_gradient", "routh_coefficients", "sideslip_gain", "steady_state_of", "to_deg_per_g",
    "understeer_gradient", "yaw_rate_gain", "yaw_rate_gain_curve", "yaw_rate_gain_peak",
]
