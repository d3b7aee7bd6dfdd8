"""Longitudinal and combined slip of the Magic Formula tyres (MF 5.2 and MF 6.1), stated once for both.

Pacejka, "Tyre and Vehicle Dynamics" (2006 2nd / 2012 3rd ed.), §4.3.2, per tyre in the file's ISO
signs: pure longitudinal slip (4.E9–4.E18) and the combined-slip weighting of F_x (4.E50–4.E57) and
F_y (4.E58–4.E67)::

  F_x0 = D_x sin(C_x atan(B_x kappa_x - E_x (B_x kappa_x - atan(B_x kappa_x)))) + S_Vx,  kappa_x = kappa + S_Hx
  mu_x = (PDX1 + PDX2 df_z)(1 + PPX3 dp_i + PPX4 dp_i^2)(1 - PDX3 gamma_x^2) LMUX,  D_x = mu_x F_z
  K_xk = F_z (PKX1 + PKX2 df_z) exp(PKX3 df_z)(1 + PPX1 dp_i + PPX2 dp_i^2) LKX,     B_x = K_xk / (C_x D_x)
  E_x = (PEX1 + PEX2 df_z + PEX3 df_z^2)(1 - PEX4 sgn(kappa_x)) LEX (<= 1),  C_x = PCX1 LCX
  S_Hx = (PHX1 + PHX2 df_z) LHX,  S_Vx = F_z (PVX1 + PVX2 df_z) LVX lambda'_mux
  F_x = G_xa F_x0,  G_xa = cos(C_xa atan(B_xa a_S - E_xa (B_xa a_S - atan(B_xa a_S)))) / (the same at a_S = S_Hxa)
      B_xa = (RBX1 + RBX3 gamma*^2) cos(atan(RBX2 kappa)) LXAL,  C_xa = RCX1,  E_xa = REX1 + REX2 df_z,
      S_Hxa = RHX1,  a_S = alpha + S_Hxa
  F_y = G_yk F_y0 + S_Vyk,  G_yk likewise in k_S = kappa + S_Hyk:  B_yk = (RBY1 + RBY4 gamma*^2)
      cos(atan(RBY2 (alpha - RBY3))) LYKA,  C_yk = RCY1,  E_yk = REY1 + REY2 df_z,  S_Hyk = RHY1 + RHY2 df_z
  S_Vyk = D_Vyk sin(RVY5 atan(RVY6 kappa)) LVYKA,  D_Vyk = mu_y F_z (RVY1 + RVY2 df_z + RVY3 gamma) cos(atan(RVY4 alpha))

The two versions differ only in what goes in (:class:`CombinedSlipInputs`): MF 6.1 takes alpha* = tan
alpha and gamma* = sin gamma in the weights, gamma itself in mu_x (as MFeval), the pressure terms
and RBX3, RBY4, and lambda'_mux = 10 LMUX / (1 + 9 LMUX) (4.E8); MF 5.2 (PAC2002, as this package's
pure lateral MF 5.2) the angle alpha and gamma_x = gamma LGAX, gamma_y = gamma LGAY, no pressure
terms, no RBX3 / RBY4, LMUX itself.

A car commands a force, not a slip: :meth:`CombinedSlipTyre.longitudinal_slip_for` finds the kappa at
which F_x = G_xa F_x0(kappa) is a tyre's share (Illinois regula falsi between 0 and the peak slip of
the pure curve, C_x atan(phi) = pi/2), or that peak's when the share is beyond it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable


@dataclass(frozen=True, slots=True)
class CombinedSlipInputs:
    """What a Magic Formula version puts into the shared equations at one operating point (module docstring)."""

    alpha: float            # the slip of the weights and D_Vyk: tan(alpha_iso) (6.1) or alpha_iso (5.2)
    gamma_mu: float         # the inclination in mu_x: gamma (6.1) or gamma LGAX (5.2)
    gamma_weights: float    # gamma* in RBX3 / RBY4 (6.1: sin(gamma); 5.2: unused, 0)
    gamma_induced: float    # the inclination in D_Vyk: sin(gamma) (6.1) or gamma LGAY (5.2)
    pressure: tuple[float, float]   # (dp_i, the pressure terms' on/off 1.0 / 0.0)
    mu_prime_scale: float   # lambda'_mux of S_Vx


def longitudinal_curve(lon: Any, scale: Any, fz: float, dfz: float, given: CombinedSlipInputs) -> tuple[float, ...]:
    """(B_x, C_x, D_x, E_x for kappa_x > 0, E_x for kappa_x < 0, E_x at kappa_x = 0, S_Hx, S_Vx, K_xk, mu_x) of
    one tyre's pure longitudinal slip (4.E9–4.E18)."""
    dpi, on = given.pressure
    ppx = [getattr(lon, f"PPX{i}", 0.0) * on for i in (1, 2, 3, 4)]
    shift_h = (lon.PHX1 + lon.PHX2 * dfz) * scale.LHX                                     # S_Hx (4.E17)
    shape = lon.PCX1 * scale.LCX                                                          # C_x (4.E11)
    mu = ((lon.PDX1 + lon.PDX2 * dfz) * (1.0 + ppx[2] * dpi + ppx[3] * dpi * dpi)
          * (1.0 - lon.PDX3 * given.gamma_mu * given.gamma_mu) * scale.LMUX)              # mu_x (4.E13)
    peak = mu * fz                                                                        # D_x (4.E12)
    stiffness = (fz * (lon.PKX1 + lon.PKX2 * dfz) * math.exp(lon.PKX3 * dfz)
                 * (1.0 + ppx[0] * dpi + ppx[1] * dpi * dpi) * scale.LKX)                 # K_xk (4.E15)
    factor = stiffness / (shape * peak) if shape * peak != 0.0 else 0.0                   # B_x (4.E16)
    shift_v = fz * (lon.PVX1 + lon.PVX2 * dfz) * scale.LVX * given.mu_prime_scale         # S_Vx (4.E18)
    base = (lon.PEX1 + lon.PEX2 * dfz + lon.PEX3 * dfz * dfz) * scale.LEX
    curvatures = [min(base * (1.0 - lon.PEX4 * sign), 1.0) for sign in (1.0, -1.0, 0.0)]  # E_x <= 1 (4.E14)
    return (factor, shape, peak, *curvatures, shift_h, shift_v, stiffness, mu)


