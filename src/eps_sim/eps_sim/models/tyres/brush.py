"""The brush (Fiala) axle tyre with a parabolic pressure distribution: the large-slip model
seed 001 §1.2 asks for (its T_z integral is damaged in the scan; this is the standard closed form,
Pacejka, "Tyre and Vehicle Dynamics", §3.2, with a rigid carcass).

With the slip sigma = tan(alpha), theta = C_alpha / (3 mu F_z) and z = theta sigma:

* adhesion and partial sliding, |z| < 1:
  F_y = mu F_z (3 z - 3 z |z| + z^3)    (= mu F_z (3 theta sigma - 3 theta^2 sigma|sigma| + theta^3 sigma^3))
  M_z = -mu F_z a theta sigma (1 - |z|)^3                (restoring, about z-up)
* full sliding, |z| >= 1 (|alpha| >= atan(3 mu F_z / C_alpha)):
  F_y = mu F_z sign(sigma), M_z = 0.

At small slip F_y -> C_alpha alpha and M_z -> -(a/3) C_alpha alpha: the zero-slip pneumatic
trail is a/3 (a = contact half-length). dF_y/dz = 3 mu F_z (1 - |z|)^2 >= 0, so F_y rises
monotonically to mu F_z, and M_z keeps its sign until it vanishes at full sliding.

The formulas are homogeneous in (C_alpha, F_z): one "axle tyre" with the axle's stiffness and
load gives exactly the sum of two tyres with half of each.

Camber (a modelling choice, see docs/MODEL.md): camber thrust enters as an equivalent slip,
sigma_eff = tan(alpha) + C_gamma gamma / C_alpha, so that slip and camber share the friction
limit and F_y -> C_alpha alpha + C_gamma gamma at small values (000 eq. 24/29). The aligning
moment is carried by the slip part only, M_z = -mu F_z a theta tan(alpha) (1 - |theta sigma_eff|)^3:
the small-slip limit is then the linear tyre's -t_p C_alpha alpha (camber thrust acts at the
contact centre, as the symmetric parabolic deflection of the one-dimensional brush model under
pure camber gives below sliding), and M_z still vanishes at full sliding.

|alpha| >= pi/2 (a wheel moving sideways or backwards) is full sliding with
F_y = mu F_z sign(sin alpha): the friction force opposes the lateral sliding velocity.
"""
from __future__ import annotations

import math

from ..inline import scalar_inlined
from ..ops import SCALAR
from .base import HALF_PI

_MINUS_HALF_PI = -HALF_PI


