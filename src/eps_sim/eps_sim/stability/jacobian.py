"""Numerical Jacobian of the coupled car's derivative function, built from the simulator's model code.

:func:`coupled_rates` evaluates, at a state x of the :class:`~.assemble.Layout`, exactly the
functions the simulator integrates:

* the vehicle: :func:`~eps_sim.models.vehicle.bicycle_rates` or
  :func:`~eps_sim.models.vehicle.roll3dof_rates` with the axle tyres' ``lateral(alpha, F_z, gamma)``
  (linear, brush or Magic Formula; static axle loads), giving v', r' (phi', phi'') and the axle
  force F_yf and aligning moment M_zf;
* the steering-axis moment M_sa = M_zf - t_m F_yf (VehicleBody.steering_axis_moment);
* the column: :func:`~eps_sim.models.steering.column_derivatives` (eq. H, C, E; with Coulomb
  friction if the vehicle has it) with inputs [T_h = 0 | theta_h = 0, motor command, M_sa];
* the assist law in continuous time (gains.py docstring) evaluated through the controller's own
  lookup tables (:meth:`BoostCurve.assist_torque`, :meth:`SpeedSchedule.value`, the return fades);
* the Padé delay block, if any (linear by construction).

:func:`numerical_jacobian` differentiates it by central differences about straight-line driving
(x = 0). For the linear tyre the result equals the analytic assembly to rounding; a test
checks that, and the brush tyre's small-slip limit (trail a/3) against the same matrix.
"""
from __future__ import annotations

import dataclasses
from typing import Callable, Sequence

import numpy as np

from .. import paths
from ..control import AssistParams
from ..models.steering import column_derivatives
from ..models.suspension import roll_parameters
from ..models.tyres import AxleTyre, LinearAxleTyre, make_axle_tyres
from ..models.vehicle import NonlinearBicycle, NonlinearRoll3dof, bicycle_rates, roll3dof_rates
from ..params.errors import ParameterError
from ..params.vehicle import VehicleParams
from .assemble import Layout, build_layout, column_constants
from .delay import pade_delay
from .errors import StabilityError
from .gains import ControllerGains, resolve_gains
from .model import LinearModel, check_inputs, check_speed
from .options import StabilityOptions

#: Central-difference step (states are SI and zero at the equilibrium).
STEP = 1e-6


def axle_tyres(vehicle: VehicleParams, tyre_model: str) -> tuple[AxleTyre, AxleTyre]:
    """(front, rear) axle tyres of ``tyre_model`` ('vehicle' = the file's choice), as the vehicle part builds them."""
    model = vehicle.tyres.model if tyre_model == "vehicle" else tyre_model
    t = vehicle.tyres
    if model == "linear":
        return (LinearAxleTyre(t.front_cornering_stiffness, t.front_camber_stiffness, t.pneumatic_trail),
                LinearAxleTyre(t.rear_cornering_stiffness, t.rear_camber_stiffness, t.pneumatic_trail))
    chosen = dataclasses.replace(vehicle, tyres=dataclasses.replace(t, model=model))
    try:
        return make_axle_tyres(chosen, paths.config_dir())
    except (ParameterError, OSError, ValueError) as exc:
        raise StabilityError(f"cannot build the {model!r} tyres: {exc}") from None


class ContinuousAssistLaw:
    """The assist law of control/assist.py without sampling: T_a(T_f, theta_c, w_c, a_f) about T_f = T_0.

    With :class:`AssistParams` the boost curve, damping schedule and return fades are evaluated
    by the controller's own tables; with :class:`ControllerGains` the law is the linear one.
    ``boost_gain`` (if not None) replaces the boost curve by a straight line of that slope.
    """

    def __init__(self, controller: AssistParams | ControllerGains, speed: float, operating_torque: float,
                 boost_gain: float | None) -> None:
        self.controller = controller
        self.speed = abs(speed)
        self.operating_torque = operating_torque
        self.boost_gain = boost_gain
        if isinstance(controller, AssistParams):
            assert controller.boost_curve is not None
            self._boost_at_operating_point = controller.boost_curve.assist_torque(operating_torque, self.speed)

    def torque(self, torque_filter: float, theta_c: float, omega_c: float, acceleration: float) -> float:
        """Assist torque at the column (N*m), deviation from the operating point."""
        c = self.controller
        if isinstance(c, ControllerGains):
            boost = (self.boost_gain if self.boost_gain is not None else c.boost) * torque_filter
            return boost - c.damping * omega_c - c.return_gain * theta_c + c.inertia * acceleration
        torque = self.operating_torque + torque_filter
        if self.boost_gain is not None:
            boost = self.boost_gain * torque_filter
        else:
            assert c.boost_curve is not None
            boost = c.boost_curve.assist_torque(torque, self.speed) - self._boost_at_operating_point
        damping = -c.damping.value(self.speed) * omega_c if c.damping is not None else 0.0
        centring = 0.0
        ret = c.active_return
        if ret is not None and ret.gain > 0.0:
            speed_fade = (self.speed - ret.fade_in_start_speed) / (ret.fade_in_full_speed - ret.fade_in_start_speed)
            torque_fade = 1.0 - (abs(torque) - ret.torque_threshold) / ret.torque_fade_width
            speed_fade = min(max(speed_fade, 0.0), 1.0)
            torque_fade = min(max(torque_fade, 0.0), 1.0)
            centring = min(max(-ret.gain * theta_c * speed_fade * torque_fade, -ret.torque_limit), ret.torque_limit)
        inertia = 0.0
        if c.inertia_compensation is not None and c.inertia_compensation.gain > 0.0:
            inertia = c.inertia_compensation.gain * acceleration
        return boost + damping + centring + inertia


