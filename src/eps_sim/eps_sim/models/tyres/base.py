"""The axle-tyre interface shared by the linear, brush and Magic Formula tyre models.

One object stands for the two tyres of one axle, because the vehicle models (seed 000 eq.
11–14, 24, 29; seed 001 eq. 1.1–1.2) are written in axle forces.

Sign conventions (ISO 8855 axes: x forward, y left, z up; docs/MODEL.md):

* ``slip_angle`` alpha is the angle from the wheel's velocity to its heading, positive when
  the wheel points to the left of where it travels: alpha_f = delta - (v + a r)/u (000 eq. 13).
  Positive alpha gives a positive (leftward) lateral force, F_y = C alpha (000 eq. 11–12).
* The aligning moment M_z is about z-up and restoring: it turns the wheel back towards its
  velocity, M_z = -t_p(alpha) F_y, i.e. negative for a small positive alpha.
* ``camber`` is the axle inclination angle, positive when the wheels lean to the left; its
  thrust is leftward, F_y += C_gamma gamma with C_gamma >= 0 (000 eq. 24, 29).
* ``vertical_load`` is the axle load (both tyres), positive in compression; a load <= 0 is a
  lifted axle and gives no force.
"""
from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

#: pi/2: slip angles at or beyond it mean the wheel travels sideways or backwards.
HALF_PI = 0.5 * math.pi


@runtime_checkable
class AxleTyre(Protocol):
    """Lateral force and aligning moment of the two tyres of one axle."""

    def lateral(self, slip_angle: float, vertical_load: float, camber: float = 0.0) -> tuple[float, float]:
        """(lateral_force N, aligning_moment N*m) of the whole axle."""
        ...

    def cornering_stiffness(self, vertical_load: float) -> float:
        """dF_y/dalpha at alpha = 0, camber 0, in N/rad."""
        ...

    def friction_limit(self, vertical_load: float) -> float:
        """The most horizontal force the axle passes (N; math.inf: none, the linear tyre), the radius of
        its friction ellipse under a longitudinal force (eps_sim.models.vehicle.longitudinal)."""
        ...


__all__ = ["AxleTyre", "HALF_PI"]
