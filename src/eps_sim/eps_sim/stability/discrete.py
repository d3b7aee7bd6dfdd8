"""The sampled lockstep as one linear map: x_k = M x_{k-1} (the 'discrete' delay option).

The batch engine and the ROS lockstep (eps_sim.parts) advance every part by one step ``dt`` from
the outputs the other parts produced at step k-1 (zero-order hold). About straight-line driving
with linear models that is exactly linear:

* column:  x_c,k = Ad_c x_c,k-1 + Bd_c [T_h = 0, m_{k-1}, M_sa,k-1]   (ZOH of continuous_matrices,
  as SteeringColumn; Coulomb friction, which SteeringColumn integrates with RK4, enters as its
  linearised viscous slope)
* vehicle: x_v,k = Ad_v x_v,k-1 + Bd_v theta_c,k-1 / G_b             (ZOH of bicycle_matrices /
  roll3dof_matrices, as VehicleBody)
* its output M_sa,k = msa . x_v,k + msa_delta theta_c,k-1 / G_b     (post-step state, held input)
* controller (AssistController.step with the samples of step k-1)::

      T_f,k    = (1 - a_T) T_f,k-1 + a_T K_s (theta_h - theta_c)_{k-1},   a_T = 1 - exp(-2 pi f_T dt)
      w_prev,k = w_c,k-1
      a_f,k    = (1 - a_a) a_f,k-1 + a_a (w_c,k-1 - w_prev,k-1) / dt,    a_a = 1 - exp(-2 pi f_a dt)
      m_k      = [k_b T_f,k - B w_c,k-1 - K_ret theta_c,k-1 + J_comp a_f,k] / (G_a K_a)
                 (+ voltage output: U = R m_k + K_e G_a w_c,k-1)

so the command computed from the samples at t_{k-1} acts over [t_k, t_{k+1}]. The state is
``[x_v, x_c, T_f, w_prev, a_f, m, M_sa]``; the exchanged signals m and M_sa are states because
the parts hold them for a step (w_prev and a_f only with inertia compensation). Eigenvalues z
of M are read as s = ln(z) / dt.
"""
from __future__ import annotations

import numpy as np

from ..control import first_order_gain
from ..models.integrators import zoh_discretise
from ..models.steering import continuous_matrices
from ..params.vehicle import VehicleParams
from .assemble import build_layout, column_constants, vehicle_blocks
from .errors import StabilityError
from .gains import ControllerGains
from .model import LinearModel, check_inputs, check_speed
from .options import StabilityOptions


def discrete_state_names(vehicle_states: tuple[str, ...], column_states: tuple[str, ...],
                         gains: ControllerGains | None) -> tuple[str, ...]:
    """Names of the lockstep state (module docstring)."""
    names = vehicle_states + column_states
    if gains is not None and column_states:
        names += ("torque_filter",)
        if gains.has_inertia:   # without inertia compensation the estimate is not used: no states
            names += ("previous_column_rate", "acceleration_filter")
        names += ("motor_command",)
    if vehicle_states and column_states:
        names += ("steering_axis_moment",)
    return names


def assemble_discrete(vehicle: VehicleParams, gains: ControllerGains | None, speed: float,
                      options: StabilityOptions) -> LinearModel:
    """M of the sampled lockstep at ``speed`` with step ``options.controller_dt``."""
    speed = check_speed(speed)
    check_inputs(vehicle, gains, options.dof, options.handwheel)
    dt = options.controller_dt
    base = build_layout(vehicle, gains, StabilityOptions(dof=options.dof, handwheel=options.handwheel,
                                                         subsystem=options.subsystem))
    names = discrete_state_names(base.vehicle, base.column, gains)
    n = len(names)
    index = {name: i for i, name in enumerate(names)}
    m = np.zeros((n, n))

    def unit(name: str) -> np.ndarray:
        row = np.zeros(n)
        if name in index:
            row[index[name]] = 1.0
        return row

    steering = vehicle.steering
    delta_previous = unit("theta_c") / steering.steering_ratio
    nv, nc = len(base.vehicle), len(base.column)
    sv, sc = slice(0, nv), slice(nv, nv + nc)
    if nv:
        a_v, b_v, msa_vehicle, msa_delta = vehicle_blocks(vehicle, options.dof, speed)
        ad_v, bd_v = zoh_discretise(a_v, b_v, dt)
        m[sv, sv] = ad_v
        if nc:
            m[sv, :] += np.outer(bd_v[:, 0], delta_previous)
            # M_sa,k from the post-step vehicle state and the held road-wheel angle
            m[index["steering_axis_moment"], :] = msa_vehicle @ m[sv, :] + msa_delta * delta_previous
    if nc:
        consts = column_constants(vehicle, gains, options)
        a_c, b_c, _, _ = continuous_matrices(consts)
        iwc = base.column.index("omega_c")
        if consts.coulomb_friction > 0.0:
            a_c[iwc, iwc] -= consts.coulomb_friction / consts.friction_velocity_scale / consts.column_inertia_total
        ad_c, bd_c = zoh_discretise(a_c, b_c, dt)
        m[sc, sc] = ad_c
        m[sc, :] += np.outer(bd_c[:, 1], unit("motor_command"))
        m[sc, :] += np.outer(bd_c[:, 2], unit("steering_axis_moment"))
        if gains is not None:
            if gains.has_inertia and not np.isfinite(gains.acceleration_filter_cutoff):
                raise StabilityError("inertia compensation needs a finite acceleration_filter_cutoff")
            a_t = first_order_gain(gains.torque_filter_cutoff, dt)
            a_a = first_order_gain(gains.acceleration_filter_cutoff, dt) if gains.has_inertia else 0.0
            sensor = steering.torsion_bar_stiffness * (unit("theta_h") - unit("theta_c"))
            omega_c = unit("omega_c")
            torque_filter = (1.0 - a_t) * unit("torque_filter") + a_t * sensor
            difference = (omega_c - unit("previous_column_rate")) / dt
            acceleration = (1.0 - a_a) * unit("acceleration_filter") + a_a * difference
            m[index["torque_filter"], :] = torque_filter
            if gains.has_inertia:
                m[index["previous_column_rate"], :] = omega_c
                m[index["acceleration_filter"], :] = acceleration
            assist = (gains.boost * torque_filter - gains.damping * omega_c - gains.return_gain * unit("theta_c")
                      + gains.inertia * acceleration)
            current = assist / (steering.motor_gear_ratio * steering.motor_torque_constant)
            command = current if gains.output == "current" else (
                steering.motor_resistance * current
                + steering.motor_back_emf_constant * steering.motor_gear_ratio * omega_c)
            m[index["motor_command"], :] = command
    if not np.all(np.isfinite(m)):
        raise StabilityError("the lockstep map is not finite: check the parameter set")
    return LinearModel(m, names, speed, "discrete", dt,
                       f"sampled lockstep, dt = {dt:g} s, {options.dof}, {options.subsystem}, "
                       f"handwheel {options.handwheel}")


__all__ = ["assemble_discrete", "discrete_state_names"]
