"""Bicycle and 3-DOF vehicle models and the VehicleBody stepper (seed 000 eq. 7–17, 21–51; 001 eq. 1.1–1.2).

References are hand-evaluated seed equations, closed-form steady states, an independent
transcription of the printed eq. 39–51, and independent integrators (fine-step RK4, scipy
solve_ivp), never the code's own output.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from eps_sim.models.integrators import rk4_step
from eps_sim.models.suspension import roll_parameters
from eps_sim.models.tyres import BrushAxleTyre, LinearAxleTyre
from eps_sim.models.vehicle import (NonlinearBicycle, NonlinearRoll3dof, VehicleBody, bicycle_linear_dynamics,
                                    bicycle_matrices, bicycle_matrices_beta, bicycle_nonlinear_dynamics,
                                    planar_kinematics, roll3dof_linear_dynamics, roll3dof_matrices,
                                    roll3dof_nonlinear_dynamics, steady_roll_angle)
from eps_sim.params import RollKinematicsParams, RollParams

DT = 0.001
S = np.diag([1.0, 1.0, -1.0, -1.0])   # seed phi_s = -phi (ISO)


def linear_tyres(car):
    t = car.tyres
    return (LinearAxleTyre(t.front_cornering_stiffness, t.front_camber_stiffness, t.pneumatic_trail),
            LinearAxleTyre(t.rear_cornering_stiffness, t.rear_camber_stiffness, t.pneumatic_trail))


def brush_tyres(car):
    t = car.tyres
    return (BrushAxleTyre(t.front_cornering_stiffness, t.friction_coefficient, t.contact_half_length,
                          t.front_camber_stiffness),
            BrushAxleTyre(t.rear_cornering_stiffness, t.friction_coefficient, t.contact_half_length,
                          t.rear_camber_stiffness))


def run(body: VehicleBody, delta, speed, steps: int) -> np.ndarray:
    """Step ``steps`` times; ``delta``/``speed`` are constants or callables of the step index."""
    out = np.empty((steps, 4))
    for k in range(steps):
        d = delta(k) if callable(delta) else delta
        u = speed(k) if callable(speed) else speed
        body.step(d, u)
        out[k] = (body.v, body.r, body.phi, body.phi_dot)
    return out


# ---------------------------------------------------------------- linear bicycle (000 eq. 15–17)

def test_bicycle_matrices_eq15_16_by_hand(seed000):
    a_matrix, b_vector = bicycle_matrices(seed000.body, seed000.tyres, 20.0)
    # eq. 15: -(C_F + C_R)/(u m) = -1e5/2e4; -((a C_F - b C_R)/(u m) + u) = -(-5000/20000 + 20)
    # eq. 16: -(a C_F - b C_R)/(u I_z) = 5000/31200; -(a² C_F + b² C_R)/(u I_z) = -156500/31200
    expected_a = [[-5.0, -19.75], [5000.0 / 31_200.0, -156_500.0 / 31_200.0]]
    np.testing.assert_allclose(a_matrix, expected_a, rtol=1e-14)
    np.testing.assert_allclose(b_vector, [50.0, 60_000.0 / 1560.0], rtol=1e-14)


def test_beta_form_eq1_1_1_2_by_hand(seed001):
    # 001: m = 2000, I_z = 3000, L1 = 1.0, L2 = 1.8, K_f = K_r = 140000, speed 20 m/s
    a_matrix, b_vector = bicycle_matrices_beta(seed001.body, seed001.tyres, 20.0)
    expected_a = [[-280_000 / (2000 * 20), -(1.0 + (140_000 - 252_000) / (2000 * 400))],
                  [-(140_000 - 252_000) / 3000, -(140_000 + 1.8**2 * 140_000) / (3000 * 20)]]
    np.testing.assert_allclose(a_matrix, expected_a, rtol=1e-14)
    np.testing.assert_allclose(b_vector, [140_000 / (2000 * 20), 140_000 / 3000], rtol=1e-14)


@pytest.mark.parametrize("speed", [3.0, 20.0, 45.0])
def test_v_r_form_equals_beta_form(seed001, speed):
    """v = u beta: A_beta = T A T^-1, B_beta = T B with T = diag(1/u, 1)."""
    a_vr, b_vr = bicycle_matrices(seed001.body, seed001.tyres, speed)
    a_beta, b_beta = bicycle_matrices_beta(seed001.body, seed001.tyres, speed)
    t = np.diag([1.0 / speed, 1.0])
    np.testing.assert_allclose(t @ a_vr @ np.linalg.inv(t), a_beta, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(t @ b_vr, b_beta, rtol=1e-12)
    # and trajectories: integrate both with RK4 and compare v with u beta
    x_vr, x_beta = np.zeros(2), np.zeros(2)
    for k in range(1500):
        delta = 0.02 * math.sin(0.004 * k)
        x_vr = rk4_step(lambda x: a_vr @ x + b_vr * delta, x_vr, DT)
        x_beta = rk4_step(lambda x: a_beta @ x + b_beta * delta, x_beta, DT)
    assert x_vr[0] == pytest.approx(speed * x_beta[0], rel=1e-10)
    assert x_vr[1] == pytest.approx(x_beta[1], rel=1e-10)


# ---------------------------------------------------------------- linear 3-DOF (000 eq. 39–51)

def printed_3dof_matrices(p: dict, u: float) -> tuple[np.ndarray, np.ndarray]:
    """000 eq. 39–51 as printed: seed roll sign, PER-TYRE stiffnesses C_af, C_ar, C_gf, C_gr.

    Signs lost in the scan are taken from eq. 36–37: a13, a23 '+', a24 '-(…)/(u I_z)'.
    """
    M, Iz, a, b = p["M"], p["Iz"], p["a"], p["b"]
    ms, h, g, Isx, Kt, Ct = p["ms"], p["h"], p["g"], p["Isx"], p["Kt"], p["Ct"]
    Caf, Car, Cgf, Cgr = p["Caf"], p["Car"], p["Cgf"], p["Cgr"]
    Ksf, Ksr, Kcf, Kcr, Klf, Klr = p["Ksf"], p["Ksr"], p["Kcf"], p["Kcr"], p["Klf"], p["Klr"]
    roll_sum = 2 * Caf * Ksf + 2 * Cgf * Kcf + 2 * Car * Ksr + 2 * Cgr * Kcr
    a11 = -(2 * Caf + 2 * Car) / (u * M)                                                    # eq. 40
    a12 = -((2 * a * Caf - 2 * b * Car) / (u * M) + u)                                      # eq. 41
    a13 = roll_sum / M                                                                      # eq. 42
    a14 = -(2 * Caf * Klf + 2 * Car * Klr) / (u * M)                                        # eq. 43
    a21 = -(2 * a * Caf - 2 * b * Car) / (u * Iz)                                           # eq. 44
    a22 = -(2 * a * a * Caf + 2 * b * b * Car) / (u * Iz)                                   # eq. 45
    a23 = (2 * a * Caf * Ksf + 2 * a * Cgf * Kcf - 2 * b * Car * Ksr - 2 * b * Cgr * Kcr) / Iz  # eq. 46
    a24 = -(2 * a * Caf * Klf - 2 * b * Car * Klr) / (u * Iz)                               # eq. 47
    a41 = ms * h * (2 * Caf + 2 * Car) / (u * M * Isx)                                      # eq. 48
    a42 = ms * h * (2 * a * Caf - 2 * b * Car) / (u * M * Isx)                              # eq. 49
    a43 = -(ms * h * roll_sum + M * (Kt - ms * g * h)) / (M * Isx)                          # eq. 50
    a44 = (ms * h * (2 * Caf * Klf + 2 * Car * Klr) - u * M * Ct) / (u * M * Isx)           # eq. 51
    a_matrix = np.array([[a11, a12, a13, a14], [a21, a22, a23, a24], [0, 0, 0, 1], [a41, a42, a43, a44]])
    b_vector = np.array([2 * Caf / M, 2 * a * Caf / Iz, 0.0, -2 * ms * h * Caf / (M * Isx)])  # eq. 39
    return a_matrix, b_vector


def test_roll3dof_matrices_equal_printed_eq39_51_with_iso_roll_sign(seed000):
    kin = RollKinematicsParams(roll_steer_front=0.12, roll_steer_rear=-0.04, roll_camber_front=0.8,
                               roll_camber_rear=0.6, roll_lateral_front=0.05, roll_lateral_rear=0.03)
    tyres = dataclasses.replace(seed000.tyres, front_cornering_stiffness=60_000.0, rear_cornering_stiffness=70_000.0,
                                front_camber_stiffness=4000.0, rear_camber_stiffness=3000.0)
    roll = RollParams(roll_stiffness=54_984.12, roll_damping=1664.65)
    seed = dict(M=1000.0, Iz=1560.0, a=1.2, b=1.3, ms=900.0, h=0.5, g=9.807, Isx=400.0, Kt=54_984.12,
                Ct=1664.65, Caf=30_000.0, Car=35_000.0, Cgf=2000.0, Cgr=1500.0,    # per tyre = axle / 2
                Ksf=0.12, Ksr=-0.04, Kcf=0.8, Kcr=0.6, Klf=0.05, Klr=0.03)
    for u in (5.0, 20.0, 38.0):
        a_iso, b_iso = roll3dof_matrices(seed000.body, tyres, kin, roll, u)
        a_seed, b_seed = printed_3dof_matrices(seed, u)
        np.testing.assert_allclose(a_iso, S @ a_seed @ S, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(b_iso, S @ b_seed, rtol=1e-12, atol=1e-15)


def test_roll3dof_without_roll_kinematics_contains_the_bicycle(seed000):
    roll = roll_parameters(seed000)
    a3, b3 = roll3dof_matrices(seed000.body, seed000.tyres, RollKinematicsParams(), roll, 20.0)
    a2, b2 = bicycle_matrices(seed000.body, seed000.tyres, 20.0)
    np.testing.assert_allclose(a3[:2, :2], a2, rtol=1e-14)
    np.testing.assert_array_equal(a3[:2, 2:], 0.0)
    np.testing.assert_allclose(b3[:2], b2, rtol=1e-14)


def test_steady_roll_angle_formula(seed000):
    roll = roll_parameters(seed000)
    # m_s h' a_y / (K_t - m_s g h') = 900·0.5·4 / (54984.12 - 4413.15)
    assert steady_roll_angle(seed000.body, roll, 4.0) == pytest.approx(1800.0 / (54_984.12 - 4413.15), rel=1e-6)


# ---------------------------------------------------------------- stepper: step steer to steady state

def test_linear_bicycle_step_steer_settles_to_eq20(seed000):
    body = VehicleBody(seed000, "bicycle", linear=True, dt=DT)
    run(body, 0.01, 20.0, 8000)
    yaw = 0.01 * 20.0 / 2.82                          # eq. 20: u / (l + k_us u²) · delta
    beta = 0.01 * (1.3 - 3.84) / 2.82                 # (b - m a u²/(l C_R)) / (l + k u²) · delta
    a_y = 20.0 * yaw
    assert body.r == pytest.approx(yaw, rel=1e-9)
    assert body.v == pytest.approx(20.0 * beta, rel=1e-9)
    assert body.beta == pytest.approx(math.atan2(20.0 * beta, 20.0), rel=1e-9)
    assert body.a_y == pytest.approx(a_y, rel=1e-9)
    # delta - l r / u = k_us a_y at steady state (the definition of k_us)
    assert body.understeer_angle == pytest.approx(0.0008 * a_y, rel=1e-8)
    # axle forces carry m a_y b/l and m a_y a/l; slip = force / stiffness
    assert body.F_yf == pytest.approx(1000.0 * a_y * 1.3 / 2.5, rel=1e-8)
    assert body.F_yr == pytest.approx(1000.0 * a_y * 1.2 / 2.5, rel=1e-8)
    assert body.alpha_f == pytest.approx(1000.0 * a_y * 1.3 / 2.5 / 50_000, rel=1e-8)
    # aligning moments -t_p F_y (t_p = 0.025 m), steering-axis moment -(t_p + t_m) F_yf (t_m = 0.02 m)
    assert body.M_zf == pytest.approx(-0.025 * body.F_yf, rel=1e-12)
    assert body.M_zr == pytest.approx(-0.025 * body.F_yr, rel=1e-12)
    assert body.steering_axis_moment == pytest.approx(-0.045 * body.F_yf, rel=1e-12)
    assert body.steering_axis_moment < 0.0         # restoring in a left turn
    assert body.psi == pytest.approx(np.sum(run(VehicleBody(seed000, "bicycle", dt=DT), 0.01, 20.0, 8000)[:, 1]) * DT,
                                     rel=2e-3)


def test_linear_roll3dof_step_steer_settles_to_closed_form(seed000):
    body = VehicleBody(seed000, "roll3dof", linear=True, dt=DT)
    states = run(body, 0.01, 20.0, 8000)
    g_roll = 450.0 / (54_984.12387 - 4413.15)          # m_s h' / (K_t - m_s g h')
    k_eff = 0.0008 + 0.1 * g_roll                      # roll steer 0.1 at the front, camber cancels
    yaw = 0.01 * 20.0 / (2.5 + k_eff * 400.0)
    assert body.r == pytest.approx(yaw, rel=1e-7)
    assert body.a_y == pytest.approx(20.0 * yaw, rel=1e-7)
    assert body.phi == pytest.approx(g_roll * 20.0 * yaw, rel=1e-6)
    assert body.phi == pytest.approx(450.0 * body.a_y / (54_984.12387 - 4413.15), rel=1e-6)
    assert body.phi > 0.0 and np.all(states[50:, 2] > 0.0)    # left turn: ISO roll positive throughout
    assert body.phi_dot == pytest.approx(0.0, abs=1e-9)
    assert body.understeer_angle == pytest.approx(k_eff * body.a_y, rel=1e-6)
    # front axle: alpha_f = delta - K_SBR,f phi - (v + a r)/u, force C alpha - C_g K_CBR phi = m a_y b / l
    assert body.F_yf == pytest.approx(1000.0 * body.a_y * 1.3 / 2.5, rel=1e-6)
    assert body.alpha_f == pytest.approx(0.01 - 0.1 * body.phi - (body.v + 1.2 * body.r) / 20.0, rel=1e-12)
    assert body.M_zf == pytest.approx(-0.025 * 50_000 * body.alpha_f, rel=1e-12)   # as LinearAxleTyre


def test_right_turn_rolls_negative(seed000):
    body = VehicleBody(seed000, "roll3dof", linear=True, dt=DT)
    run(body, -0.01, 20.0, 3000)
    assert body.phi < 0.0 and body.r < 0.0 and body.a_y < 0.0 and body.F_yf < 0.0


def test_roll3dof_without_roll_kinematics_tracks_the_bicycle_exactly(seed000):
    flat = dataclasses.replace(seed000, roll_kinematics=RollKinematicsParams())
    delta = lambda k: 0.02 * math.sin(2 * math.pi * 0.7 * k * DT)  # noqa: E731
    s2 = run(VehicleBody(flat, "bicycle", dt=DT), delta, 20.0, 3000)
    s3 = run(VehicleBody(flat, "roll3dof", dt=DT), delta, 20.0, 3000)
    np.testing.assert_allclose(s3[:, :2], s2[:, :2], rtol=1e-9, atol=1e-12)
    assert np.max(np.abs(s3[:, 2])) > 1e-4            # it still rolls


def test_roll3dof_with_very_stiff_roll_approaches_the_bicycle(seed000):
    stiff = dataclasses.replace(seed000, roll=RollParams(roll_stiffness=1e9, roll_damping=4e5))
    delta = lambda k: 0.02 * math.sin(2 * math.pi * 0.7 * k * DT)  # noqa: E731
    s2 = run(VehicleBody(stiff, "bicycle", dt=DT), delta, 20.0, 3000)
    s3 = run(VehicleBody(stiff, "roll3dof", dt=DT), delta, 20.0, 3000)
    scale = np.max(np.abs(s2[:, :2]), axis=0)
    assert np.max(np.abs(s3[:, :2] - s2[:, :2]) / scale) < 1e-5
    assert np.max(np.abs(s3[:, 2])) < 1e-6


# ---------------------------------------------------------------- nonlinear models

FULL_KINEMATICS = RollKinematicsParams(roll_steer_front=0.1, roll_steer_rear=0.05, roll_camber_front=0.8,
                                       roll_camber_rear=0.6, roll_lateral_front=0.04, roll_lateral_rear=0.02)


@pytest.mark.parametrize("dof, kinematics", [("bicycle", None), ("roll3dof", None), ("roll3dof", FULL_KINEMATICS)])
def test_nonlinear_with_linear_tyres_matches_linear_at_small_slip(seed000, dof, kinematics):
    if kinematics is not None:
        seed000 = dataclasses.replace(seed000, roll_kinematics=kinematics)
    front, rear = linear_tyres(seed000)
    delta = lambda k: 0.002 * math.sin(2 * math.pi * 0.5 * k * DT) + (0.001 if k > 500 else 0.0)  # noqa: E731
    lin = VehicleBody(seed000, dof, linear=True, dt=DT)
    non = VehicleBody(seed000, dof, linear=False, front_tyre=front, rear_tyre=rear, dt=DT)
    s_lin = run(lin, delta, 20.0, 3000)
    s_non = run(non, delta, 20.0, 3000)
    scale = np.max(np.abs(s_lin), axis=0)
    cols = 2 if dof == "bicycle" else 4
    assert np.max(np.abs(s_non[:, :cols] - s_lin[:, :cols]) / scale[:cols]) < 1e-4
    for name in ("a_y", "alpha_f", "alpha_r", "F_yf", "F_yr", "M_zf", "M_zr", "steering_axis_moment",
                 "understeer_angle", "x", "y", "psi"):
        assert getattr(non, name) == pytest.approx(getattr(lin, name), rel=1e-3, abs=1e-9), name


def test_nonlinear_functions_reduce_to_linear_matrices(seed000):
    """f(x, u) of the nonlinear models with linear tyres ~ A x + B delta for small x, delta."""
    front, rear = linear_tyres(seed000)
    roll = roll_parameters(seed000)
    x4 = np.array([0.003, -0.002, 0.001, 0.004])
    u = (0.0015, 20.0)
    f3 = roll3dof_nonlinear_dynamics(x4, u, NonlinearRoll3dof.from_parts(seed000.body, seed000.kinematics, roll,
                                                                         front, rear))
    a3, b3 = roll3dof_matrices(seed000.body, seed000.tyres, seed000.kinematics, roll, 20.0)
    np.testing.assert_allclose(f3, a3 @ x4 + b3 * u[0], rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(f3, roll3dof_linear_dynamics(x4, u, seed000.body, seed000.tyres, seed000.kinematics,
                                                            roll), rtol=1e-5, atol=1e-9)
    f2 = bicycle_nonlinear_dynamics(x4[:2], u, NonlinearBicycle.from_body(seed000.body, front, rear))
    np.testing.assert_allclose(f2, bicycle_linear_dynamics(x4[:2], u, seed000.body, seed000.tyres), rtol=1e-5,
                               atol=1e-9)


def test_nonlinear_functions_at_large_angles_by_hand(seed000):
    """alpha = steer - atan2(contact-patch lateral velocity, u); front force along the steered wheel."""
    front, rear = linear_tyres(seed000)
    v, r, delta, u = 0.5, 0.2, 0.3, 10.0
    alpha_f = 0.3 - math.atan2(0.5 + 1.2 * 0.2, 10.0)
    alpha_r = -math.atan2(0.5 - 1.3 * 0.2, 10.0)
    fyf, fyr = 50_000 * alpha_f * math.cos(0.3), 50_000 * alpha_r
    f2 = bicycle_nonlinear_dynamics((v, r), (delta, u), NonlinearBicycle.from_body(seed000.body, front, rear))
    np.testing.assert_allclose(f2, [(fyf + fyr) / 1000 - u * r, (1.2 * fyf - 1.3 * fyr) / 1560], rtol=1e-12)

    roll = roll_parameters(seed000)
    phi, q = 0.05, -0.3
    kin = RollKinematicsParams(roll_steer_front=0.1, roll_steer_rear=0.05, roll_camber_front=0.8,
                               roll_camber_rear=0.6, roll_lateral_front=0.04, roll_lateral_rear=0.02)
    steer_f, steer_r = 0.3 - 0.1 * phi, -0.05 * phi
    alpha_f = steer_f - math.atan2(0.5 + 1.2 * 0.2 - 0.04 * q, 10.0)
    alpha_r = steer_r - math.atan2(0.5 - 1.3 * 0.2 - 0.02 * q, 10.0)
    fyf = (50_000 * alpha_f - 5000 * 0.8 * phi) * math.cos(steer_f)
    fyr = (50_000 * alpha_r - 5000 * 0.6 * phi) * math.cos(steer_r)
    a_y = (fyf + fyr) / 1000
    phi_ddot = (450 * a_y * math.cos(phi) + 900 * 9.807 * 0.5 * math.sin(phi) - roll.roll_stiffness * phi
                - roll.roll_damping * q) / 400
    f4 = roll3dof_nonlinear_dynamics((v, r, phi, q), (delta, u),
                                     NonlinearRoll3dof.from_parts(seed000.body, kin, roll, front, rear))
    np.testing.assert_allclose(f4, [a_y - u * r, (1.2 * fyf - 1.3 * fyr) / 1560, q, phi_ddot], rtol=1e-12)


def test_nonlinear_uses_static_axle_loads(seed000):
    p = NonlinearBicycle.from_body(seed000.body, *brush_tyres(seed000))
    # M g b / l and M g a / l with g = 9.807
    assert p.front_axle_load == pytest.approx(1000 * 9.807 * 1.3 / 2.5)
    assert p.rear_axle_load == pytest.approx(1000 * 9.807 * 1.2 / 2.5)


@pytest.mark.parametrize("dof", ["bicycle", "roll3dof"])
def test_nonlinear_stepper_is_rk4_and_matches_solve_ivp(seed000, dof):
    """Large slip with brush tyres: the unrolled stepper equals rk4_step on f(x, u, p) and an
    independent high-accuracy integrator (DOP853)."""
    front, rear = brush_tyres(seed000)
    roll = roll_parameters(seed000)
    if dof == "bicycle":
        p = NonlinearBicycle.from_body(seed000.body, front, rear)
        f = bicycle_nonlinear_dynamics
        n = 2
    else:
        p = NonlinearRoll3dof.from_parts(seed000.body, seed000.kinematics, roll, front, rear)
        f = roll3dof_nonlinear_dynamics
        n = 4
    delta, speed, steps = 0.06, 20.0, 1500
    body = VehicleBody(seed000, dof, linear=False, front_tyre=front, rear_tyre=rear, dt=DT)
    states = run(body, delta, speed, steps)[:, :n]
    x = np.zeros(n)
    for k in range(200):
        x = rk4_step(lambda s: f(s, (delta, speed), p), x, DT)
        np.testing.assert_allclose(states[k], x, rtol=1e-12, atol=1e-15)
    sol = solve_ivp(lambda t, s: f(s, (delta, speed), p), (0.0, steps * DT), np.zeros(n), method="DOP853",
                    rtol=1e-12, atol=1e-14, t_eval=DT * np.arange(1, steps + 1))
    np.testing.assert_allclose(states, sol.y.T, rtol=0, atol=1e-9)
    # well into the nonlinear range: the front force is below 80 % of the linear C alpha
    assert abs(body.F_yf) < 0.8 * 50_000 * abs(body.alpha_f)
    assert abs(body.F_yf) <= 1.0 * 1000 * 9.807 * 1.3 / 2.5      # mu F_zf
    # post-step a_y is v' + u r from f at the post-step state
    xdot = f(states[-1], (delta, speed), p)
    assert body.a_y == pytest.approx(xdot[0] + speed * body.r, rel=1e-12)


def test_brush_tyre_saturates_lateral_acceleration(seed000):
    front, rear = brush_tyres(seed000)
    body = VehicleBody(seed000, "bicycle", linear=False, front_tyre=front, rear_tyre=rear, dt=DT)
    run(body, 0.3, 20.0, 4000)                # far beyond the adhesion limit
    assert abs(body.a_y) <= 1.0 * 9.807 + 1e-6   # mu g


def test_nonlinear_low_speed_substeps_keep_rk4_stable(seed001):
    front, rear = linear_tyres(seed001)
    body = VehicleBody(seed001, "bicycle", linear=False, front_tyre=front, rear_tyre=rear, dt=0.02)
    lin = VehicleBody(seed001, "bicycle", linear=True, dt=0.02)
    s_non = run(body, 0.01, 0.3, 200)       # |lambda| ~ 660 1/s: 14 substeps of 1.4 ms
    s_lin = run(lin, 0.01, 0.3, 200)
    assert np.all(np.isfinite(s_non))
    np.testing.assert_allclose(s_non[-1, :2], s_lin[-1, :2], rtol=1e-3)


# ---------------------------------------------------------------- ZOH stepper vs RK4 reference

@pytest.mark.parametrize("dof", ["bicycle", "roll3dof"])
def test_zoh_stepper_equals_fine_rk4_reference(seed000, dof):
    """The exact ZOH stepper against RK4 of the same continuous model, x' = A(u) x + B(u) delta with
    psi' = r and the planar kinematics, at 5 sub-steps of 0.2 ms a step. A(u), B(u) are the matrices
    of bicycle_linear_dynamics / roll3dof_linear_dynamics, taken once per speed (the run has two:
    20 and 25 m/s) instead of being rebuilt in each of the reference's 40 000 evaluations. The
    reference is converged: the largest checked difference is at most 0.22 % of its tolerance at
    5 sub-steps (0.1 % at 10, 0.03 % at 40)."""
    roll = roll_parameters(seed000)
    n = 2 if dof == "bicycle" else 4

    def linear_dynamics(x, delta, speed):
        if dof == "bicycle":
            return bicycle_linear_dynamics(x, (delta, speed), seed000.body, seed000.tyres)
        return roll3dof_linear_dynamics(x, (delta, speed), seed000.body, seed000.tyres, seed000.kinematics, roll)

    matrices = {}
    for u in (20.0, 25.0):
        matrices[u] = (bicycle_matrices(seed000.body, seed000.tyres, u) if dof == "bicycle" else
                       roll3dof_matrices(seed000.body, seed000.tyres, seed000.kinematics, roll, u))
        probe = np.array([0.3, -0.2, 0.05, 0.4][:n])
        a_matrix, b_vector = matrices[u]     # the very f of *_linear_dynamics, bit for bit
        assert np.array_equal(a_matrix @ probe + b_vector * 0.02, linear_dynamics(probe, 0.02, u))

    def f(x, delta, speed):
        a_matrix, b_vector = matrices[speed]
        v, r, psi = x[0], x[1], x[n]
        return np.concatenate([a_matrix @ x[:n] + b_vector * delta, [r], planar_kinematics(psi, speed, v, r)[:2]])

    delta = lambda k: 0.03 * math.sin(2 * math.pi * 0.5 * k * DT)  # noqa: E731
    speed = lambda k: 20.0 if k < 1000 else (25.0 if k < 1500 else 20.0)  # noqa: E731
    body = VehicleBody(seed000, dof, linear=True, dt=DT)
    x = np.zeros(n + 3)   # state, psi, x, y
    for k in range(2000):
        body.step(delta(k), speed(k))
        for _ in range(5):
            x = rk4_step(f, x, DT / 5, delta(k), speed(k))
        if k % 97 == 0 or k == 1999:
            np.testing.assert_allclose(body.state, x[:n], rtol=1e-9, atol=1e-12)
            assert body.psi == pytest.approx(x[n], rel=1e-9, abs=1e-12)
            assert body.x == pytest.approx(x[n + 1], abs=1e-5)
            assert body.y == pytest.approx(x[n + 2], abs=1e-5)


def test_linear_output_a_y_is_v_dot_plus_u_r(seed000):
    roll = roll_parameters(seed000)
    body = VehicleBody(seed000, "roll3dof", linear=True, dt=DT)
    run(body, lambda k: 0.02 * math.sin(0.01 * k), 18.0, 400)
    xdot = roll3dof_linear_dynamics(body.state, (body.road_wheel_angle, 18.0), seed000.body, seed000.tyres,
                                    seed000.kinematics, roll)
    assert body.a_y == pytest.approx(xdot[0] + 18.0 * body.r, rel=1e-12)


def test_speed_change_recomputes_and_cache_returns_same_result(seed000):
    a = VehicleBody(seed000, "roll3dof", dt=DT)
    run(a, 0.01, 20.0, 100)
    state_20 = a.state
    run(a, 0.01, 30.0, 100)
    b = VehicleBody(seed000, "roll3dof", dt=DT)
    b.reset(state_20)
    run(b, 0.01, 30.0, 100)
    assert a.state == b.state
    run(a, 0.01, 20.0, 100)       # back to a cached speed
    c = VehicleBody(seed000, "roll3dof", dt=DT)
    c.reset(b.state)
    run(c, 0.01, 20.0, 100)
    assert a.state == c.state


# ---------------------------------------------------------------- kinematics

def test_planar_kinematics_iso_rep103():
    assert planar_kinematics(0.0, 10.0, 1.0, 0.3) == pytest.approx((10.0, 1.0, 0.3))
    assert planar_kinematics(math.pi / 2, 10.0, 1.0, 0.3) == pytest.approx((-1.0, 10.0, 0.3))


def test_steady_turn_draws_the_closed_form_circle(seed000):
    u = 20.0
    r = 0.01 * u / 2.82
    v = u * 0.01 * (1.3 - 3.84) / 2.82
    body = VehicleBody(seed000, "bicycle", dt=DT)
    body.reset((v, r))
    for k in range(1, 6001):
        body.step(0.01, u)
        if k % 1500 == 0:
            t = k * DT
            # x = (u sin rt + v cos rt - v)/r, y = (u - u cos rt + v sin rt)/r for constant v, r
            assert body.psi == pytest.approx(r * t, rel=1e-9)
            assert body.x == pytest.approx((u * math.sin(r * t) + v * math.cos(r * t) - v) / r, abs=1e-4)
            assert body.y == pytest.approx((u - u * math.cos(r * t) + v * math.sin(r * t)) / r, abs=1e-4)
    assert body.y > 0.0     # left turn goes to +y


# ---------------------------------------------------------------- API contract

@pytest.mark.parametrize("linear", [True, False])
@pytest.mark.parametrize("bad_speed", [0.0, -5.0, float("nan"), 0.05])
def test_non_positive_speed_raises(seed000, linear, bad_speed):
    tyres = linear_tyres(seed000)
    body = VehicleBody(seed000, "roll3dof", linear=linear, front_tyre=tyres[0], rear_tyre=tyres[1], dt=DT)
    with pytest.raises(ValueError, match="speed"):
        body.step(0.01, bad_speed)


def test_matrices_refuse_zero_speed(seed000):
    with pytest.raises(ValueError, match="speed"):
        bicycle_matrices(seed000.body, seed000.tyres, 0.0)


def test_constructor_checks(seed000):
    with pytest.raises(ValueError, match="front_tyre"):
        VehicleBody(seed000, "bicycle", linear=False, dt=DT)
    with pytest.raises(ValueError, match="dof"):
        VehicleBody(seed000, "four_wheel", dt=DT)
    with pytest.raises(ValueError, match="dt"):
        VehicleBody(seed000, "bicycle", dt=0.0)


def test_reset_and_state(seed000):
    body = VehicleBody(seed000, "roll3dof", dt=DT)
    assert body.state_names == ("v", "r", "phi", "phi_dot")
    body.reset((0.1, 0.2, 0.01, 0.0), x=1.0, y=2.0, psi=0.5)
    assert body.state == (0.1, 0.2, 0.01, 0.0) and body.pose == (1.0, 2.0, 0.5)
    run(body, 0.0, 15.0, 10)
    body.reset()
    assert body.state == (0.0, 0.0, 0.0, 0.0) and body.pose == (0.0, 0.0, 0.0) and body.F_yf == 0.0
    with pytest.raises(ValueError, match="entries"):
        body.reset((0.1, 0.2))
    bike = VehicleBody(seed000, "bicycle", dt=DT)
    assert bike.state_names == ("v", "r") and bike.state == (0.0, 0.0)
