"""The linear axle tyre of seed 000 eq. 11–12, 24, 29 with a constant pneumatic trail.

F_y = C_alpha alpha + C_gamma gamma (000 eq. 24 / 29; eq. 11 / 12 without camber) and
M_z = -t_p C_alpha alpha: the slip part of the force acts a pneumatic trail t_p behind the
contact centre, camber thrust is taken to act at the centre (no camber aligning moment).
Load-independent, valid only at small slip angles (001 §1.2).
"""
from __future__ import annotations

import math


class LinearAxleTyre:
    """Linear axle tyre: constant cornering and camber stiffness, constant pneumatic trail."""

    __slots__ = ("_cornering_stiffness", "_camber_stiffness", "_minus_trail_times_stiffness")

    def __init__(self, cornering_stiffness: float, camber_stiffness: float = 0.0,
                 pneumatic_trail: float = 0.03) -> None:
        """``cornering_stiffness`` C_alpha (N/rad, axle), ``camber_stiffness`` C_gamma (N/rad, axle),
        ``pneumatic_trail`` t_p (m)."""
        if not cornering_stiffness > 0.0:
            raise ValueError(f"cornering_stiffness must be > 0 N/rad (got {cornering_stiffness!r})")
        if not camber_stiffness >= 0.0:
            raise ValueError(f"camber_stiffness must be >= 0 N/rad (got {camber_stiffness!r})")
        if not pneumatic_trail >= 0.0:
            raise ValueError(f"pneumatic_trail must be >= 0 m (got {pneumatic_trail!r})")
        self._cornering_stiffness = float(cornering_stiffness)
        self._camber_stiffness = float(camber_stiffness)
        self._minus_trail_times_stiffness = -float(pneumatic_trail) * float(cornering_stiffness)

    def lateral(self, slip_angle: float, vertical_load: float, camber: float = 0.0) -> tuple[float, float]:
        """(F_y, M_z) of the axle; ``vertical_load`` is ignored (load-independent tyre)."""
        lateral_force = self._cornering_stiffness * slip_angle + self._camber_stiffness * camber  # 000 eq. 24/29
        aligning_moment = self._minus_trail_times_stiffness * slip_angle  # M_z = -t_p C_alpha alpha
        return lateral_force, aligning_moment

    def cornering_stiffness(self, vertical_load: float) -> float:
        """C_alpha, N/rad, at any load."""
        return self._cornering_stiffness

    def friction_limit(self, vertical_load: float) -> float:
        """math.inf: a linear tyre has no friction limit (eps_sim.models.vehicle.longitudinal)."""
        return math.inf

    def __repr__(self) -> str:
        return (f"LinearAxleTyre(cornering_stiffness={self._cornering_stiffness!r}, "
                f"camber_stiffness={self._camber_stiffness!r}, "
                f"pneumatic_trail={-self._minus_trail_times_stiffness / self._cornering_stiffness!r})")


__all__ = ["LinearAxleTyre"]
