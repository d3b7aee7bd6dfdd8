"""Analytic assembly of the coupled car's A matrix from the model code's own matrices.

Blocks (all about straight-line driving at speed u, hands off unless ``handwheel='held'``):

* vehicle ``x_v' = A_v x_v + B_v delta`` from :func:`~eps_sim.models.vehicle.bicycle_matrices`
  (000 eq. 17; 001 eq. 1.1–1.2 in v instead of beta) or
  :func:`~eps_sim.models.vehicle.roll3dof_matrices` (000 eq. 39–51);
* column ``x_c' = A_c x_c + B_c [T_h, motor_input, M_sa]`` from
  :func:`~eps_sim.models.steering.continuous_matrices` (001 §1.3–1.4 in the frame
  theta_m = G_a theta_c, eq. (H), (C), (E) of models/steering/column.py), with the Coulomb
  friction linearised as the viscous slope F_c / v_s (tanh'(0) = 1);
* coupling vehicle -> column through the steering-axis moment
  ``M_sa = M_zf - t_m F_yf = -(t_p + t_m) C_F alpha_f + t_m C_gF K_CBR,f phi`` with
  ``alpha_f = delta - K_SBR,f phi - (v + a r - K_SCBR,f phi') / u`` (000 eq. 24–27; the linear
  tyre's M_z = -t_p C_F alpha_f), and column -> vehicle through ``delta = theta_c / G_b``;
* the assist law's linear part (gains.py): ``T_a = k_b T_f - B w_c - K_ret theta_c + J_comp a_f``
  with ``T_f' = w_T (K_s (theta_h - theta_c) - T_f)`` and ``a_f = w_a (w_c - q)``,
  ``q' = w_a (w_c - q)``; motor command ``i_cmd = T_a / (G_a K_a)`` (current output) or
  ``U = R i_cmd + K_e G_a w_c`` (voltage output), optionally delayed by a Padé block (delay.py).

Seed 001's own system (2.2) drops both couplings (no T_z and no T_a in the homogeneous system),
so its A is block triangular; here the loop vehicle -> column is closed (seed001.py has the
printed system for comparison).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..models.steering import ColumnConstants, continuous_matrices
from ..models.suspension import roll_parameters
from ..models.vehicle import bicycle_matrices, roll3dof_matrices
from ..params.vehicle import VehicleParams
from .delay import pade_delay
from .errors import StabilityError
from .gains import ControllerGains
from .model import LinearModel, check_inputs, check_speed
from .options import StabilityOptions

VEHICLE_STATES = {"bicycle": ("v", "r"), "roll3dof": ("v", "r", "phi", "phi_dot")}


@dataclass(frozen=True)
class Layout:
    """Where each part's states sit in the coupled state vector."""

    vehicle: tuple[str, ...]
    column: tuple[str, ...]
    controller: tuple[str, ...]
    delay: tuple[str, ...]

    @property
    def names(self) -> tuple[str, ...]:
        return self.vehicle + self.column + self.controller + self.delay

    @property
    def size(self) -> int:
        return len(self.names)

    def slice(self, part: str) -> slice:
        start = 0
        for name in ("vehicle", "column", "controller", "delay"):
            count = len(getattr(self, name))
            if name == part:
                return slice(start, start + count)
            start += count
        raise KeyError(part)

    def index(self, state: str) -> int:
        return self.names.index(state)

    def unit_row(self, state: str) -> np.ndarray:
        row = np.zeros(self.size)
        if state in self.names:
            row[self.index(state)] = 1.0
        return row


def column_constants(vehicle: VehicleParams, gains: ControllerGains | None, options: StabilityOptions
                     ) -> ColumnConstants:
    """The column's constants for the analysis: torque mode (free) or angle mode (held); the motor
    mode is the controller's output (current for manual steering: zero current, as manual.yaml)."""
    handwheel_mode = "torque" if options.handwheel == "free" else "angle"
    motor_mode = gains.output if gains is not None else "current"
    return ColumnConstants.from_params(vehicle.steering, handwheel_mode, motor_mode)


def build_layout(vehicle: VehicleParams, gains: ControllerGains | None, options: StabilityOptions) -> Layout:
    """The state layout of the model ``options`` asks for (shared by both assemblies)."""
    vehicle_states = VEHICLE_STATES[options.dof] if options.subsystem != "steering" else ()
    if options.subsystem == "vehicle":
        return Layout(vehicle_states, (), (), ())
    column_states = column_constants(vehicle, gains, options).state_names
    controller_states: tuple[str, ...] = ()
    delay_states: tuple[str, ...] = ()
    if gains is not None:
        if gains.has_torque_filter:
            controller_states += ("torque_filter",)
        if gains.has_inertia:
            if not np.isfinite(gains.acceleration_filter_cutoff):
                raise StabilityError("inertia compensation needs a finite acceleration_filter_cutoff "
                                     "(an unfiltered acceleration feedback is an algebraic loop)")
            controller_states += ("rate_filter",)
        if options.delay == "pade" and options.delay_time > 0.0:
            delay_states = tuple(f"delay_{k + 1}" for k in range(options.pade_order))
    return Layout(vehicle_states, column_states, controller_states, delay_states)