def coupled_rates_function(vehicle: VehicleParams, controller: AssistParams | ControllerGains | None, speed: float,
                           options: StabilityOptions) -> tuple[Callable[[np.ndarray], np.ndarray], Layout]:
    """(f, layout): f(x) -> x' of the coupled car at ``speed`` from the model functions (module docstring)."""
    speed = check_speed(speed)
    gains = resolve_gains(controller, speed, options.operating_torque, options.boost_gain)
    check_inputs(vehicle, gains, options.dof, options.handwheel)
    layout = build_layout(vehicle, gains, options)
    steering = vehicle.steering
    front, rear = axle_tyres(vehicle, options.tyre_model)
    model: NonlinearBicycle | NonlinearRoll3dof
    if options.dof == "bicycle":
        model = NonlinearBicycle.from_body(vehicle.body, front, rear)
    else:
        model = NonlinearRoll3dof.from_parts(vehicle.body, vehicle.kinematics, roll_parameters(vehicle), front, rear)
    mechanical_trail = vehicle.tyres.front_mechanical_trail
    consts = column_constants(vehicle, gains, options) if layout.column else None
    law = None
    if gains is not None and controller is not None:
        law = ContinuousAssistLaw(controller, speed, options.operating_torque, options.boost_gain)
    pade = pade_delay(options.delay_time, options.pade_order) if layout.delay else None
    sv, sc, sd = (layout.slice(p) for p in ("vehicle", "column", "delay"))
    names = layout.names
    g_a_k_a = steering.motor_gear_ratio * steering.motor_torque_constant

    def value(x: np.ndarray, name: str) -> float:
        return float(x[names.index(name)]) if name in names else 0.0

    def f(x: np.ndarray) -> np.ndarray:
        rates = np.zeros(layout.size)
        theta_c = value(x, "theta_c")
        delta = theta_c / steering.steering_ratio if layout.column else 0.0
        moment = 0.0
        if layout.vehicle:
            xv = x[sv]
            if options.dof == "bicycle":
                out = bicycle_rates(float(xv[0]), float(xv[1]), delta, speed, model)  # type: ignore[arg-type]
                rates[sv] = out[:2]
                fyf, mzf = out[5], out[6]
            else:
                out = roll3dof_rates(float(xv[0]), float(xv[1]), float(xv[2]), float(xv[3]), delta, speed,
                                     model)  # type: ignore[arg-type]
                rates[sv] = out[:4]
                fyf, mzf = out[7], out[8]
            moment = mzf - mechanical_trail * fyf            # VehicleBody.steering_axis_moment
        if not layout.column:
            return rates
        omega_c = value(x, "omega_c")
        command = 0.0
        if gains is not None and law is not None:
            sensor = steering.torsion_bar_stiffness * (value(x, "theta_h") - theta_c)
            torque_filter = value(x, "torque_filter") if gains.has_torque_filter else sensor
            acceleration = 0.0
            if gains.has_torque_filter:
                rates[names.index("torque_filter")] = gains.torque_filter_rate * (sensor - torque_filter)
            if gains.has_inertia:
                acceleration = gains.acceleration_filter_rate * (omega_c - value(x, "rate_filter"))
                rates[names.index("rate_filter")] = acceleration
            current = law.torque(torque_filter, theta_c, omega_c, acceleration) / g_a_k_a
            command = current if gains.output == "current" else (
                steering.motor_resistance * current
                + steering.motor_back_emf_constant * steering.motor_gear_ratio * omega_c)
        if pade is not None:
            a_d, b_d, c_d, d_d = pade
            xd = x[sd]
            rates[sd] = a_d @ xd + b_d[:, 0] * command
            command = float(c_d[0] @ xd + d_d[0, 0] * command)
        assert consts is not None
        handwheel_input = 0.0  # T_h = 0 (free) or theta_h = 0 (held)
        rates[sc] = column_derivatives(list(x[sc]), [handwheel_input, command, moment], consts)
        return rates

    return f, layout


def numerical_jacobian(f: Callable[[np.ndarray], np.ndarray], x0: Sequence[float], step: float = STEP) -> np.ndarray:
    """Central-difference Jacobian df/dx at x0 with an absolute step ``step`` per state."""
    x0 = np.asarray(x0, dtype=float)
    n = x0.size
    jac = np.empty((n, n))
    for j in range(n):
        dx = np.zeros(n)
        dx[j] = step
        jac[:, j] = (f(x0 + dx) - f(x0 - dx)) / (2.0 * step)
    return jac


def assemble_numerical(vehicle: VehicleParams, controller: AssistParams | ControllerGains | None, speed: float,
                       options: StabilityOptions) -> LinearModel:
    """The continuous A as the numerical Jacobian of :func:`coupled_rates_function` at x = 0."""
    f, layout = coupled_rates_function(vehicle, controller, speed, options)
    x0 = np.zeros(layout.size)
    residual = f(x0)
    if not np.all(np.isfinite(residual)) or float(np.max(np.abs(residual), initial=0.0)) > 1e-9:
        raise StabilityError(f"x = 0 is not an equilibrium of the model (|f(0)| = {np.max(np.abs(residual)):.3g})")
    a = numerical_jacobian(f, x0)
    if not np.all(np.isfinite(a)):
        raise StabilityError("the numerical Jacobian is not finite: check the parameter set")
    return LinearModel(a, layout.names, float(speed), "continuous", None,
                       f"numerical Jacobian ({options.tyre_model} tyres), {options.dof}, {options.subsystem}, "
                       f"handwheel {options.handwheel}, delay {options.delay}")


__all__ = ["ContinuousAssistLaw", "STEP", "assemble_numerical", "axle_tyres", "coupled_rates_function",
           "numerical_jacobian"]