def longitudinal_force_of(lon: Any, scale: Any, curve: tuple[float, ...], dfz: float,
                          given: CombinedSlipInputs) -> Callable[[float], float]:
    """F_x(kappa) = G_xa F_x0 of one tyre (4.E9, 4.E50–4.E57), with what does not depend on kappa worked out once."""
    factor, shape, peak, e_drive, e_brake, e_zero, shift_h, shift_v = curve[:8]
    rbx3 = getattr(lon, "RBX3", 0.0)
    weight_factor = (lon.RBX1 + rbx3 * given.gamma_weights * given.gamma_weights) * scale.LXAL
    weight_slope, weight_shape, weight_shift = lon.RBX2, lon.RCX1, lon.RHX1
    weight_curvature = min(lon.REX1 + lon.REX2 * dfz, 1.0)                                # E_xa (4.E56)
    slip = given.alpha + weight_shift                                                     # alpha_S (4.E53)
    atan, cos, sin = math.atan, math.cos, math.sin

    def force(kappa: float) -> float:
        kappa_x = kappa + shift_h                                                         # (4.E10)
        curvature = e_drive if kappa_x > 0.0 else (e_brake if kappa_x < 0.0 else e_zero)
        x = factor * kappa_x
        pure = peak * sin(shape * atan(x - curvature * (x - atan(x)))) + shift_v          # F_x0 (4.E9)
        b = weight_factor * cos(atan(weight_slope * kappa))                               # B_xa (4.E54)
        bs, b0 = b * slip, b * weight_shift
        weight = (cos(weight_shape * atan(bs - weight_curvature * (bs - atan(bs))))
                  / cos(weight_shape * atan(b0 - weight_curvature * (b0 - atan(b0)))))   # G_xa (4.E51–52)
        return weight * pure                                                              # (4.E50)
    return force


def lateral_weight(com: Any, scale: Any, kappa: float, dfz: float, given: CombinedSlipInputs) -> float:
    """G_yk: the combined-slip weighting of F_y (4.E59–4.E65)."""
    rby4 = getattr(com, "RBY4", 0.0)
    factor = ((com.RBY1 + rby4 * given.gamma_weights * given.gamma_weights)
              * math.cos(math.atan(com.RBY2 * (given.alpha - com.RBY3))) * scale.LYKA)  # B_yk (4.E62)
    return _weight(factor, com.RCY1, min(com.REY1 + com.REY2 * dfz, 1.0), kappa, com.RHY1 + com.RHY2 * dfz)


