"""Planar kinematics and the fixed-step vehicle-body stepper used by the nodes and the batch engine.

:class:`VehicleBody` advances one of the lateral models (bicycle [v, r] or 3-DOF
[v, r, phi, phi_dot]; linear or nonlinear) plus the world pose (x, y, psi) by one step ``dt``
with the road-wheel angle and the speed held over the step (zero-order hold):

* linear: exact ZOH discretisation (``zoh_discretise``) of the model augmented with psi' = r,
  cached per speed value (recomputed when the speed changes; the cache is cleared past
  :attr:`VehicleBody.CACHE_SIZE` speeds; the speeds a prescribed speed will take can be prepared
  ahead, many at once: :meth:`VehicleBody.prepare_speeds`);
* nonlinear: classic RK4 (``rk4_sequence_step``) of the rates functions, with enough equal
  substeps that |lambda| h <= 1 for the fastest linearised mode (1 substep at normal speeds).

Every variant states no physics of its own: the linear models are the exact linearisation of
the nonlinear rates functions at straight running (bicycle_jacobian, roll3dof_jacobian)
executed as ZOH matrices and output rows; the nonlinear ones call the rates functions.

x and y are advanced by the midpoint rule on psi and v (second order: local error O(dt^3); about
1e-6 m after a full 280 m circle at dt = 1 ms).
"""
from __future__ import annotations

import math
from contextlib import contextmanager
from contextvars import ContextVar
from typing import Any, Callable, Iterator, Optional, Sequence

import numpy as np

from ...params.vehicle import VehicleParams
from .. import MINIMUM_SPEED
from ..integrators import rk4_sequence_step, zoh_discretise
from ..ops import ARRAY_DUAL, DUAL, SCALAR
from ..inline import scalar_inlined, unrolled
from ..suspension import roll_parameters
from .bicycle import (BICYCLE_LINEAR_ROWS, BICYCLE_OUTPUTS, AxleTyre, NonlinearBicycle, bicycle_jacobian,
                      bicycle_rates, linear_axle_tyres)
from .longitudinal import LongitudinalModel, driving_resistance, longitudinal_loads, speed_rate
from .roll3dof import (ROLL3DOF_LINEAR_ROWS, ROLL3DOF_OUTPUTS, NonlinearRoll3dof, roll3dof_jacobian,
                       roll3dof_linear_constants, roll3dof_rates)

#: Where the rates functions' results with a longitudinal force put u' (then a_x, F_xf, F_xr, F_zf, F_zr):
#: after the state's rates and the outputs
BICYCLE_SPEED_RATE = 2 + len(BICYCLE_OUTPUTS)
ROLL3DOF_SPEED_RATE = 4 + len(ROLL3DOF_OUTPUTS)


def planar_kinematics(psi: float, speed: float, v: float, r: float, ops: Any = SCALAR) -> tuple[float, float, float]:
    """World-frame pose rates (x', y', psi') of the CG (ISO 8855 / REP 103, z up).

    x' = u cos(psi) - v sin(psi),  y' = u sin(psi) + v cos(psi),  psi' = r.
    """
    c, s = ops.cos(psi), ops.sin(psi)
    return speed * c - v * s, speed * s + v * c, r


DOFS = ("bicycle", "roll3dof")
#: The dynamic state of each body model, in the layout of :attr:`VehicleBody.state`.
STATE_NAMES = {"bicycle": ("v", "r"), "roll3dof": ("v", "r", "phi", "phi_dot")}
#: The outputs of the linear models, each a row of the linearisation over [state, delta].
LINEAR_OUTPUTS = ("a_y", "alpha_f", "alpha_r", "F_yf", "M_zf", "F_yr", "M_zr")


#: While :func:`preparation_deferred` runs: the (body, speed) of each linear body's prepare(), not yet done
_DEFERRED: ContextVar[Optional[list]] = ContextVar("eps_sim_deferred_body_preparation", default=None)


@contextmanager
def preparation_deferred() -> Iterator[list]:
    """Within it, a linear body's :meth:`VehicleBody.prepare` notes (body, speed) in the list it yields
    instead of linearising, for a caller that then does them together
    (:meth:`VehicleBody.prepare_together`: eps_sim.batch.variants, a sweep's variants in one array
    evaluation). Per thread (a context variable): a worker's tasks in threads do not share it."""
    pending: list = []
    token = _DEFERRED.set(pending)
    try:
        yield pending
    finally:
        _DEFERRED.reset(token)


