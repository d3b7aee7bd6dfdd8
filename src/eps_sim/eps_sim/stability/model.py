"""The linear model the stability analysis works on, and the checks of its inputs.

A :class:`LinearModel` is either continuous, ``x' = A x``, or the sampled lockstep,
``x_k = M x_{k-1}`` with period ``dt``; in both cases the state names say what each entry is.
Eigenvalues of a discrete model are reported as their continuous equivalents
``s = ln(z) / dt`` so that every delay option is read on the same axes (Re s < 0 is stable).

:func:`check_inputs` refuses what would make the model undefined — a speed that is not a
finite number > 0 (every lateral model divides by it), a parameter that is not finite, an
inertia, mass or ratio <= 0 (a singular mass matrix) — with a :class:`StabilityError` naming
the quantity.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..params.schema import iter_quantities
from ..params.vehicle import VehicleParams
from .errors import StabilityError
from .gains import ControllerGains

#: |z| at or below this is a pure hold state of a discrete model (z = 0 up to rounding).
ZERO_Z = 1e-12

#: Units of the named states (for reports and mode shapes).
STATE_UNITS = {
    "v": "m/s", "r": "rad/s", "phi": "rad", "phi_dot": "rad/s",
    "theta_h": "rad", "omega_h": "rad/s", "theta_c": "rad", "omega_c": "rad/s", "motor_current": "A",
    "torque_filter": "N*m", "rate_filter": "rad/s", "previous_column_rate": "rad/s",
    "acceleration_filter": "rad/s^2", "motor_command": "A|V", "steering_axis_moment": "N*m",
}


@dataclass(frozen=True)
class LinearModel:
    """``matrix`` is A of x' = A x (``time_domain`` 'continuous') or M of x_k = M x_{k-1} ('discrete')."""

    matrix: np.ndarray
    state_names: tuple[str, ...]
    speed: float
    time_domain: str
    dt: float | None
    description: str

    @property
    def size(self) -> int:
        return len(self.state_names)

    def index(self, name: str) -> int:
        """Position of state ``name``; StabilityError if the model has no such state."""
        try:
            return self.state_names.index(name)
        except ValueError:
            raise StabilityError(f"the model has no state {name!r} (states: {', '.join(self.state_names)})") from None

    def eigen(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(eigenvalues as continuous s, right eigenvectors, left eigenvectors) of the matrix.

        Discrete models: s = ln(z)/dt; |z| <= ZERO_Z (a pure one-step hold state, z = 0 up to
        rounding) gives s = -inf. Left eigenvectors w satisfy w^H M = lambda w^H and w^H v = 1.
        """
        values, right = np.linalg.eig(self.matrix)
        try:
            left = np.linalg.inv(right).conj().T
        except np.linalg.LinAlgError:  # defective matrix: participation factors are undefined
            left = np.full_like(right, np.nan)
        if self.time_domain == "discrete":
            assert self.dt is not None
            z = values.astype(complex)
            values = np.full(z.shape, complex(-math.inf, 0.0))
            nonzero = np.abs(z) > ZERO_Z
            values[nonzero] = np.log(z[nonzero]) / self.dt
        return values.astype(complex), right, left

    def spectral_abscissa(self) -> float:
        """max Re(s) over the eigenvalues (continuous equivalent): < 0 iff asymptotically stable."""
        values = np.linalg.eigvals(self.matrix)
        if self.time_domain == "discrete":
            assert self.dt is not None
            radius = float(np.max(np.abs(values)))
            return math.log(radius) / self.dt if radius > 0.0 else -math.inf
        return float(np.max(values.real))


def check_speed(speed: float) -> float:
    """The speed as a float; StabilityError unless it is a finite number > 0 m/s."""
    try:
        value = float(speed)
    except (TypeError, ValueError):
        raise StabilityError(f"speed must be a number in m/s (got {speed!r})") from None
    if not math.isfinite(value):
        raise StabilityError(f"speed must be finite (got {value!r} m/s)")
    if not value > 0.0:
        raise StabilityError(f"speed must be > 0 m/s (got {value:g} m/s): the lateral vehicle models divide by the "
                             "speed (slip angle = lateral velocity / u), so straight-line driving at standstill "
                             "has no linearisation in this model")
    return value


def _check_finite(section: object, prefix: str) -> None:
    for info, value in iter_quantities(section, prefix):
        if value is None or isinstance(value, bool):
            continue
        if not math.isfinite(float(value)):
            raise StabilityError(f"vehicle parameter {info.name} is not finite ({value!r} {info.unit})")


def check_inputs(vehicle: VehicleParams, gains: ControllerGains | None, dof: str, handwheel: str) -> None:
    """Refuse a parameter set the linear model cannot be built from (see the module docstring)."""
    if not isinstance(vehicle, VehicleParams):
        raise StabilityError(f"vehicle must be a VehicleParams (got {type(vehicle).__name__})")
    _check_finite(vehicle.body, "body.")
    _check_finite(vehicle.tyres, "tyres.")
    _check_finite(vehicle.kinematics, "roll_kinematics.")
    _check_finite(vehicle.steering, "steering.")
    if vehicle.roll is not None:
        _check_finite(vehicle.roll, "roll.")
    body, tyres, steering = vehicle.body, vehicle.tyres, vehicle.steering
    positive = [
        ("body.mass", body.mass, "kg", "the lateral equation divides by it"),
        ("body.yaw_inertia", body.yaw_inertia, "kg*m^2", "the yaw equation divides by it"),
        ("body.cg_to_front_axle + body.cg_to_rear_axle", body.wheelbase, "m", "wheelbase"),
        ("tyres.front_cornering_stiffness", tyres.front_cornering_stiffness, "N/rad", "front axle force"),
        ("tyres.rear_cornering_stiffness", tyres.rear_cornering_stiffness, "N/rad", "rear axle force"),
        ("steering.column_inertia + G_a^2 steering.motor_inertia",
         steering.column_inertia + steering.motor_gear_ratio ** 2 * steering.motor_inertia, "kg*m^2",
         "the column equation (C) divides by it"),
        ("steering.steering_ratio", steering.steering_ratio, "1", "delta = theta_c / G_b"),
        ("steering.motor_gear_ratio", steering.motor_gear_ratio, "1", "theta_m = G_a theta_c"),
        ("steering.motor_resistance", steering.motor_resistance, "ohm", "the current equation (E) divides by it"),
        ("steering.torsion_bar_stiffness", steering.torsion_bar_stiffness, "N*m/rad", "torque sensor"),
    ]
    if handwheel == "free":
        positive.append(("steering.handwheel_inertia", steering.handwheel_inertia, "kg*m^2",
                         "the handwheel equation (H) divides by it"))
    if gains is not None:
        positive.append(("steering.motor_torque_constant", steering.motor_torque_constant, "N*m/A",
                         "i_cmd = T_a / (G_a K_a) divides by it"))
    if dof == "roll3dof":
        positive.append(("body.roll_inertia", body.roll_inertia, "kg*m^2", "the roll equation divides by it"))
    for name, value, unit, why in positive:
        if not value > 0.0:
            raise StabilityError(f"{name} must be > 0 {unit} (got {value:g}): the model is singular ({why})")
    # negative dampings are allowed (an unphysical but well-defined study); a negative inductance is not
    if steering.motor_inductance < 0.0:
        raise StabilityError(f"steering.motor_inductance must be >= 0 H (got {steering.motor_inductance:g})")


__all__ = ["LinearModel", "STATE_UNITS", "ZERO_Z", "check_inputs", "check_speed"]
