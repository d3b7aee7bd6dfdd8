"""Suspension rates, roll stiffness and roll damping from ride data (seed 000 §1, eq. 1–6).

All functions are plain closed forms in SI units; angles in rad unless a name says ``deg``.
Corner masses use the SPRUNG mass m_s: only then do eq. (1)–(2) reproduce the printed
spring rates 9864.68 / 13402.62 N/m (NOTES.md, "Spring rates"). ``a`` is CG-to-front-axle,
``b`` CG-to-rear-axle (NOTES.md, "Axle distances").

The roll stiffness ``K_t`` of a target roll gradient phi' follows from the steady roll balance
(000 eq. 23, ISO sign) ``(K_t - m_s g h') phi = m_s h' a_y``: per g of lateral acceleration
``phi' = m_s g h' / (K_t - m_s g h')``, i.e. ``K_t = m_s g h' (1 + 1/phi')`` with phi' in rad/g.
"""
from __future__ import annotations

import math

from ..params.vehicle import BodyParams, RollParams, SuspensionParams, VehicleParams

#: The 0.159 of 000 eq. (2), i.e. 1/(2 pi) rounded as the seed prints it.
RIDE_FREQUENCY_FACTOR = 0.159


def ride_rate(spring_rate: float, tyre_vertical_stiffness: float) -> float:
    """RR = K_s K_t / (K_s + K_t): suspension spring and tyre in series (000 eq. 1), N/m."""
    return spring_rate * tyre_vertical_stiffness / (spring_rate + tyre_vertical_stiffness)


def ride_frequency(ride_rate_value: float, corner_mass: float,
                   factor: float = RIDE_FREQUENCY_FACTOR) -> float:
    """f_n = 0.159 sqrt(RR / (W/g)) (000 eq. 2), Hz; ``corner_mass`` is W/g in kg."""
    return factor * math.sqrt(ride_rate_value / corner_mass)


def corner_masses(body: BodyParams) -> tuple[float, float]:
    """Sprung corner masses (front, rear) in kg: b m_s / (2 l) and a m_s / (2 l) (000 eq. 3–4).

    The seed writes M (curb mass) but its printed spring rates need m_s (NOTES.md).
    """
    half_over_l = 0.5 * body.sprung_mass / body.wheelbase
    return body.cg_to_rear_axle * half_over_l, body.cg_to_front_axle * half_over_l


def spring_rate_from_ride_frequency(frequency: float, corner_mass: float, tyre_vertical_stiffness: float,
                                    factor: float = RIDE_FREQUENCY_FACTOR) -> float:
    """Suspension spring rate K_s (N/m) giving ride frequency ``frequency`` (000 eq. 1–2 inverted).

    eq. 2: RR = (W/g) (f_n / 0.159)^2; eq. 1: K_s = RR K_t / (K_t - RR).
    """
    rate = corner_mass * (frequency / factor) ** 2
    if rate >= tyre_vertical_stiffness:
        raise ValueError(f"ride rate {rate:g} N/m needs a tyre stiffer than {tyre_vertical_stiffness:g} N/m "
                         "(the tyre alone is softer than the required series rate)")
    return rate * tyre_vertical_stiffness / (tyre_vertical_stiffness - rate)


def spring_rates(body: BodyParams, suspension: SuspensionParams) -> tuple[float, float]:
    """Front and rear spring rates (N/m) from the ride frequencies (000 §1.1–1.2)."""
    front_mass, rear_mass = corner_masses(body)
    kt = suspension.tyre_vertical_stiffness
    return (spring_rate_from_ride_frequency(suspension.front_ride_frequency, front_mass, kt),
            spring_rate_from_ride_frequency(suspension.rear_ride_frequency, rear_mass, kt))


def roll_stiffness_from_gradient(roll_gradient_deg_per_g: float, sprung_mass: float, roll_arm: float,
                                 gravity: float) -> float:
    """K_t = m_s g h' (1 + 1/phi') with phi' the roll gradient in rad/g (000 §1.3, eq. 23), N·m/rad."""
    gradient_rad_per_g = math.radians(roll_gradient_deg_per_g)
    return sprung_mass * gravity * roll_arm * (1.0 + 1.0 / gradient_rad_per_g)


