"""Attitude conversions shared by the vehicle node's messages and the batch engine.

The yaw angle reaches the driver through the orientation quaternion of /vehicle/odom; the batch
engine passes it through the very same two functions, so both see identical floats.
"""
from __future__ import annotations

import math


def quaternion_from_roll_yaw(roll: float, yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of R = Rz(yaw) · Rx(roll) (ISO 8855 / REP 103 body attitude, zero pitch)."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return (cy * sr, sy * sr, sy * cr, cy * cr)


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Yaw (rotation about z) of a unit quaternion, in (-pi, pi]."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def roll_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Roll (rotation about x) of a unit quaternion."""
    return math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))


def yaw_through_quaternion(roll: float, yaw: float) -> float:
    """The yaw a subscriber of /vehicle/odom reads back: ``yaw_from_quaternion(quaternion(...))``."""
    return yaw_from_quaternion(*quaternion_from_roll_yaw(roll, yaw))
