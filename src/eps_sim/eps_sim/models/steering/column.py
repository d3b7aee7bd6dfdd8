"""Handwheel, torsion bar, steering column and DC assist motor of a column EPS (seed 001 §1.3–1.4).

Frame (resolves NOTES.md "Motor coupling")
------------------------------------------
Seed 001 §1.4 writes the column and the motor equations with the same T_a and no gear ratio.
This model fixes one frame:

* the motor turns at ``theta_m = G_a * theta_c`` (G_a = ``motor_gear_ratio``);
* ``T_a`` is the torque the motor shaft delivers to the reduction gear, so 001's motor equation
  ``J_m theta_m'' + B_m theta_m' = T_m - T_a`` holds with ``T_m = K_a i``;
* the column receives ``G_a * T_a`` (ideal, loss-free gear: power ``T_a theta_m' = G_a T_a theta_c'``).

Eliminating ``T_a`` gives the one column equation this module integrates::

    (J_c + G_a^2 J_m) theta_c'' + (B_c + G_a^2 B_m) theta_c'
        = K_s (theta_h - theta_c) + G_a K_a i + M_sa / G_b - T_friction          (C)
    J_h theta_h'' + B_h theta_h' = T_h - K_s (theta_h - theta_c)                  (H, 001 §1.4)
    L di/dt = U - R i - K_e G_a theta_c'                                          (E, 001 §1.3)
    delta = theta_c / G_b                                                         (road-wheel angle)

``M_sa`` is the moment of the front axle about the steering axes, ISO 8855 z-up sign: positive
turns the road wheels to the left (positive delta). A restoring aligning moment in a left turn is
negative. Seed 001 writes ``-T_z / G_b`` with T_z the aligning-torque magnitude, i.e. M_sa = -T_z.
``T_friction = F_c tanh(theta_c' / v_s)`` is an optional Coulomb friction on the column
(``column_coulomb_friction``, ``friction_velocity_scale``); it is zero for the seed cars.
With ``L = 0`` (as 001 §1.3 assumes) the current is algebraic: ``i = (U - K_e G_a theta_c') / R``,
which adds the back-EMF damping ``G_a^2 K_a K_e / R`` to (C).

Input modes (fixed at construction)
-----------------------------------
* handwheel ``'torque'``: T_h is the input; theta_h, omega_h are states.
* handwheel ``'angle'`` (steering robot): the handwheel angle and rate are prescribed each step;
  over a step the handwheel moves as ``theta_h(t_k + s) = theta_h,k + omega_h,k * s`` (the ZOH of
  the prescribed rate, exact for a ramp). The reaction torque
  ``T_h = J_h theta_h'' + B_h theta_h' + K_s (theta_h - theta_c)`` is an output, with
  ``theta_h'' = (omega_h,k - omega_h,k-1) / dt``.
* motor ``'current'``: ideal current loop, ``i = i_cmd``; the voltage it needs,
  ``U = R i + L di/dt + K_e G_a theta_c'`` with ``di/dt = (i_k - i_k-1) / dt``, is an output.
* motor ``'voltage'``: U is the input; i is a state when L > 0, algebraic when L = 0.

State layout
------------
* torque mode: ``[theta_h, omega_h, theta_c, omega_c]`` (+ ``[i]`` in voltage mode with L > 0)
* angle mode: ``[theta_c, omega_c]`` (+ ``[i]`` in voltage mode with L > 0)

Inputs of the continuous model (``continuous_matrices``, ``column_derivatives``):
``[handwheel_input, motor_input, steering_axis_moment]`` where handwheel_input is T_h (torque
mode) or theta_h at that instant (angle mode) and motor_input is i_cmd or U.

Integration
-----------
Without Coulomb friction the model is linear and :meth:`SteeringColumn.step` applies its exact
ZOH discretisation (computed once in ``__init__``), with inputs held over the step. With
friction it takes ``substeps`` classic RK4 sub-steps per step. The default number of sub-steps
is the smallest n with ``rho * dt / n <= 1``, where rho is the spectral radius of the Jacobian at
zero column speed (the friction's steepest slope ``F_c / v_s`` added to the column damping). RK4
is stable up to ``|lambda h| ~ 2.8`` on the real and imaginary axes, so this keeps a margin of
about 2.8 on the stiffest mode. For the seed-001 steering with F_c = 1 N*m and v_s = 0.01 rad/s
at dt = 1 ms (rho ~ 2.4e3 1/s) it gives 3 sub-steps; with F_c = 0.3 N*m it gives 1 (current
mode) or 2 (voltage mode, whose back-EMF damping adds to rho).

Outputs (``theta_h`` ... ``handwheel_torque``) are consistent with the state at the end of the
step, i.e. at the time the lockstep node stamps them.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from ...params.vehicle import SteeringParams
from ..inline import unrolled
from ..integrators import rk4_sequence_step, zoh_discretise
from ..ops import SCALAR

HANDWHEEL_MODES = ("torque", "angle")
MOTOR_MODES = ("current", "voltage")

#: Largest |lambda * h| the default friction sub-stepping allows (RK4 is stable to ~2.8).
RK4_STABILITY_TARGET = 1.0


@dataclass(frozen=True)
class ColumnConstants:
    """Constants of the column model for one input configuration (``params_consts``).

    Derived once from :class:`SteeringParams`; :func:`column_derivatives` and the stepping code
    read only these.
    """

    handwheel_mode: str
    motor_mode: str
    has_current_state: bool  #: voltage mode with L > 0: the current i is a state
    handwheel_inertia: float  #: J_h (001 §1.4)
    handwheel_damping: float  #: B_h (001 §1.4)
    torsion_bar_stiffness: float  #: K_s (001 §1.4)
    column_inertia_total: float  #: J_c + G_a^2 J_m, eq. (C)
    column_damping_total: float  #: B_c + G_a^2 B_m, eq. (C)
    motor_gear_ratio: float  #: G_a
    steering_ratio: float  #: G_b
    motor_resistance: float  #: R (001 §1.3)
    motor_inductance: float  #: L
    back_emf_per_column_rate: float  #: K_e G_a: back-EMF per unit theta_c', eq. (E)
    assist_per_ampere: float  #: G_a K_a: column torque per ampere, eq. (C)
    motor_torque_constant: float  #: K_a (001 §1.3, T_m = K_a i)
    coulomb_friction: float  #: F_c
    friction_velocity_scale: float  #: v_s

    @classmethod
    def from_params(cls, params: SteeringParams, handwheel_mode: str = "torque",
                    motor_mode: str = "current") -> "ColumnConstants":
        """Build the constants; raises ValueError for an unknown mode."""
        if handwheel_mode not in HANDWHEEL_MODES:
            raise ValueError(f"handwheel_mode must be one of {HANDWHEEL_MODES} (got {handwheel_mode!r})")
        if motor_mode not in MOTOR_MODES:
            raise ValueError(f"motor_mode must be one of {MOTOR_MODES} (got {motor_mode!r})")
        gear = params.motor_gear_ratio
        return cls(
            handwheel_mode=handwheel_mode,
            motor_mode=motor_mode,
            has_current_state=motor_mode == "voltage" and params.motor_inductance > 0.0,
            handwheel_inertia=params.handwheel_inertia,
            handwheel_damping=params.handwheel_damping,
            torsion_bar_stiffness=params.torsion_bar_stiffness,
            column_inertia_total=params.column_inertia + gear * gear * params.motor_inertia,
            column_damping_total=params.column_damping + gear * gear * params.motor_damping,
            motor_gear_ratio=gear,
            steering_ratio=params.steering_ratio,
            motor_resistance=params.motor_resistance,
            motor_inductance=params.motor_inductance,
            back_emf_per_column_rate=params.motor_back_emf_constant * gear,
            assist_per_ampere=gear * params.motor_torque_constant,
            motor_torque_constant=params.motor_torque_constant,
            coulomb_friction=params.column_coulomb_friction,
            friction_velocity_scale=params.friction_velocity_scale,
        )

    @property
    def state_names(self) -> tuple[str, ...]:
        """Names of the state vector entries, in order (see the module docstring)."""
        mechanical = (("theta_h", "omega_h", "theta_c", "omega_c") if self.handwheel_mode == "torque"
                      else ("theta_c", "omega_c"))
        return mechanical + (("motor_current",) if self.has_current_state else ())

    @property
    def input_names(self) -> tuple[str, ...]:
        """Names of the continuous-model inputs, in order."""
        handwheel = "handwheel_torque" if self.handwheel_mode == "torque" else "handwheel_angle"
        motor = "motor_current_command" if self.motor_mode == "current" else "motor_voltage"
        return (handwheel, motor, "steering_axis_moment")


def motor_current_of(motor_input: float, omega_c: float, current_state: float,
                     consts: ColumnConstants) -> float:
    """Armature current i for the motor mode (001 §1.3).

    current mode: i = i_cmd; voltage mode, L > 0: the state; voltage mode, L = 0:
    i = (U - K_e G_a theta_c') / R (eq. E with L di/dt = 0).
    """
    if consts.motor_mode == "current":
        return motor_input
    if consts.has_current_state:
        return current_state
    return (motor_input - consts.back_emf_per_column_rate * omega_c) / consts.motor_resistance


def column_derivatives(state: Sequence[float], inputs: Sequence[float],
                       params_consts: ColumnConstants, ops: Any = SCALAR) -> list[float]:
    """Time derivative of the state (layout in the module docstring), CommonRoad style: the one
    statement of eqs. (H), (C), (E) that the stepping, the ZOH matrices and the stability
    analysis all use.

    ``inputs = [handwheel_input, motor_input, steering_axis_moment]``: handwheel_input is T_h
    (torque mode) or theta_h at this instant (angle mode); motor_input is i_cmd or U. Includes the
    Coulomb friction when ``params_consts.coulomb_friction > 0``. ``ops`` (eps_sim.models.ops):
    floats, or arrays of variants.
    """
    c = params_consts
    handwheel_input, motor_input, steering_axis_moment = inputs
    if c.handwheel_mode == "torque":
        theta_h, omega_h, theta_c, omega_c = state[0], state[1], state[2], state[3]
        electrical_index = 4
    else:
        theta_h, omega_h = handwheel_input, 0.0
        theta_c, omega_c = state[0], state[1]
        electrical_index = 2
    current_state = state[electrical_index] if c.has_current_state else 0.0
    current = motor_current_of(motor_input, omega_c, current_state, c)
    # K_s (theta_h - theta_c): torsion-bar torque (001 §1.4)
    torsion_bar_torque = c.torsion_bar_stiffness * (theta_h - theta_c)
    # T_friction = F_c tanh(theta_c' / v_s)
    friction_torque = c.coulomb_friction * ops.tanh(omega_c / c.friction_velocity_scale)
    # eq. (C): (J_c + G_a^2 J_m) theta_c'' = K_s(theta_h - theta_c) + G_a K_a i + M_sa/G_b
    #          - (B_c + G_a^2 B_m) theta_c' - T_friction
    column_acceleration = (torsion_bar_torque + c.assist_per_ampere * current
                           + steering_axis_moment / c.steering_ratio
                           - c.column_damping_total * omega_c - friction_torque) / c.column_inertia_total
    if c.handwheel_mode == "torque":
        # eq. (H), 001 §1.4: J_h theta_h'' = T_h - B_h theta_h' - K_s(theta_h - theta_c)
        handwheel_acceleration = (handwheel_input - c.handwheel_damping * omega_h
                                  - torsion_bar_torque) / c.handwheel_inertia
        rates = [omega_h, handwheel_acceleration, omega_c, column_acceleration]
    else:
        rates = [omega_c, column_acceleration]
    if c.has_current_state:
        # eq. (E), 001 §1.3: L di/dt = U - R i - K_e G_a theta_c'
        rates.append((motor_input - c.motor_resistance * current_state
                      - c.back_emf_per_column_rate * omega_c) / c.motor_inductance)
    return rates


def continuous_matrices(params_consts: ColumnConstants) -> tuple[np.ndarray, np.ndarray, tuple[str, ...],
                                                                  tuple[str, ...]]:
    """(A, B, state_names, input_names) of the linear part ``x' = A x + B u`` (friction excluded).

    Read off :func:`column_derivatives` itself: without the friction it is linear in (x, u) and
    zero at zero, so column j of A is f(e_j, 0) and column j of B is f(0, e_j).
    """
    c = dataclasses.replace(params_consts, coulomb_friction=0.0)
    names = c.state_names
    n = len(names)
    def unit(size: int, j: int) -> list[float]:
        return [1.0 if i == j else 0.0 for i in range(size)]
    a = np.array([column_derivatives(unit(n, j), [0.0] * 3, c) for j in range(n)]).T.reshape(n, n)
    b = np.array([column_derivatives([0.0] * n, unit(3, j), c) for j in range(3)]).T.reshape(n, 3)
    return a, b, names, c.input_names


def default_friction_substeps(params_consts: ColumnConstants, dt: float) -> int:
    """Smallest RK4 sub-step count n with ``rho * dt / n <= RK4_STABILITY_TARGET``.

    rho: spectral radius of the Jacobian at zero column speed, i.e. of A with the friction's
    steepest slope ``F_c / v_s`` added to the column damping.
    """
    c = params_consts
    a, _, names, _ = continuous_matrices(c)
    omega_c_index = names.index("omega_c")
    a[omega_c_index, omega_c_index] -= c.coulomb_friction / c.friction_velocity_scale / c.column_inertia_total
    spectral_radius = float(np.max(np.abs(np.linalg.eigvals(a))))
    return max(1, math.ceil(spectral_radius * dt / RK4_STABILITY_TARGET - 1e-12))


def _flat(matrix: np.ndarray) -> tuple[float, ...]:
    """Row-major plain floats of a matrix (for the float-arithmetic step)."""
    return tuple(float(v) for v in np.asarray(matrix).ravel())


class SteeringColumn:
    """Column EPS mechanics and assist motor, stepped at a fixed lockstep ``dt`` (001 §1.3–1.4).

    Outputs are plain attributes, all at the end of the last step: the state-like ones
    (``theta_h``, ``omega_h``, ``theta_c``, ``omega_c``, ``motor_current``, ``motor_voltage``,
    ``handwheel_torque``) and the ones derived from them (``theta_m``, ``omega_m``,
    ``torsion_bar_torque`` and its second sensor channel ``torsion_bar_torque_2``, ``road_wheel_angle``,
    ``road_wheel_rate``, ``motor_torque``, ``assist_torque_column``), which every step variant and :meth:`reset` update (they are read
    every step by the lockstep exchange and the logs, so they are stored, not properties).
    Read them, do not assign them; use :meth:`reset` to set a state.
    """

    theta_h: float  #: handwheel angle [rad]
    omega_h: float  #: handwheel rate [rad/s]
    theta_c: float  #: column (pinion side of the torsion bar) angle [rad]
    omega_c: float  #: column rate [rad/s]
    motor_current: float  #: armature current i [A]
    motor_voltage: float  #: terminal voltage U [V] (input in voltage mode, needed voltage in current mode)
    handwheel_torque: float  #: T_h [N*m] (input in torque mode, robot reaction torque in angle mode)
    theta_m: float  #: motor angle theta_m = G_a theta_c [rad]
    omega_m: float  #: motor speed theta_m' = G_a theta_c' [rad/s]
    torsion_bar_torque: float  #: torque-sensor torque K_s (theta_h - theta_c) [N*m] (001 §1.4)
    #: the torque sensor's second channel [N*m]: the same K_s (theta_h - theta_c) (a fault may make the
    #: channels differ: eps_sim.faults; a supervision compares them: eps_sim.control.supervision)
    torsion_bar_torque_2: float
    road_wheel_angle: float  #: front road-wheel steer angle delta = theta_c / G_b [rad], positive to the left
    road_wheel_rate: float  #: delta' = theta_c' / G_b [rad/s]
    motor_torque: float  #: electromagnetic motor torque T_m = K_a i [N*m] (001 §1.3)
    assist_torque_column: float  #: assist torque on the column G_a K_a i [N*m] (frame of the module docstring)

    __slots__ = (
        "params", "dt", "handwheel_mode", "motor_mode", "rigid", "consts", "state_names", "input_names",
        "has_friction", "substeps", "theta_h", "omega_h", "theta_c", "omega_c", "motor_current", "motor_voltage",
        "handwheel_torque", "theta_m", "omega_m", "torsion_bar_torque", "torsion_bar_torque_2", "road_wheel_angle",
        "road_wheel_rate", "motor_torque", "assist_torque_column",
        # step code constants and the bound step variant
        "_step_variant", "_dt", "_inv_dt", "_current_mode", "_has_current_state", "_jh", "_bh", "_ks", "_r", "_l",
        "_inv_r", "_keg", "_g_a", "_inv_g_b", "_ka", "_ga_ka", "_voltage_per_input",
        "_voltage_per_previous_current", "_voltage_per_omega_c", "_current_per_input", "_current_per_omega_c",
        "_ad", "_bd", "_ops",
        # the RK4 sub-step of the friction variant and its RK4 for the state's length
        "_h", "_rk4_step",
    )

    def __init__(self, params: SteeringParams, dt: float, handwheel_mode: str = "torque",
                 motor_mode: str = "current", substeps: int | None = None, rigid: bool = False) -> None:
        if not dt > 0.0:
            raise ValueError(f"dt must be > 0 s (got {dt!r})")
        if rigid and handwheel_mode != "angle":
            raise ValueError("rigid steering needs the angle handwheel mode (the angle is prescribed)")
        if substeps is not None and substeps < 1:
            raise ValueError(f"substeps must be >= 1 (got {substeps!r})")
        self.params = params
        self.dt = float(dt)
        self.handwheel_mode = handwheel_mode
        self.motor_mode = motor_mode
        #: rigid steering (driver.input: road_wheel): :meth:`_step_rigid`, the vehicle alone
        self.rigid = rigid
        self.consts = c = ColumnConstants.from_params(params, handwheel_mode, motor_mode)
        self.state_names: tuple[str, ...] = c.state_names
        self.input_names: tuple[str, ...] = c.input_names
        self.has_friction = c.coulomb_friction > 0.0
        #: RK4 sub-steps per step (friction only; 0 when the exact ZOH update is used)
        self.substeps = 0
        if self.has_friction:
            self.substeps = substeps if substeps is not None else default_friction_substeps(c, self.dt)

        self._ops = SCALAR  # floats; eps_sim.batch.variants gives an array copy ARRAY
        # plain-float constants of the step code
        self._dt = self.dt
        self._inv_dt = 1.0 / self.dt
        self._current_mode = motor_mode == "current"
        self._has_current_state = c.has_current_state
        self._jh = c.handwheel_inertia
        self._bh = c.handwheel_damping
        self._ks = c.torsion_bar_stiffness
        self._r = c.motor_resistance
        self._l = c.motor_inductance
        self._inv_r = 1.0 / c.motor_resistance
        self._keg = c.back_emf_per_column_rate
        self._g_a = c.motor_gear_ratio
        self._inv_g_b = 1.0 / c.steering_ratio
        self._ka = c.motor_torque_constant
        self._ga_ka = self._g_a * self._ka  # assist_torque_column per ampere
        # end-of-step motor outputs when i is not a state, eq. (E):
        # U = v_u u + v_p i_k-1 + v_w omega_c and i = c_u u + c_w omega_c
        if self._current_mode:  # U = (R + L/dt) i_cmd - (L/dt) i_k-1 + K_e G_a omega_c; i = i_cmd
            self._voltage_per_input = self._r + self._l * self._inv_dt
            self._voltage_per_previous_current = -self._l * self._inv_dt
            self._voltage_per_omega_c = self._keg
            self._current_per_input = 1.0
            self._current_per_omega_c = 0.0
        else:  # voltage mode, L = 0: i = (U - K_e G_a omega_c) / R
            self._voltage_per_input = 1.0
            self._voltage_per_previous_current = 0.0
            self._voltage_per_omega_c = 0.0
            self._current_per_input = self._inv_r
            self._current_per_omega_c = -self._keg * self._inv_r

        a, b, _, _ = continuous_matrices(c)
        if rigid:
            step = self._step_rigid
        elif self.has_friction:
            self._h = self.dt / self.substeps
            self._rk4_step = unrolled(rk4_sequence_step, len(c.state_names))  # RK4 for this state's length
            step = self._step_friction
        elif handwheel_mode == "torque":
            # exact ZOH of x' = A x + B [T_h, motor_input, M_sa]
            ad, bd = zoh_discretise(a, b, self.dt)
            self._ad, self._bd = _flat(ad), _flat(bd)
            step = self._step_torque_linear_5 if c.has_current_state else self._step_torque_linear_4
        else:
            # exact discretisation with theta_h(t_k + s) = theta_h,k + omega_h,k s: augment the
            # state with theta_h (theta_h' = omega_h) and apply the ZOH to [omega_h, motor, M_sa]
            n = a.shape[0]
            a_aug = np.zeros((n + 1, n + 1))
            a_aug[:n, :n] = a
            a_aug[:n, n] = b[:, 0]
            b_aug = np.zeros((n + 1, 3))
            b_aug[n, 0] = 1.0
            b_aug[:n, 1:] = b[:, 1:]
            ad_aug, bd_aug = zoh_discretise(a_aug, b_aug, self.dt)
            # columns of the update: [x..., theta_h,k, omega_h,k, motor_input, M_sa]
            self._ad = _flat(np.hstack([ad_aug[:n, :n + 1], bd_aug[:n, :]]))
            step = self._step_angle_linear_3 if c.has_current_state else self._step_angle_linear_2
        self._step_variant = step
        self.reset()

    # ------------------------------------------------------------------ public API
    def step(self, handwheel_input: float, handwheel_rate: float, motor_input: float,
             steering_axis_moment: float) -> None:
        """Advance one lockstep step ``dt`` with the inputs held over it.

        handwheel_input: T_h [N*m] (torque mode) or theta_h at the step start [rad] (angle mode);
        handwheel_rate: prescribed omega_h [rad/s] (angle mode only; ignored in torque mode);
        motor_input: i_cmd [A] (current mode) or U [V] (voltage mode);
        steering_axis_moment: M_sa [N*m], front-axle moment about the steering axes, z-up.
        (Per-step callers can call :attr:`stepper` instead: the same, without this dispatch.)
        """
        self._step_variant(handwheel_input, handwheel_rate, motor_input, steering_axis_moment)

    @property
    def stepper(self) -> Callable[[float, float, float, float], None]:
        """The bound step variant of this configuration: ``stepper(...)`` is ``step(...)`` without the
        dispatch call (for per-step callers such as eps_sim.parts.PlantPart)."""
        return self._step_variant

    def reset(self, theta_h: float = 0.0, omega_h: float = 0.0, theta_c: float = 0.0,
              omega_c: float = 0.0, motor_current: float = 0.0, handwheel_torque: float = 0.0) -> None:
        """Set the state; outputs become consistent with it.

        In angle mode theta_h / omega_h are the prescribed handwheel values (omega_h is also the
        previous rate for the first theta_h''), and handwheel_torque is recomputed as
        ``B_h omega_h + K_s (theta_h - theta_c)``. In torque mode handwheel_torque is the reported
        input until the first step. motor_current is the state (voltage, L > 0), the previous
        command (current mode) or the reported current (voltage, L = 0); motor_voltage is set to
        the steady ``R i + K_e G_a omega_c``.
        """
        self.theta_h = float(theta_h)
        self.omega_h = float(omega_h)
        self.theta_c = float(theta_c)
        self.omega_c = float(omega_c)
        self.motor_current = float(motor_current)
        self.motor_voltage = self._r * self.motor_current + self._keg * self.omega_c
        if self.handwheel_mode == "angle":
            self.handwheel_torque = self._bh * self.omega_h + self._ks * (self.theta_h - self.theta_c)
        else:
            self.handwheel_torque = float(handwheel_torque)
        self._derive_outputs()

    #: The state and outputs a parameter change keeps (:meth:`change_parameters`).
    KEPT_OVER_A_PARAMETER_CHANGE = ("theta_h", "omega_h", "theta_c", "omega_c", "motor_current", "motor_voltage",
                                    "handwheel_torque", "theta_m", "omega_m", "torsion_bar_torque",
                                    "torsion_bar_torque_2", "road_wheel_angle",
                                    "road_wheel_rate", "motor_torque", "assist_torque_column")

    def change_parameters(self, params: SteeringParams) -> None:
        """Go on from the present state with ``params`` (a parameter change at a step boundary, e.g. a
        fault: eps_sim.faults): the step constants and the step variant are those of ``params``, the
        state and the outputs (those of the step that ended) are kept. Same modes; the friction
        sub-steps are the default for ``params``. Callers that hold :attr:`stepper` take it again."""
        kept = {name: getattr(self, name) for name in self.KEPT_OVER_A_PARAMETER_CHANGE}
        SteeringColumn.__init__(self, params, self.dt, self.handwheel_mode, self.motor_mode, rigid=self.rigid)
        for name, value in kept.items():
            setattr(self, name, value)

    @property
    def state(self) -> tuple[float, ...]:
        """The state vector in the documented layout (``state_names``)."""
        mechanical: tuple[float, ...]
        if self.handwheel_mode == "torque":
            mechanical = (self.theta_h, self.omega_h, self.theta_c, self.omega_c)
        else:
            mechanical = (self.theta_c, self.omega_c)
        return mechanical + ((self.motor_current,) if self._has_current_state else ())

    def continuous_matrices(self) -> tuple[np.ndarray, np.ndarray, tuple[str, ...], tuple[str, ...]]:
        """(A, B, state_names, input_names) of the linear part (Coulomb friction excluded)."""
        return continuous_matrices(self.consts)

    def _derive_outputs(self) -> None:
        """Update the derived outputs from the state attributes (see the attribute list above).

        The two plain ZOH variants compute the same expressions inline, from their locals.
        """
        theta_c = self.theta_c
        omega_c = self.omega_c
        current = self.motor_current
        self.theta_m = self._g_a * theta_c
        self.omega_m = self._g_a * omega_c
        self.torsion_bar_torque = self.torsion_bar_torque_2 = self._ks * (self.theta_h - theta_c)
        self.road_wheel_angle = theta_c * self._inv_g_b
        self.road_wheel_rate = omega_c * self._inv_g_b
        self.motor_torque = self._ka * current
        self.assist_torque_column = self._ga_ka * current

    # ------------------------------------------------------------------ exact ZOH variants
    def _step_torque_linear_4(self, handwheel_input: float, handwheel_rate: float, motor_input: float,
                              steering_axis_moment: float) -> None:
        """x_{k+1} = Ad x_k + Bd u_k, x = [theta_h, omega_h, theta_c, omega_c], u = [T_h, i_cmd|U, M_sa]."""
        (a00, a01, a02, a03, a10, a11, a12, a13, a20, a21, a22, a23, a30, a31, a32, a33) = self._ad
        (b00, b01, b02, b10, b11, b12, b20, b21, b22, b30, b31, b32) = self._bd
        x0 = self.theta_h
        x1 = self.omega_h
        x2 = self.theta_c
        x3 = self.omega_c
        u0 = handwheel_input
        u1 = motor_input
        u2 = steering_axis_moment
        omega_c = a30 * x0 + a31 * x1 + a32 * x2 + a33 * x3 + b30 * u0 + b31 * u1 + b32 * u2
        theta_h = a00 * x0 + a01 * x1 + a02 * x2 + a03 * x3 + b00 * u0 + b01 * u1 + b02 * u2
        theta_c = a20 * x0 + a21 * x1 + a22 * x2 + a23 * x3 + b20 * u0 + b21 * u1 + b22 * u2
        self.theta_h = theta_h
        self.omega_h = a10 * x0 + a11 * x1 + a12 * x2 + a13 * x3 + b10 * u0 + b11 * u1 + b12 * u2
        self.theta_c = theta_c
        self.omega_c = omega_c
        self.handwheel_torque = u0
        # motor outputs at the step end, eq. (E) (see _update_motor_outputs; branch-free form)
        current = self._current_per_input * u1 + self._current_per_omega_c * omega_c
        self.motor_voltage = self._voltage_per_input * u1 + self._voltage_per_previous_current * self.motor_current \
            + self._voltage_per_omega_c * omega_c
        self.motor_current = current
        # derived outputs (_derive_outputs, inline)
        g_a = self._g_a
        self.theta_m = g_a * theta_c
        self.omega_m = g_a * omega_c
        self.torsion_bar_torque = self.torsion_bar_torque_2 = self._ks * (theta_h - theta_c)
        self.road_wheel_angle = theta_c * self._inv_g_b
        self.road_wheel_rate = omega_c * self._inv_g_b
        self.motor_torque = self._ka * current
        self.assist_torque_column = self._ga_ka * current

    def _step_torque_linear_5(self, handwheel_input: float, handwheel_rate: float, motor_input: float,
                              steering_axis_moment: float) -> None:
        """x_{k+1} = Ad x_k + Bd u_k, x = [theta_h, omega_h, theta_c, omega_c, i], u = [T_h, U, M_sa]."""
        (a00, a01, a02, a03, a04, a10, a11, a12, a13, a14, a20, a21, a22, a23, a24,
         a30, a31, a32, a33, a34, a40, a41, a42, a43, a44) = self._ad
        (b00, b01, b02, b10, b11, b12, b20, b21, b22, b30, b31, b32, b40, b41, b42) = self._bd
        x0 = self.theta_h
        x1 = self.omega_h
        x2 = self.theta_c
        x3 = self.omega_c
        x4 = self.motor_current
        u0 = handwheel_input
        u1 = motor_input
        u2 = steering_axis_moment
        self.theta_h = a00 * x0 + a01 * x1 + a02 * x2 + a03 * x3 + a04 * x4 + b00 * u0 + b01 * u1 + b02 * u2
        self.omega_h = a10 * x0 + a11 * x1 + a12 * x2 + a13 * x3 + a14 * x4 + b10 * u0 + b11 * u1 + b12 * u2
        self.theta_c = a20 * x0 + a21 * x1 + a22 * x2 + a23 * x3 + a24 * x4 + b20 * u0 + b21 * u1 + b22 * u2
        self.omega_c = a30 * x0 + a31 * x1 + a32 * x2 + a33 * x3 + a34 * x4 + b30 * u0 + b31 * u1 + b32 * u2
        self.motor_current = a40 * x0 + a41 * x1 + a42 * x2 + a43 * x3 + a44 * x4 + b40 * u0 + b41 * u1 + b42 * u2
        self.motor_voltage = u1
        self.handwheel_torque = u0
        self._derive_outputs()

    def _step_angle_linear_2(self, handwheel_input: float, handwheel_rate: float, motor_input: float,
                             steering_axis_moment: float) -> None:
        """x_{k+1} = Ad x_k + Bd [theta_h,k, omega_h,k, i_cmd|U, M_sa], x = [theta_c, omega_c]."""
        (a00, a01, p0, r0, b01, b02, a10, a11, p1, r1, b11, b12) = self._ad
        x0 = self.theta_c
        x1 = self.omega_c
        theta_h0 = handwheel_input
        rate = handwheel_rate
        u1 = motor_input
        u2 = steering_axis_moment
        theta_c = a00 * x0 + a01 * x1 + p0 * theta_h0 + r0 * rate + b01 * u1 + b02 * u2
        omega_c = a10 * x0 + a11 * x1 + p1 * theta_h0 + r1 * rate + b11 * u1 + b12 * u2
        # handwheel at the step end and its reaction torque (see _finish_angle_step)
        theta_h = theta_h0 + rate * self._dt
        torsion = self._ks * (theta_h - theta_c)
        self.handwheel_torque = self._jh * (rate - self.omega_h) * self._inv_dt + self._bh * rate + torsion
        self.theta_h = theta_h
        self.omega_h = rate
        self.theta_c = theta_c
        self.omega_c = omega_c
        # motor outputs at the step end, eq. (E) (see _update_motor_outputs; branch-free form)
        current = self._current_per_input * u1 + self._current_per_omega_c * omega_c
        self.motor_voltage = self._voltage_per_input * u1 + self._voltage_per_previous_current * self.motor_current \
            + self._voltage_per_omega_c * omega_c
        self.motor_current = current
        # derived outputs (_derive_outputs, inline)
        g_a = self._g_a
        self.theta_m = g_a * theta_c
        self.omega_m = g_a * omega_c
        self.torsion_bar_torque = self.torsion_bar_torque_2 = torsion
        self.road_wheel_angle = theta_c * self._inv_g_b
        self.road_wheel_rate = omega_c * self._inv_g_b
        self.motor_torque = self._ka * current
        self.assist_torque_column = self._ga_ka * current

    def _step_angle_linear_3(self, handwheel_input: float, handwheel_rate: float, motor_input: float,
                             steering_axis_moment: float) -> None:
        """x_{k+1} = Ad x_k + Bd [theta_h,k, omega_h,k, U, M_sa], x = [theta_c, omega_c, i]."""
        (a00, a01, a02, p0, r0, b01, b02, a10, a11, a12, p1, r1, b11, b12,
         a20, a21, a22, p2, r2, b21, b22) = self._ad
        x0 = self.theta_c
        x1 = self.omega_c
        x2 = self.motor_current
        theta_h0 = handwheel_input
        rate = handwheel_rate
        u1 = motor_input
        u2 = steering_axis_moment
        theta_c = a00 * x0 + a01 * x1 + a02 * x2 + p0 * theta_h0 + r0 * rate + b01 * u1 + b02 * u2
        omega_c = a10 * x0 + a11 * x1 + a12 * x2 + p1 * theta_h0 + r1 * rate + b11 * u1 + b12 * u2
        self.motor_current = a20 * x0 + a21 * x1 + a22 * x2 + p2 * theta_h0 + r2 * rate + b21 * u1 + b22 * u2
        self.motor_voltage = u1
        self._finish_angle_step(theta_h0, rate, theta_c, omega_c)
        self._derive_outputs()

    def _step_rigid(self, handwheel_input: float, handwheel_rate: float, motor_input: float,
                    steering_axis_moment: float) -> None:
        """Rigid steering (driver.input: road_wheel, the vehicle alone, docs/MODEL.md §4.5): the column
        turns with the handwheel, theta_c = theta_h = theta_h,k + omega_h,k dt, delta = theta_c / G_b;
        no torsion-bar twist and no motor (its command is not applied); the handwheel torque is the
        one that holds the road load, T_h = -M_sa / G_b (eq. C with theta_c = theta_h and no inertia,
        damping or assist)."""
        theta = handwheel_input + handwheel_rate * self._dt
        zero = theta - theta          # 0.0, and an array of zeros for an array of variants
        self.theta_h = theta
        self.omega_h = handwheel_rate
        self.theta_c = theta
        self.omega_c = handwheel_rate
        self.handwheel_torque = -steering_axis_moment * self._inv_g_b
        self.motor_current = zero
        self.motor_voltage = zero
        self.theta_m = self._g_a * theta
        self.omega_m = self._g_a * handwheel_rate
        self.torsion_bar_torque = self.torsion_bar_torque_2 = zero
        self.road_wheel_angle = theta * self._inv_g_b
        self.road_wheel_rate = handwheel_rate * self._inv_g_b
        self.motor_torque = zero
        self.assist_torque_column = zero

    # ------------------------------------------------------------------ shared output updates
    def _finish_angle_step(self, theta_h0: float, rate: float, theta_c: float, omega_c: float) -> None:
        """Angle mode: handwheel at the step end and its reaction torque.

        theta_h = theta_h,k + omega_h,k dt; T_h = J_h theta_h'' + B_h theta_h' + K_s (theta_h - theta_c)
        with theta_h'' = (omega_h,k - omega_h,k-1) / dt (001 §1.4 handwheel equation solved for T_h).
        """
        theta_h = theta_h0 + rate * self._dt
        self.handwheel_torque = (self._jh * (rate - self.omega_h) * self._inv_dt + self._bh * rate
                                 + self._ks * (theta_h - theta_c))
        self.theta_h = theta_h
        self.omega_h = rate
        self.theta_c = theta_c
        self.omega_c = omega_c

    def _update_motor_outputs(self, motor_input: float, omega_c: float) -> None:
        """Current and voltage at the step end when i is not a state (001 §1.3, eq. E).

        current mode: i = i_cmd, U = R i + L (i_k - i_k-1)/dt + K_e G_a omega_c;
        voltage mode, L = 0: i = (U - K_e G_a omega_c) / R.
        """
        if self._current_mode:
            self.motor_voltage = (self._r * motor_input + self._l * (motor_input - self.motor_current) * self._inv_dt
                                  + self._keg * omega_c)
            self.motor_current = motor_input
        else:
            self.motor_voltage = motor_input
            self.motor_current = (motor_input - self._keg * omega_c) * self._inv_r

    # ------------------------------------------------------------------ RK4 with Coulomb friction
    def _step_friction(self, handwheel_input: float, handwheel_rate: float, motor_input: float,
                       steering_axis_moment: float) -> None:
        """``substeps`` classic RK4 sub-steps of :func:`column_derivatives` (friction included) with
        the inputs held; in angle mode the prescribed handwheel moves as theta_h,k + omega_h,k s."""
        consts = self.consts
        ops = self._ops
        angle_mode = self.handwheel_mode == "angle"

        def rates(s: float, state: Sequence[float]) -> list[float]:
            handwheel = handwheel_input + handwheel_rate * s if angle_mode else handwheel_input
            return column_derivatives(state, (handwheel, motor_input, steering_axis_moment), consts, ops)

        h = self._h
        rk4_step = self._rk4_step
        state = list(self.state)
        for i in range(self.substeps):
            state = rk4_step(rates, i * h, state, h)
        if angle_mode:
            theta_c, omega_c = state[0], state[1]
        else:
            self.theta_h, self.omega_h, theta_c, omega_c = state[0], state[1], state[2], state[3]
        if self._has_current_state:
            self.motor_current = state[-1]
            self.motor_voltage = motor_input
        if angle_mode:
            self._finish_angle_step(handwheel_input, handwheel_rate, theta_c, omega_c)
        else:
            self.theta_c, self.omega_c = theta_c, omega_c
            self.handwheel_torque = handwheel_input
        if not self._has_current_state:
            self._update_motor_outputs(motor_input, omega_c)
        self._derive_outputs()


__all__ = [
    "HANDWHEEL_MODES", "MOTOR_MODES", "RK4_STABILITY_TARGET", "ColumnConstants", "SteeringColumn",
    "column_derivatives", "continuous_matrices", "default_friction_substeps", "motor_current_of",
]
