"""Understeer gradient, Routh stability and steady-state gains (seed 000 §2.1.2–2.1.4).

Reference numbers are the seed's printed values or closed forms worked out by hand in the
tests (comments show the arithmetic), never the code's own output.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from eps_sim.models import handling as hd
from eps_sim.models.suspension import roll_parameters
from eps_sim.models.vehicle import bicycle_matrices, roll3dof_matrices
from eps_sim.params import RollKinematicsParams

K_US_SEED000 = 0.0008                  # rad/(m/s²), 000 eq. 18 worked example
K_US_DEG_PER_G = 0.44951976774783865   # 000 §2.1.2 (printed to 32 digits)


@pytest.fixture(scope="module")
def oversteer_body(seed000):
    # a = 1.4, b = 1.1, C_F = C_R = 50 kN/rad: k_us = 1000 (1.1 - 1.4) 5e4 / (2.5 · 2.5e9) = -0.0024
    return dataclasses.replace(seed000.body, cg_to_front_axle=1.4, cg_to_rear_axle=1.1)


def test_understeer_gradient_seed000(seed000):
    k = hd.understeer_gradient(seed000.body, seed000.tyres)
    assert k == pytest.approx(K_US_SEED000, rel=1e-12)
    assert hd.to_deg_per_g(k, 9.807) == pytest.approx(K_US_DEG_PER_G, rel=1e-12)
    assert hd.to_deg_per_g(k, 9.807) == pytest.approx(0.44952, abs=5e-6)


def test_understeer_gradient_seed001(seed001):
    # 2000 (1.8 · 140000 - 1.0 · 140000) / (2.8 · 140000²) = 1600 / 392000
    assert hd.understeer_gradient(seed001.body, seed001.tyres) == pytest.approx(1600.0 / 392000.0, rel=1e-12)


def test_characteristic_and_critical_speed(seed000, oversteer_body):
    assert hd.characteristic_speed(2.5, K_US_SEED000) == pytest.approx(55.9017, abs=1e-4)
    k_os = hd.understeer_gradient(oversteer_body, seed000.tyres)
    assert k_os == pytest.approx(-0.0024, rel=1e-12)
    assert hd.critical_speed(2.5, k_os) == pytest.approx(math.sqrt(2.5 / 0.0024), rel=1e-12)   # 32.27 m/s
    with pytest.raises(ValueError, match=r"a characteristic speed needs understeer \(k_us > 0\); got -"):
        hd.characteristic_speed(2.5, k_os)
    with pytest.raises(ValueError, match=r"a critical speed needs oversteer \(k_us < 0\); got "):
        hd.critical_speed(2.5, K_US_SEED000)
    with pytest.raises(ValueError, match=r"a characteristic speed needs understeer \(k_us > 0\); got 0\.0$"):
        hd.characteristic_speed(2.5, 0.0)


def test_yaw_rate_gain_eq20_values():
    # u / (2.5 + 0.0008 u²) by hand
    assert hd.yaw_rate_gain(2.5, K_US_SEED000, 10.0) == pytest.approx(10.0 / 2.58, rel=1e-12)
    assert hd.yaw_rate_gain(2.5, K_US_SEED000, 20.0) == pytest.approx(20.0 / 2.82, rel=1e-12)
    assert hd.yaw_rate_gain(2.5, K_US_SEED000, 100.0) == pytest.approx(100.0 / 10.5, rel=1e-12)
    assert hd.lateral_acceleration_gain(2.5, K_US_SEED000, 20.0) == pytest.approx(400.0 / 2.82, rel=1e-12)
    # neutral steer: r/delta = u / l
    assert hd.yaw_rate_gain(2.5, 0.0, 30.0) == pytest.approx(12.0)


def test_yaw_rate_gain_curve_peak_fig1():
    speeds = np.linspace(0.5, 120.0, 239_001)        # 0.0005 m/s grid
    gains = hd.yaw_rate_gain_curve(2.5, K_US_SEED000, speeds)
    assert gains.shape == speeds.shape
    i = int(np.argmax(gains))
    assert speeds[i] == pytest.approx(55.90, abs=0.005)
    assert gains[i] == pytest.approx(11.18, abs=0.005)
    # increasing below the peak, decreasing above (000 §2.1.4 text)
    assert np.all(np.diff(gains[:i]) > 0) and np.all(np.diff(gains[i + 1:]) < 0)
    peak_speed, peak_gain = hd.yaw_rate_gain_peak(2.5, K_US_SEED000)
    assert peak_speed == pytest.approx(55.9017, abs=1e-4)
    assert peak_gain == pytest.approx(11.1803, abs=1e-4)
    # The seed's text reads "10.6 1/s near 55 m/s" off its Fig. 1; eq. 20 says 11.18 (NOTES.md).
    assert abs(peak_gain - 10.6) > 0.5


def test_routh_coefficients_seed000_by_hand(seed000):
    rc = hd.routh_coefficients(seed000.body, seed000.tyres, 20.0)
    # a1 = [(1.2²·5e4 + 1.3²·5e4)/1560 + 1e5/1000] / 20
    assert rc.a1 == pytest.approx(((72_000 + 84_500) / 1560 + 100.0) / 20.0, rel=1e-12)
    # a0 = [2.5²·5e4·5e4/20² - 1000 (1.2·5e4 - 1.3·5e4)] / (1000·1560)
    assert rc.a0 == pytest.approx((39_062_500 + 5_000_000) / 1.56e6, rel=1e-12)
    assert rc.stable
    a_matrix, _ = bicycle_matrices(seed000.body, seed000.tyres, 20.0)
    assert rc.a1 == pytest.approx(-np.trace(a_matrix), rel=1e-12)
    assert rc.a0 == pytest.approx(np.linalg.det(a_matrix), rel=1e-12)


def test_printed_a0_has_c_af_for_c_ar(seed000):
    """With C_F != C_R the printed ``a C_af - b C_af`` differs from det(A); ``b C_ar`` matches."""
    tyres = dataclasses.replace(seed000.tyres, front_cornering_stiffness=40_000.0, rear_cornering_stiffness=60_000.0)
    m, iz, a, b, l, u = 1000.0, 1560.0, 1.2, 1.3, 2.5, 20.0
    corrected = (l**2 * 40_000 * 60_000 / u**2 - m * (a * 40_000 - b * 60_000)) / (m * iz)   # 43.269
    as_printed = (l**2 * 40_000 * 60_000 / u**2 - m * (a * 40_000 - b * 40_000)) / (m * iz)  # 26.603
    a_matrix, _ = bicycle_matrices(seed000.body, tyres, u)
    assert np.linalg.det(a_matrix) == pytest.approx(corrected, rel=1e-12)
    assert hd.routh_coefficients(seed000.body, tyres, u).a0 == pytest.approx(corrected, rel=1e-12)
    assert abs(as_printed - corrected) > 10.0


@pytest.mark.parametrize("u", [0.5, 5.0, 20.0, 55.9, 100.0, 250.0], ids=lambda u: f"u={u:g}")
def test_understeering_car_is_stable_at_all_speeds(seed000, u):
    assert hd.routh_coefficients(seed000.body, seed000.tyres, u).stable
    a_matrix, _ = bicycle_matrices(seed000.body, seed000.tyres, u)
    assert np.max(np.linalg.eigvals(a_matrix).real) < 0.0


V_CRIT_OVERSTEER = math.sqrt(2.5 / 0.0024)     # 32.275 m/s: the critical speed of ``oversteer_body``


@pytest.mark.parametrize("u, expect_stable", [
    (10.0, True), (V_CRIT_OVERSTEER - 0.2, True), (V_CRIT_OVERSTEER + 0.2, False), (60.0, False),
], ids=["u=10", "v_crit-0.2", "v_crit+0.2", "u=60"])
def test_oversteering_car_unstable_above_critical_speed(seed000, oversteer_body, u, expect_stable):
    rc = hd.routh_coefficients(oversteer_body, seed000.tyres, u)
    assert rc.stable is expect_stable, u
    a_matrix, _ = bicycle_matrices(oversteer_body, seed000.tyres, u)
    assert bool(np.max(np.linalg.eigvals(a_matrix).real) < 0.0) is expect_stable, u


def test_oversteering_car_routh_a0_vanishes_at_the_critical_speed(seed000, oversteer_body):
    assert hd.routh_coefficients(oversteer_body, seed000.tyres, V_CRIT_OVERSTEER).a0 == pytest.approx(0.0, abs=1e-9)


def test_bicycle_sideslip_gain(seed000):
    # (b - m a u² / (l C_R)) / (l + k u²) at 20 m/s: (1.3 - 3.84) / 2.82
    assert hd.sideslip_gain(seed000.body, seed000.tyres, 20.0) == pytest.approx(-2.54 / 2.82, rel=1e-12)
    # zero-sideslip speed sqrt(b l C_R / (m a)) = sqrt(1.3 · 2.5 · 5e4 / 1200)
    u0 = math.sqrt(1.3 * 2.5 * 50_000 / 1200.0)
    assert hd.sideslip_gain(seed000.body, seed000.tyres, u0) == pytest.approx(0.0, abs=1e-12)
    numeric = hd.bicycle_steady_state_gains_numeric(seed000.body, seed000.tyres, 20.0)
    closed = hd.bicycle_steady_state_gains(seed000.body, seed000.tyres, 20.0)
    assert numeric.yaw_rate == pytest.approx(20.0 / 2.82, rel=1e-12)
    assert closed.yaw_rate == pytest.approx(20.0 / 2.82, rel=1e-12)
    assert numeric.sideslip == pytest.approx(-2.54 / 2.82, rel=1e-12)


def _roll_gain(body_ms=900.0, h=0.5, kt=54_984.12387, g=9.807):
    """phi / a_y = m_s h' / (K_t - m_s g h'), rad/(m/s²)."""
    return body_ms * h / (kt - body_ms * g * h)


def test_roll3dof_steady_state_with_roll_steer_and_camber(seed000):
    roll = roll_parameters(seed000)
    u = 20.0
    gains = hd.roll3dof_steady_state_gains(seed000.body, seed000.tyres, seed000.kinematics, roll, u)
    # By hand: k_eff = k_us + G [(K_SBR,f + C_gF K_CBR,f / C_F) - (K_SBR,r + C_gR K_CBR,r / C_R)]
    #                = 0.0008 + G [(0.1 + 5000·0.8/50000) - (0 + 0.08)] = 0.0008 + 0.1 G
    g_roll = _roll_gain()
    k_eff = 0.0008 + 0.1 * g_roll
    yaw = u / (2.5 + k_eff * u * u)                        # 6.2974 1/s
    assert gains.yaw_rate == pytest.approx(yaw, rel=1e-6)
    assert gains.lateral_acceleration == pytest.approx(u * yaw, rel=1e-6)
    assert gains.roll_angle == pytest.approx(g_roll * u * yaw, rel=1e-6)
    assert gains.roll_angle > 0.0                           # ISO: left steer -> right side down
    # rear axle: beta = b r/u - K_SBR,r phi - (m a a_y / l + C_gR K_CBR,r phi) / C_R
    phi, ay = g_roll * u * yaw, u * yaw
    beta = 1.3 * yaw / u - (1000 * 1.2 * ay / 2.5 + 5000 * 0.8 * phi) / 50_000
    assert gains.sideslip == pytest.approx(beta, rel=1e-6)
    assert hd.roll_understeer_gradient(seed000.body, seed000.tyres, seed000.kinematics, roll) == \
        pytest.approx(0.1 * g_roll, rel=1e-6)
    # roll steer/camber weakens the yaw response relative to the bicycle (000 Fig. 3 text)
    assert gains.yaw_rate < hd.yaw_rate_gain(2.5, 0.0008, u)


@pytest.mark.parametrize("u", [5.0, 20.0, 40.0], ids=lambda u: f"u={u:g}")
def test_roll3dof_without_roll_kinematics_has_bicycle_gains(seed000, u):
    roll = roll_parameters(seed000)
    gains = hd.roll3dof_steady_state_gains(seed000.body, seed000.tyres, RollKinematicsParams(), roll, u)
    yaw = u / (2.5 + 0.0008 * u * u)
    assert gains.yaw_rate == pytest.approx(yaw, rel=1e-10)
    assert gains.sideslip == pytest.approx((1.3 - 1000 * 1.2 * u * u / (2.5 * 50_000)) / (2.5 + 0.0008 * u * u),
                                           rel=1e-10)
    assert gains.roll_angle == pytest.approx(_roll_gain() * u * yaw, rel=1e-6)


def test_roll3dof_matrix_singular_speed_refused(seed000):
    with pytest.raises(ValueError, match="speed"):
        roll3dof_matrices(seed000.body, seed000.tyres, seed000.kinematics, roll_parameters(seed000), 0.0)
    with pytest.raises(ValueError, match="speed"):
        hd.routh_coefficients(seed000.body, seed000.tyres, -1.0)
