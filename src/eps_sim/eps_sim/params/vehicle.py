"""The vehicle parameter set: body, axle tyres, roll kinematics, suspension, steering.

One YAML file under ``config/vehicles/`` holds one car. Its top-level sections map to the
dataclasses below. Conventions (see docs/MODEL.md): ISO 8855 axes (x forward, y left,
z up), SI units, axle quantities (both tyres of an axle together) unless a name says
``per_tyre``; ``a`` is the CG-to-front-axle distance and ``b`` CG-to-rear (000 §2, NOTES.md).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .errors import ParameterError
from .references import referenced_file
from .schema import CrossFieldError, choice, load_section, quantity, section, text
from .yamlfile import memoised_build, read_yaml



@dataclass(frozen=True, kw_only=True)
class BodyParams:
    """Rigid-body properties (000 eq. 7–10, 21–23; 001 eq. 1.1–1.2)."""

    mass: float = quantity("kg", "total vehicle mass M (000 eq. 21; m in 001 eq. 1.1)", gt=0)
    yaw_inertia: float = quantity("kg*m^2", "yaw moment of inertia I_z about the CG (000 eq. 8)", gt=0)
    cg_to_front_axle: float = quantity("m", "a: CG to front axle (000 §2; L1 in 001)", gt=0)
    cg_to_rear_axle: float = quantity("m", "b: CG to rear axle (000 §2; L2 in 001)", gt=0)
    sprung_mass: float = quantity("kg", "sprung mass m_s (000 eq. 23)", gt=0)
    roll_inertia: float = quantity("kg*m^2", "sprung-mass roll inertia I_sx about the roll axis (000 eq. 23)", gt=0)
    cg_height: float = quantity("m", "h1: sprung-mass CG height above ground (000 §1.3)", ge=0)
    roll_axis_height: float = quantity("m", "h2: roll-axis height under the CG (000 §1.3)", ge=0)
    track_width: float = quantity("m", "track width T (000 eq. 5–6)", gt=0)
    gravity: float = quantity("m/s^2", "gravitational acceleration g (000 uses 9.807)", gt=0,
                              default=9.80665)

    def validate(self) -> None:
        if self.sprung_mass > self.mass:
            raise ValueError(f"sprung_mass ({self.sprung_mass:g} kg) exceeds mass ({self.mass:g} kg)")
        if self.roll_axis_height > self.cg_height:
            raise ValueError("roll_axis_height above cg_height: the roll arm h' = h1 - h2 would be negative")

    @property
    def wheelbase(self) -> float:
        """l = a + b."""
        return self.cg_to_front_axle + self.cg_to_rear_axle

    @property
    def roll_arm(self) -> float:
        """h' = h1 - h2, the CG height above the roll axis (000 §1.3, eq. 23)."""
        return self.cg_height - self.roll_axis_height

    def static_axle_loads(self) -> tuple[float, float]:
        """Static vertical loads (front, rear) in N: F_zf = M g b / l, F_zr = M g a / l."""
        w = self.mass * self.gravity / self.wheelbase
        return w * self.cg_to_rear_axle, w * self.cg_to_front_axle


#: The tyre models (eps_sim.models.tyres.make_axle_tyres): the one list the vehicle file, the
#: scenario's model choice and the stability analysis take theirs from.
TYRE_MODELS = ("linear", "brush", "magic_formula", "simple_magic_formula")


@dataclass(frozen=True, kw_only=True)
class SimpleMagicFormulaParams:
    """One axle's constant-coefficient Magic Formula (Pacejka & Bakker 1987; Pacejka 2006 §4.3.1):
    F_y = D F_z sin(C atan(B alpha - E (B alpha - atan(B alpha)))), D the peak F_y / F_z."""

    B: float = quantity("1/rad", "stiffness factor", gt=0)
    C: float = quantity("1", "shape factor (1 < C < 2 for a lateral force with a peak)", gt=0, lt=2)
    D: float = quantity("1", "peak factor: peak lateral force over the axle load (the friction coefficient)",
                        gt=0, le=3)
    E: float = quantity("1", "curvature factor", le=1)


