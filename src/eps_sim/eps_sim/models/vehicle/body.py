"""Planar kinematics and the fixed-step vehicle-body stepper used by the nodes and the batch engine.

:class:`VehicleBody` advances one of the lateral models (bicycle [v, r] or 3-DOF
[v, r, phi, phi_dot]; linear or nonlinear) plus the world pose (x, y, psi) by one step ``dt``
with the road-wheel angle and the speed held over the step (zero-order hold):

* linear: exact ZOH discretisation (``zoh_discretise``) of the model augmented with psi' = r,
  cached per speed value (recomputed when the speed changes; the cache is cleared past
  :attr:`VehicleBody.CACHE_SIZE` speeds);
* nonlinear: classic RK4 (the stages of ``rk4_step`` unrolled on floats), with enough equal
  substeps that |lambda| h <= 1 for the fastest linearised mode (1 substep at normal speeds).

x and y are advanced by the midpoint rule on psi and v (second order: local error O(dt^3); about
1e-6 m after a full 280 m circle at dt = 1 ms).
"""
from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np

from ...params.vehicle import VehicleParams
from ..integrators import zoh_discretise
from ..ops import SCALAR
from ..suspension import roll_parameters
from .bicycle import AxleTyre, NonlinearBicycle, bicycle_matrices, bicycle_rates
from .roll3dof import NonlinearRoll3dof, roll3dof_matrices, roll3dof_rates


def planar_kinematics(psi: float, speed: float, v: float, r: float) -> tuple[float, float, float]:
    """World-frame pose rates (x', y', psi') of the CG (ISO 8855 / REP 103, z up).

    x' = u cos(psi) - v sin(psi),  y' = u sin(psi) + v cos(psi),  psi' = r.
    """
    c, s = math.cos(psi), math.sin(psi)
    return speed * c - v * s, speed * s + v * c, r


DOFS = ("bicycle", "roll3dof")


