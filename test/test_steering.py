"""Tests of the column EPS model (seed 001 §1.3–1.4): statics, free response, energy, exactness.

Reference numbers come from closed forms or from an RK4 integration of the equations written out
again here (``reference_rates``), not from the module under test.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Callable

import numpy as np
import pytest
from scipy.integrate import trapezoid
from scipy.optimize import brentq

from eps_sim.models.steering import (ColumnConstants, SteeringColumn, column_derivatives, continuous_matrices,
                                     default_friction_substeps)
from eps_sim.params.vehicle import SteeringParams

DT = 1e-3


def with_(params: SteeringParams, **changes: float) -> SteeringParams:
    return dataclasses.replace(params, **changes)


def column_inertia_total(p: SteeringParams) -> float:
    return p.column_inertia + p.motor_gear_ratio ** 2 * p.motor_inertia


def column_damping_total(p: SteeringParams) -> float:
    return p.column_damping + p.motor_gear_ratio ** 2 * p.motor_damping


# ---------------------------------------------------------------------------- independent reference
def reference_rates(p: SteeringParams, handwheel_mode: str, motor_mode: str, x: list[float],
                    theta_h_now: float, torque_h: float, motor_input: float, moment: float) -> list[float]:
    """The brief's equations, written out independently of the module.

    (J_c + G_a^2 J_m) wc' + (B_c + G_a^2 B_m) wc = K_s(th - tc) + G_a K_a i + M/G_b - F_c tanh(wc/v_s)
    J_h wh' + B_h wh = T_h - K_s(th - tc);  L i' = U - R i - K_e G_a wc.
    """
    if handwheel_mode == "torque":
        th, wh, tc, wc = x[0], x[1], x[2], x[3]
        rest = x[4:]
    else:
        th, wh = theta_h_now, 0.0
        tc, wc = x[0], x[1]
        rest = x[2:]
    ga = p.motor_gear_ratio
    if motor_mode == "current":
        i = motor_input
    elif p.motor_inductance > 0:
        i = rest[0]
    else:
        i = (motor_input - p.motor_back_emf_constant * ga * wc) / p.motor_resistance
    twist_torque = p.torsion_bar_stiffness * (th - tc)
    friction = p.column_coulomb_friction * math.tanh(wc / p.friction_velocity_scale)
    wc_dot = (twist_torque + ga * p.motor_torque_constant * i + moment / p.steering_ratio
              - column_damping_total(p) * wc - friction) / column_inertia_total(p)
    out = []
    if handwheel_mode == "torque":
        out += [wh, (torque_h - p.handwheel_damping * wh - twist_torque) / p.handwheel_inertia]
    out += [wc, wc_dot]
    if motor_mode == "voltage" and p.motor_inductance > 0:
        out.append((motor_input - p.motor_resistance * i - p.motor_back_emf_constant * ga * wc) / p.motor_inductance)
    return out


def reference_step(p: SteeringParams, handwheel_mode: str, motor_mode: str, x: list[float], dt: float,
                   substeps: int, hw_input: float, hw_rate: float, motor_input: float, moment: float) -> list[float]:
    """Classic RK4 with ``substeps`` sub-steps; in angle mode theta_h(t) = theta_h,k + rate * t."""
    h = dt / substeps
    t = 0.0

    def f(state: list[float], tau: float) -> list[float]:
        theta_now = hw_input + hw_rate * tau
        return reference_rates(p, handwheel_mode, motor_mode, state, theta_now, hw_input, motor_input, moment)

    for _ in range(substeps):
        k1 = f(x, t)
        k2 = f([a + 0.5 * h * b for a, b in zip(x, k1)], t + 0.5 * h)
        k3 = f([a + 0.5 * h * b for a, b in zip(x, k2)], t + 0.5 * h)
        k4 = f([a + h * b for a, b in zip(x, k3)], t + h)
        x = [a + h / 6.0 * (b1 + 2 * b2 + 2 * b3 + b4) for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)]
        t += h
    return x


def varying_inputs(handwheel_mode: str, motor_mode: str, t: float) -> tuple[float, float, float, float]:
    """Inputs sampled at the step start t (held over the step by the lockstep contract)."""
    if handwheel_mode == "torque":
        hw, rate = 1.5 * math.sin(2 * math.pi * 1.3 * t) + 0.3, 0.0
    else:
        w = 2 * math.pi * 0.8
        hw, rate = 0.2 * math.sin(w * t), 0.2 * w * math.cos(w * t)
    motor = 8.0 * math.sin(2 * math.pi * 2.0 * t) if motor_mode == "current" else 3.0 * math.sin(2 * math.pi * 1.7 * t)
    moment = -10.0 * math.sin(2 * math.pi * 0.6 * t) + 2.0
    return hw, rate, motor, moment


CONFIGS = [("torque", "current", 0.0), ("torque", "voltage", 0.0), ("torque", "voltage", 5e-4),
           ("angle", "current", 0.0), ("angle", "voltage", 0.0), ("angle", "voltage", 5e-4),
           ("torque", "current", 5e-4)]


# ---------------------------------------------------------------------------- (1) static balance
@pytest.mark.parametrize("motor_mode", ["current", "voltage"])
def test_static_balance_torque_mode_with_spring_load(seed001_steering: SteeringParams, motor_mode: str) -> None:
    """Constant T_h and motor input against a test-only road-wheel spring M_sa = -k delta."""
    col = SteeringColumn(seed001_steering, DT, "torque", motor_mode)
    torque_h, motor_input, k = 2.0, (10.0 if motor_mode == "current" else 1.5), 20000.0
    moment = 0.0
    for _ in range(15000):  # slowest decay: the handwheel mode, ~3 1/s through the column damping
        col.step(torque_h, 0.0, motor_input, moment)
        moment = -k * col.road_wheel_angle  # from the output, applied next step
    current = (motor_input if motor_mode == "current"
               else motor_input / seed001_steering.motor_resistance)  # at rest: i = U/R
    assist = seed001_steering.motor_gear_ratio * seed001_steering.motor_torque_constant * current
    assert abs(col.omega_c) < 1e-9 and abs(col.omega_h) < 1e-9
    assert col.motor_current == pytest.approx(current, rel=1e-9)
    # column balance K_s(th - tc) + G_a K_a i + M_sa/G_b = 0
    residual = col.torsion_bar_torque + assist + moment / seed001_steering.steering_ratio
    assert abs(residual) < 1e-9
    assert col.torsion_bar_torque == pytest.approx(torque_h, rel=1e-9)
    # closed form: tc = G_b^2 (T_h + G_a K_a i) / k; th = tc + T_h / K_s
    theta_c = seed001_steering.steering_ratio ** 2 * (torque_h + assist) / k
    assert col.theta_c == pytest.approx(theta_c, rel=1e-9)
    assert col.theta_h == pytest.approx(theta_c + torque_h / seed001_steering.torsion_bar_stiffness, rel=1e-9)
    assert col.road_wheel_angle == pytest.approx(theta_c / 15.0, rel=1e-9)
    assert col.theta_m == pytest.approx(30.0 * theta_c, rel=1e-9)
    assert col.assist_torque_column == pytest.approx(assist, rel=1e-9)
    assert col.motor_torque == pytest.approx(0.02 * current, rel=1e-9)


@pytest.mark.parametrize("motor_input, moment", [(0.0, 5.0), (5.0, 0.0)], ids=["steering-axis-moment", "motor-current"])
def test_iso_signs(seed001_steering: SteeringParams, motor_input: float, moment: float) -> None:
    """Positive M_sa and positive current turn the road wheels to the left (positive delta)."""
    col = SteeringColumn(seed001_steering, DT, "angle", "current")
    col.reset(motor_current=motor_input)
    for _ in range(50):
        col.step(0.0, 0.0, motor_input, moment)
    assert col.road_wheel_angle > 0.0 and col.road_wheel_rate > 0.0
    assert col.torsion_bar_torque < 0.0  # the held handwheel resists


# ---------------------------------------------------------------------------- (2) free response
def zero_crossing_frequency(samples: list[float], dt: float) -> float:
    """Angular frequency pi / (mean spacing of zero crossings), crossings linearly interpolated."""
    crossings = []
    for k in range(1, len(samples)):
        a, b = samples[k - 1], samples[k]
        if a == 0.0 or a * b < 0.0:
            crossings.append((k - 1 + a / (a - b)) * dt)
    assert len(crossings) >= 5
    spacing = (crossings[-1] - crossings[0]) / (len(crossings) - 1)
    return math.pi / spacing


@pytest.mark.parametrize("handwheel_damping", [None, 1.0])
def test_handwheel_free_response_against_held_column(seed001_steering: SteeringParams,
                                                     handwheel_damping: float | None) -> None:
    p = with_(seed001_steering, column_inertia=1e6)  # the column does not move
    if handwheel_damping is not None:
        p = with_(p, handwheel_damping=handwheel_damping)
    col = SteeringColumn(p, DT, "torque", "current")
    col.reset(theta_h=0.01)
    twist = []
    for _ in range(500):
        col.step(0.0, 0.0, 0.0, 0.0)
        twist.append(col.theta_h - col.theta_c)
    jh, bh, ks = p.handwheel_inertia, p.handwheel_damping, p.torsion_bar_stiffness
    damped = math.sqrt(ks / jh - (bh / (2 * jh)) ** 2)
    measured = zero_crossing_frequency(twist, DT)
    assert measured == pytest.approx(damped, rel=5e-3)
    if handwheel_damping is not None:  # the check tells damped from undamped
        assert abs(measured / math.sqrt(ks / jh) - 1.0) > 0.02
    assert abs(col.theta_c) < 1e-6


# ---------------------------------------------------------------------------- (3) energy
def stored_energy(p: SteeringParams, col: SteeringColumn) -> float:
    """1/2 J_h wh^2 + 1/2 (J_c + G_a^2 J_m) wc^2 + 1/2 K_s (th - tc)^2 + 1/2 L i^2."""
    electric = 0.5 * p.motor_inductance * col.motor_current ** 2 if col.state_names[-1] == "motor_current" else 0.0
    return (0.5 * p.handwheel_inertia * col.omega_h ** 2 + 0.5 * column_inertia_total(p) * col.omega_c ** 2
            + 0.5 * p.torsion_bar_stiffness * (col.theta_h - col.theta_c) ** 2 + electric)


@pytest.mark.parametrize("motor_mode, inductance", [("current", 0.0), ("voltage", 0.0), ("voltage", 5e-4)])
def test_energy_never_increases(seed001_steering: SteeringParams, motor_mode: str, inductance: float) -> None:
    p = with_(seed001_steering, motor_inductance=inductance)
    col = SteeringColumn(p, DT, "torque", motor_mode)
    col.reset(theta_h=0.05, omega_c=-1.0, motor_current=3.0 if inductance > 0 else 0.0)
    energy = [stored_energy(p, col)]
    for _ in range(2000):
        col.step(0.0, 0.0, 0.0, 0.0)
        energy.append(stored_energy(p, col))
    increments = np.diff(energy)
    assert np.all(increments <= 1e-14 * energy[0])
    assert energy[-1] < 1e-3 * energy[0]


def test_back_emf_dissipates_and_energy_balance(seed001_steering: SteeringParams) -> None:
    """E0 - E(t) = integral of B_h wh^2 + B_eq wc^2 + R i^2; in voltage mode with U = 0,
    i = -K_e G_a wc / R and the R i^2 (back-EMF) share is needed to close the balance."""
    fine_dt = 1e-5
    for motor_mode in ("current", "voltage"):
        col = SteeringColumn(seed001_steering, fine_dt, "torque", motor_mode)
        col.reset(theta_h=0.05, omega_c=-0.5)
        e0 = stored_energy(seed001_steering, col)
        mechanical, electrical = [0.0], [0.0]  # at t = 0 (omega_c = -0.5)
        mechanical[0] = column_damping_total(seed001_steering) * 0.25
        electrical[0] = ((seed001_steering.motor_back_emf_constant * 30 * 0.5) ** 2 / 0.15 if motor_mode == "voltage"
                         else 0.0)
        for _ in range(20000):  # 0.2 s
            col.step(0.0, 0.0, 0.0, 0.0)
            mechanical.append(seed001_steering.handwheel_damping * col.omega_h ** 2
                              + column_damping_total(seed001_steering) * col.omega_c ** 2)
            electrical.append(seed001_steering.motor_resistance * col.motor_current ** 2)
        lost = e0 - stored_energy(seed001_steering, col)
        dissipated_mechanical = float(trapezoid(mechanical, dx=fine_dt))
        dissipated_electrical = float(trapezoid(electrical, dx=fine_dt))
        assert lost == pytest.approx(dissipated_mechanical + dissipated_electrical, rel=1e-6)
        if motor_mode == "voltage":
            back_emf = seed001_steering.motor_back_emf_constant
            assert col.motor_current == pytest.approx(-back_emf * 30 * col.omega_c / 0.15, rel=1e-12)
            assert dissipated_electrical > 0.05 * lost
        else:
            assert dissipated_electrical == 0.0


# ---------------------------------------------------------------------------- (4) exactness
@pytest.mark.parametrize("handwheel_mode, motor_mode, inductance", CONFIGS)
def test_zoh_equals_fine_rk4_reference(seed001_steering: SteeringParams, handwheel_mode: str, motor_mode: str,
                                       inductance: float) -> None:
    p = with_(seed001_steering, motor_inductance=inductance)
    col = SteeringColumn(p, DT, handwheel_mode, motor_mode)
    assert col.substeps == 0  # linear: exact ZOH
    x = list(col.state)
    worst = 0.0
    previous_current = 0.0
    previous_rate = 0.0
    for k in range(1000):
        hw, rate, motor, moment = varying_inputs(handwheel_mode, motor_mode, k * DT)
        col.step(hw, rate, motor, moment)
        x = reference_step(p, handwheel_mode, motor_mode, x, DT, 50, hw, rate, motor, moment)
        worst = max(worst, max(abs(a - b) for a, b in zip(col.state, x)))
        names = dict(zip(col.state_names, x))
        wc, tc = names["omega_c"], names["theta_c"]
        if handwheel_mode == "angle":
            theta_h = hw + rate * DT
            assert col.theta_h == pytest.approx(theta_h, abs=1e-15)
            reaction = (p.handwheel_inertia * (rate - previous_rate) / DT + p.handwheel_damping * rate
                        + p.torsion_bar_stiffness * (theta_h - tc))
            assert col.handwheel_torque == pytest.approx(reaction, abs=1e-6)
        else:
            assert col.handwheel_torque == hw
        if motor_mode == "current":
            voltage = (p.motor_resistance * motor + p.motor_inductance * (motor - previous_current) / DT
                       + p.motor_back_emf_constant * 30.0 * wc)
            assert col.motor_current == motor
            assert col.motor_voltage == pytest.approx(voltage, abs=1e-7)
        else:
            assert col.motor_voltage == motor
            if inductance == 0.0:
                assert col.motor_current == pytest.approx((motor - 0.02 * 30.0 * wc) / 0.15, abs=1e-7)
        previous_current, previous_rate = motor, rate
    assert worst < 1e-9
    assert max(abs(v) for v in x) > 1e-3  # the run did move


@pytest.mark.parametrize("handwheel_mode, motor_mode, inductance", CONFIGS)
def test_derivatives_and_matrices_match_reference(seed001_steering: SteeringParams, handwheel_mode: str,
                                                  motor_mode: str, inductance: float) -> None:
    p = with_(seed001_steering, motor_inductance=inductance, column_coulomb_friction=0.7)
    consts = ColumnConstants.from_params(p, handwheel_mode, motor_mode)
    a, b, names, inputs = continuous_matrices(consts)
    assert names == SteeringColumn(p, DT, handwheel_mode, motor_mode).state_names
    assert len(inputs) == 3
    rng = np.random.default_rng(7)
    for _ in range(20):
        x = list(rng.normal(size=len(names)))
        u = list(rng.normal(size=3))
        expected = reference_rates(p, handwheel_mode, motor_mode, x, u[0], u[0], u[1], u[2])
        assert column_derivatives(x, u, consts) == pytest.approx(expected, rel=1e-12, abs=1e-9)
        # linear part: the friction enters only the omega_c row, as -F_c tanh(wc / v_s) / J_eq
        linear = a @ np.array(x) + b @ np.array(u)
        wc = x[names.index("omega_c")]
        linear[names.index("omega_c")] -= 0.7 * math.tanh(wc / p.friction_velocity_scale) / column_inertia_total(p)
        assert linear == pytest.approx(expected, rel=1e-12, abs=1e-9)


def test_angle_mode_eigenvalues_closed_form(seed001_steering: SteeringParams) -> None:
    """Held handwheel, current mode: J_eq s^2 + B_eq s + K_s = 0."""
    a, _, _, _ = SteeringColumn(seed001_steering, DT, "angle", "current").continuous_matrices()
    jeq, beq, ks = 0.0044 + 900 * 5e-5, 0.3 + 900 * 0.02, 115.0
    disc = math.sqrt(beq ** 2 - 4 * jeq * ks)
    expected = sorted([(-beq - disc) / (2 * jeq), (-beq + disc) / (2 * jeq)])
    assert sorted(np.linalg.eigvals(a).real) == pytest.approx(expected, rel=1e-12)


# ---------------------------------------------------------------------------- (5) angle mode
def test_angle_mode_static_reaction_and_column_follows(seed001_steering: SteeringParams) -> None:
    col = SteeringColumn(seed001_steering, DT, "angle", "current")
    theta_h, current, moment = 0.05, 5.0, -20.0
    col.reset(motor_current=current)
    for _ in range(6000):  # slow pole of J_eq s^2 + B_eq s + K_s: -6.5 1/s
        col.step(theta_h, 0.0, current, moment)
    external = (seed001_steering.motor_gear_ratio * seed001_steering.motor_torque_constant * current
                + moment / seed001_steering.steering_ratio)
    assert abs(col.omega_c) < 1e-9
    assert col.theta_c == pytest.approx(theta_h + external / seed001_steering.torsion_bar_stiffness, rel=1e-9)
    assert col.handwheel_torque == pytest.approx(col.torsion_bar_torque, rel=1e-9)
    assert col.handwheel_torque == pytest.approx(-external, rel=1e-9)
    assert col.theta_h == theta_h and col.omega_h == 0.0
    # no load: the column follows the handwheel exactly
    for _ in range(6000):
        col.step(theta_h, 0.0, 0.0, 0.0)
    assert col.theta_c == pytest.approx(theta_h, abs=1e-10)
    assert abs(col.handwheel_torque) < 1e-8


@pytest.mark.parametrize("motor_mode, back_emf_damping", [("current", 0.0), ("voltage", 900 * 0.02 * 0.02 / 0.15)])
def test_angle_mode_ramp_lag_and_reaction(seed001_steering: SteeringParams, motor_mode: str,
                                          back_emf_damping: float) -> None:
    """Steady handwheel ramp: wc = rate, K_s lag = B_total rate, T_h = (B_h + B_total) rate."""
    rate = 0.5
    col = SteeringColumn(seed001_steering, DT, "angle", motor_mode)
    col.reset(omega_h=rate)
    for k in range(6000):
        col.step(rate * k * DT, rate, 0.0, 0.0)
    damping = column_damping_total(seed001_steering) + back_emf_damping
    assert col.theta_h == pytest.approx(rate * 6000 * DT, rel=1e-12)
    assert col.omega_c == pytest.approx(rate, rel=1e-9)
    assert col.theta_h - col.theta_c == pytest.approx(damping * rate / seed001_steering.torsion_bar_stiffness, rel=1e-9)
    assert col.handwheel_torque == pytest.approx((seed001_steering.handwheel_damping + damping) * rate, rel=1e-9)


# ---------------------------------------------------------------------------- (6) inductance
@pytest.mark.parametrize("handwheel_mode", ["torque", "angle"])
def test_voltage_mode_inductance_negligible_for_slow_input(seed001_steering: SteeringParams,
                                                           handwheel_mode: str) -> None:
    """L/R = 0.67 ms against a 0.5 Hz voltage: the L > 0 and L = 0 models agree to ~0.2 %."""
    runs = {}
    for inductance in (0.0, 1e-4):
        col = SteeringColumn(with_(seed001_steering, motor_inductance=inductance), DT, handwheel_mode, "voltage")
        currents, angles = [], []
        for k in range(4000):
            u = 2.0 * math.sin(2 * math.pi * 0.5 * k * DT)
            col.step(0.0, 0.0, u, 0.0)
            currents.append(col.motor_current)
            angles.append(col.theta_c)
        runs[inductance] = (np.array(currents), np.array(angles))
    (i0, a0), (i1, a1) = runs[0.0], runs[1e-4]
    assert np.max(np.abs(i1 - i0)) < 1e-2 * np.max(np.abs(i0))
    assert np.max(np.abs(a1 - a0)) < 1e-2 * np.max(np.abs(a0))
    assert np.max(np.abs(i1 - i0)) > 1e-5 * np.max(np.abs(i0))  # the two models are not the same code path


# ---------------------------------------------------------------------------- (7) friction
def test_friction_small_torque_barely_moves_column(seed001_steering: SteeringParams) -> None:
    """T_h = 0.5 N*m < F_c = 1 N*m: creep speed solves T_h = (B_h + B_eq) w + F_c tanh(w / v_s)."""
    p = with_(seed001_steering, column_coulomb_friction=1.0)
    torque_h = 0.5
    col = SteeringColumn(p, DT, "torque", "current")
    free = SteeringColumn(seed001_steering, DT, "torque", "current")
    assert col.substeps == default_friction_substeps(col.consts, DT) == 3
    for _ in range(20000):  # the handwheel rings against the stuck column, decaying at ~0.9 1/s
        col.step(torque_h, 0.0, 0.0, 0.0)
        free.step(torque_h, 0.0, 0.0, 0.0)
    damping = p.handwheel_damping + column_damping_total(p)
    creep = brentq(lambda w: damping * w + 1.0 * math.tanh(w / p.friction_velocity_scale) - torque_h, 0.0, 1.0)
    assert col.omega_c == pytest.approx(creep, rel=1e-6)
    assert free.omega_c == pytest.approx(torque_h / damping, rel=1e-6)
    assert col.theta_c < 0.2 * free.theta_c
    assert col.torsion_bar_torque == pytest.approx(torque_h - p.handwheel_damping * creep, rel=1e-6)


@pytest.mark.parametrize("handwheel_mode, motor_mode, inductance", CONFIGS)
def test_rk4_variants_with_negligible_friction_match_zoh(seed001_steering: SteeringParams, handwheel_mode: str,
                                                         motor_mode: str, inductance: float) -> None:
    """The RK4 friction code, with F_c -> 0, reproduces the exact linear update."""
    p = with_(seed001_steering, motor_inductance=inductance)
    exact = SteeringColumn(p, DT, handwheel_mode, motor_mode)
    rk4 = SteeringColumn(with_(p, column_coulomb_friction=1e-12), DT, handwheel_mode, motor_mode, substeps=20)
    for k in range(1000):
        inputs = varying_inputs(handwheel_mode, motor_mode, k * DT)
        exact.step(*inputs)
        rk4.step(*inputs)
        assert rk4.state == pytest.approx(exact.state, abs=1e-9)
        for name in ("theta_h", "omega_h", "handwheel_torque", "motor_current", "motor_voltage"):
            assert getattr(rk4, name) == pytest.approx(getattr(exact, name), abs=1e-7)


@pytest.mark.parametrize("handwheel_mode, motor_mode, inductance",
                         [("torque", "current", 0.0), ("angle", "voltage", 0.0), ("torque", "voltage", 5e-4)])
def test_friction_default_substeps_against_reference(seed001_steering: SteeringParams, handwheel_mode: str,
                                                     motor_mode: str, inductance: float) -> None:
    """Default sub-stepping vs an independent RK4 reference with 40 sub-steps, through velocity reversals."""
    p = with_(seed001_steering, motor_inductance=inductance, column_coulomb_friction=1.0)
    col = SteeringColumn(p, DT, handwheel_mode, motor_mode)
    assert col.substeps >= 3
    x = list(col.state)
    scale = 0.0
    for k in range(1000):
        inputs = varying_inputs(handwheel_mode, motor_mode, k * DT)
        col.step(*inputs)
        x = reference_step(p, handwheel_mode, motor_mode, x, DT, 40, *inputs)
        scale = max(scale, max(abs(v) for v in x))
        assert col.state == pytest.approx(x, abs=1e-5 * max(scale, 1.0))


# ---------------------------------------------------------------------------- API details
def test_reset_and_invalid_arguments(seed001_steering: SteeringParams) -> None:
    col = SteeringColumn(seed001_steering, DT, "angle", "current")
    col.reset(theta_h=0.1, omega_h=0.2, theta_c=0.05, motor_current=2.0)
    assert col.handwheel_torque == pytest.approx(0.0261 * 0.2 + 115.0 * 0.05)
    assert col.motor_voltage == pytest.approx(0.15 * 2.0)
    assert col.state == (0.05, 0.0)
    twin = SteeringColumn(seed001_steering, DT, "angle", "current")
    twin.reset(theta_h=0.1, omega_h=0.2, theta_c=0.05, motor_current=2.0)
    col.step(0.1, 0.2, 1.0, 3.0)
    SteeringColumn.step(twin, 0.1, 0.2, 1.0, 3.0)  # the class method reaches the same variant
    assert twin.state == col.state and twin.handwheel_torque == col.handwheel_torque
    with pytest.raises(ValueError, match=r"handwheel_mode must be one of .* \(got 'position'\)"):
        SteeringColumn(seed001_steering, DT, "position", "current")
    with pytest.raises(ValueError, match=r"motor_mode must be one of .* \(got 'pwm'\)"):
        SteeringColumn(seed001_steering, DT, "torque", "pwm")
    with pytest.raises(ValueError, match=r"dt must be > 0 s \(got 0\.0\)"):
        SteeringColumn(seed001_steering, 0.0)
    with pytest.raises(ValueError, match=r"substeps must be >= 1 \(got 0\)"):
        SteeringColumn(with_(seed001_steering, column_coulomb_friction=1.0), DT, substeps=0)


def test_step_cost_is_small(seed001_steering: SteeringParams) -> None:
    """Loose guard on the hot path (the measured cost is ~1 us/step; see the report)."""
    import time
    col = SteeringColumn(seed001_steering, DT)
    step: Callable[[float, float, float, float], None] = col.step
    best = math.inf
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(20000):
            step(0.5, 0.0, 1.0, -2.0)
        best = min(best, (time.perf_counter() - t0) / 20000)
    assert best < 20e-6