@dataclass(frozen=True, kw_only=True)
class AxleTyreParams:
    """Tyre properties of the two axles, lumped per axle (000 eq. 11–12, 19, 24, 29).

    A file may give the cornering and camber stiffnesses per tyre (``per: tyre``, as many textbook
    sets do); they are converted to per axle once, here (two tyres an axle), so that every model
    reads per-axle values, and the loaded set says ``per: axle``. A parameter override of such a
    file (``-p vehicle.tyres.front_cornering_stiffness=...``) is per tyre too: it replaces the file's
    value before the conversion.
    """

    #: The values ``per`` applies to, and the tyres of an axle.
    PER_TYRE_FIELDS = ("front_cornering_stiffness", "rear_cornering_stiffness", "front_camber_stiffness",
                       "rear_camber_stiffness")
    TYRES_PER_AXLE = 2

    model: str = choice(TYRE_MODELS, "tyre model used by the nonlinear vehicle models")
    per: str = choice(("axle", "tyre"), "what the cornering and camber stiffnesses are given for: an axle (both "
                                        "tyres, as the seeds) or one tyre", default="axle")
    front_cornering_stiffness: float = quantity("N/rad", "C_aF: front axle cornering stiffness (000 eq. 11, 19)", gt=0)
    rear_cornering_stiffness: float = quantity("N/rad", "C_aR: rear axle cornering stiffness (000 eq. 12, 19)", gt=0)
    front_camber_stiffness: float = quantity("N/rad", "C_gf: front axle camber stiffness (000 eq. 24)", ge=0, default=0.0)
    rear_camber_stiffness: float = quantity("N/rad", "C_gr: rear axle camber stiffness (000 eq. 29)", ge=0, default=0.0)
    friction_coefficient: float = quantity("1", "mu: road friction coefficient (brush tyre, 001 §1.2)", gt=0, le=3.0,
                                           default=1.0)
    contact_half_length: float = quantity("m", "a_c: contact-patch half-length (brush tyre, 001 §1.2)", gt=0,
                                          default=0.1)
    pneumatic_trail: float = quantity("m", "t_p: pneumatic trail of the linear tyre (M_z = -t_p F_y)", ge=0,
                                      default=0.03)
    front_mechanical_trail: float = quantity("m", "t_m: caster (mechanical) trail of the front wheels", ge=0,
                                             default=0.0)
    magic_formula_file: str = text("Magic Formula coefficient file (relative to the vehicle file or config/)",
                                   default="tyres/passenger_205_55r16.yaml")
    front_simple_magic_formula: SimpleMagicFormulaParams = section(
        SimpleMagicFormulaParams, "front axle B, C, D, E (model simple_magic_formula)", optional=True)
    rear_simple_magic_formula: SimpleMagicFormulaParams = section(
        SimpleMagicFormulaParams, "rear axle B, C, D, E (model simple_magic_formula)", optional=True)

    def __post_init__(self) -> None:
        if self.per == "tyre":   # once: the loaded set is per axle (and says so)
            for name in self.PER_TYRE_FIELDS:
                object.__setattr__(self, name, self.TYRES_PER_AXLE * getattr(self, name))
            object.__setattr__(self, "per", "axle")

    def validate(self) -> None:
        if self.model == "magic_formula" and not self.magic_formula_file:
            raise ValueError("model magic_formula needs magic_formula_file")
        if self.model == "simple_magic_formula" and None in (self.front_simple_magic_formula,
                                                              self.rear_simple_magic_formula):
            raise ValueError("model simple_magic_formula needs front_simple_magic_formula and "
                             "rear_simple_magic_formula (B, C, D, E of each axle)")