class VehicleBody:
    """Fixed-step lateral/yaw(/roll) vehicle body with world pose; see the module docstring.

    After each :meth:`step` these attributes hold the post-step values (plain floats, SI, ISO):
    ``speed`` u, ``v``, ``r``, ``phi``, ``phi_dot`` (0 for the bicycle), ``beta`` = atan2(v, u),
    ``a_y`` = v' + u r (post-step state, held input), ``alpha_f``, ``alpha_r`` (axle slip angles),
    ``F_yf``, ``F_yr`` (axle lateral forces in the wheel frames), ``M_zf``, ``M_zr`` (axle aligning
    moments), ``steering_axis_moment`` = M_zf - t_m F_yf (z up; negative = restoring in a left
    turn), ``understeer_angle`` = delta - l r / u, ``road_wheel_angle``, ``x``, ``y``, ``psi``.

    Linear models take their coefficients from ``vehicle.tyres`` (the seed's axle stiffnesses;
    aligning moments M_z = -t_p C alpha as :class:`~eps_sim.models.tyres.LinearAxleTyre`) and
    ignore ``front_tyre`` / ``rear_tyre``; nonlinear ones need those (e.g. from
    ``eps_sim.models.tyres.make_axle_tyres``) and load them with the static axle loads.
    """

    #: Speeds below this are refused: every lateral model divides by u (m/s).
    MINIMUM_SPEED = 0.1
    #: Number of cached per-speed discretisations kept before the cache is cleared.
    CACHE_SIZE = 4096

    __slots__ = (
        "dof", "linear", "dt", "speed", "v", "r", "phi", "phi_dot", "beta", "a_y", "alpha_f", "alpha_r",
        "F_yf", "F_yr", "M_zf", "M_zr", "steering_axis_moment", "understeer_angle", "road_wheel_angle",
        "x", "y", "psi", "_vehicle", "_roll", "_model", "_cache", "_selected_speed", "_coefficients",
        "_substeps", "_step_impl", "_a", "_b", "_l", "_cf", "_cr", "_cgf", "_cgr", "_tp", "_tm",
        "_tpcf", "_tpcr", "_ksf", "_ksr", "_kcf", "_kcr", "_klf", "_klr",
        "_mz_per_alpha_f", "_mz_per_alpha_r", "_fy_per_phi_f", "_fy_per_phi_r", "_rear_steer_per_phi", "_ops",
    )
    #: Per-speed caches, which an array copy of bodies (eps_sim.batch.variants) starts empty.
    FRESH_IN_ARRAY_COPY = ("_cache",)

    def __init__(self, vehicle: VehicleParams, dof: str = "bicycle", linear: bool = True,
                 front_tyre: AxleTyre | None = None, rear_tyre: AxleTyre | None = None,
                 dt: float = 0.001) -> None:
        if dof not in DOFS:
            raise ValueError(f"dof must be one of {DOFS} (got {dof!r})")
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ValueError(f"dt must be a finite time step > 0 s (got {dt!r})")
        self.dof = dof
        self.linear = bool(linear)
        self.dt = float(dt)
        self._ops = SCALAR  # floats; eps_sim.batch.variants gives an array copy ARRAY (linear models)
        self._vehicle = vehicle
        body, tyres, kin = vehicle.body, vehicle.tyres, vehicle.kinematics
        self._roll = roll_parameters(vehicle) if dof == "roll3dof" else None
        self._a, self._b, self._l = body.cg_to_front_axle, body.cg_to_rear_axle, body.wheelbase
        self._cf, self._cr = tyres.front_cornering_stiffness, tyres.rear_cornering_stiffness
        self._cgf, self._cgr = tyres.front_camber_stiffness, tyres.rear_camber_stiffness
        self._tp, self._tm = tyres.pneumatic_trail, tyres.front_mechanical_trail
        # Linear aligning moments as LinearAxleTyre: M_z = -t_p C alpha (camber thrust at the centre).
        self._tpcf, self._tpcr = self._tp * self._cf, self._tp * self._cr
        self._ksf, self._ksr = kin.roll_steer_front, kin.roll_steer_rear
        self._kcf, self._kcr = kin.roll_camber_front, kin.roll_camber_rear
        self._klf, self._klr = kin.roll_lateral_front, kin.roll_lateral_rear
        # products and negations of the linear steppers, folded once (same floats as in the formulas)
        self._mz_per_alpha_f, self._mz_per_alpha_r = -self._tpcf, -self._tpcr    # M_z = -t_p C alpha
        self._fy_per_phi_f = self._cgf * self._kcf                               # camber thrust per roll angle
        self._fy_per_phi_r = self._cgr * self._kcr
        self._rear_steer_per_phi = -self._ksr                                    # rear roll steer
        self._cache: dict[float, tuple[float, ...]] = {}
        self._coefficients: tuple[float, ...] = ()
        self._substeps = 1
        self._selected_speed = math.nan
        self._model: NonlinearBicycle | NonlinearRoll3dof | None = None
        if not self.linear:
            if front_tyre is None or rear_tyre is None:
                raise ValueError("a nonlinear vehicle body needs front_tyre and rear_tyre "
                                 "(eps_sim.models.tyres.make_axle_tyres)")
            if dof == "bicycle":
                self._model = NonlinearBicycle.from_body(body, front_tyre, rear_tyre)
            else:
                assert self._roll is not None
                self._model = NonlinearRoll3dof.from_parts(body, kin, self._roll, front_tyre, rear_tyre)
        steppers: dict[tuple[str, bool], Callable[[float, float], None]] = {
            ("bicycle", True): self._step_linear_bicycle,
            ("roll3dof", True): self._step_linear_roll3dof,
            ("bicycle", False): self._step_nonlinear_bicycle,
            ("roll3dof", False): self._step_nonlinear_roll3dof,
        }
        self._step_impl = steppers[(dof, self.linear)]
        self.speed = math.nan
        self.reset()

    # ------------------------------------------------------------------ public API
    @property
    def state_names(self) -> tuple[str, ...]:
        """Names of :attr:`state`: ("v", "r") or ("v", "r", "phi", "phi_dot")."""
        return ("v", "r") if self.dof == "bicycle" else ("v", "r", "phi", "phi_dot")

    @property
    def state(self) -> tuple[float, ...]:
        """Dynamic state in the documented layout: (v, r) or (v, r, phi, phi_dot)."""
        if self.dof == "bicycle":
            return (self.v, self.r)
        return (self.v, self.r, self.phi, self.phi_dot)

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

    def step(self, road_wheel_angle: float, speed: float) -> None:
        """Advance by dt with ``road_wheel_angle`` (rad, +left) and ``speed`` (m/s) held (ZOH)."""
        self._step_impl(road_wheel_angle, speed)

    def prepare(self, speed: float) -> None:
        """Do the set-up for ``speed`` now (the linear models' discretisation at that speed, the
        nonlinear ones' RK4 sub-step count), so that the first step at it does none; no effect on
        the results. A speed the models refuse is left for :meth:`step` to report."""
        if speed >= self.MINIMUM_SPEED and speed != self._selected_speed:
            self._select_speed(speed)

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
            coefficients = self._cache.get(speed)
            if coefficients is None:
                if len(self._cache) >= self.CACHE_SIZE:
                    self._cache.clear()
                coefficients = self._linear_coefficients(speed)
                self._cache[speed] = coefficients
            self._coefficients = coefficients
        else:
            self._substeps = self._rk4_substeps(speed)
        self._selected_speed = speed

    def _linear_coefficients(self, speed: float) -> tuple[float, ...]:
        """Flattened (Ad, Bd, psi-increment row, a_y row, 1/u) of the ZOH model at ``speed``."""
        body, tyres = self._vehicle.body, self._vehicle.tyres
        if self.dof == "bicycle":
            a_matrix, b_vector = bicycle_matrices(body, tyres, speed)
        else:
            assert self._roll is not None
            a_matrix, b_vector = roll3dof_matrices(body, tyres, self._vehicle.kinematics, self._roll, speed)
        n = a_matrix.shape[0]
        augmented = np.zeros((n + 1, n + 1))    # append psi' = r
        augmented[:n, :n] = a_matrix
        augmented[n, 1] = 1.0
        ad, bd = zoh_discretise(augmented, np.append(b_vector, 0.0), self.dt)
        lateral_acceleration_row = a_matrix[0].copy()   # a_y = v' + u r
        lateral_acceleration_row[1] += speed
        values = [*ad[:n, :n].ravel(), *bd[:n, 0], *ad[n, :n], bd[n, 0],
                  *lateral_acceleration_row, b_vector[0], 1.0 / speed]
        return tuple(float(x) for x in values)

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
        """Midpoint-rule x, y update and the new psi (the linear steppers have this inline)."""
        psi_mid = 0.5 * (self.psi + psi_new)
        v_mid = 0.5 * (v_old + v_new)
        c, s = math.cos(psi_mid), math.sin(psi_mid)
        dt = self.dt
        self.x += dt * (speed * c - v_mid * s)
        self.y += dt * (speed * s + v_mid * c)
        self.psi = psi_new

    def _step_linear_bicycle(self, delta: float, speed: float) -> None:
        ops = self._ops
        if ops.changed(speed, self._selected_speed):
            self._select_speed(speed)
        (a00, a01, a10, a11, b0, b1, pv, pr, pd, yv, yr, yd, inv_u) = self._coefficients
        v0, r0, psi0 = self.v, self.r, self.psi
        v = a00 * v0 + a01 * r0 + b0 * delta
        r = a10 * v0 + a11 * r0 + b1 * delta
        psi = psi0 + pv * v0 + pr * r0 + pd * delta
        # _advance_pose, inline
        psi_mid = 0.5 * (psi0 + psi)
        v_mid = 0.5 * (v0 + v)
        c, s = ops.cos(psi_mid), ops.sin(psi_mid)
        dt = self.dt
        self.x = self.x + dt * (speed * c - v_mid * s)
        self.y = self.y + dt * (speed * s + v_mid * c)
        self.psi = psi
        self.v = v
        self.r = r
        self.speed = speed
        self.road_wheel_angle = delta
        alpha_f = delta - (v + self._a * r) * inv_u          # 000 eq. 13
        alpha_r = (self._b * r - v) * inv_u                  # 000 eq. 14
        fyf = self._cf * alpha_f                             # 000 eq. 11
        fyr = self._cr * alpha_r                             # 000 eq. 12
        mzf = self._mz_per_alpha_f * alpha_f
        self.alpha_f = alpha_f
        self.alpha_r = alpha_r
        self.F_yf = fyf
        self.F_yr = fyr
        self.M_zf = mzf
        self.M_zr = self._mz_per_alpha_r * alpha_r
        self.steering_axis_moment = mzf - self._tm * fyf
        self.a_y = yv * v + yr * r + yd * delta
        self.beta = ops.atan2(v, speed)
        self.understeer_angle = delta - self._l * r * inv_u

    def _step_linear_roll3dof(self, delta: float, speed: float) -> None:
        ops = self._ops
        if ops.changed(speed, self._selected_speed):
            self._select_speed(speed)
        (a00, a01, a02, a03, a10, a11, a12, a13, a20, a21, a22, a23, a30, a31, a32, a33,
         b0, b1, b2, b3, pv, pr, pp, pq, pd, yv, yr, yp, yq, yd, inv_u) = self._coefficients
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
        # _advance_pose, inline
        psi_mid = 0.5 * (psi0 + psi)
        v_mid = 0.5 * (v0 + v)
        c, s = ops.cos(psi_mid), ops.sin(psi_mid)
        dt = self.dt
        self.x = self.x + dt * (speed * c - v_mid * s)
        self.y = self.y + dt * (speed * s + v_mid * c)
        self.psi = psi
        self.v = v
        self.r = r
        self.phi = phi
        self.phi_dot = phi_dot
        self.speed = speed
        self.road_wheel_angle = delta
        alpha_f = delta - self._ksf * phi - (v + self._a * r - self._klf * phi_dot) * inv_u   # 000 eq. 25–26
        alpha_r = self._rear_steer_per_phi * phi - (v - self._b * r - self._klr * phi_dot) * inv_u  # 000 eq. 30–31
        fyf = self._cf * alpha_f - self._fy_per_phi_f * phi                                   # 000 eq. 24, 27
        fyr = self._cr * alpha_r - self._fy_per_phi_r * phi                                   # 000 eq. 29, 32
        mzf = self._mz_per_alpha_f * alpha_f
        self.alpha_f = alpha_f
        self.alpha_r = alpha_r
        self.F_yf = fyf
        self.F_yr = fyr
        self.M_zf = mzf
        self.M_zr = self._mz_per_alpha_r * alpha_r
        self.steering_axis_moment = mzf - self._tm * fyf
        self.a_y = yv * v + yr * r + yp * phi + yq * phi_dot + yd * delta
        self.beta = ops.atan2(v, speed)
        self.understeer_angle = delta - self._l * r * inv_u

    def _step_nonlinear_bicycle(self, delta: float, speed: float) -> None:
        if speed != self._selected_speed:
            self._select_speed(speed)
        p = self._model
        rates = bicycle_rates
        v0 = v = self.v
        r = self.r
        psi = self.psi
        h = self.dt / self._substeps
        hh = 0.5 * h
        h6 = h / 6.0
        for _ in range(self._substeps):
            k1 = rates(v, r, delta, speed, p)  # type: ignore[arg-type]
            r2 = r + hh * k1[1]
            k2 = rates(v + hh * k1[0], r2, delta, speed, p)  # type: ignore[arg-type]
            r3 = r + hh * k2[1]
            k3 = rates(v + hh * k2[0], r3, delta, speed, p)  # type: ignore[arg-type]
            r4 = r + h * k3[1]
            k4 = rates(v + h * k3[0], r4, delta, speed, p)  # type: ignore[arg-type]
            psi += h6 * (r + 2.0 * r2 + 2.0 * r3 + r4)
            v += h6 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
            r += h6 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
        self._advance_pose(psi, v0, v, speed)
        self.v = v
        self.r = r
        self.speed = speed
        self.road_wheel_angle = delta
        _, _, a_y, alpha_f, alpha_r, fyf, mzf, fyr, mzr = rates(v, r, delta, speed, p)  # type: ignore[arg-type]
        self.a_y, self.alpha_f, self.alpha_r = a_y, alpha_f, alpha_r
        self.F_yf = fyf
        self.M_zf = mzf
        self.F_yr = fyr
        self.M_zr = mzr
        self.steering_axis_moment = mzf - self._tm * fyf
        self.beta = math.atan2(v, speed)
        self.understeer_angle = delta - self._l * r / speed

    def _step_nonlinear_roll3dof(self, delta: float, speed: float) -> None:
        if speed != self._selected_speed:
            self._select_speed(speed)
        p = self._model
        rates = roll3dof_rates
        v0 = v = self.v
        r, phi, q = self.r, self.phi, self.phi_dot
        psi = self.psi
        h = self.dt / self._substeps
        hh = 0.5 * h
        h6 = h / 6.0
        for _ in range(self._substeps):
            k1 = rates(v, r, phi, q, delta, speed, p)  # type: ignore[arg-type]
            r2 = r + hh * k1[1]
            k2 = rates(v + hh * k1[0], r2, phi + hh * k1[2], q + hh * k1[3], delta, speed, p)  # type: ignore[arg-type]
            r3 = r + hh * k2[1]
            k3 = rates(v + hh * k2[0], r3, phi + hh * k2[2], q + hh * k2[3], delta, speed, p)  # type: ignore[arg-type]
            r4 = r + h * k3[1]
            k4 = rates(v + h * k3[0], r4, phi + h * k3[2], q + h * k3[3], delta, speed, p)  # type: ignore[arg-type]
            psi += h6 * (r + 2.0 * r2 + 2.0 * r3 + r4)
            v += h6 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
            r += h6 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
            phi += h6 * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
            q += h6 * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3])
        self._advance_pose(psi, v0, v, speed)
        self.v = v
        self.r = r
        self.phi = phi
        self.phi_dot = q
        self.speed, self.road_wheel_angle = speed, delta
        out = rates(v, r, phi, q, delta, speed, p)  # type: ignore[arg-type]
        self.a_y, self.alpha_f, self.alpha_r = out[4], out[5], out[6]
        self.F_yf = out[7]
        self.M_zf = out[8]
        self.F_yr = out[9]
        self.M_zr = out[10]
        self.steering_axis_moment = out[8] - self._tm * out[7]
        self.beta = math.atan2(v, speed)
        self.understeer_angle = delta - self._l * r / speed


__all__ = ["DOFS", "VehicleBody", "planar_kinematics"]
