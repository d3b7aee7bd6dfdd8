"""Seed 001's own system (2.1)–(2.2) as printed, for comparison with the coupled model.

Ning & Tan (2013) §2 write the 7-state system x = (beta, omega, theta_h, theta_1h, theta_c,
theta_1c, theta_1m) and, with T_h = 0 and U = 0, drop T_z and T_a (eq. 2.2)::

    beta'     = -(A12/A11) beta - (A13/A11) omega - (A14/A11) theta_c
    omega'    = -(A22/A21) omega - (A23/A21) beta - (A24/A21) theta_c
    theta_h'  = theta_1h
    theta_1h' = -(A32/A31) theta_1h - (A33/A31) theta_h - (A34/A31) theta_c
    theta_c'  = theta_1c
    theta_1c' = -(A42/A41) theta_1c - (A43/A41) theta_c - (A44/A41) theta_h
    theta_1m' = -(A52/A51) theta_1m

with A11 = m v, A12 = K_f + K_r, A13 = m v + (L1 K_f - L2 K_r)/v, A14 = -K_f/G_b, A21 = I_z,
A22 = (L1² K_f + L2² K_r)/v, A23 = L1 K_f - L2 K_r, A24 = -L1 K_f/G_b, A31 = J_h, A32 = B_h,
A33 = A43 = K_s, A34 = A44 = -K_s, A41 = J_c, A42 = B_c, A51 = J_m, A52 = B_m.

Without T_z (no aligning moment on the column) and T_a (no motor on the column) this A is block
triangular: its eigenvalues are those of the bicycle, of the handwheel/column pair (J_c, B_c only,
with a zero eigenvalue: nothing ties the pair to the ground) and -B_m/J_m. Only the bicycle's
depend on the speed, so for an understeering car the printed system (2.2) is marginally stable at
every speed and has no critical speed.

Also here: the printed closed-form speed condition of §2 (damaged in the scan, NOTES.md), evaluated
as it stands, and the paper's number.
"""
from __future__ import annotations

import math

import numpy as np

from ..params.vehicle import VehicleParams
from .model import LinearModel, check_speed

#: The critical speed seed 001 §2 prints for its parameter set (m/s).
PAPER_CRITICAL_SPEED = 33.14

#: State names of seed 001 eq. (2.2).
PRINTED_STATES = ("beta", "omega", "theta_h", "theta_1h", "theta_c", "theta_1c", "theta_1m")


def printed_system(vehicle: VehicleParams, speed: float) -> LinearModel:
    """The A of seed 001 eq. (2.2) as printed (module docstring), from ``vehicle``'s parameters."""
    v = check_speed(speed)
    body, tyres, s = vehicle.body, vehicle.tyres, vehicle.steering
    m, iz, l1, l2 = body.mass, body.yaw_inertia, body.cg_to_front_axle, body.cg_to_rear_axle
    kf, kr = tyres.front_cornering_stiffness, tyres.rear_cornering_stiffness
    a11, a12, a13, a14 = m * v, kf + kr, m * v + (l1 * kf - l2 * kr) / v, -kf / s.steering_ratio
    a21, a22, a23, a24 = iz, (l1 * l1 * kf + l2 * l2 * kr) / v, l1 * kf - l2 * kr, -l1 * kf / s.steering_ratio
    a31, a32, a33, a34 = s.handwheel_inertia, s.handwheel_damping, s.torsion_bar_stiffness, -s.torsion_bar_stiffness
    a41, a42, a43, a44 = s.column_inertia, s.column_damping, s.torsion_bar_stiffness, -s.torsion_bar_stiffness
    a51, a52 = s.motor_inertia, s.motor_damping
    a = np.zeros((7, 7))
    a[0, 0], a[0, 1], a[0, 4] = -a12 / a11, -a13 / a11, -a14 / a11
    a[1, 1], a[1, 0], a[1, 4] = -a22 / a21, -a23 / a21, -a24 / a21
    a[2, 3] = 1.0
    a[3, 3], a[3, 2], a[3, 4] = -a32 / a31, -a33 / a31, -a34 / a31
    a[4, 5] = 1.0
    a[5, 5], a[5, 4], a[5, 2] = -a42 / a41, -a43 / a41, -a44 / a41
    a[6, 6] = -a52 / a51
    return LinearModel(a, PRINTED_STATES, v, "continuous", None, "seed 001 eq. (2.2) as printed")


def printed_closed_form_speed(vehicle: VehicleParams) -> float:
    """Seed 001 §2's closed-form speed, as printed (the scan is damaged; NOTES.md)::

        v = (2 [m A12 (L1² k_f + L2² k_r)]^½ - I_z^½ (L1 k_f + L2 k_r))
            / (m I_z^½ (1 + (L1 k_f + L2 k_r) / A12))

    It does not give the paper's 33.14 m/s with the printed parameters.
    """
    body, tyres = vehicle.body, vehicle.tyres
    m, iz, l1, l2 = body.mass, body.yaw_inertia, body.cg_to_front_axle, body.cg_to_rear_axle
    kf, kr = tyres.front_cornering_stiffness, tyres.rear_cornering_stiffness
    a12 = kf + kr
    numerator = 2.0 * math.sqrt(m * a12 * (l1 * l1 * kf + l2 * l2 * kr)) - math.sqrt(iz) * (l1 * kf + l2 * kr)
    return numerator / (m * math.sqrt(iz) * (1.0 + (l1 * kf + l2 * kr) / a12))


__all__ = ["PAPER_CRITICAL_SPEED", "PRINTED_STATES", "printed_closed_form_speed", "printed_system"]