@dataclass(frozen=True, kw_only=True)
class RollKinematicsParams:
    """Roll steer and roll camber coefficients (000 eq. 25–33).

    Signs follow the seed's coefficients: positive ``roll_steer_*`` and ``roll_camber_*``
    reduce that axle's lateral force in a steady turn (at the front: roll understeer; at the
    rear: roll oversteer), as the same-sign sums of 000 eq. 42 and 50 imply. With ISO roll angle
    phi (positive right side down, i.e. positive in a left turn) the model applies
    ``delta_roll = -roll_steer * phi`` (docs/MODEL.md, "roll sign").
    """

    roll_steer_front: float = quantity("rad/rad", "K_SBR,f: front steer by roll (000 eq. 26)", default=0.0)
    roll_steer_rear: float = quantity("rad/rad", "K_SBR,r: rear steer by roll (000 eq. 31)", default=0.0)
    roll_camber_front: float = quantity("rad/rad", "K_CBR,f: front camber by roll (000 eq. 27)", default=0.0)
    roll_camber_rear: float = quantity("rad/rad", "K_CBR,r: rear camber by roll (000 eq. 32)", default=0.0)
    roll_lateral_front: float = quantity("m/rad", "K_SCBR,f: front contact-patch lateral travel per roll angle "
                                                  "(000 eq. 25, multiplies roll rate)", default=0.0)
    roll_lateral_rear: float = quantity("m/rad", "K_SCBR,r: rear contact-patch lateral travel per roll angle "
                                                 "(000 eq. 30)", default=0.0)


@dataclass(frozen=True, kw_only=True)
class SuspensionParams:
    """Suspension inputs from which roll stiffness and damping follow (000 §1, eq. 1–6).

    Give either ``roll_gradient`` (the front anti-roll bar is then sized to reach it, as
    000 §1.3 does) or ``front_anti_roll_bar``; ``roll_stiffness`` / ``roll_damping`` given
    directly override the derivation.
    """

    front_ride_frequency: float = quantity("Hz", "f_n front, undamped corner ride frequency (000 eq. 2)", gt=0)
    rear_ride_frequency: float = quantity("Hz", "f_n rear (000 eq. 2)", gt=0)
    tyre_vertical_stiffness: float = quantity("N/m", "K_t tyre vertical stiffness per tyre (000 eq. 1)", gt=0)
    spring_track: float = quantity("m", "T_s: lateral spacing of the springs (000 eq. 5)", gt=0)
    damper_track: float = quantity("m", "T_CS: lateral spacing of the dampers (000 eq. 6)", gt=0)
    front_damping: float = quantity("N*s/m", "c_s|f: front damper rate per corner (000 eq. 6)", ge=0)
    rear_damping: float = quantity("N*s/m", "c_s|r: rear damper rate per corner (000 eq. 6)", ge=0)
    rear_anti_roll_bar: float = quantity("N*m/rad", "k_t,ARB,r (000 eq. 5)", ge=0, default=0.0)
    roll_gradient: float = quantity("deg/g", "target roll gradient phi' (000 §1.3); sizes the front bar",
                                    gt=0, default=math.nan)
    front_anti_roll_bar: float = quantity("N*m/rad", "k_t,ARB,f (000 eq. 5), used when roll_gradient is absent",
                                          ge=0, default=math.nan)

    def validate(self) -> None:
        has_gradient = not math.isnan(self.roll_gradient)
        has_bar = not math.isnan(self.front_anti_roll_bar)
        if has_gradient == has_bar:
            raise ValueError("give exactly one of roll_gradient and front_anti_roll_bar")


@dataclass(frozen=True, kw_only=True)
class RollParams:
    """Roll stiffness and damping of the sprung mass (000 eq. 23)."""

    roll_stiffness: float = quantity("N*m/rad", "K_t total roll stiffness (000 eq. 5, 23)", gt=0)
    roll_damping: float = quantity("N*m*s/rad", "C_t total roll damping (000 eq. 6, 23)", ge=0)


