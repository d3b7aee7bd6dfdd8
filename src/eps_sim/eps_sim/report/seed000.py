"""What seed 000 (Luo & Chen 2020) shows and claims in §2.1.4 and §3, as data.

* Fig. 1: steady-state yaw-rate gain r/δ = u / (l + k_us u²) (eq. 20) vs speed, with its peak at
  u* = √(l/k_us) and gain 1/(2√(l k_us)); the text reads "increases up to 55 m/s, then decreases;
  at most 10.6 1/s" off its figure (eq. 20 gives 55.90 m/s and 11.18 1/s, NOTES.md).
* Figs. 2–8: 2-DOF (bicycle) vs 3-DOF (roll) time histories and one qualitative claim each.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..models import handling
from ..params.vehicle import VehicleParams

FIG1_TEXT_ZH = "偏航速度增益随着车速的增加而增大,当车速达到 55 m/s时,速度增益随车速的增加而减小。最大偏航速度增益可以达到 10.6 s⁻¹。"
FIG1_TEXT_EN = ("The yaw-rate gain increases with speed; from 55 m/s on it decreases with speed. "
                "The maximum yaw-rate gain reaches 10.6 1/s.")
FIG1_TEXT_PEAK_SPEED = 55.0
FIG1_TEXT_PEAK_GAIN = 10.6


@dataclass(frozen=True)
class Fig1Analytic:
    """Eq. 18–20 of the vehicle: understeer gradient and the yaw-rate-gain peak."""

    wheelbase_m: float
    understeer_gradient_rad_per_mps2: float
    understeer_gradient_deg_per_g: float
    peak_speed_mps: float
    peak_gain_1_s: float

    def gain(self, speed: Any) -> Any:
        """r/δ = u / (l + k_us u²) (eq. 20), 1/s; ``speed`` may be an array."""
        return handling.yaw_rate_gain(self.wheelbase_m, self.understeer_gradient_rad_per_mps2, speed)


def fig1_analytic(vehicle: VehicleParams) -> Fig1Analytic:
    """The Fig. 1 curve of ``vehicle`` (seed-000 car: k_us = 0.0008 rad/(m/s²), peak 55.90 m/s, 11.18 1/s)."""
    k = handling.understeer_gradient(vehicle.body, vehicle.tyres)
    speed, gain = handling.yaw_rate_gain_peak(vehicle.body.wheelbase, k)
    return Fig1Analytic(wheelbase_m=vehicle.body.wheelbase, understeer_gradient_rad_per_mps2=k,
                        understeer_gradient_deg_per_g=handling.to_deg_per_g(k, vehicle.body.gravity),
                        peak_speed_mps=speed, peak_gain_1_s=gain)


def roll3dof_gain_curve(vehicle: VehicleParams, speeds: np.ndarray) -> np.ndarray:
    """Steady yaw-rate gain r/δ of the linear 3-DOF model (A x = −B) at each speed."""
    from ..models.suspension import roll_parameters
    rp = roll_parameters(vehicle)
    return np.array([handling.roll3dof_steady_state_gains(vehicle.body, vehicle.tyres, vehicle.kinematics, rp,
                                                          float(u)).yaw_rate for u in speeds])


@dataclass(frozen=True)
class Claim:
    """One of Figs. 2–8: the quantity, and the paper's statement about 3-DOF vs 2-DOF.

    ``direction``: 'weaker' — the paper says roll makes the response weaker (|3-DOF| < |2-DOF|);
    'stronger' — larger. ``scale``/``unit``: how the figure shows the signal.
    """

    figure: int
    signal: str
    quantity: str
    unit: str
    scale: float
    direction: str
    text_zh: str
    text_en: str
    reading: str = ""


DEG = math.degrees(1.0)

CLAIMS: tuple[Claim, ...] = (
    Claim(2, "vehicle.v", "lateral velocity v", "m/s", 1.0, "weaker",
          "滚动运动在车辆的横向响应中起着关键作用,在仿真中,车辆的滚动运动会削弱车辆的横向响应。因此,2 自由度模型的侧向响应远强于 3 自由度模型。",
          "Roll plays a key role in the lateral response; in the simulation roll weakens the lateral response, "
          "so the 2-DOF model's lateral response is much stronger than the 3-DOF model's."),
    Claim(3, "vehicle.r", "yaw rate r", "deg/s", DEG, "weaker",
          "滚动运动在车辆的横摆响应中起着关键作用,在仿真中,车辆的滚动运动会削弱车辆的横摆响应。因此,自行车模型的偏航响应远强于3自由度模型。",
          "Roll weakens the yaw response, so the bicycle model's yaw response is much stronger than the 3-DOF "
          "model's."),
    Claim(4, "vehicle.a_y", "lateral acceleration a_y", "m/s²", 1.0, "weaker",
          "滚动横摇运动会削弱车辆的横向加速度响应。因此,自行车模型的侧向加速度响应远强于3自由度模型。",
          "Roll weakens the lateral-acceleration response, so the bicycle model's lateral acceleration is much "
          "stronger than the 3-DOF model's."),
    Claim(5, "vehicle.understeer_angle", "understeer angle δ − l·r/u", "deg", DEG, "stronger",
          "滚动运动会削弱车辆的过度转向特性。因此,2自由度模型的过度转向特性要比3自由度模型强得多。",
          "Roll weakens the vehicle's oversteer characteristic, so the 2-DOF model's oversteer characteristic is "
          "much stronger than the 3-DOF model's.",
          reading="Read as: the 3-DOF car is further from oversteer, i.e. its understeer angle δ − l·r/u (the "
                  "quantity of Fig. 5) is larger. If the paper's figure instead shows a larger 2-DOF curve, the "
                  "reading is the opposite; the numbers below give both magnitudes."),
    Claim(6, "vehicle.beta", "sideslip angle β", "deg", DEG, "weaker",
          "滚动运动会削弱车辆侧滑响应。因此,自行车模型的车辆侧滑响应远强于3自由度模型。",
          "Roll weakens the sideslip response, so the bicycle model's sideslip is much stronger than the 3-DOF "
          "model's."),
    Claim(7, "vehicle.alpha_f", "front tyre slip angle α_f", "deg", DEG, "stronger",
          "车辆的滚动运动可以增加车辆前胎侧滑响应。因此,3自由度模型的车辆前胎侧滑移响应远强于2自由度模型。",
          "Roll increases the front-tyre slip response, so the 3-DOF model's front slip is much stronger than the "
          "2-DOF model's."),
    Claim(8, "vehicle.alpha_r", "rear tyre slip angle α_r", "deg", DEG, "weaker",
          "车辆的滚动运动会削弱车辆后胎侧滑响应。因此,二自由度模型后胎侧滑移响应远强于3自由度模型。",
          "Roll weakens the rear-tyre slip response, so the 2-DOF model's rear slip is much stronger than the "
          "3-DOF model's."),
)