def roll_gradient_from_stiffness(roll_stiffness: float, sprung_mass: float, roll_arm: float,
                                 gravity: float) -> float:
    """Roll gradient phi' = m_s g h' / (K_t - m_s g h') in deg/g (000 eq. 23 at steady state)."""
    overturning = sprung_mass * gravity * roll_arm
    if roll_stiffness <= overturning:
        raise ValueError(f"roll stiffness {roll_stiffness:g} N*m/rad does not exceed m_s g h' = "
                         f"{overturning:g} N*m/rad: the sprung mass would roll over")
    return math.degrees(overturning / (roll_stiffness - overturning))


def roll_stiffness_from_springs(front_spring_rate: float, rear_spring_rate: float, spring_track: float,
                                front_anti_roll_bar: float = 0.0, rear_anti_roll_bar: float = 0.0) -> float:
    """k_t = ½ T_s² k_s|f + ½ T_s² k_s|r + k_ARB,f + k_ARB,r (000 eq. 5), N·m/rad."""
    half_track_sq = 0.5 * spring_track * spring_track
    return half_track_sq * (front_spring_rate + rear_spring_rate) + front_anti_roll_bar + rear_anti_roll_bar


def front_anti_roll_bar_for_target(target_roll_stiffness: float, front_spring_rate: float,
                                   rear_spring_rate: float, spring_track: float,
                                   rear_anti_roll_bar: float = 0.0) -> float:
    """Front bar k_ARB,f that makes eq. (5) reach ``target_roll_stiffness`` (000 §1.3), N·m/rad."""
    bar = target_roll_stiffness - roll_stiffness_from_springs(front_spring_rate, rear_spring_rate,
                                                              spring_track, 0.0, rear_anti_roll_bar)
    if bar < 0.0:
        raise ValueError(f"springs and rear bar alone exceed the target roll stiffness by {-bar:g} N*m/rad")
    return bar


def roll_damping(front_damping: float, rear_damping: float, damper_track: float) -> float:
    """c_t = ½ T_CS² c_s|f + ½ T_CS² c_s|r (000 eq. 6), N·m·s/rad.

    With T_CS = 1.3 m, 920 and 1050 N·s/m this is 1664.65; the seed prints 1580.15, which is
    ½·1.3²·(920 + 950), i.e. a rear damper of 950 N·s/m (NOTES.md, "Roll damping").
    """
    return 0.5 * damper_track * damper_track * (front_damping + rear_damping)


def derived_roll_parameters(body: BodyParams, suspension: SuspensionParams) -> RollParams:
    """Roll stiffness and damping from a ``suspension`` section (000 §1.3–1.4).

    With ``roll_gradient`` the total stiffness is the gradient's (and the front bar is whatever
    eq. 5 needs); with ``front_anti_roll_bar`` the total is eq. 5 itself.
    """
    if not math.isnan(suspension.roll_gradient):
        stiffness = roll_stiffness_from_gradient(suspension.roll_gradient, body.sprung_mass, body.roll_arm,
                                                 body.gravity)
    else:
        front_k, rear_k = spring_rates(body, suspension)
        stiffness = roll_stiffness_from_springs(front_k, rear_k, suspension.spring_track,
                                                suspension.front_anti_roll_bar, suspension.rear_anti_roll_bar)
    damping = roll_damping(suspension.front_damping, suspension.rear_damping, suspension.damper_track)
    return RollParams(roll_stiffness=stiffness, roll_damping=damping)


def roll_parameters(vehicle: VehicleParams) -> RollParams:
    """The roll stiffness and damping the vehicle models use.

    The direct ``roll`` section wins; otherwise they are derived from ``suspension``.
    """
    if vehicle.roll is not None:
        return vehicle.roll
    if vehicle.suspension is None:  # VehicleParams.validate forbids this; kept for hand-built objects
        raise ValueError(f"vehicle {vehicle.name!r} has neither a 'roll' nor a 'suspension' section")
    return derived_roll_parameters(vehicle.body, vehicle.suspension)


__all__ = [
    "RIDE_FREQUENCY_FACTOR", "corner_masses", "derived_roll_parameters", "front_anti_roll_bar_for_target",
    "ride_frequency", "ride_rate", "roll_damping", "roll_gradient_from_stiffness", "roll_parameters",
    "roll_stiffness_from_gradient", "roll_stiffness_from_springs", "spring_rate_from_ride_frequency",
    "spring_rates",
]