class BrushAxleTyre:
    """Brush-model axle tyre: saturating F_y and M_z, load-dependent through theta = C/(3 mu F_z)."""

    __slots__ = ("_cornering_stiffness", "_friction_coefficient", "_contact_half_length",
                 "_camber_stiffness", "_stiffness_over_3mu", "_camber_slip_per_rad", "_ops")

    def __init__(self, cornering_stiffness: float, friction_coefficient: float, contact_half_length: float,
                 camber_stiffness: float = 0.0) -> None:
        """``cornering_stiffness`` C_alpha (N/rad, axle), ``friction_coefficient`` mu (1),
        ``contact_half_length`` a (m), ``camber_stiffness`` C_gamma (N/rad, axle)."""
        if not cornering_stiffness > 0.0:
            raise ValueError(f"cornering_stiffness must be > 0 N/rad (got {cornering_stiffness!r})")
        if not friction_coefficient > 0.0:
            raise ValueError(f"friction_coefficient must be > 0 (got {friction_coefficient!r})")
        if not contact_half_length > 0.0:
            raise ValueError(f"contact_half_length must be > 0 m (got {contact_half_length!r})")
        if not camber_stiffness >= 0.0:
            raise ValueError(f"camber_stiffness must be >= 0 N/rad (got {camber_stiffness!r})")
        self._cornering_stiffness = float(cornering_stiffness)
        self._friction_coefficient = float(friction_coefficient)
        self._contact_half_length = float(contact_half_length)
        self._camber_stiffness = float(camber_stiffness)
        # theta = C_alpha / (3 mu F_z) = _stiffness_over_3mu / F_z
        self._stiffness_over_3mu = self._cornering_stiffness / (3.0 * self._friction_coefficient)
        # sigma_eff = tan(alpha) + (C_gamma / C_alpha) gamma
        self._camber_slip_per_rad = self._camber_stiffness / self._cornering_stiffness
        self._ops = SCALAR  # floats; an array copy of the tyre (eps_sim.batch.variants) has ARRAY

    @scalar_inlined
    def lateral(self, slip_angle: float, vertical_load: float, camber: float = 0.0) -> tuple[float, float]:
        """(F_y, M_z) of the axle at ``slip_angle`` (rad), axle ``vertical_load`` (N), ``camber`` (rad).

        One expression for every regime (floats, or arrays of variants through ``ops``): z = theta sigma_eff
        held to [-1, 1] gives full sliding, F_y = mu F_z sign(z) and M_z = 0, from the partial-sliding
        formulas themselves (3 - 3|z| + z^2 = 1 and 1 - |z| = 0 at |z| = 1); a wheel moving sideways or
        backwards (|alpha| >= pi/2) is z = sign(sin alpha) with no moment; a lifted axle (F_z <= 0) has
        no force (NaN stays NaN)."""
        ops = self._ops
        lifted = vertical_load <= 0.0
        sliding_force = ops.where(lifted, 0.0, self._friction_coefficient * vertical_load)  # mu F_z
        theta = self._stiffness_over_3mu / ops.where(lifted, 1.0, vertical_load)  # C / (3 mu F_z)
        sideways = (slip_angle >= HALF_PI) | (slip_angle <= _MINUS_HALF_PI)      # |alpha| >= pi/2
        slip = ops.where(sideways, 0.0, ops.tan(slip_angle))  # sigma = tan(alpha)
        z = ops.clip(ops.where(sideways, ops.sign(ops.sin(slip_angle)),
                               theta * (slip + self._camber_slip_per_rad * camber)), -1.0, 1.0)  # theta sigma_eff
        abs_z = abs(z)
        lateral_force = sliding_force * z * (3.0 - 3.0 * abs_z + z * z)  # mu F_z (3z - 3z|z| + z^3)
        adhesion = 1.0 - abs_z
        aligning_moment = (-sliding_force * self._contact_half_length * theta * slip
                           * adhesion * adhesion * adhesion)  # -mu F_z a theta sigma (1 - |z|)^3
        return lateral_force, aligning_moment

    def cornering_stiffness(self, vertical_load: float) -> float:
        """C_alpha (N/rad) for a loaded axle, 0 for a lifted one (no force at all)."""
        return self._cornering_stiffness if vertical_load > 0.0 else 0.0

    def friction_limit(self, vertical_load: float) -> float:
        """mu F_z (N): the most horizontal force the axle passes, in any direction; 0 lifted."""
        return self._ops.where(vertical_load <= 0.0, 0.0, self._friction_coefficient * vertical_load)

    def sliding_slip_angle(self, vertical_load: float, camber: float = 0.0) -> float:
        """Smallest alpha >= 0 (rad) of full sliding: tan(alpha) = 3 mu F_z / C_alpha - C_gamma gamma / C_alpha.

        Returns 0 when camber alone already saturates the tyre and pi/2 for a lifted axle.
        """
        if vertical_load <= 0.0:
            return HALF_PI
        slip = 1.0 / (self._stiffness_over_3mu / vertical_load) - self._camber_slip_per_rad * camber
        return math.atan(slip) if slip > 0.0 else 0.0

    def __repr__(self) -> str:
        return (f"BrushAxleTyre(cornering_stiffness={self._cornering_stiffness!r}, "
                f"friction_coefficient={self._friction_coefficient!r}, "
                f"contact_half_length={self._contact_half_length!r}, "
                f"camber_stiffness={self._camber_stiffness!r})")


__all__ = ["BrushAxleTyre"]
