"""Suspension rates, roll stiffness and roll damping against the numbers printed in seed 000 §1.

Reference values are the seed's printed numbers (and NOTES.md "Facts checked by recomputation"),
not outputs of the code under test.
"""
from __future__ import annotations

import dataclasses
import math

import pytest

from eps_sim.models import suspension as susp

# Seed 000 §1 inputs, typed in from the paper.
SPRUNG_MASS = 900.0          # m_s, kg (§1.3; NOTES.md: also the corner mass of eq. 3–4)
CURB_MASS = 1000.0           # M, kg
A_FRONT, B_REAR, WHEELBASE = 1.2, 1.3, 2.5
TYRE_RATE = 150_000.0        # K_t, N/m
TRACK = 1.3                  # T_s = T_CS, m
GRAVITY = 9.807

# Seed 000 printed results.
FRONT_SPRING = 9864.68       # N/m, §1.1
REAR_SPRING = 13402.62       # N/m, §1.2
TOTAL_ROLL_STIFFNESS = 54984.12   # N·m/rad, §1.3
FRONT_BAR = 35323.25         # N·m/rad, §1.3
PRINTED_ROLL_DAMPING = 1580.15    # N·m·s/rad, §1.4 (does not follow from eq. 6)
EQ6_ROLL_DAMPING = 1664.65        # ½·1.3²·(920 + 1050), NOTES.md


def test_front_and_rear_spring_rates_match_seed_with_sprung_corner_mass():
    front_mass = B_REAR * SPRUNG_MASS / (2 * WHEELBASE)    # 234 kg
    rear_mass = A_FRONT * SPRUNG_MASS / (2 * WHEELBASE)    # 216 kg
    assert susp.spring_rate_from_ride_frequency(1.0, front_mass, TYRE_RATE) == pytest.approx(FRONT_SPRING, abs=0.01)
    assert susp.spring_rate_from_ride_frequency(1.2, rear_mass, TYRE_RATE) == pytest.approx(REAR_SPRING, abs=0.01)


def test_curb_mass_corner_does_not_reproduce_printed_spring_rate():
    """The seed's eq. 3 writes M; with M = 1000 kg the front rate is far from 9864.68 (NOTES.md)."""
    with_curb_mass = susp.spring_rate_from_ride_frequency(1.0, B_REAR * CURB_MASS / (2 * WHEELBASE), TYRE_RATE)
    assert abs(with_curb_mass - FRONT_SPRING) > 500.0


def test_spring_rates_from_vehicle_file(seed000):
    assert susp.corner_masses(seed000.body) == pytest.approx((234.0, 216.0))
    front, rear = susp.spring_rates(seed000.body, seed000.suspension)
    assert front == pytest.approx(FRONT_SPRING, abs=0.01)
    assert rear == pytest.approx(REAR_SPRING, abs=0.01)


def test_ride_rate_and_frequency_round_trip():
    # eq. 1 for a hand case: 10 kN/m spring on a 150 kN/m tyre -> 10*150/160 kN/m.
    assert susp.ride_rate(10_000.0, TYRE_RATE) == pytest.approx(9375.0)
    rr = susp.ride_rate(FRONT_SPRING, TYRE_RATE)
    assert susp.ride_frequency(rr, 234.0) == pytest.approx(1.0, abs=1e-6)


def test_spring_rate_impossible_when_tyre_too_soft():
    with pytest.raises(ValueError, match="tyre"):
        susp.spring_rate_from_ride_frequency(3.0, 500.0, 50_000.0)


def test_total_roll_stiffness_from_5_deg_per_g():
    k = susp.roll_stiffness_from_gradient(5.0, SPRUNG_MASS, 0.75 - 0.25, GRAVITY)
    assert k == pytest.approx(TOTAL_ROLL_STIFFNESS, abs=0.01)
    assert susp.roll_gradient_from_stiffness(TOTAL_ROLL_STIFFNESS, SPRUNG_MASS, 0.5, GRAVITY) == \
        pytest.approx(5.0, abs=1e-6)


def test_roll_gradient_rejects_roll_over():
    with pytest.raises(ValueError, match="roll over"):
        susp.roll_gradient_from_stiffness(4000.0, SPRUNG_MASS, 0.5, GRAVITY)   # < m_s g h' = 4413 N·m/rad


def test_front_anti_roll_bar_eq5():
    bar = susp.front_anti_roll_bar_for_target(TOTAL_ROLL_STIFFNESS, FRONT_SPRING, REAR_SPRING, TRACK, 0.0)
    assert bar == pytest.approx(FRONT_BAR, abs=0.01)
    assert susp.roll_stiffness_from_springs(FRONT_SPRING, REAR_SPRING, TRACK, FRONT_BAR, 0.0) == \
        pytest.approx(TOTAL_ROLL_STIFFNESS, abs=0.01)
    with pytest.raises(ValueError, match="exceed"):
        susp.front_anti_roll_bar_for_target(1000.0, FRONT_SPRING, REAR_SPRING, TRACK)


def test_roll_damping_eq6_is_1664_65_not_the_printed_1580_15():
    c = susp.roll_damping(920.0, 1050.0, TRACK)
    assert c == pytest.approx(EQ6_ROLL_DAMPING, abs=0.005)
    assert abs(c - PRINTED_ROLL_DAMPING) > 80.0
    # The printed value is eq. 6 with a 950 N·s/m rear damper: ½·1.69·1870 = 1580.15.
    assert susp.roll_damping(920.0, 950.0, TRACK) == pytest.approx(PRINTED_ROLL_DAMPING, abs=0.005)


def test_roll_parameters_derived_from_suspension(seed000):
    assert seed000.roll is None
    roll = susp.roll_parameters(seed000)
    assert roll.roll_stiffness == pytest.approx(TOTAL_ROLL_STIFFNESS, abs=0.01)
    assert roll.roll_damping == pytest.approx(EQ6_ROLL_DAMPING, abs=0.005)


def test_roll_parameters_from_front_bar_instead_of_gradient(seed000):
    suspension = dataclasses.replace(seed000.suspension, roll_gradient=math.nan, front_anti_roll_bar=FRONT_BAR)
    roll = susp.derived_roll_parameters(seed000.body, suspension)
    assert roll.roll_stiffness == pytest.approx(TOTAL_ROLL_STIFFNESS, abs=0.02)


def test_direct_roll_section_wins(seed001):
    roll = susp.roll_parameters(seed001)
    assert (roll.roll_stiffness, roll.roll_damping) == (110_000.0, 5000.0)