def induced_lateral_force(com: Any, scale: Any, mu_y: float, fz: float, kappa: float, dfz: float,
                          given: CombinedSlipInputs) -> float:
    """S_Vyk, the kappa-induced side force (4.E66–4.E67)."""
    peak = (mu_y * fz * (com.RVY1 + com.RVY2 * dfz + com.RVY3 * given.gamma_induced)
            * math.cos(math.atan(com.RVY4 * given.alpha)))                                # D_Vyk (4.E67)
    return peak * math.sin(com.RVY5 * math.atan(com.RVY6 * kappa)) * scale.LVYKA          # S_Vyk (4.E66)


def _weight(factor: float, shape: float, curvature: float, slip: float, shift: float) -> float:
    """A combined-slip weighting function, cos(C atan(B s - E (B s - atan(B s)))) at s = slip + shift over
    its value at s = shift (G_xa of 4.E51–4.E53, G_yk of 4.E59–4.E61)."""
    def curve(z: float) -> float:
        bz = factor * z
        return math.cos(shape * math.atan(bz - curvature * (bz - math.atan(bz))))
    return curve(slip + shift) / curve(shift)


def peak_slip(direction: float, curve: tuple[float, ...]) -> float:
    """|kappa| of the pure longitudinal curve's peak on the side ``direction`` (+1 drive, -1 brake), at most 1:
    C_x atan(phi) = pi/2 with phi = B_x kappa_x - E_x (B_x kappa_x - atan(B_x kappa_x)); 1 when C_x <= 1 (no
    peak). ``curve``: :func:`longitudinal_curve`'s constants."""
    factor, shape, _, e_drive, e_brake, _, shift_h = curve[:7]
    if shape <= 1.0 or factor == 0.0:
        return 1.0
    curvature = e_drive if direction > 0.0 else e_brake
    target = direction * math.tan(0.5 * math.pi / shape)
    y = target
    for _ in range(50):          # Newton on (1 - E) y + E atan(y) = target: increasing in y for E <= 1
        step = ((1.0 - curvature) * y + curvature * math.atan(y) - target) / (
            (1.0 - curvature) + curvature / (1.0 + y * y))
        y -= step
        if abs(step) < 1e-15 * max(1.0, abs(y)):
            break
    return min(abs(y / factor - shift_h), 1.0)


def slip_for(force_of: Callable[[float], float], curve: tuple[float, ...], force: float) -> float:
    """The kappa with ``force_of(kappa) == force``, between 0 and the pure curve's peak slip of that side (Illinois
    regula falsi, to 1e-13 in kappa), or that peak slip when ``force`` is beyond the force there."""
    residual_0 = force_of(0.0) - force
    if residual_0 == 0.0:
        return 0.0
    direction = 1.0 if residual_0 < 0.0 else -1.0          # more drive (kappa > 0) or more brake
    end = direction * peak_slip(direction, curve)
    residual_end = force_of(end) - force
    if (residual_end < 0.0) == (residual_0 < 0.0):         # beyond the peak: the most it passes
        return end
    low, high, f_low, f_high, side = 0.0, end, residual_0, residual_end, 0
    kappa = 0.0
    for _ in range(100):
        kappa = (low * f_high - high * f_low) / (f_high - f_low)
        value = force_of(kappa) - force
        if value == 0.0 or abs(high - low) < 1e-13:
            return kappa
        if (value < 0.0) == (f_low < 0.0):
            low, f_low = kappa, value
            if side == -1:
                f_high *= 0.5
            side = -1
        else:
            high, f_high = kappa, value
            if side == 1:
                f_low *= 0.5
            side = 1
    return kappa