def vehicle_blocks(vehicle: VehicleParams, dof: str, speed: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(A_v, B_v, M_sa per vehicle state, M_sa per delta) of the linear vehicle at ``speed``.

    M_sa = -(t_p + t_m) C_F alpha_f + t_m C_gF K_CBR,f phi (body.py, ``steering_axis_moment``).
    """
    body, tyres, kin = vehicle.body, vehicle.tyres, vehicle.kinematics
    if dof == "bicycle":
        a_v, b_v = bicycle_matrices(body, tyres, speed)
        alpha_row = np.array([-1.0 / speed, -body.cg_to_front_axle / speed])
        camber_row = np.zeros(2)
    else:
        a_v, b_v = roll3dof_matrices(body, tyres, kin, roll_parameters(vehicle), speed)
        alpha_row = np.array([-1.0 / speed, -body.cg_to_front_axle / speed, -kin.roll_steer_front,
                              kin.roll_lateral_front / speed])
        camber_row = np.array([0.0, 0.0, tyres.front_mechanical_trail * tyres.front_camber_stiffness
                               * kin.roll_camber_front, 0.0])
    trail_stiffness = (tyres.pneumatic_trail + tyres.front_mechanical_trail) * tyres.front_cornering_stiffness
    return a_v, np.asarray(b_v, dtype=float), -trail_stiffness * alpha_row + camber_row, -trail_stiffness


def motor_command_row(layout: Layout, vehicle: VehicleParams, gains: ControllerGains | None) -> np.ndarray:
    """The motor command (i_cmd in A, or U in V) as a row over the state: the assist law's linear part."""
    row = np.zeros(layout.size)
    if gains is None:
        return row
    steering = vehicle.steering
    ks = steering.torsion_bar_stiffness
    sensor = ks * (layout.unit_row("theta_h") - layout.unit_row("theta_c"))  # theta_h absent when held: 0
    omega_c = layout.unit_row("omega_c")
    boost_input = layout.unit_row("torque_filter") if gains.has_torque_filter else sensor
    assist = gains.boost * boost_input - gains.damping * omega_c - gains.return_gain * layout.unit_row("theta_c")
    if gains.has_inertia:
        assist += gains.inertia * gains.acceleration_filter_rate * (omega_c - layout.unit_row("rate_filter"))
    current = assist / (steering.motor_gear_ratio * steering.motor_torque_constant)
    if gains.output == "current":
        return current
    return steering.motor_resistance * current + steering.motor_back_emf_constant * steering.motor_gear_ratio * omega_c


def assemble_analytic(vehicle: VehicleParams, gains: ControllerGains | None, speed: float,
                      options: StabilityOptions) -> LinearModel:
    """The continuous A of the coupled car from the model matrices (module docstring)."""
    speed = check_speed(speed)
    check_inputs(vehicle, gains, options.dof, options.handwheel)
    layout = build_layout(vehicle, gains, options)
    n = layout.size
    a = np.zeros((n, n))
    sv = layout.slice("vehicle")
    theta_c = layout.unit_row("theta_c")
    if layout.vehicle:
        a_v, b_v, msa_vehicle, msa_delta = vehicle_blocks(vehicle, options.dof, speed)
        a[sv, sv] = a_v
        if layout.column:
            a[sv, :] += np.outer(b_v, theta_c / vehicle.steering.steering_ratio)   # delta = theta_c / G_b
    if layout.column:
        consts = column_constants(vehicle, gains, options)
        a_c, b_c, _, _ = continuous_matrices(consts)
        sc = layout.slice("column")
        iwc = layout.index("omega_c") - sc.start
        if consts.coulomb_friction > 0.0:  # F_c tanh(w_c / v_s) ~ (F_c / v_s) w_c
            a_c[iwc, iwc] -= consts.coulomb_friction / consts.friction_velocity_scale / consts.column_inertia_total
        a[sc, sc] = a_c
        if layout.vehicle:
            msa = np.zeros(n)
            msa[sv] = msa_vehicle
            msa += msa_delta * theta_c / vehicle.steering.steering_ratio
            a[sc, :] += np.outer(b_c[:, 2], msa)
        command = motor_command_row(layout, vehicle, gains)
        if layout.delay:
            sd = layout.slice("delay")
            a_d, b_d, c_d, d_d = pade_delay(options.delay_time, options.pade_order)
            a[sd, sd] = a_d
            a[sd, :] += np.outer(b_d[:, 0], command)
            delayed = d_d[0, 0] * command
            delayed[sd] += c_d[0]
            command = delayed
        a[sc, :] += np.outer(b_c[:, 1], command)
        if gains is not None and gains.has_torque_filter:
            ks = vehicle.steering.torsion_bar_stiffness
            sensor = ks * (layout.unit_row("theta_h") - theta_c)
            a[layout.index("torque_filter"), :] = gains.torque_filter_rate * (sensor - layout.unit_row("torque_filter"))
        if gains is not None and gains.has_inertia:
            a[layout.index("rate_filter"), :] = gains.acceleration_filter_rate * (
                layout.unit_row("omega_c") - layout.unit_row("rate_filter"))
    if not np.all(np.isfinite(a)):
        raise StabilityError("the assembled A matrix is not finite: check the parameter set")
    return LinearModel(a, layout.names, speed, "continuous", None,
                       f"analytic, {options.dof}, {options.subsystem}, handwheel {options.handwheel}, "
                       f"delay {options.delay}")


__all__ = ["Layout", "VEHICLE_STATES", "assemble_analytic", "build_layout", "column_constants",
           "motor_command_row", "vehicle_blocks"]