@dataclass(frozen=True, kw_only=True)
class SteeringParams:
    """Handwheel, torsion bar, column, assist motor and rack (001 §1.3–1.4).

    Frame (docs/MODEL.md, "motor coupling"): the motor turns at theta_m = G_a * theta_c and
    puts G_a * (its shaft torque) on the column; the front road wheels turn at
    delta = theta_c / G_b.
    """

    handwheel_inertia: float = quantity("kg*m^2", "J_h (001 §1.4)", gt=0)
    handwheel_damping: float = quantity("N*m*s/rad", "B_h (001 §1.4)", ge=0)
    torsion_bar_stiffness: float = quantity("N*m/rad", "K_s torque-sensor stiffness (001 §1.4; printed N*m*s/rad)", gt=0)
    column_inertia: float = quantity("kg*m^2", "J_c: column + rack + wheels, reflected to the column (001 §1.4)", gt=0)
    column_damping: float = quantity("N*m*s/rad", "B_c reflected to the column (001 §1.4)", ge=0)
    motor_inertia: float = quantity("kg*m^2", "J_m rotor inertia (001 §1.4)", ge=0)
    motor_damping: float = quantity("N*m*s/rad", "B_m rotor damping (001 §1.4)", ge=0)
    motor_gear_ratio: float = quantity("1", "G_a motor-to-column reduction (001 §1.4)", gt=0)
    steering_ratio: float = quantity("1", "G_b column-to-road-wheel ratio (001 §1.4)", gt=0)
    motor_resistance: float = quantity("ohm", "R armature resistance (001 §1.3)", gt=0)
    motor_inductance: float = quantity("H", "L armature inductance; 0 neglects it as 001 §1.3 does", ge=0,
                                       default=0.0)
    motor_back_emf_constant: float = quantity("V*s/rad", "K_e (001 §1.3)", ge=0)
    motor_torque_constant: float = quantity("N*m/A", "K_a (001 §1.3)", gt=0)
    column_coulomb_friction: float = quantity("N*m", "Coulomb friction torque on the column (optional)", ge=0,
                                              default=0.0)
    friction_velocity_scale: float = quantity("rad/s", "velocity over which Coulomb friction builds up (tanh)",
                                              gt=0, default=0.01)
    handwheel_radius: float = quantity("m", "steering-wheel rim radius: an effort at the rim is the handwheel "
                                            "torque over it (the steering limits' override effort); absent: not given",
                                       gt=0, default=math.nan)



@dataclass(frozen=True, kw_only=True)
class LongitudinalParams:
    """The longitudinal degree of freedom's car data (a scenario with ``driver.longitudinal``;
    docs/MODEL.md §3.5): how the drive and brake forces split between the axles and the driving
    resistances. Every entry is optional; without the section the car has no resistances and
    front-wheel drive."""

    drive_front_fraction: float = quantity("1", "share of a drive force (F_x > 0) on the front axle: 1 front-, "
                                                "0 rear-wheel drive", ge=0, le=1, default=1.0)
    brake_front_fraction: float = quantity("1", "share of a brake force (F_x < 0) on the front axle (the brake "
                                                "balance)", ge=0, le=1, default=0.7)
    rolling_resistance_coefficient: float = quantity("1", "f_r: rolling resistance f_r M g against the motion",
                                                     ge=0, default=0.0)
    drag_area: float = quantity("m^2", "C_d A: aerodynamic drag 0.5 rho C_d A u^2, acting at the CG height",
                                ge=0, default=0.0)
    air_density: float = quantity("kg/m^3", "rho of the air", gt=0, default=1.204)