class CombinedSlipTyre:
    """Longitudinal and combined slip for a Magic Formula axle tyre whose ``coefficients`` may have
    ``longitudinal`` and ``combined`` sets. The tyre class gives :meth:`_combined_inputs` (what its version
    puts in) and :meth:`_pure_lateral` (one tyre's F_y0, M_z and mu_y, ISO signs)."""

    coefficients: Any
    _count: float
    _per_tyre: float
    _nominal_load: float

    def _combined_inputs(self, alpha: float, gamma: float) -> CombinedSlipInputs:
        raise NotImplementedError

    def _pure_lateral(self, alpha: float, fz: float, gamma: float) -> tuple[float, float, float]:
        raise NotImplementedError

    @property
    def has_combined_slip(self) -> bool:
        """Whether the file has its longitudinal coefficients and the combined-slip F_y coefficients."""
        return self.coefficients.longitudinal is not None

    def _force_of(self, alpha: float, fz: float, gamma: float) -> tuple[Callable[[float], float], tuple, float,
                                                                         CombinedSlipInputs]:
        c = self.coefficients
        dfz = (fz - self._nominal_load) / self._nominal_load
        given = self._combined_inputs(alpha, gamma)
        curve = longitudinal_curve(c.longitudinal, c.scaling, fz, dfz, given)
        return longitudinal_force_of(c.longitudinal, c.scaling, curve, dfz, given), curve, dfz, given

    def tyre_combined(self, alpha: float, kappa: float, fz: float, gamma: float) -> dict[str, float]:
        """One tyre in combined slip, the file's ISO signs (alpha_iso, longitudinal slip kappa, F_z > 0,
        gamma_iso): F_x = G_xa F_x0 (4.E50), F_y = G_yk F_y0 + S_Vyk (4.E58), K_xk and mu_x (MFeval's names)."""
        c = self.coefficients
        force_of, curve, dfz, given = self._force_of(alpha, fz, gamma)
        fy0, _, mu_y = self._pure_lateral(alpha, fz, gamma)
        weight = lateral_weight(c.combined, c.scaling, kappa, dfz, given)
        induced = induced_lateral_force(c.combined, c.scaling, mu_y, fz, kappa, dfz, given)
        return {"Fx": force_of(kappa), "Fy": weight * fy0 + induced, "Kxk": curve[8], "mux": curve[9], "Gyk": weight}

    def longitudinal_slip_for(self, force: float, alpha: float, fz: float, gamma: float) -> float:
        """The longitudinal slip at which one tyre (ISO signs) gives ``force`` in combined slip, or the slip of
        the pure curve's peak of that sign when ``force`` is beyond what the tyre passes there (:func:`slip_for`)."""
        force_of, curve, _, _ = self._force_of(alpha, fz, gamma)
        return slip_for(force_of, curve, force)

    def combined(self, slip_angle: float, vertical_load: float, camber: float, force_command: float
                 ) -> tuple[float, float, float]:
        """(F_y, M_z, F_x) of the axle carrying ``force_command`` (N, + forward; eps_sim signs): each tyre at
        the longitudinal slip that gives its share, F_y = G_yk F_y0 + S_Vyk, M_z = G_yk M_z,pure (the combined
        M_z's s F_x and equivalent slips are not modelled: docs/MODEL.md §2.5); 0 for a lifted axle."""
        if vertical_load <= 0.0:
            return 0.0, 0.0, 0.0
        c = self.coefficients
        fz = vertical_load * self._per_tyre
        alpha, gamma = -slip_angle, -camber
        force_of, curve, dfz, given = self._force_of(alpha, fz, gamma)
        kappa = slip_for(force_of, curve, force_command * self._per_tyre)
        fy0, moment, mu_y = self._pure_lateral(alpha, fz, gamma)
        weight = lateral_weight(c.combined, c.scaling, kappa, dfz, given)
        fy = weight * fy0 + induced_lateral_force(c.combined, c.scaling, mu_y, fz, kappa, dfz, given)
        return self._count * fy, self._count * weight * moment, self._count * force_of(kappa)


def check_pair(longitudinal: Any, combined: Any) -> None:
    """A file gives its longitudinal coefficients and the combined-slip F_y ones together, or neither."""
    if (longitudinal is None) != (combined is None):
        given = "[LONGITUDINAL_COEFFICIENTS]" if longitudinal is not None else "RBY1 ... RVY6"
        raise ValueError(f"combined slip needs [LONGITUDINAL_COEFFICIENTS] and the RBY1 ... RVY6 of "
                         f"[LATERAL_COEFFICIENTS] together; the file gives only {given}")


__all__ = ["CombinedSlipInputs", "CombinedSlipTyre", "check_pair", "longitudinal_curve", "slip_for"]
