"""What a fit or a validation compares: the measured quantities, their SI units and the simulated signals.

A recording (one of the simulator's own bags, or any rosbag2 bag through a topic/field map) is read
as the named quantities of :data:`QUANTITIES` (name, SI unit, the batch signal that simulates it) on
a uniform time grid; a quantity is either an input the replay plays into the batch engine
(:data:`INPUTS`) or an output compared with its simulated signal. Units a map may give
(:data:`UNIT_FACTORS`) convert by a factor to the quantity's SI unit.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Quantity:
    """A measured quantity: its name, SI unit and the batch signal that simulates it."""

    name: str
    unit: str
    simulated: str
    meaning: str


QUANTITIES: dict[str, Quantity] = {q.name: q for q in (
    Quantity("handwheel_angle", "rad", "plant.theta_h", "handwheel angle (ISO 8855: positive to the left)"),
    Quantity("handwheel_torque", "N*m", "plant.handwheel_torque", "torque at the handwheel (the driver's or robot's)"),
    Quantity("torsion_bar_torque", "N*m", "plant.torsion_bar_torque", "torsion-bar torque (the EPS torque sensor)"),
    Quantity("motor_current", "A", "plant.motor_current", "EPS motor current"),
    Quantity("column_angle", "rad", "plant.theta_c", "column angle below the torsion bar"),
    Quantity("road_wheel_angle", "rad", "plant.road_wheel_angle", "road-wheel steer angle"),
    Quantity("speed", "m/s", "vehicle.speed", "longitudinal speed u"),
    Quantity("yaw_rate", "rad/s", "vehicle.r", "yaw rate r"),
    Quantity("lateral_acceleration", "m/s^2", "vehicle.a_y", "lateral acceleration a_y"),
    Quantity("lateral_velocity", "m/s", "vehicle.v", "lateral velocity v"),
    Quantity("sideslip_angle", "rad", "vehicle.beta", "sideslip angle beta"),
    Quantity("roll_angle", "rad", "vehicle.phi", "roll angle phi"),
    Quantity("roll_rate", "rad/s", "vehicle.phi_dot", "roll rate"),
)}

#: The quantities a replay can play in, and what each one drives: the handwheel (one of the two, which
#: sets the driver's mode), the speed, the motor (the recorded current in place of the controller).
INPUTS: dict[str, str] = {"handwheel_angle": "angle", "handwheel_torque": "torque", "speed": "speed",
                          "motor_current": "motor"}
#: Steps by which the replay's command of an input leads the recording: the simulated quantity of
#: step k is the command of step k - 1 held over step k (the lockstep exchange), except the handwheel
#: angle, which the column reaches at the end of the step through the commanded rate (eps_sim.driver).
REPLAY_LEAD: dict[str, int] = {"handwheel_angle": 0, "handwheel_torque": 1, "speed": 1, "motor_current": 1}
HANDWHEEL_INPUTS = ("handwheel_angle", "handwheel_torque")

#: unit -> (its SI unit, factor to it).
UNIT_FACTORS: dict[str, tuple[str, float]] = {
    "rad": ("rad", 1.0), "deg": ("rad", math.pi / 180.0), "mrad": ("rad", 1e-3),
    "rad/s": ("rad/s", 1.0), "deg/s": ("rad/s", math.pi / 180.0),
    "N*m": ("N*m", 1.0), "N*cm": ("N*m", 1e-2), "mN*m": ("N*m", 1e-3), "kN*m": ("N*m", 1e3),
    "A": ("A", 1.0), "mA": ("A", 1e-3),
    "m/s": ("m/s", 1.0), "km/h": ("m/s", 1.0 / 3.6), "mph": ("m/s", 0.44704),
    "m/s^2": ("m/s^2", 1.0), "g": ("m/s^2", 9.80665),
}


def unit_factor(unit: str, quantity: Quantity) -> float | None:
    """The factor from ``unit`` to the quantity's SI unit (None: it does not convert)."""
    si, factor = UNIT_FACTORS.get(unit, (None, 0.0))
    return factor if si == quantity.unit else None


def units_of(quantity: Quantity) -> list[str]:
    return [unit for unit, (si, _) in UNIT_FACTORS.items() if si == quantity.unit]


_PART = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)$")


def parse_field(path: str) -> tuple[tuple[str | int, ...], str | None]:
    """A message field path (``twist.twist.angular.z``, ``position[0]``, ``data``) as attribute names
    and indices; (steps, None) or ((), why it is not one)."""
    steps: list[str | int] = []
    for part in path.split("."):
        match = _PART.match(part)
        if match is None:
            return (), f"{path!r} is not a field path (names with [index]: e.g. position[0], twist.twist.angular.z)"
        steps.append(match.group(1))
        steps += [int(i) for i in re.findall(r"\[(\d+)\]", match.group(2))]
    return tuple(steps), None


def read_field(message: Any, steps: tuple[str | int, ...]) -> float:
    """The number at ``steps`` of a deserialized message (AttributeError/IndexError if absent)."""
    value = message
    for step in steps:
        value = value[step] if isinstance(step, int) else getattr(value, step)
    return float(value)


__all__ = ["HANDWHEEL_INPUTS", "INPUTS", "QUANTITIES", "REPLAY_LEAD", "Quantity", "UNIT_FACTORS", "parse_field", "read_field",
           "unit_factor", "units_of"]