@dataclass(frozen=True, kw_only=True)
class VehicleParams:
    """A whole car as one parameter set."""

    name: str = text("short identifier of this car")
    description: str = text("where the numbers come from", default="-")
    body: BodyParams = section(BodyParams, "rigid body")
    tyres: AxleTyreParams = section(AxleTyreParams, "axle tyres")
    roll_kinematics: RollKinematicsParams = section(RollKinematicsParams, "roll steer / camber", optional=True)
    suspension: SuspensionParams = section(SuspensionParams, "suspension inputs for roll", optional=True)
    roll: RollParams = section(RollParams, "roll stiffness and damping given directly", optional=True)
    steering: SteeringParams = section(SteeringParams, "column EPS mechanics and motor")
    longitudinal: LongitudinalParams = section(LongitudinalParams, "drive/brake split and driving resistances "
                                                                   "(the longitudinal DOF)", optional=True)

    def validate(self) -> None:
        if self.suspension is None and self.roll is None:
            raise ValueError("needs a 'suspension' section or a 'roll' section (roll stiffness and damping)")
        if self.roll is None:
            from ..models.suspension import derived_roll_parameters  # the models import this module
            try:
                derived_roll_parameters(self.body, self.suspension)
            except ValueError as exc:
                raise CrossFieldError("suspension", str(exc)) from None

    @property
    def kinematics(self) -> RollKinematicsParams:
        return self.roll_kinematics if self.roll_kinematics is not None else RollKinematicsParams()


MAGIC_FORMULA_KEY = "tyres.magic_formula_file"
#: The ``format`` tag of a vehicle file (optional; another value is refused).
VEHICLE_FORMAT = "eps_sim/vehicle/1"


def load_vehicle(path: str | Path) -> VehicleParams:
    """Read and validate a vehicle file; raises :class:`ParameterError` naming file, key and reason.

    ``tyres.magic_formula_file`` comes back resolved (next to the vehicle file, else under
    config/); a tyre model ``magic_formula`` needs it to exist.
    """
    path = Path(path)
    return vehicle_from_mapping(read_yaml(path), path)


def vehicle_from_mapping(data: Any, origin: Path | str = "<mapping>") -> VehicleParams:
    """Build a vehicle from the data of a vehicle file named ``origin`` (tests, parameter overrides)."""
    if isinstance(data, dict):
        file_format = data.get("format", VEHICLE_FORMAT)
        if file_format != VEHICLE_FORMAT:
            raise ParameterError(origin, "format", f"must be {VEHICLE_FORMAT!r} (got {file_format!r})")
        data = {k: v for k, v in data.items() if k != "format"}
    vehicle = _vehicle_section(data, origin)
    return with_magic_formula_file(vehicle, Path(origin), required=vehicle.tyres.model == "magic_formula")


@memoised_build
def _vehicle_section(data: Any, origin: Path | str) -> VehicleParams:
    """The vehicle file's values, checked (its Magic Formula file, another file, resolved by the caller)."""
    return load_section(VehicleParams, data, origin)


def with_magic_formula_file(vehicle: VehicleParams, origin: Path, *, required: bool) -> VehicleParams:
    """``vehicle`` with its Magic Formula file resolved against ``origin`` (the vehicle file), then config/.

    Not found: an error naming ``origin`` and the key when ``required``, else left as written.
    """
    try:
        found = referenced_file(vehicle.tyres.magic_formula_file, origin, MAGIC_FORMULA_KEY)
    except ParameterError:
        if required:
            raise
        return vehicle
    return dataclasses.replace(vehicle, tyres=dataclasses.replace(vehicle.tyres, magic_formula_file=str(found)))


__all__ = [
    "TYRE_MODELS", "SimpleMagicFormulaParams", "AxleTyreParams", "BodyParams", "LongitudinalParams", "ParameterError", "RollKinematicsParams", "RollParams",
    "SteeringParams", "SuspensionParams", "VEHICLE_FORMAT", "VehicleParams", "load_vehicle", "vehicle_from_mapping",
    "with_magic_formula_file",
]