class VehicleBody:
    """Fixed-step lateral/yaw(/roll) vehicle body with world pose; see the module docstring.

    After each :meth:`step` these attributes hold the post-step values (plain floats, SI, ISO):
    ``speed`` u (and ``speed_signal``, the vehicle-speed signal the car's bus carries: u, unless a fault
    acts on it, eps_sim.faults), ``v``, ``r``, ``phi``, ``phi_dot`` (0 for the bicycle), ``beta`` = atan2(v, u),
    ``a_y`` = v' + u r (post-step state, held input), ``alpha_f``, ``alpha_r`` (axle slip angles),
    ``F_yf``, ``F_yr`` (axle lateral forces in the wheel frames), ``M_zf``, ``M_zr`` (axle aligning
    moments), ``steering_axis_moment`` = M_zf - t_m F_yf (z up; negative = restoring in a left
    turn), ``understeer_angle`` = delta - l r / u, ``road_wheel_angle``, ``x``, ``y``, ``psi``; ``F_zf``,
    ``F_zr`` (axle loads: the static ones with a prescribed speed), ``F_xf``, ``F_xr`` (axle longitudinal
    forces) and ``a_x`` = u' - v r (0 with a prescribed speed).

    ``longitudinal`` (eps_sim.models.vehicle.longitudinal; default None: the speed is the driver's,
    prescribed): the speed is a state, and :meth:`step`'s second argument is the commanded total
    longitudinal force F_x (N) instead of the speed. The speed starts at :attr:`speed` (set it before
    the first step).

    Linear models take their coefficients from ``vehicle.tyres`` (the seed's axle stiffnesses;
    aligning moments M_z = -t_p C alpha as :class:`~eps_sim.models.tyres.LinearAxleTyre`) and
    ignore ``front_tyre`` / ``rear_tyre``; nonlinear ones need those (e.g. from
    ``eps_sim.models.tyres.make_axle_tyres``) and load them with the static axle loads.
    """

    #: Speeds below this are refused: every lateral model divides by u (m/s).
    MINIMUM_SPEED = MINIMUM_SPEED
    #: Number of cached per-speed discretisations kept before the cache is cleared.
    CACHE_SIZE = 4096

    __slots__ = (
        "dof", "linear", "dt", "speed", "speed_signal", "v", "r", "phi", "phi_dot", "beta", "a_y", "alpha_f", "alpha_r",
        "F_yf", "F_yr", "M_zf", "M_zr", "steering_axis_moment", "understeer_angle", "road_wheel_angle",
        "x", "y", "psi", "_vehicle", "_roll", "_model", "_cache", "_selected_speed", "_coefficients",
        "_substeps", "_rk4_step", "_step_impl", "_l", "_tm", "_output_rows", "_ops", "pose_wanted",
        "a_x", "F_xf", "F_xr", "F_zf", "F_zr", "_longitudinal", "_static_loads", "_linear_lateral_step",
    )
    #: Per-speed caches, which an array copy of bodies (eps_sim.batch.variants) starts empty.
    FRESH_IN_ARRAY_COPY = ("_cache",)

    def __init__(self, vehicle: VehicleParams, dof: str = "bicycle", linear: bool = True,
                 front_tyre: AxleTyre | None = None, rear_tyre: AxleTyre | None = None,
                 dt: float = 0.001, longitudinal: LongitudinalModel | None = None) -> None:
        if dof not in DOFS:
            raise ValueError(f"dof must be one of {DOFS} (got {dof!r})")
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ValueError(f"dt must be a finite time step > 0 s (got {dt!r})")
        self.dof = dof
        self.linear = bool(linear)
        self.dt = float(dt)
        self._ops = SCALAR  # floats; eps_sim.batch.variants gives an array copy ARRAY (linear models)
        #: False: the array form of the linear bodies leaves x, y, psi as they are (an array run that
        #: neither logs them nor feeds them to a part: eps_sim.batch.variants); the other outputs are the same
        self.pose_wanted = True
        self._vehicle = vehicle
        self._longitudinal = longitudinal
        body, kin = vehicle.body, vehicle.kinematics
        self._static_loads = body.static_axle_loads()
        self._roll = roll_parameters(vehicle) if dof == "roll3dof" else None
        self._l, self._tm = body.wheelbase, vehicle.tyres.front_mechanical_trail
        self._cache: dict[float, tuple] = {}
        self._coefficients: tuple[float, ...] = ()
        self._output_rows: tuple[float, ...] = ()
        self._substeps = 1
        # RK4 of the nonlinear models' [v, r, psi] or [v, r, phi, phi_dot, psi] (with the longitudinal
        # DOF [v, r, u, psi] or [v, r, phi, phi_dot, u, psi]), for that length
        self._rk4_step = unrolled(rk4_sequence_step, (3 if dof == "bicycle" else 5) + (longitudinal is not None))
        self._selected_speed = math.nan
        self._model: NonlinearBicycle | NonlinearRoll3dof | None = None
        if not self.linear:
            if front_tyre is None or rear_tyre is None:
                raise ValueError("a nonlinear vehicle body needs front_tyre and rear_tyre "
                                 "(eps_sim.models.tyres.make_axle_tyres)")
            if dof == "bicycle":
                self._model = NonlinearBicycle.from_body(body, front_tyre, rear_tyre, longitudinal)
            else:
                assert self._roll is not None
                self._model = NonlinearRoll3dof.from_parts(body, kin, self._roll, front_tyre, rear_tyre, longitudinal)
        steppers: dict[tuple[str, bool], Callable[[float, float], None]] = {
            ("bicycle", True): self._step_linear_bicycle,
            ("roll3dof", True): self._step_linear_roll3dof,
            ("bicycle", False): self._step_nonlinear_bicycle,
            ("roll3dof", False): self._step_nonlinear_roll3dof,
        }
        self._step_impl = steppers[(dof, self.linear)]
        self._linear_lateral_step = self._step_impl   # (the longitudinal DOF's linear step wraps it)
        if longitudinal is not None:
            self._step_impl = self._step_linear_longitudinal if self.linear else self._step_nonlinear_longitudinal
        self.speed = self.speed_signal = math.nan
        self.reset()

    # ------------------------------------------------------------------ public API
    @property
    def state_names(self) -> tuple[str, ...]:
        """Names of :attr:`state`: ("v", "r") or ("v", "r", "phi", "phi_dot") (STATE_NAMES)."""
        return STATE_NAMES[self.dof]

    @property
    def state(self) -> tuple[float, ...]:
        """Dynamic state in the documented layout: (v, r) or (v, r, phi, phi_dot)."""
        if self.dof == "bicycle":
            return (self.v, self.r)
        return (self.v, self.r, self.phi, self.phi_dot)

    #: The state and outputs a parameter change keeps (:meth:`change_parameters`).
    KEPT_OVER_A_PARAMETER_CHANGE = ("speed", "speed_signal", "v", "r", "phi", "phi_dot", "beta", "a_y", "alpha_f", "alpha_r", "F_yf",
                                    "F_yr", "M_zf", "M_zr", "steering_axis_moment", "understeer_angle",
                                    "road_wheel_angle", "x", "y", "psi", "a_x", "F_xf", "F_xr", "F_zf", "F_zr")

    def change_parameters(self, vehicle: VehicleParams, front_tyre: AxleTyre | None = None,
                          rear_tyre: AxleTyre | None = None) -> None:
        """Go on from the present state and pose with ``vehicle`` and these tyres (a parameter change at
        a step boundary, e.g. a fault: eps_sim.faults): the model's coefficients are those of the new
        parameters, the state and the outputs (those of the step that ended) are kept. Same model and
        dt. Callers that hold :attr:`stepper` take it again."""
        kept = {name: getattr(self, name) for name in self.KEPT_OVER_A_PARAMETER_CHANGE}
        VehicleBody.__init__(self, vehicle, self.dof, self.linear, front_tyre, rear_tyre, self.dt, self._longitudinal)
        for name, value in kept.items():
            setattr(self, name, value)

    @property
    def pose(self) -> tuple[float, float, float]:
        """World pose (x, y, psi) of the CG."""
        return (self.x, self.y, self.psi)

    def reset(self, state: Sequence[float] | None = None, x: float = 0.0, y: float = 0.0,
              psi: float = 0.0) -> None:
        """Set the dynamic state (default all zero) and the pose; zero the per-step outputs."""
        n = 2 if self.dof == "bicycle" else 4
        values = [0.0] * n if state is None else [float(s) for s in state]
        if len(values) != n:
            raise ValueError(f"state for dof {self.dof!r} has {n} entries {self.state_names} (got {len(values)})")
        self.v, self.r = values[0], values[1]
        self.phi, self.phi_dot = (values[2], values[3]) if n == 4 else (0.0, 0.0)
        self.x, self.y, self.psi = float(x), float(y), float(psi)
        self.beta = self.a_y = self.alpha_f = self.alpha_r = 0.0
        self.F_yf = self.F_yr = self.M_zf = self.M_zr = 0.0
        self.steering_axis_moment = self.understeer_angle = self.road_wheel_angle = 0.0
        self.a_x = self.F_xf = self.F_xr = 0.0
        self.F_zf, self.F_zr = self._static_loads

    def derive_outputs(self, road_wheel_angle: float, speed: float) -> None:
        """Set the per-step outputs from the current state with ``road_wheel_angle`` and ``speed``, as a
        step that ended in this state reports them (the step-0 outputs of a run that starts in a given
        state: eps_sim.scenario's ``initial``). Floats only."""
        delta = float(road_wheel_angle)
        self._select_speed(speed)
        if self.linear:   # the output rows of the linearisation, over [state, delta]
            state = (*self.state, delta)
            n, rows = len(state), self._output_rows
            outputs = [sum(rows[i * n + j] * state[j] for j in range(n)) for i in range(len(LINEAR_OUTPUTS))]
        elif self.dof == "bicycle":
            outputs = list(bicycle_rates(self.v, self.r, delta, speed, self._model, self._ops)[2:9])  # type: ignore[arg-type]
        else:
            outputs = list(roll3dof_rates(self.v, self.r, self.phi, self.phi_dot, delta, speed,  # type: ignore[arg-type]
                                          self._model, self._ops)[4:11])
        self.speed = self.speed_signal = speed
        self.road_wheel_angle = delta
        self._set_outputs(delta, speed, *outputs)

    def step(self, road_wheel_angle: float, speed: float) -> None:
        """Advance by dt with ``road_wheel_angle`` (rad, +left) and ``speed`` (m/s) held (ZOH); with the
        longitudinal DOF the second argument is the commanded longitudinal force F_x (N), held."""
        self._step_impl(road_wheel_angle, speed)

    def prepare(self, speed: float) -> None:
        """Do the set-up for ``speed`` now (the linear models' discretisation at that speed, the
        nonlinear ones' RK4 sub-step count), so that the first step at it does none; no effect on
        the results. A speed the models refuse is left for :meth:`step` to report. Under
        :func:`preparation_deferred` a linear body only notes it."""
        if speed >= self.MINIMUM_SPEED and speed != self._selected_speed:
            deferred = _DEFERRED.get()
            if deferred is not None and self.linear:
                deferred.append((self, float(speed)))
            else:
                self._select_speed(speed)

    @staticmethod
    def prepare_together(pending: Sequence[tuple["VehicleBody", float]], arrays_of: Callable[[list], Any]) -> None:
        """The deferred :meth:`prepare` of ``pending`` (:func:`preparation_deferred`): the linearisations
        of the bodies of one configuration (dof, dt) in one evaluation of the one statement on arrays
        over them (``arrays_of``: eps_sim.batch.variants.array_copy, the constants of many bodies as
        one with arrays), then each body's ZOH matrices as a single prepare() gives them (the same
        floats: element-wise IEEE arithmetic, scipy's expm of a stack). A body that has selected a
        speed since (a start in a given state, a steady state) keeps its own."""
        groups: dict[tuple[str, float], list[tuple[VehicleBody, float]]] = {}
        for body, speed in pending:
            if body._selected_speed != body._selected_speed:      # NaN: nothing selected since
                groups.setdefault((body.dof, body.dt), []).append((body, speed))
        for members in groups.values():
            bodies = [body for body, _ in members]
            speeds = np.array([speed for _, speed in members])
            linearised = bodies[0]._linearised_at(arrays_of([body._linear_constants() for body in bodies]), speeds)
            for (body, speed), linear in zip(members, linearised):
                body._select_linear(speed, linear)

    def prepare_speeds(self, speeds: Sequence[float]) -> None:
        """Prepare a linear body for each of ``speeds`` it does not keep yet (those a prescribed speed
        will take: eps_sim.parts.VehiclePart), in one evaluation of its linearisation on an array of
        them and one expm of the stack: the same floats as :meth:`prepare` one speed at a time (tested),
        kept in the per-speed cache; the selected speed is unchanged. No effect on the results; a
        speed the models refuse is left for :meth:`step` to report."""
        if not self.linear:
            return
        wanted = [speed for speed in dict.fromkeys(map(float, speeds)) if speed >= self.MINIMUM_SPEED]
        new = [speed for speed in wanted if speed not in self._cache]
        if not new:
            return
        if len(self._cache) + len(new) > self.CACHE_SIZE:   # no room: keep these speeds alone
            self._cache.clear()
            new = wanted[:self.CACHE_SIZE]
        self._cache.update(zip(new, self._linearised_at(self._linear_constants(), np.array(new))))

    @property
    def stepper(self) -> Callable[[float, float], None]:
        """The bound step variant of this configuration: ``stepper(delta, u)`` is ``step(delta, u)``
        without the dispatch call (for per-step callers such as eps_sim.parts.VehiclePart)."""
        return self._step_impl

    # ------------------------------------------------------------------ per-speed setup
    def _select_speed(self, speed: float) -> None:
        if not speed >= self.MINIMUM_SPEED:  # also catches NaN
            raise ValueError(f"VehicleBody needs a longitudinal speed >= {self.MINIMUM_SPEED} m/s "
                             f"(the lateral models divide by u; standstill is not modelled); got {speed!r}")
        speed = float(speed)
        if self.linear:
            linear = self._cache.get(speed)
            if linear is None:
                linear = self._linear_coefficients(speed)
            self._select_linear(speed, linear)
        else:
            self._substeps = self._rk4_substeps(speed)
            self._selected_speed = speed

    def _select_linear(self, speed: float, linear: tuple[tuple[float, ...], tuple[float, ...]]) -> None:
        """Select (and keep) the linear model ``linear`` (:meth:`_linear_coefficients`) at ``speed``."""
        if speed not in self._cache:
            if len(self._cache) >= self.CACHE_SIZE:
                self._cache.clear()
            self._cache[speed] = linear
        self._coefficients, self._output_rows = linear
        self._selected_speed = speed

    def _linear_coefficients(self, speed: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """The linear model at ``speed``, from the linearisation of the one statement of the body
        (:func:`~.bicycle.bicycle_jacobian`, :func:`~.roll3dof.roll3dof_jacobian`): see :meth:`_coefficients_of`."""
        return self._coefficients_of(self._linear_jacobian(self._linear_constants(), speed, DUAL), np.array([speed]))[0]

    def _linearised_at(self, constants: Any, speeds: np.ndarray) -> list[tuple[tuple[float, ...], tuple[float, ...]]]:
        """:meth:`_linear_coefficients` of each variant at each of ``speeds`` in one evaluation on arrays
        (ARRAY_DUAL): ``constants`` of one body, or of many as one with arrays (one per speed)."""
        return self._coefficients_of(self._linear_jacobian(constants, speeds, ARRAY_DUAL), speeds)

    def _linear_constants(self) -> NonlinearBicycle | NonlinearRoll3dof:
        """The constants of the rates function with the linear axle tyres of the vehicle file."""
        body, tyres = self._vehicle.body, self._vehicle.tyres
        if self.dof == "bicycle":
            return NonlinearBicycle.from_body(body, *linear_axle_tyres(tyres))
        assert self._roll is not None
        return roll3dof_linear_constants(body, tyres, self._vehicle.kinematics, self._roll)

    def _linear_jacobian(self, constants: Any, speed: Any, ops: Any) -> np.ndarray:
        """J (rows :data:`BICYCLE_LINEAR_ROWS` or :data:`ROLL3DOF_LINEAR_ROWS`, columns [state, delta]) at
        straight running; with ARRAY_DUAL on constants and speeds over variants, J[row, column, variant]."""
        if self.dof == "bicycle":
            return bicycle_jacobian(constants, speed, ops)
        return roll3dof_jacobian(constants, speed, ops)

    def _coefficients_of(self, jacobians: np.ndarray, speeds: np.ndarray) -> list[tuple[tuple[float, ...], tuple[float, ...]]]:
        """For each variant of ``jacobians`` (J[row, column, variant], :meth:`_linear_jacobian`) at its
        speed: (the exact ZOH of the state augmented with psi' = r, flattened: Ad, Bd, the psi row, then
        1/u; the rows of a_y, alpha_f, alpha_r, F_yf, M_zf, F_yr, M_zr over [state, delta], flattened)."""
        names = BICYCLE_LINEAR_ROWS if self.dof == "bicycle" else ROLL3DOF_LINEAR_ROWS
        n = len(self.state_names)
        count = len(speeds)
        if jacobians.ndim == 2:
            jacobians = jacobians[..., None]
        stack = np.moveaxis(np.broadcast_to(jacobians, jacobians.shape[:2] + (count,)), -1, 0)   # (variant, row, column)
        augmented = np.zeros((count, n + 1, n + 1))    # append psi' = r
        augmented[:, :n, :n] = stack[:, :n, :n]
        augmented[:, n, 1] = 1.0
        inputs = np.zeros((count, n + 1, 1))
        inputs[:, :n, 0] = stack[:, :n, n]
        ad, bd = zoh_discretise(augmented, inputs, self.dt)
        steps = np.concatenate((ad[:, :n, :n].reshape(count, -1), bd[:, :n, 0], ad[:, n, :n], bd[:, n],
                                (1.0 / speeds)[:, None]), axis=1)
        rows = stack[:, [names.index(name) for name in LINEAR_OUTPUTS]].reshape(count, -1)
        return [(tuple(step), tuple(row)) for step, row in zip(steps.tolist(), rows.tolist())]

    def _rk4_substeps(self, speed: float) -> int:
        """RK4 substeps so that |lambda| h <= 1 for a bound on the linearised eigenvalues."""
        model = self._model
        assert model is not None
        body = self._vehicle.body
        cf = model.front_tyre.cornering_stiffness(model.front_axle_load)
        cr = model.rear_tyre.cornering_stiffness(model.rear_axle_load)
        a, b = body.cg_to_front_axle, body.cg_to_rear_axle
        rate = (cf + cr) / (body.mass * speed) + (a * a * cf + b * b * cr) / (body.yaw_inertia * speed)
        if self._roll is not None:
            rate += (self._roll.roll_damping + math.sqrt(self._roll.roll_stiffness * body.roll_inertia)
                     ) / body.roll_inertia
        return max(1, math.ceil(rate * self.dt))

    # ------------------------------------------------------------------ steppers (hot path)
    def _advance_pose(self, psi_new: float, v_old: float, v_new: float, speed: float) -> None:
        """Midpoint-rule x, y update (planar_kinematics at the step's mid-point) and the new psi."""
        x_rate, y_rate, _ = planar_kinematics(0.5 * (self.psi + psi_new), speed, 0.5 * (v_old + v_new), 0.0, self._ops)
        self.x = self.x + self.dt * x_rate
        self.y = self.y + self.dt * y_rate
        self.psi = psi_new

    @scalar_inlined
    def _step_linear_bicycle(self, delta: float, speed: float) -> None:
        ops = self._ops
        if ops.changed(speed, self._selected_speed):
            self._select_speed(speed)
        (a00, a01, a10, a11, b0, b1, pv, pr, pd, inv_u) = self._coefficients
        v0, r0, psi0 = self.v, self.r, self.psi
        v = a00 * v0 + a01 * r0 + b0 * delta
        r = a10 * v0 + a11 * r0 + b1 * delta
        psi = psi0 + pv * v0 + pr * r0 + pd * delta
        self._advance_pose(psi, v0, v, speed)
        self.v = v
        self.r = r
        self.speed = self.speed_signal = speed
        self.road_wheel_angle = delta
        # the linearised outputs of bicycle_rates (000 eq. 9, 11–14): one row of _output_rows each,
        # over [v, r, delta] (unpacked into locals: the step's hot path)
        (y0, y1, y2, af0, af1, af2, ar0, ar1, ar2, ff0, ff1, ff2, mf0, mf1, mf2, fr0, fr1, fr2,
         mr0, mr1, mr2) = self._output_rows
        a_y = y0 * v + y1 * r + y2 * delta
        alpha_f = af0 * v + af1 * r + af2 * delta
        alpha_r = ar0 * v + ar1 * r + ar2 * delta
        fyf = ff0 * v + ff1 * r + ff2 * delta
        mzf = mf0 * v + mf1 * r + mf2 * delta
        fyr = fr0 * v + fr1 * r + fr2 * delta
        mzr = mr0 * v + mr1 * r + mr2 * delta
        self.a_y = a_y
        self.alpha_f = alpha_f
        self.alpha_r = alpha_r
        self.F_yf = fyf
        self.F_yr = fyr
        self.M_zf = mzf
        self.M_zr = mzr
        self.steering_axis_moment = mzf - self._tm * fyf
        self.beta = ops.atan2(v, speed)
        self.understeer_angle = delta - self._l * r * inv_u

    @scalar_inlined
    def _step_linear_roll3dof(self, delta: float, speed: float) -> None:
        ops = self._ops
        if ops.changed(speed, self._selected_speed):
            self._select_speed(speed)
        (a00, a01, a02, a03, a10, a11, a12, a13, a20, a21, a22, a23, a30, a31, a32, a33,
         b0, b1, b2, b3, pv, pr, pp, pq, pd, inv_u) = self._coefficients
        v0 = self.v  # one name a line: a tuple assignment of more than three builds a tuple
        r0 = self.r
        p0 = self.phi
        q0 = self.phi_dot
        psi0 = self.psi
        v = a00 * v0 + a01 * r0 + a02 * p0 + a03 * q0 + b0 * delta
        r = a10 * v0 + a11 * r0 + a12 * p0 + a13 * q0 + b1 * delta
        phi = a20 * v0 + a21 * r0 + a22 * p0 + a23 * q0 + b2 * delta
        phi_dot = a30 * v0 + a31 * r0 + a32 * p0 + a33 * q0 + b3 * delta
        psi = psi0 + pv * v0 + pr * r0 + pp * p0 + pq * q0 + pd * delta
        self._advance_pose(psi, v0, v, speed)
        self.v = v
        self.r = r
        self.phi = phi
        self.phi_dot = phi_dot
        self.speed = self.speed_signal = speed
        self.road_wheel_angle = delta
        # the linearised outputs of roll3dof_rates (000 eq. 21, 24–32): one row of _output_rows each,
        # over [v, r, phi, phi_dot, delta] (unpacked into locals: the step's hot path)
        (y0, y1, y2, y3, y4, af0, af1, af2, af3, af4, ar0, ar1, ar2, ar3, ar4, ff0, ff1, ff2, ff3, ff4,
         mf0, mf1, mf2, mf3, mf4, fr0, fr1, fr2, fr3, fr4, mr0, mr1, mr2, mr3, mr4) = self._output_rows
        a_y = y0 * v + y1 * r + y2 * phi + y3 * phi_dot + y4 * delta
        alpha_f = af0 * v + af1 * r + af2 * phi + af3 * phi_dot + af4 * delta
        alpha_r = ar0 * v + ar1 * r + ar2 * phi + ar3 * phi_dot + ar4 * delta
        fyf = ff0 * v + ff1 * r + ff2 * phi + ff3 * phi_dot + ff4 * delta
        mzf = mf0 * v + mf1 * r + mf2 * phi + mf3 * phi_dot + mf4 * delta
        fyr = fr0 * v + fr1 * r + fr2 * phi + fr3 * phi_dot + fr4 * delta
        mzr = mr0 * v + mr1 * r + mr2 * phi + mr3 * phi_dot + mr4 * delta
        self.a_y = a_y
        self.alpha_f = alpha_f
        self.alpha_r = alpha_r
        self.F_yf = fyf
        self.F_yr = fyr
        self.M_zf = mzf
        self.M_zr = mzr
        self.steering_axis_moment = mzf - self._tm * fyf
        self.beta = ops.atan2(v, speed)
        self.understeer_angle = delta - self._l * r * inv_u

    #: The linear steppers' form for an array copy of bodies (eps_sim.batch.variants): the same ZOH
    #: matrices and output rows as one product over the variants, in about a third of the numpy
    #: operations of the unrolled forms run on arrays (docs/SWEEPS.md).
    ARRAY_FORMS = {"_step_linear_bicycle": "_step_linear_arrays", "_step_linear_roll3dof": "_step_linear_arrays"}

    def _step_linear_arrays(self, delta: Any, speed: Any) -> None:
        """:meth:`_step_linear_bicycle` / :meth:`_step_linear_roll3dof` for arrays of variants: the
        same matrices, each sum of products term by term in the unrolled forms' order (einsum over
        the variant axis), so the same floats (tested against the unrolled forms run on arrays)."""
        ops = self._ops
        if ops.changed(speed, self._selected_speed):
            self._select_speed(speed)
        n = len(self.state_names)
        coefficients = _per_variant(self._coefficients)
        variants = coefficients.shape[1:]
        ad = coefficients[:n * n].reshape((n, n) + variants)
        bd = coefficients[n * n:n * n + n]
        psi_row = coefficients[n * n + n:n * n + 2 * n]
        pd, inv_u = coefficients[n * n + 2 * n], coefficients[n * n + 2 * n + 1]
        old = _stacked(self.state)                                      # (n, variants)
        new = np.einsum(_PRODUCT, ad, old) + bd * delta                   # x' = Ad x + Bd delta
        if self.pose_wanted:
            psi = self.psi
            for j in range(n):
                psi = psi + psi_row[j] * old[j]
            psi = psi + pd * delta
            self._advance_pose(psi, old[0], new[0], speed)
        self.v, self.r = new[0], new[1]
        if n == 4:
            self.phi, self.phi_dot = new[2], new[3]
        self.speed = self.speed_signal = speed
        self.road_wheel_angle = delta
        rows = _per_variant(self._output_rows)   # its own variant axis: shared while the ZOH matrices differ
        rows = rows.reshape((len(LINEAR_OUTPUTS), n + 1) + rows.shape[1:])
        outputs = np.einsum(_PRODUCT, rows, _stacked((*new, delta)))   # the rows over [state, delta]
        self.a_y, self.alpha_f, self.alpha_r, fyf, mzf, fyr, mzr = outputs
        self.F_yf = fyf
        self.M_zf = mzf
        self.F_yr = fyr
        self.M_zr = mzr
        self.steering_axis_moment = mzf - self._tm * fyf
        self.beta = ops.atan2(new[0], speed)
        self.understeer_angle = delta - self._l * new[1] * inv_u

    def _step_nonlinear_bicycle(self, delta: float, speed: float) -> None:
        ops = self._ops
        if ops.changed(speed, self._selected_speed):
            self._select_speed(speed)
        p = self._model

        def rates(s: float, x: Sequence[float]) -> list[float]:   # [v', r', psi'] (psi' = r)
            v_dot, r_dot = bicycle_rates(x[0], x[1], delta, speed, p, ops)[:2]  # type: ignore[arg-type]
            return [v_dot, r_dot, x[1]]

        v0 = self.v
        state = [v0, self.r, self.psi]
        h = self.dt / self._substeps
        rk4_step = self._rk4_step
        for i in range(self._substeps):
            state = rk4_step(rates, i * h, state, h)
        v, r, psi = state
        self._advance_pose(psi, v0, v, speed)
        self.v = v
        self.r = r
        self.speed = self.speed_signal = speed
        self.road_wheel_angle = delta
        _, _, a_y, alpha_f, alpha_r, fyf, mzf, fyr, mzr = bicycle_rates(v, r, delta, speed, p, ops)  # type: ignore[arg-type]
        self._set_outputs(delta, speed, a_y, alpha_f, alpha_r, fyf, mzf, fyr, mzr)

    def _step_nonlinear_roll3dof(self, delta: float, speed: float) -> None:
        ops = self._ops
        if ops.changed(speed, self._selected_speed):
            self._select_speed(speed)
        p = self._model

        def rates(s: float, x: Sequence[float]) -> list[float]:   # [v', r', phi', phi'', psi'] (psi' = r)
            v_dot, r_dot, phi_dot, phi_ddot = roll3dof_rates(x[0], x[1], x[2], x[3], delta, speed, p, ops)[:4]  # type: ignore[arg-type]
            return [v_dot, r_dot, phi_dot, phi_ddot, x[1]]

        v0 = self.v
        state = [v0, self.r, self.phi, self.phi_dot, self.psi]
        h = self.dt / self._substeps
        rk4_step = self._rk4_step
        for i in range(self._substeps):
            state = rk4_step(rates, i * h, state, h)
        v, r, phi, phi_dot, psi = state
        self._advance_pose(psi, v0, v, speed)
        self.v = v
        self.r = r
        self.phi = phi
        self.phi_dot = phi_dot
        self.speed = self.speed_signal = speed
        self.road_wheel_angle = delta
        out = roll3dof_rates(v, r, phi, phi_dot, delta, speed, p, ops)  # type: ignore[arg-type]
        self._set_outputs(delta, speed, *out[4:11])

    def _step_nonlinear_longitudinal(self, delta: float, force: float) -> None:
        """The nonlinear models with the speed a state (eps_sim.models.vehicle.longitudinal): RK4 of
        [v, r, (phi, phi_dot,) u, psi] with the road-wheel angle and the longitudinal force held; the
        sub-step count is the one of the step's starting speed."""
        ops = self._ops
        speed0 = self.speed
        if ops.changed(speed0, self._selected_speed):
            self._select_speed(speed0)
        p = self._model
        bicycle = self.dof == "bicycle"
        if bicycle:
            def rates(s: float, x: Sequence[float]) -> list[float]:   # [v', r', u', psi']
                out = bicycle_rates(x[0], x[1], delta, x[2], p, ops, force)  # type: ignore[arg-type]
                return [out[0], out[1], out[BICYCLE_SPEED_RATE], x[1]]
            state = [self.v, self.r, speed0, self.psi]
        else:
            def rates(s: float, x: Sequence[float]) -> list[float]:   # [v', r', phi', phi'', u', psi']
                out = roll3dof_rates(x[0], x[1], x[2], x[3], delta, x[4], p, ops, force)  # type: ignore[arg-type]
                return [out[0], out[1], out[2], out[3], out[ROLL3DOF_SPEED_RATE], x[1]]
            state = [self.v, self.r, self.phi, self.phi_dot, speed0, self.psi]
        v0 = self.v
        h = self.dt / self._substeps
        rk4_step = self._rk4_step
        for i in range(self._substeps):
            state = rk4_step(rates, i * h, state, h)
        speed = state[-2]
        if not speed >= self.MINIMUM_SPEED:
            raise ValueError(f"the car has slowed to {speed!r} m/s (the longitudinal force {force!r} N): the lateral "
                             f"models divide by u, standstill (< {self.MINIMUM_SPEED} m/s) is not modelled")
        self._advance_pose(state[-1], v0, state[0], 0.5 * (speed0 + speed))
        self.v, self.r = state[0], state[1]
        if bicycle:
            out = bicycle_rates(self.v, self.r, delta, speed, p, ops, force)  # type: ignore[arg-type]
            lateral, longitudinal = out[2:BICYCLE_SPEED_RATE], out[BICYCLE_SPEED_RATE + 1:]
        else:
            self.phi, self.phi_dot = state[2], state[3]
            out = roll3dof_rates(self.v, self.r, self.phi, self.phi_dot, delta, speed, p, ops, force)  # type: ignore[arg-type]
            lateral, longitudinal = out[4:4 + len(LINEAR_OUTPUTS)], out[ROLL3DOF_SPEED_RATE + 1:]
        self.speed = self.speed_signal = speed
        self.road_wheel_angle = delta
        self._set_outputs(delta, speed, *lateral)
        self.a_x, self.F_xf, self.F_xr, self.F_zf, self.F_zr = longitudinal

    def _step_linear_longitudinal(self, delta: float, force: float) -> None:
        """The linear models with the speed a state: the lateral step of the linear model at the step's
        starting speed u_k (its exact ZOH, recomputed as u changes), then u' = (F_x - F_res(u))/M + v r
        by Heun's rule (the linear tyres take F_x whole: no friction limit; F_y sin(delta) is second order);
        the outputs are those of the end state at the new speed u_k+1."""
        lon = self._longitudinal
        speed0 = self.speed
        v0, r0 = self.v, self.r
        self._linear_lateral_step(delta, speed0)
        fzf, fzr, fxf, fxr, resistance = longitudinal_loads(force, speed0, lon, self._ops)
        rate0, _ = speed_rate(force, resistance, v0, r0, lon)
        predicted = speed0 + self.dt * rate0
        rate1, _ = speed_rate(force, driving_resistance(predicted, lon), self.v, self.r, lon)
        speed = speed0 + 0.5 * self.dt * (rate0 + rate1)
        if not speed >= self.MINIMUM_SPEED:
            raise ValueError(f"the car has slowed to {speed!r} m/s (the longitudinal force {force!r} N): the lateral "
                             f"models divide by u, standstill (< {self.MINIMUM_SPEED} m/s) is not modelled")
        _, self.a_x = speed_rate(force, driving_resistance(speed, lon), self.v, self.r, lon)
        # the step's outputs at its end state, the new speed with them (that speed's linear model, set up
        # here, is the next step's: no step sets up two)
        self.derive_outputs(delta, speed)
        self.F_xf, self.F_xr, self.F_zf, self.F_zr = fxf, fxr, fzf, fzr

    def _set_outputs(self, delta: float, speed: float, a_y: float, alpha_f: float, alpha_r: float, fyf: float,
                     mzf: float, fyr: float, mzr: float) -> None:
        """The per-step outputs of a nonlinear model from its rates at the post-step state (and of
        :meth:`derive_outputs`), in the order of LINEAR_OUTPUTS."""
        self.a_y, self.alpha_f, self.alpha_r = a_y, alpha_f, alpha_r
        self.F_yf = fyf
        self.M_zf = mzf
        self.F_yr = fyr
        self.M_zr = mzr
        self.steering_axis_moment = mzf - self._tm * fyf
        self.beta = self._ops.atan2(self.v, speed)
        self.understeer_angle = delta - self._l * self.r / speed


#: A matrix per variant times a vector per variant (the variant axis last), each sum term by term
_PRODUCT = "ij...,j...->i..."


def _per_variant(entries: Any) -> np.ndarray:
    """Coefficients as (entries, variants), or (entries, 1) when every variant shares them (a tuple)."""
    entries = np.asarray(entries)
    return entries if entries.ndim == 2 else entries[:, None]


def _stacked(values: Sequence[Any]) -> np.ndarray:
    """``values`` (floats, or arrays over the variants) as one (len(values), ...) array."""
    try:
        return np.array(values)   # (np.stack checks its arguments in Python: 4x the cost)
    except ValueError:            # floats and arrays mixed (e.g. a state still at its shared start)
        return np.array(np.broadcast_arrays(*values))


__all__ = ["DOFS", "STATE_NAMES", "VehicleBody", "planar_kinematics", "preparation_deferred"]
