"""Small-signal gains of the EPS assist law about straight-line driving.

:class:`~eps_sim.control.AssistController` computes, every controller period (control/assist.py)::

    T_f   = low-pass(T_s)                         T_s = K_s (theta_h - theta_c), cut-off f_T
    T_a   = boost(T_f, |u|) - B(|u|) w_c - K_r fade_u fade_T theta_c + J_comp a_f
    i_cmd = T_a / (G_a K_a)                       (voltage output: U = R i_cmd + K_e G_a w_c)

About straight-line driving (T_f = T_0, theta_c = w_c = 0, no limit active) its linear part is
``dT_a = k_b dT_f - B dw_c - K_ret dtheta_c + J_comp da_f`` with the gains of
:class:`ControllerGains`: ``k_b`` the local slope of the boost curve at (T_0, |u|) (0 inside the
deadband, so 0 on centre for the shipped curve), ``B`` the damping schedule at |u|, ``K_ret`` the
active-return gain times its speed and torque fades (the fades multiply theta_c = 0, so their own
derivatives drop out), ``J_comp`` the inertia-compensation gain. The limits do not act on small
signals. The continuous counterparts of the two filters are ``T_f' = w_T (T_s - T_f)`` and, for
the acceleration estimate ``a_f = w_a (w_c - q)``, ``q' = w_a (w_c - q)`` (a first-order high-pass
derivative), with ``w = 2 pi f``.

The gains are read from the controller's tables analytically here; the numerical Jacobian
(jacobian.py) evaluates the tables themselves, and a test checks the two against each other.
"""
from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass

from ..control import AssistParams, BoostCurve

#: The controller outputs the analysis knows.
OUTPUTS = ("current", "voltage")


@dataclass(frozen=True)
class ControllerGains:
    """Linear gains of the assist law at one operating point (all torques at the column).

    ``torque_filter_cutoff`` / ``acceleration_filter_cutoff`` in Hz; ``math.inf`` means no
    filter (the signal is used directly). ``inertia = 0`` switches inertia compensation off.
    """

    name: str
    output: str                         #: 'current' (i_cmd) or 'voltage' (U = R i_cmd + K_e G_a w_c)
    boost: float                        #: k_b = dT_a/dT_f (1)
    damping: float                      #: B, N*m*s/rad on the column rate
    return_gain: float                  #: K_ret, N*m/rad on the column angle
    inertia: float                      #: J_comp, kg*m^2 on the estimated column acceleration
    torque_filter_cutoff: float         #: f_T, Hz
    acceleration_filter_cutoff: float   #: f_a, Hz

    def __post_init__(self) -> None:
        if self.output not in OUTPUTS:
            raise ValueError(f"output must be one of {OUTPUTS} (got {self.output!r})")
        for key in ("boost", "damping", "return_gain", "inertia"):
            value = getattr(self, key)
            if not math.isfinite(value):
                raise ValueError(f"controller gain {key} is not finite ({value!r})")
        for key in ("torque_filter_cutoff", "acceleration_filter_cutoff"):
            value = getattr(self, key)
            if not value > 0.0:
                raise ValueError(f"{key} must be > 0 Hz or inf (got {value!r})")

    @classmethod
    def linear_boost(cls, gain: float, output: str = "current") -> "ControllerGains":
        """A pure proportional boost T_a = gain * T_s: no filter, damping, return or inertia term."""
        return cls(name=f"linear_boost_{gain:g}", output=output, boost=float(gain), damping=0.0, return_gain=0.0,
                   inertia=0.0, torque_filter_cutoff=math.inf, acceleration_filter_cutoff=math.inf)

    def with_boost(self, gain: float) -> "ControllerGains":
        """The same law with the boost slope replaced (the 'assist gain' of the stability maps)."""
        return ControllerGains(self.name, self.output, float(gain), self.damping, self.return_gain, self.inertia,
                               self.torque_filter_cutoff, self.acceleration_filter_cutoff)

    @property
    def has_torque_filter(self) -> bool:
        return math.isfinite(self.torque_filter_cutoff)

    @property
    def has_inertia(self) -> bool:
        return self.inertia > 0.0

    @property
    def torque_filter_rate(self) -> float:
        """w_T = 2 pi f_T (1/s)."""
        return 2.0 * math.pi * self.torque_filter_cutoff

    @property
    def acceleration_filter_rate(self) -> float:
        """w_a = 2 pi f_a (1/s)."""
        return 2.0 * math.pi * self.acceleration_filter_cutoff


