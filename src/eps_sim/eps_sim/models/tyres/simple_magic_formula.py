"""The constant-coefficient Magic Formula axle tyre (Pacejka & Bakker 1987; Pacejka, "Tyre and Vehicle
Dynamics", 2006, §4.3.1), the four-coefficient form textbooks and other tools print:

  F_y = D F_z sin(C atan(B alpha - E (B alpha - atan(B alpha)))) + C_gamma gamma
  M_z = -t_p F_y,slip

with the axle load F_z (the peak force D F_z scales with it: D is the peak F_y / F_z, a friction
coefficient), the cornering stiffness dF_y/dalpha at 0 = B C D F_z, camber thrust C_gamma gamma added
as in the linear tyre (000 eq. 24/29), and the aligning moment of the slip part through the vehicle's
constant pneumatic trail t_p. Signs as base.py: positive alpha, positive (leftward) F_y. A lifted axle
(F_z <= 0) carries nothing.
"""
from __future__ import annotations

import math


class SimpleMagicFormulaAxleTyre:
    """F_y = D F_z sin(C atan(B alpha - E (B alpha - atan(B alpha)))) of one axle (module docstring)."""

    __slots__ = ("B", "C", "D", "E", "_camber_stiffness", "_minus_trail")

    def __init__(self, B: float, C: float, D: float, E: float, camber_stiffness: float = 0.0,
                 pneumatic_trail: float = 0.03) -> None:
        if not (B > 0.0 and 0.0 < C < 2.0 and D > 0.0 and E <= 1.0):
            raise ValueError(f"need B > 0, 0 < C < 2, D > 0, E <= 1 (got B={B!r}, C={C!r}, D={D!r}, E={E!r})")
        self.B, self.C, self.D, self.E = float(B), float(C), float(D), float(E)
        self._camber_stiffness = float(camber_stiffness)
        self._minus_trail = -float(pneumatic_trail)

    def lateral(self, slip_angle: float, vertical_load: float, camber: float = 0.0) -> tuple[float, float]:
        """(F_y, M_z) of the axle at axle load ``vertical_load``."""
        if vertical_load <= 0.0:
            return 0.0, 0.0
        x = self.B * slip_angle
        slip_force = self.D * vertical_load * math.sin(self.C * math.atan(x - self.E * (x - math.atan(x))))
        return slip_force + self._camber_stiffness * camber, self._minus_trail * slip_force

    def cornering_stiffness(self, vertical_load: float) -> float:
        """B C D F_z (N/rad): dF_y/dalpha at alpha = 0."""
        return self.B * self.C * self.D * max(vertical_load, 0.0)

    def friction_limit(self, vertical_load: float) -> float:
        """D F_z (N): the peak of the slip force, the friction ellipse's radius; 0 lifted."""
        return self.D * max(vertical_load, 0.0)

    def __repr__(self) -> str:
        return f"SimpleMagicFormulaAxleTyre(B={self.B!r}, C={self.C!r}, D={self.D!r}, E={self.E!r})"


__all__ = ["SimpleMagicFormulaAxleTyre"]
