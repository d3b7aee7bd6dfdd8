"""ISO 3888 severe lane changes: the course geometries and a closed-loop path-following driver.

**ISO 3888-1 double lane change** (ISO 3888-1:2018, Table 1 and Figure 1; ``path: {type:
double_lane_change}``; vehicle width b, lane widths between the cone rows)::

    section   1        2       3          4       5          6
    length    15 m     30 m    25 m       25 m    15 m       15 m
    width     1.1b+0.25  -     1.2b+0.25   -      1.3b+0.25  1.3b+0.25
    lane      entry    change  side lane  change  exit lane  exit lane

The side lane (section 3) is offset by ``lane_offset`` = 3.5 m towards the lane-change side,
measured as Figure 1 draws it: between the outer cone rows of sections 1 and 3 (the right-hand
rows for a change to the left); the exit lane (sections 5–6) shares its outer row with the entry
lane (section 1).

**ISO 3888-2 obstacle avoidance** (ISO 3888-2:2011, Table 1 and Figure 1; ``path: {type:
obstacle_avoidance}``; total length 61 m, §4.1)::

    section   1          2        3        4        5
    length    12 m       13.5 m   11 m     12.5 m   12 m
    width     1.1b+0.25  -        b+1      -        1.3b+0.25, at least 3 m
    lane      entry      change   side     change   exit

Here ``lane_offset`` = 1 m is the gap Figure 1 draws between the inner row of the entry lane (its
left-hand row for a change to the left) and the near row of the side lane (its right-hand row);
the exit lane shares its outer row with the entry lane, as in ISO 3888-1.

World frame ISO 8855 / REP 103: x along the course, y to the left; the entry lane's centre line is
y = 0 and the course begins at ``start_x``.

**ISO 4138 constant radius** (ISO 4138:2021, the constant-radius method; ``path: {type:
constant_radius, radius: R}``): a circle of radius R entered at the origin heading along x; with a
slowly rising speed (a ``table`` speed profile) the run is quasi-steady circular driving and
``analyze`` reads the understeer gradient off it (eps_sim.analysis.steady_state). The driver is the
same; its target is the circle's point the preview distance ahead along the arc.

**Reference path** ``y_ref(x)``: the centre lines of the gated sections, joined across the open
sections 2 and 4 by the quintic ``s^3 (10 - 15 s + 6 s^2)`` (s from 0 to 1 along the section):
zero slope *and* zero curvature at both ends, so the path's curvature is continuous and the
driver gets no steering step at a gate (a cosine blend would jump in curvature there).

**Driver** (the standard leaves the driver to the test engineer; this is a model driver):
single-point preview, pure pursuit (Coulter 1992), from a predicted pose.

1. Lag compensation: the pose is extrapolated ``tau`` (``response_lag``) ahead along the
   velocity, (x, y) + tau (u cos psi - v sin psi, u sin psi + v cos psi), heading kept: a real
   car's lateral motion lags the steer (tyre slip build-up, yaw inertia, column compliance),
   and steering for where the car is about to be restores the phase the lag takes away.
2. The preview point is ``d = max(u t_p, d_min)`` ahead of that pose along its heading; the
   target is the path point at that x. The circle through the pose, tangent to the heading
   and through the target has curvature ``kappa = 2 e_y / (e_x^2 + e_y^2)``, (e_x, e_y) the
   target in vehicle axes.
3. Road-wheel angle ``delta = atan((l + K u^2) kappa)``: the kinematic steer for that curvature
   (wheelbase l) plus the steady-state understeer term (understeer gradient K, rad/(m/s^2),
   ISO 4138). On a kinematic car with tau = 0 the loop has natural frequency sqrt(2)/t_p and
   damping ratio 0.707 at any speed.
4. The handwheel angle ``G_b delta`` is saturated and rate-limited (arm or steering robot).
   In torque mode the driver closes an angle loop through the handwheel,
   ``T_h = K_p (theta_des - theta_h) - K_d omega_h`` with the measured theta_h, omega_h of the
   previous step, saturated at the driver's strength.

Defaults: t_p = 0.7 s, tau = 0.2 s, d_min = 5 m, 540 deg, 1000 deg/s, K_p = 100 N*m/rad,
K_d = 3 N*m*s/rad, 20 N*m. They are a compromise between a lag-free kinematic car (for which
tau = 0 and t_p = 0.5 s track tighter, whole car inside the cones) and real cars with soft
tyres and a compliant column (which need the lag compensation and the longer preview to stay
stable and in the lanes): at 80 km/h with G_b = 15 the vehicle's CG stays inside every lane
for the kinematic car, an understeering linear single-track car (test/test_driver.py) and the
seed-000 car on brush tyres with the EPS column in angle and torque mode, with peak lateral
accelerations of 4–6 m/s^2 (worst CG error about half the lane half-width). The preview cuts
corners: the car turns in before the end of each gate, by up to 0.6 m on the kinematic car,
so its *body* can touch the cones (ISO 3888-1 counts a cone down); for a clean run tighten the
preview (t_p = 0.5 s, tau = 0 keep a kinematic car's whole width inside) and set
``understeer_gradient`` from the car's ISO 4138 result, or the car runs wide after each change.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

from ..params.errors import ParameterError
from ..params.schema import choice, load_section, quantity

if TYPE_CHECKING:  # driver.py imports this module
    from .driver import DriverCommand, DriverObservation

#: ISO 3888-1 section lengths [m], sections 1..6.
ISO3888_1_SECTION_LENGTHS = (15.0, 30.0, 25.0, 25.0, 15.0, 15.0)
#: ISO 3888-1 lateral offset of the side lane (section 3) [m]: between the outer rows of sections 1 and 3.
ISO3888_1_LANE_OFFSET = 3.5
#: ISO 3888-2 section lengths [m], sections 1..5 (61 m in all).
ISO3888_2_SECTION_LENGTHS = (12.0, 13.5, 11.0, 12.5, 12.0)
#: ISO 3888-2 lateral offset of the side lane [m]: the gap between the entry lane's inner row and the
#: side lane's near row.
ISO3888_2_LANE_OFFSET = 1.0
#: ISO 3888-2: the exit lane is at least this wide [m].
ISO3888_2_MIN_EXIT_WIDTH = 3.0
STANDARDS = ("ISO 3888-1:2018", "ISO 3888-2:2011")


def iso3888_1_lane_widths(vehicle_width: float) -> tuple[float, float, float]:
    """Lane widths [m] of sections 1, 3 and 5/6: 1.1 b + 0.25, 1.2 b + 0.25, 1.3 b + 0.25 (ISO 3888-1 Table 1)."""
    return 1.1 * vehicle_width + 0.25, 1.2 * vehicle_width + 0.25, 1.3 * vehicle_width + 0.25


def iso3888_2_lane_widths(vehicle_width: float) -> tuple[float, float, float]:
    """Lane widths [m] of sections 1, 3 and 5: 1.1 b + 0.25, b + 1, 1.3 b + 0.25 but at least 3 m
    (ISO 3888-2 Table 1)."""
    return (1.1 * vehicle_width + 0.25, vehicle_width + 1.0,
            max(1.3 * vehicle_width + 0.25, ISO3888_2_MIN_EXIT_WIDTH))


def smooth_transition(s: float) -> float:
    """Quintic blend 0 -> 1 on s in [0, 1] with zero slope and curvature at both ends."""
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


def smooth_transition_slope(s: float) -> float:
    """d smooth_transition / ds = 30 s^2 (1 - s)^2."""
    return 30.0 * s * s * (1.0 - s) * (1.0 - s)


@dataclass(frozen=True)
class CourseSection:
    """One course section: its x range and, for a gated (coned) section, its lane."""

    number: int
    x_start: float
    x_end: float
    width: float | None  # lane width between the cone rows; None for an open section (2, 4)
    centre_y: float | None

    @property
    def length(self) -> float:
        return self.x_end - self.x_start

    @property
    def gated(self) -> bool:
        return self.width is not None

    @property
    def left_y(self) -> float:
        """y of the left cone row (gated sections only)."""
        assert self.width is not None and self.centre_y is not None
        return self.centre_y + 0.5 * self.width

    @property
    def right_y(self) -> float:
        """y of the right cone row (gated sections only)."""
        assert self.width is not None and self.centre_y is not None
        return self.centre_y - 0.5 * self.width


class DoubleLaneChangeCourse:
    """An ISO 3888 course for a vehicle of width ``vehicle_width``: sections, cones, reference path.
    ``standard``: ISO 3888-1 (the double lane change, default) or ISO 3888-2 (obstacle avoidance),
    see the module doc; ``lane_offset`` as that standard measures it (default: the standard's)."""

    def __init__(self, vehicle_width: float, start_x: float = 0.0, lane_offset: float | None = None,
                 direction: str = "left", standard: str = STANDARDS[0]) -> None:
        if not vehicle_width > 0.0:
            raise ValueError(f"vehicle_width must be > 0 m (got {vehicle_width!r})")
        if direction not in ("left", "right"):
            raise ValueError(f"direction must be 'left' or 'right' (got {direction!r})")
        if standard not in STANDARDS:
            raise ValueError(f"standard must be one of {STANDARDS} (got {standard!r})")
        part_1 = standard == STANDARDS[0]
        if lane_offset is None:
            lane_offset = ISO3888_1_LANE_OFFSET if part_1 else ISO3888_2_LANE_OFFSET
        self.vehicle_width = vehicle_width
        self.start_x = start_x
        self.lane_offset = lane_offset
        self.direction = direction
        self.standard = standard
        side = 1.0 if direction == "left" else -1.0
        entry_width, side_width, exit_width = (iso3888_1_lane_widths if part_1 else iso3888_2_lane_widths)(vehicle_width)
        outer_row = -0.5 * entry_width  # the outer cone row shared by the entry and exit lanes
        entry_centre = 0.0
        if part_1:      # offset between the outer rows of the entry and side lanes
            side_centre = side * (outer_row + lane_offset + 0.5 * side_width)
        else:           # offset: the gap between the entry lane's inner row and the side lane's near row
            side_centre = side * (0.5 * entry_width + lane_offset + 0.5 * side_width)
        exit_centre = side * (outer_row + 0.5 * exit_width)
        lanes = ((entry_width, entry_centre), (None, None), (side_width, side_centre), (None, None),
                 (exit_width, exit_centre), (exit_width, exit_centre))
        lengths = ISO3888_1_SECTION_LENGTHS if part_1 else ISO3888_2_SECTION_LENGTHS
        sections = []
        x = start_x
        for number, (length, (width, centre)) in enumerate(zip(lengths, lanes), start=1):
            sections.append(CourseSection(number, x, x + length, width, centre))
            x += length
        self.sections: tuple[CourseSection, ...] = tuple(sections)
        self.gates: tuple[CourseSection, ...] = tuple(s for s in sections if s.gated)
        self.end_x = x
        # hot-path constants of y_ref
        s1, s2, s3, s4 = sections[0], sections[1], sections[2], sections[3]
        self._x_first_change = s1.x_end
        self._x_side_lane = s2.x_end
        self._x_second_change = s3.x_end
        self._x_exit_lane = s4.x_end
        self._inv_first = 1.0 / s2.length
        self._inv_second = 1.0 / s4.length
        self._entry_y = entry_centre
        self._side_y = side_centre
        self._exit_y = exit_centre
        self._first_shift = side_centre - entry_centre
        self._second_shift = exit_centre - side_centre

    @property
    def length(self) -> float:
        """Course length from the start of section 1 to the end of the last (125 m; ISO 3888-2: 61 m)."""
        return self.end_x - self.start_x

    def y_ref(self, x: float) -> float:
        """Reference path: lateral position [m] of the centre line at course position x."""
        if x <= self._x_first_change:
            return self._entry_y
        if x < self._x_side_lane:
            return self._entry_y + self._first_shift * smooth_transition((x - self._x_first_change) * self._inv_first)
        if x <= self._x_second_change:
            return self._side_y
        if x < self._x_exit_lane:
            return self._side_y + self._second_shift * smooth_transition((x - self._x_second_change) * self._inv_second)
        return self._exit_y

    def y_ref_slope(self, x: float) -> float:
        """dy_ref/dx of the reference path."""
        if self._x_first_change < x < self._x_side_lane:
            s = (x - self._x_first_change) * self._inv_first
            return self._first_shift * self._inv_first * smooth_transition_slope(s)
        if self._x_second_change < x < self._x_exit_lane:
            s = (x - self._x_second_change) * self._inv_second
            return self._second_shift * self._inv_second * smooth_transition_slope(s)
        return 0.0

    def preview_offset(self, x: float, y: float, cos_psi: float, sin_psi: float, d: float) -> tuple[float, float]:
        """(dx, dy) in world axes from (x, y) to the target: ``d`` ahead along the heading, on the path."""
        dx = d * cos_psi
        return dx, self.y_ref(x + dx) - y

    def gate_at(self, x: float) -> CourseSection | None:
        """The gated section (1, 3, 5 or 6; ISO 3888-2: 1, 3, 5) whose x range holds x, or None."""
        for gate in self.gates:
            if gate.x_start <= x <= gate.x_end:
                return gate
        return None

    def cone_positions(self) -> tuple[tuple[float, float], ...]:
        """(x, y) of cones on both rows at the start, middle and end of each gated section.

        The lane limits are the lines through each row (ISO 3888 draws them tangent to the
        cone bases; cone size is not modelled). Sections 5 and 6 share their boundary cones.
        """
        cones: list[tuple[float, float]] = []
        for gate in self.gates:
            for x in (gate.x_start, 0.5 * (gate.x_start + gate.x_end), gate.x_end):
                for y in (gate.left_y, gate.right_y):
                    if (x, y) not in cones:
                        cones.append((x, y))
        return tuple(cones)


@dataclass(frozen=True, kw_only=True)
class PathDriverParams:
    """The driver's fields of every ``path:`` mapping (the course's are its subclass's)."""

    wheelbase: float = quantity("m", "wheelbase l of the driver's pure-pursuit geometry (the car's a + b)",
                                gt=0, le=10.0)
    direction: str = choice(("left", "right"), "side the course turns to first", default="left")
    preview_time: float = quantity("s", "preview time t_p: preview distance u t_p", gt=0, le=5.0, default=0.7)
    min_preview_distance: float = quantity("m", "lower limit d_min of the preview distance (low speed)",
                                           gt=0, default=5.0)
    response_lag: float = quantity("s", "the driver steers from the pose extrapolated this far ahead along the "
                                        "velocity: compensates the car's lag from steer to lateral motion",
                                   ge=0, le=2.0, default=0.2)
    understeer_gradient: float = quantity("rad*s^2/m", "K of delta = (l + K u^2) kappa, the driver's model of "
                                                       "the car's understeer (ISO 4138); 0 = kinematic",
                                          ge=-0.1, le=0.1, default=0.0)
    max_handwheel_angle: float = quantity("rad", "saturation of the handwheel angle command (540 deg)", gt=0,
                                          default=math.radians(540.0))
    max_handwheel_rate: float = quantity("rad/s", "rate limit of the handwheel angle command (1000 deg/s)", gt=0,
                                         default=math.radians(1000.0))
    handwheel_angle_gain: float = quantity("N*m/rad", "torque mode: K_p of T_h = K_p (theta_des - theta_h) - "
                                                      "K_d omega_h", ge=0, default=100.0)
    handwheel_rate_gain: float = quantity("N*m*s/rad", "torque mode: K_d (damping on the measured handwheel rate)",
                                          ge=0, default=3.0)
    max_handwheel_torque: float = quantity("N*m", "torque mode: saturation of T_h (driver strength)", gt=0,
                                           default=20.0)


@dataclass(frozen=True, kw_only=True)
class DoubleLaneChangeParams(PathDriverParams):
    """The ``path:`` mapping for ``type: double_lane_change`` (ISO 3888-1; see the module docstring)."""

    #: the course's standard (eps_sim.driver.lane_change.STANDARDS)
    STANDARD: ClassVar[str] = STANDARDS[0]

    vehicle_width: float = quantity("m", "vehicle width b that sizes the lanes (ISO 3888 Table 1)", gt=0, le=3.0)
    start_x: float = quantity("m", "world x of the start of section 1", default=30.0)
    lane_offset: float = quantity("m", "side-lane offset between the outer cone rows (ISO 3888-1: 3.5 m)",
                                  gt=0, le=10.0, default=ISO3888_1_LANE_OFFSET)

    def course(self) -> "DoubleLaneChangeCourse":
        return DoubleLaneChangeCourse(self.vehicle_width, self.start_x, self.lane_offset, self.direction,
                                      self.STANDARD)


@dataclass(frozen=True, kw_only=True)
class ObstacleAvoidanceParams(DoubleLaneChangeParams):
    """The ``path:`` mapping for ``type: obstacle_avoidance`` (ISO 3888-2; see the module docstring):
    the fields of the double lane change, the lane offset measured as ISO 3888-2 does."""

    STANDARD: ClassVar[str] = STANDARDS[1]

    lane_offset: float = quantity("m", "gap between the entry lane's inner cone row and the side lane's near row "
                                       "(ISO 3888-2: 1 m)", gt=0, le=10.0, default=ISO3888_2_LANE_OFFSET)


class CircleCourse:
    """ISO 4138 constant radius: a circle of ``radius`` entered at the origin heading along +x and
    turning to ``direction`` (centre at (0, +-radius)). The driver's target is the point of the circle
    the preview distance ahead, along the arc, of where the pose sees itself on it."""

    standard = "ISO 4138:2021"

    def __init__(self, radius: float, direction: str = "left") -> None:
        if not radius > 0.0:
            raise ValueError(f"radius must be > 0 m (got {radius!r})")
        if direction not in ("left", "right"):
            raise ValueError(f"direction must be 'left' or 'right' (got {direction!r})")
        self.radius = radius
        self.direction = direction
        self._side = 1.0 if direction == "left" else -1.0
        self.centre_y = self._side * radius

    def preview_offset(self, x: float, y: float, cos_psi: float, sin_psi: float, d: float) -> tuple[float, float]:
        """(dx, dy) in world axes from (x, y) to the target: the circle's point ``d`` further along the arc."""
        angle = math.atan2(y - self.centre_y, x) + self._side * d / self.radius
        return self.radius * math.cos(angle) - x, self.centre_y + self.radius * math.sin(angle) - y


@dataclass(frozen=True, kw_only=True)
class ConstantRadiusParams(PathDriverParams):
    """The ``path:`` mapping for ``type: constant_radius`` (ISO 4138 constant radius: the driver holds a
    circle while the speed profile raises the speed slowly; see :class:`CircleCourse`)."""

    STANDARD: ClassVar[str] = CircleCourse.standard

    radius: float = quantity("m", "radius R of the circle (ISO 4138: 40 m at least, 100 m preferred)", gt=0,
                             le=10_000.0)

    def course(self) -> CircleCourse:
        return CircleCourse(self.radius, self.direction)


#: YAML ``path: type`` -> parameter dataclass.
PATH_TYPES: dict[str, type] = {"double_lane_change": DoubleLaneChangeParams,
                               "obstacle_avoidance": ObstacleAvoidanceParams,
                               "constant_radius": ConstantRadiusParams}


def make_path_params(mapping: Mapping[str, Any], file: str, *, prefix: str = "") -> PathDriverParams:
    """Load the ``path:`` mapping; :class:`ParameterError` for an unknown type or a bad value."""
    where = prefix.rstrip(".") or "<path>"
    if not isinstance(mapping, Mapping):
        raise ParameterError(file, where, f"expected a mapping, got {type(mapping).__name__}")
    kind = mapping.get("type")
    if not isinstance(kind, str) or kind not in PATH_TYPES:
        reason = "missing" if kind is None else f"unknown path type {kind!r}"
        raise ParameterError(file, f"{prefix}type", f"{reason}; known: {', '.join(PATH_TYPES)}")
    data = {key: value for key, value in mapping.items() if key != "type"}
    return load_section(PATH_TYPES[kind], data, file, prefix)


class PreviewSteeringController:
    """Pure-pursuit single-point preview: road-wheel angle from the pose (see the module docstring)."""

    def __init__(self, course: "DoubleLaneChangeCourse | CircleCourse", wheelbase: float, understeer_gradient: float,
                 preview_time: float, min_preview_distance: float, response_lag: float = 0.0) -> None:
        self.course = course
        self._response_lag = response_lag
        self._preview_offset = course.preview_offset
        self._wheelbase = wheelbase
        self._understeer_gradient = understeer_gradient
        self._preview_time = preview_time
        self._min_preview = min_preview_distance

    def preview_distance(self, speed: float) -> float:
        """d = max(u t_p, d_min) [m]."""
        d = speed * self._preview_time
        return d if d > self._min_preview else self._min_preview

    def road_wheel_angle(self, x: float, y: float, psi: float, speed: float, lateral_velocity: float = 0.0) -> float:
        """delta [rad] that puts the car, extrapolated by the response lag, on the circle through the target."""
        cos_psi = math.cos(psi)
        sin_psi = math.sin(psi)
        lag = self._response_lag
        x += lag * (speed * cos_psi - lateral_velocity * sin_psi)
        y += lag * (speed * sin_psi + lateral_velocity * cos_psi)
        d = speed * self._preview_time
        if d < self._min_preview:
            d = self._min_preview
        dx, dy = self._preview_offset(x, y, cos_psi, sin_psi, d)
        lateral = cos_psi * dy - sin_psi * dx  # target in vehicle axes: e_y
        distance_sq = dx * dx + dy * dy  # e_x^2 + e_y^2
        curvature = 2.0 * lateral / distance_sq if distance_sq > 1e-12 else 0.0
        return math.atan((self._wheelbase + self._understeer_gradient * speed * speed) * curvature)


class PathFollowingDriver:
    """Closed-loop driver on a course (the lane changes, the constant-radius circle): handwheel angle
    (and torque) commands.

    State: the rate-limited handwheel angle command. ``steer`` is a function of (k, obs, state);
    a repeated k recomputes that step from the same state, so it is safe to call twice.
    """

    def __init__(self, params: PathDriverParams, steering_ratio: float, dt: float, mode: str) -> None:
        if not steering_ratio > 0.0:
            raise ValueError(f"steering_ratio must be > 0 (got {steering_ratio!r})")
        if not dt > 0.0:
            raise ValueError(f"dt must be > 0 s (got {dt!r})")
        if mode not in ("angle", "torque"):
            raise ValueError(f"mode must be 'angle' or 'torque' (got {mode!r})")
        self.params = params
        self.course = params.course()
        self.controller = PreviewSteeringController(self.course, params.wheelbase, params.understeer_gradient,
                                                    params.preview_time, params.min_preview_distance,
                                                    params.response_lag)
        self._road_wheel_angle = self.controller.road_wheel_angle
        self._steering_ratio = steering_ratio
        self._dt = dt
        self._max_angle = params.max_handwheel_angle
        self._max_angle_step = params.max_handwheel_rate * dt
        self._torque_mode = mode == "torque"
        self._kp = params.handwheel_angle_gain
        self._kd = params.handwheel_rate_gain
        self._max_torque = params.max_handwheel_torque
        self.reset()

    def reset(self) -> None:
        """Forget the command history: the next step starts from the measured handwheel angle."""
        self._last_k = -1
        self._steps = 1  # steps spanned by the last call (k - previous k)
        self._angle_before = 0.0  # command before step _last_k
        self._angle = 0.0  # command at step _last_k

    def desired_handwheel_angle(self, x: float, y: float, psi: float, speed: float,
                                lateral_velocity: float = 0.0) -> float:
        """G_b delta, saturated, before the rate limit [rad]."""
        theta = self._steering_ratio * self._road_wheel_angle(x, y, psi, speed, lateral_velocity)
        limit = self._max_angle
        return limit if theta > limit else (-limit if theta < -limit else theta)

    def steer(self, k: int, obs: DriverObservation, command: DriverCommand) -> None:
        """Fill ``command.handwheel_angle/_rate/_torque`` for step k from the step k-1 observation."""
        if k == self._last_k:
            previous, steps = self._angle_before, self._steps
        elif k > self._last_k:
            previous = self._angle if self._last_k >= 0 else obs.handwheel_angle
            steps = k - self._last_k if self._last_k >= 0 else 1
        else:
            raise ValueError(f"step {k} after step {self._last_k}: steps must not go back (reset() first)")
        theta = self.desired_handwheel_angle(obs.x, obs.y, obs.psi, obs.speed, obs.v)
        max_step = self._max_angle_step * steps
        change = theta - previous
        if change > max_step:
            theta = previous + max_step
        elif change < -max_step:
            theta = previous - max_step
        self._last_k, self._steps, self._angle_before, self._angle = k, steps, previous, theta
        command.handwheel_angle = theta
        command.handwheel_rate = (theta - previous) / (self._dt * steps)
        if self._torque_mode:
            torque = self._kp * (theta - obs.handwheel_angle) - self._kd * obs.handwheel_rate
            limit = self._max_torque
            command.handwheel_torque = limit if torque > limit else (-limit if torque < -limit else torque)
        else:
            command.handwheel_torque = math.nan


__all__ = [
    "CourseSection", "DoubleLaneChangeCourse", "DoubleLaneChangeParams", "ISO3888_1_LANE_OFFSET",
    "ISO3888_1_SECTION_LENGTHS", "ISO3888_2_LANE_OFFSET", "ISO3888_2_MIN_EXIT_WIDTH", "ISO3888_2_SECTION_LENGTHS",
    "CircleCourse", "ConstantRadiusParams", "ObstacleAvoidanceParams", "PATH_TYPES", "PathDriverParams", "PathFollowingDriver", "PreviewSteeringController", "STANDARDS",
    "iso3888_1_lane_widths", "iso3888_2_lane_widths", "make_path_params", "smooth_transition",
]