def boost_curve_slope(curve: BoostCurve, torque: float, speed: float) -> float:
    """d(assist)/d(torque) of :meth:`BoostCurve.assist_torque` at (torque, speed), from the table.

    The lookup table is (deadband, 0) followed by the breakpoints above the deadband, bilinear,
    clamped beyond the ends and odd in torque (control/tables.py). Inside the deadband and
    beyond the last breakpoint the slope is 0; on a breakpoint the segment above it is used
    (the curve has a kink there; a central difference would give the mean of the two slopes).
    """
    magnitude = abs(torque)
    keep = [j for j, t in enumerate(curve.torque_breakpoints) if t > curve.deadband]
    torques = (curve.deadband,) + tuple(curve.torque_breakpoints[j] for j in keep)
    rows = tuple((0.0,) + tuple(row[j] for j in keep) for row in curve.assist)
    if magnitude < torques[0] or magnitude >= torques[-1]:  # inside the deadband / clamped beyond the table
        return 0.0
    j = bisect_right(torques, magnitude) - 1

    def row_slope(row: tuple[float, ...]) -> float:
        return (row[j + 1] - row[j]) / (torques[j + 1] - torques[j])

    speeds = curve.speed_breakpoints
    if speed <= speeds[0]:
        return row_slope(rows[0])
    if speed >= speeds[-1]:
        return row_slope(rows[-1])
    i = bisect_right(speeds, speed) - 1
    weight = (speed - speeds[i]) / (speeds[i + 1] - speeds[i])
    return (1.0 - weight) * row_slope(rows[i]) + weight * row_slope(rows[i + 1])


def return_fade(params: AssistParams, speed: float, torque: float) -> float:
    """fade_u(|u|) * fade_T(|T_f|) of the active return, clamped to [0, 1] as the controller does."""
    ret = params.active_return
    if ret is None or ret.gain <= 0.0:
        return 0.0
    speed_fade = (abs(speed) - ret.fade_in_start_speed) / (ret.fade_in_full_speed - ret.fade_in_start_speed)
    torque_fade = 1.0 - (abs(torque) - ret.torque_threshold) / ret.torque_fade_width
    return min(max(speed_fade, 0.0), 1.0) * min(max(torque_fade, 0.0), 1.0)


def controller_gains(params: AssistParams, speed: float, operating_torque: float = 0.0) -> ControllerGains | None:
    """The small-signal gains of ``params`` at vehicle speed ``speed`` (m/s) and filtered torsion-bar
    torque ``operating_torque`` (N*m); None for a controller in mode 'none' (manual steering)."""
    if params.mode == "none":
        return None
    speed = abs(speed)
    assert params.boost_curve is not None  # mode 'assist' guarantees it (AssistParams.__post_init__)
    ret = params.active_return
    inertia = params.inertia_compensation
    has_inertia = inertia is not None and inertia.gain > 0.0
    inertia_gain = inertia.gain if inertia is not None and has_inertia else 0.0
    inertia_cutoff = inertia.acceleration_filter_cutoff if inertia is not None and has_inertia else math.inf
    return ControllerGains(
        name=params.name,
        output=params.output,
        boost=boost_curve_slope(params.boost_curve, operating_torque, speed),
        damping=params.damping.value(speed) if params.damping is not None else 0.0,
        return_gain=(ret.gain * return_fade(params, speed, operating_torque)) if ret is not None else 0.0,
        inertia=inertia_gain,
        torque_filter_cutoff=params.torque_sensor_cutoff_frequency,
        acceleration_filter_cutoff=inertia_cutoff,
    )


def resolve_gains(controller: AssistParams | ControllerGains | None, speed: float, operating_torque: float = 0.0,
                  boost_gain: float | None = None) -> ControllerGains | None:
    """The gains at ``speed`` of a controller file (:class:`AssistParams`), of given gains, or None
    (manual steering); ``boost_gain`` replaces the boost slope when given."""
    if controller is None:
        return None
    gains = controller if isinstance(controller, ControllerGains) else controller_gains(
        controller, speed, operating_torque)
    if gains is not None and boost_gain is not None:
        gains = gains.with_boost(boost_gain)
    return gains


__all__ = ["ControllerGains", "OUTPUTS", "boost_curve_slope", "controller_gains", "resolve_gains", "return_fade"]
