"""Pacejka Magic Formula 6.1: pure lateral slip (F_y0, M_z) and, where the file has them, longitudinal
and combined slip, of a tyre lumped per axle.

Equations: H. B. Pacejka, "Tyre and Vehicle Dynamics", 3rd ed. (2012), §4.3.2, eq. 4.E1–4.E49
(the MF-Tyre 6.1 set, FITTYP 61), pure side slip without turn slip (every zeta = 1), with the
inflation-pressure terms, at the speed-independent friction (LMUV = 0). Per tyre, with
F'_z0 = FNOMIN LFZO, df_z = (F_z - F'_z0)/F'_z0, dp_i = (INFLPRES - NOMPRES)/NOMPRES, in the ISO
tyre signs of the file (magic_formula.py, "Sign convention"):

  alpha* = tan(alpha) (4.E3)                        gamma* = sin(gamma) (4.E4)
  lambda'_mu = A_mu LMUY / (1 + (A_mu - 1) LMUY), A_mu = 10 (4.E8)
  K_ya = PKY1 F'_z0 (1 + PPY1 dp_i)(1 - PKY3 |gamma*|)
         sin(PKY4 atan((F_z/F'_z0) / ((PKY2 + PKY5 gamma*^2)(1 + PPY2 dp_i)))) LKY        (4.E25)
  K_yg0 = F_z (PKY6 + PKY7 df_z)(1 + PPY5 dp_i) LKYC                                       (4.E30)
  S_Vyg = F_z (PVY3 + PVY4 df_z) gamma* LKYC lambda'_mu                                    (4.E28)
  S_Vy = F_z (PVY1 + PVY2 df_z) LVY lambda'_mu + S_Vyg                                     (4.E29)
  S_Hy = (PHY1 + PHY2 df_z) LHY + (K_yg0 gamma* - S_Vyg) / K_ya                            (4.E27)
  alpha_y = alpha* + S_Hy (4.E20)                   C_y = PCY1 LCY (4.E21)
  mu_y = (PDY1 + PDY2 df_z)(1 + PPY3 dp_i + PPY4 dp_i^2)(1 - PDY3 gamma*^2) LMUY            (4.E23)
  D_y = mu_y F_z (4.E22)                            B_y = K_ya / (C_y D_y) (4.E26)
  E_y = (PEY1 + PEY2 df_z)(1 + PEY5 gamma*^2 - (PEY3 + PEY4 gamma*) sgn(alpha_y)) LEY  (<= 1, 4.E24)
  F_y0 = D_y sin(C_y atan(B_y alpha_y - E_y (B_y alpha_y - atan(B_y alpha_y)))) + S_Vy     (4.E19)

  S_Ht = QHZ1 + QHZ2 df_z + (QHZ3 + QHZ4 df_z) gamma* (4.E35)      alpha_t = alpha* + S_Ht (4.E34)
  B_t = (QBZ1 + QBZ2 df_z + QBZ3 df_z^2)(1 + QBZ4 gamma + QBZ5 |gamma|) LKY / LMUY          ([B] A58)
  C_t = QCZ1 (4.E41)
  D_t = F_z (R0/F'_z0)(QDZ1 + QDZ2 df_z)(1 - PPZ1 dp_i)(1 + QDZ3 gamma + QDZ4 gamma^2) LTR   ([B] A59-60)
  E_t = (QEZ1 + QEZ2 df_z + QEZ3 df_z^2)(1 + (QEZ4 + QEZ5 gamma*)(2/pi) atan(B_t C_t alpha_t))  (<= 1, 4.E44)
  t = D_t cos(C_t atan(B_t alpha_t - E_t (B_t alpha_t - atan(B_t alpha_t)))) cos(alpha)       (4.E33)
  S_Hf = S_Hy + S_Vy / K_ya (4.E38)                 alpha_r = alpha* + S_Hf (4.E37)
  B_r = QBZ9 LKY / LMUY + QBZ10 B_y C_y (4.E45)
  D_r = F_z R0 ((QDZ6 + QDZ7 df_z) LRES + ((QDZ8 + QDZ9 df_z)(1 + PPZ2 dp_i)
        + (QDZ10 + QDZ11 df_z) |gamma*|) gamma* LKZC) LMUY cos(alpha)                       (4.E47)
  M_zr = D_r cos(atan(B_r alpha_r)) (4.E36)
  M_z = -t F'_y + M_zr,  F'_y = F_y0 at gamma = 0                                          (4.E71, 4.E74)

B_t and D_t are those of [B] = I. J. M. Besselink, A. J. C. Schmeitz, H. B. Pacejka, "An improved
Magic Formula/Swift tyre model that can handle inflation pressure changes", Vehicle System Dynamics
48 (2010) 337-352, eq. A58-A60, in the inclination angle itself, not the book's 4.E40 and 4.E43
(QBZ5 |gamma*| + QBZ6 gamma*^2, QDZ3 |gamma*|): MFeval computes them so (its note on 4.E43: the
book's form did not match TNO's MF-Tyre solver at negative inclination), and the MFeval reference
values this model is tested against agree with this form to 1e-7 in the trail of a cambered tyre
and differ from the book's by up to 17 % (docs/MODEL.md §2.5). QBZ6 is not read.

The aligning moment is the combined-slip one at zero longitudinal slip (4.E71 with kappa = 0: the
equivalent slip angles are alpha_t and alpha_r, G_yk = 1, S_Vyk = 0, and s F_x is left out: no
longitudinal force here): the pneumatic trail acts on the lateral force of the uncambered tyre,
camber's moment is M_zr's. This is what MF-Tyre and MFeval give a car model at kappa = 0
(docs/MODEL.md §2.5). cos(alpha) stands for cos'(alpha) = V_cx / V_c (4.E6), which it is when the
wheel rolls without longitudinal slip.

Longitudinal and combined slip, where the file has [LONGITUDINAL_COEFFICIENTS] and the R*Y coefficients
of its lateral section (4.E9-4.E18, 4.E50-4.E67; :meth:`MagicFormula61AxleTyre.tyre_combined`,
:meth:`MagicFormula61AxleTyre.combined`, docs/MODEL.md §2.5)::

  F_x0 = D_x sin(C_x atan(B_x kappa_x - E_x (B_x kappa_x - atan(B_x kappa_x)))) + S_Vx,  kappa_x = kappa + S_Hx
  F_x = G_xa F_x0,  G_xa = cos(C_xa atan(B_xa alpha_S - E_xa (...))) / (the same at alpha_S = S_Hxa)
  F_y = G_yk F_y0 + S_Vyk,  G_yk likewise in kappa_S = kappa + S_Hyk

A file's [OPERATING_CONDITIONS] INFLPRES is the pressure the car runs at (NOMPRES the one the
coefficients refer to). Per axle as MF 5.2 (magic_formula.py): n identical tyres share the load.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ...params.schema import quantity, section
from ..inline import scalar_inlined
from ..ops import SCALAR
from .combined_slip import CombinedSlipInputs, CombinedSlipTyre
from .magic_formula import (TIR_SECTIONS, MagicFormulaAligning, MagicFormulaCoefficients, MagicFormulaCombinedLateral,
                            MagicFormulaLateral, MagicFormulaLongitudinal, MagicFormulaScaling, _coefficient, _scale)

#: The ``format`` tag of an MF 6.1 coefficient YAML file (the sections and names of a .tir file).
MAGIC_FORMULA_61_FORMAT = "eps_sim/magic_formula_61/1"

_DIMENSIONLESS = "1"
#: A_mu of 4.E8 (the "digressive" friction scaling of the vertical shifts).
_A_MU = 10.0
_TWO_OVER_PI = 2.0 / math.pi


@dataclass(frozen=True, kw_only=True)
class MagicFormula61Operating:
    """[OPERATING_CONDITIONS] of an MF 6.1 .tir file."""

    INFLPRES: float = quantity("Pa", "inflation pressure the tyre runs at", gt=0)
    NOMPRES: float = quantity("Pa", "nominal pressure p_i0 of the coefficients (dp_i, 4.E2b)", gt=0)


@dataclass(frozen=True, kw_only=True)
class MagicFormula61Scaling(MagicFormulaScaling):
    """[SCALING_COEFFICIENTS] of an MF 6.1 file used by pure lateral slip (all default 1)."""

    LKYC: float = _scale("scale factor of camber stiffness K_y,gamma", ge=0)
    LKZC: float = _scale("scale factor of camber moment stiffness K_z,gamma", ge=0)


@dataclass(frozen=True, kw_only=True)
class MagicFormula61Lateral(MagicFormulaLateral):
    """[LATERAL_COEFFICIENTS] of an MF 6.1 file used by pure lateral slip (ISO signs)."""

    PHY3: float = quantity(_DIMENSIONLESS, "unused in MF 6.1 (camber acts through K_y,gamma0); default 0",
                           default=0.0)
    PEY5: float = _coefficient("variation of curvature E_fy with camber squared")
    PKY4: float = _coefficient("curvature of the stiffness K_fy over load", gt=0)
    PKY5: float = _coefficient("peak stiffness variation with camber squared")
    PKY6: float = _coefficient("camber stiffness K_fy,gamma / F_z at F_z0 (ISO signs)")
    PKY7: float = _coefficient("variation of camber stiffness with load")
    PPY1: float = _coefficient("pressure effect on cornering stiffness magnitude")
    PPY2: float = _coefficient("pressure effect on location of cornering stiffness peak")
    PPY3: float = _coefficient("linear pressure effect on lateral friction")
    PPY4: float = _coefficient("quadratic pressure effect on lateral friction")
    PPY5: float = _coefficient("influence of inflation pressure on camber stiffness")


@dataclass(frozen=True, kw_only=True)
class MagicFormula61Aligning(MagicFormulaAligning):
    """[ALIGNING_COEFFICIENTS] of an MF 6.1 file used by pure lateral slip (ISO signs)."""

    QBZ4: float = _coefficient("variation of slope B_pt with camber ([B] A58)")
    QBZ5: float = _coefficient("variation of slope B_pt with absolute camber ([B] A58)")
    QDZ10: float = _coefficient("variation of peak residual torque with absolute camber times camber")
    QDZ11: float = _coefficient("variation of QDZ10 with load")
    PPZ1: float = _coefficient("effect of inflation pressure on length of pneumatic trail")
    PPZ2: float = _coefficient("influence of inflation pressure on residual aligning torque")


@dataclass(frozen=True, kw_only=True)
class MagicFormula61Longitudinal(MagicFormulaLongitudinal):
    """[LONGITUDINAL_COEFFICIENTS] of an MF 6.1 file: MF 5.2's with the pressure terms and RBX3."""

    PPX1: float = _coefficient("linear pressure effect on slip stiffness")
    PPX2: float = _coefficient("quadratic pressure effect on slip stiffness")
    PPX3: float = _coefficient("linear pressure effect on longitudinal friction")
    PPX4: float = _coefficient("quadratic pressure effect on longitudinal friction")
    RBX3: float = _coefficient("influence of camber on stiffness for F_x combined")


@dataclass(frozen=True, kw_only=True)
class MagicFormula61CombinedLateral(MagicFormulaCombinedLateral):
    """The combined-slip coefficients of F_y of an MF 6.1 file: MF 5.2's with RBY4."""

    RBY4: float = _coefficient("influence of camber on stiffness of F_y combined")


@dataclass(frozen=True, kw_only=True)
class MagicFormula61Coefficients(MagicFormulaCoefficients):
    """One tyre's MF 6.1 pure-lateral coefficient set, named and grouped as in a .tir file: the MF 5.2
    sections with MF 6.1's coefficients, and [OPERATING_CONDITIONS]."""

    operating: MagicFormula61Operating = section(MagicFormula61Operating, "[OPERATING_CONDITIONS]")
    scaling: MagicFormula61Scaling = section(MagicFormula61Scaling, "[SCALING_COEFFICIENTS], all default 1",
                                             optional=True)
    lateral: MagicFormula61Lateral = section(MagicFormula61Lateral, "[LATERAL_COEFFICIENTS]")
    aligning: MagicFormula61Aligning = section(MagicFormula61Aligning, "[ALIGNING_COEFFICIENTS]")
    longitudinal: MagicFormula61Longitudinal = section(
        MagicFormula61Longitudinal, "[LONGITUDINAL_COEFFICIENTS]: pure and combined longitudinal slip", optional=True)
    combined: MagicFormula61CombinedLateral = section(
        MagicFormula61CombinedLateral, "combined-slip F_y (RBY*, RCY1, REY*, RHY*, RVY* of [LATERAL_COEFFICIENTS])",
        optional=True)



#: our section field -> (its .tir section, its dataclass) of an MF 6.1 file (magic_formula.read_tir).
TIR_SECTIONS_61: dict[str, tuple[str, type]] = {
    "dimension": TIR_SECTIONS["dimension"],
    "operating": ("OPERATING_CONDITIONS", MagicFormula61Operating),
    "vertical": TIR_SECTIONS["vertical"],
    "scaling": ("SCALING_COEFFICIENTS", MagicFormula61Scaling),
    "lateral": ("LATERAL_COEFFICIENTS", MagicFormula61Lateral),
    "aligning": ("ALIGNING_COEFFICIENTS", MagicFormula61Aligning),
    "longitudinal": ("LONGITUDINAL_COEFFICIENTS", MagicFormula61Longitudinal),
    "combined": ("LATERAL_COEFFICIENTS", MagicFormula61CombinedLateral),
}


class MagicFormula61AxleTyre(CombinedSlipTyre):
    """MF 6.1 pure-lateral axle tyre: ``tyres_per_axle`` identical tyres sharing the axle load.

    ``lateral`` maps eps_sim's slip angle and camber onto the file's ISO tyre signs (magic_formula.py),
    evaluates one tyre at F_z / n (:meth:`tyre`) and returns n times its (F_y, M_z).
    """

    def __init__(self, coefficients: MagicFormula61Coefficients, tyres_per_axle: int = 2) -> None:
        if isinstance(tyres_per_axle, bool) or not isinstance(tyres_per_axle, int) or tyres_per_axle < 1:
            raise ValueError(f"tyres_per_axle must be an integer >= 1 (got {tyres_per_axle!r})")
        self.coefficients = coefficients
        self.tyres_per_axle = tyres_per_axle
        self._count = float(tyres_per_axle)
        self._per_tyre = 1.0 / tyres_per_axle
        scale = coefficients.scaling
        self._nominal_load = coefficients.vertical.FNOMIN * scale.LFZO            # F'_z0 (4.E1)
        operating = coefficients.operating
        self._dpi = (operating.INFLPRES - operating.NOMPRES) / operating.NOMPRES   # dp_i (4.E2b)
        self._lambda_mu_prime = _A_MU * scale.LMUY / (1.0 + (_A_MU - 1.0) * scale.LMUY)  # (4.E8)
        self._ops = SCALAR  # floats; an array copy of the tyre (eps_sim.batch.variants) has ARRAY

    def tyre(self, alpha: float, fz: float, gamma: float) -> dict[str, float]:
        """One tyre in the file's ISO signs (alpha_iso, F_z > 0, gamma_iso): F_y0, M_z and the
        intermediate quantities MFeval reports (K_ya, mu_y, t, M_zr), by the module docstring's equations."""
        return dict(zip(("Fy", "Mz", "Kya", "muy", "t", "Mzr"), self._evaluate(alpha, fz, gamma)))

    @scalar_inlined
    def _lateral_force(self, alpha_star: float, fz: float, dfz: float, g: float) -> tuple[float, ...]:
        """(F_y0, K_ya, mu_y, B_y, C_y, D_y, E_y, alpha_y, S_Hy, S_Vy) of one tyre at gamma* = g (4.E19–4.E30)."""
        c = self.coefficients
        lat, scale = c.lateral, c.scaling
        ops = self._ops
        atan = ops.atan
        nominal = self._nominal_load
        dpi = self._dpi
        lambda_mu = self._lambda_mu_prime
        g2 = g * g
        stiffness = (lat.PKY1 * nominal * (1.0 + lat.PPY1 * dpi) * (1.0 - lat.PKY3 * abs(g))
                     * ops.sin(lat.PKY4 * atan((fz / nominal) / ((lat.PKY2 + lat.PKY5 * g2) * (1.0 + lat.PPY2 * dpi))))
                     * scale.LKY)                                                          # K_ya (4.E25)
        camber_stiffness = fz * (lat.PKY6 + lat.PKY7 * dfz) * (1.0 + lat.PPY5 * dpi) * scale.LKYC   # K_yg0 (4.E30)
        shift_v_camber = fz * (lat.PVY3 + lat.PVY4 * dfz) * g * scale.LKYC * lambda_mu            # S_Vyg (4.E28)
        shift_v = fz * (lat.PVY1 + lat.PVY2 * dfz) * scale.LVY * lambda_mu + shift_v_camber        # S_Vy (4.E29)
        shift_h = ((lat.PHY1 + lat.PHY2 * dfz) * scale.LHY
                   + ops.quotient_or_zero(camber_stiffness * g - shift_v_camber, stiffness))          # (4.E27)
        alpha_y = alpha_star + shift_h                                                       # (4.E20)
        shape = lat.PCY1 * scale.LCY                                                         # C_y (4.E21)
        mu = ((lat.PDY1 + lat.PDY2 * dfz) * (1.0 + lat.PPY3 * dpi + lat.PPY4 * dpi * dpi)
              * (1.0 - lat.PDY3 * g2) * scale.LMUY)                                          # mu_y (4.E23)
        peak = mu * fz                                                                       # D_y (4.E22)
        sign_alpha_y = ops.sign(alpha_y)
        curvature = ((lat.PEY1 + lat.PEY2 * dfz)
                     * (1.0 + lat.PEY5 * g2 - (lat.PEY3 + lat.PEY4 * g) * sign_alpha_y) * scale.LEY)  # (4.E24)
        curvature = ops.where(curvature > 1.0, 1.0, curvature)                             # E_y <= 1
        shape_times_peak = shape * peak
        factor = ops.quotient_or_zero(stiffness, shape_times_peak)                          # B_y (4.E26)
        x = factor * alpha_y
        force = peak * ops.sin(shape * atan(x - curvature * (x - atan(x)))) + shift_v       # F_y0 (4.E19)
        return force, stiffness, mu, factor, shape, peak, curvature, alpha_y, shift_h, shift_v

    @scalar_inlined
    def _evaluate(self, alpha: float, fz: float, gamma: float) -> tuple[float, float, float, float, float, float]:
        """(F_y0, M_z, K_ya, mu_y, t, M_zr) of one tyre in ISO signs (module docstring)."""
        c = self.coefficients
        alg, scale = c.aligning, c.scaling
        ops = self._ops
        atan = ops.atan
        nominal = self._nominal_load
        dpi = self._dpi
        dfz = (fz - nominal) / nominal                                                       # (4.E2a)
        alpha_star = ops.tan(alpha)                                                          # (4.E3)
        gamma_star = ops.sin(gamma)                                                          # (4.E4)
        force, stiffness, mu, factor, shape, _, _, _, shift_h, shift_v = \
            self._lateral_force(alpha_star, fz, dfz, gamma_star)
        uncambered = (self._lateral_force(alpha_star, fz, dfz, 0.0)[0] if ops.changed(gamma_star, 0.0)
                      else force)                                                            # F'_y (4.E74)
        stiffness_over_friction = scale.LKY / scale.LMUY
        cos_alpha = ops.cos(alpha)
        radius = c.dimension.UNLOADED_RADIUS
        # pneumatic trail t (4.E33–4.E44)
        alpha_t = alpha_star + alg.QHZ1 + alg.QHZ2 * dfz + (alg.QHZ3 + alg.QHZ4 * dfz) * gamma_star
        trail_b = ((alg.QBZ1 + alg.QBZ2 * dfz + alg.QBZ3 * dfz * dfz)
                   * (1.0 + alg.QBZ4 * gamma + alg.QBZ5 * abs(gamma)) * stiffness_over_friction)   # (A58)
        trail_d = (fz * (radius / nominal) * (alg.QDZ1 + alg.QDZ2 * dfz) * (1.0 - alg.PPZ1 * dpi)
                   * (1.0 + alg.QDZ3 * gamma + alg.QDZ4 * gamma * gamma) * scale.LTR)              # (A60)
        trail_e = ((alg.QEZ1 + alg.QEZ2 * dfz + alg.QEZ3 * dfz * dfz)
                   * (1.0 + (alg.QEZ4 + alg.QEZ5 * gamma_star) * _TWO_OVER_PI * atan(trail_b * alg.QCZ1 * alpha_t)))
        trail_e = ops.where(trail_e > 1.0, 1.0, trail_e)                                    # E_t <= 1
        xt = trail_b * alpha_t
        trail = trail_d * ops.cos(alg.QCZ1 * atan(xt - trail_e * (xt - atan(xt)))) * cos_alpha
        # residual torque M_zr (4.E36–4.E47)
        alpha_r = alpha_star + shift_h + ops.quotient_or_zero(shift_v, stiffness)
        residual_b = alg.QBZ9 * stiffness_over_friction + alg.QBZ10 * factor * shape
        residual_d = (fz * radius
                      * ((alg.QDZ6 + alg.QDZ7 * dfz) * scale.LRES
                         + ((alg.QDZ8 + alg.QDZ9 * dfz) * (1.0 + alg.PPZ2 * dpi)
                            + (alg.QDZ10 + alg.QDZ11 * dfz) * abs(gamma_star)) * gamma_star * scale.LKZC)
                      * scale.LMUY * cos_alpha)
        u = residual_b * alpha_r
        residual = residual_d / ops.sqrt(1.0 + u * u)                                        # D_r cos(atan(B_r alpha_r))
        return force, residual - trail * uncambered, stiffness, mu, trail, residual

    @scalar_inlined
    def lateral(self, slip_angle: float, vertical_load: float, camber: float = 0.0) -> tuple[float, float]:
        """(F_y, M_z) of the axle; eps_sim signs in and out (magic_formula.py, "Sign convention").
        Floats, or arrays of variants through ``ops`` (a lifted axle, F_z <= 0, has no force)."""
        ops = self._ops
        lifted = vertical_load <= 0.0
        fz = ops.where(lifted, 0.0, vertical_load * self._per_tyre)
        force, moment, *_ = self._evaluate(-slip_angle, fz, -camber)
        count = ops.where(lifted, 0.0, self._count)
        return count * force, count * moment

    def cornering_stiffness(self, vertical_load: float) -> float:
        """Exact dF_y/dalpha (N/rad, axle) at alpha = 0, camber 0, the shifts S_Hy, S_Vy included:
        dF_y0,iso/dalpha = D_y C_y B_y cos(C_y atan phi) / (1 + phi^2) (1 - E_y x^2/(1 + x^2)) with
        x = B_y S_Hy, phi = x - E_y (x - atan x) (d tan(alpha)/d alpha = 1 at 0); eps_sim's is its
        negative. 0 for a lifted axle."""
        if vertical_load <= 0.0:
            return 0.0
        fz = vertical_load * self._per_tyre
        dfz = (fz - self._nominal_load) / self._nominal_load
        _, _, _, factor, shape, peak, curvature, alpha_y, _, _ = self._lateral_force(0.0, fz, dfz, 0.0)
        x = factor * alpha_y
        phi = x - curvature * (x - math.atan(x))
        slope_iso = (peak * shape * math.cos(shape * math.atan(phi)) / (1.0 + phi * phi)
                     * (1.0 - curvature * x * x / (1.0 + x * x)) * factor)
        return -self._count * slope_iso

    # ------------------------------------------------------------ longitudinal and combined slip
    def _combined_inputs(self, alpha: float, gamma: float) -> CombinedSlipInputs:
        """MF 6.1's inputs of the shared combined-slip equations (eps_sim.models.tyres.combined_slip)."""
        scale = self.coefficients.scaling
        gamma_star = math.sin(gamma)                                                         # (4.E4)
        return CombinedSlipInputs(alpha=math.tan(alpha), gamma_mu=gamma, gamma_weights=gamma_star,
                                  gamma_induced=gamma_star, pressure=(self._dpi, 1.0),
                                  mu_prime_scale=_A_MU * scale.LMUX / (1.0 + (_A_MU - 1.0) * scale.LMUX))  # (4.E8)

    def _pure_lateral(self, alpha: float, fz: float, gamma: float) -> tuple[float, float, float]:
        """(F_y0, M_z, mu_y) of one tyre, ISO signs."""
        force, moment, _, mu, _, _ = self._evaluate(alpha, fz, gamma)
        return force, moment, mu

    def friction_limit(self, vertical_load: float) -> float:
        """The lateral peak D_y = mu_y F_z of the axle at zero camber (4.E22–4.E23, N), the friction
        ellipse's radius (eps_sim.models.vehicle.longitudinal); 0 lifted."""
        ops = self._ops
        lifted = vertical_load <= 0.0
        fz = ops.where(lifted, 0.0, vertical_load * self._per_tyre)
        dfz = (fz - self._nominal_load) / self._nominal_load
        _, _, mu, *_ = self._lateral_force(0.0, fz, dfz, 0.0)
        return self._count * abs(mu) * fz

    def __repr__(self) -> str:
        return f"MagicFormula61AxleTyre({self.coefficients.name!r}, tyres_per_axle={self.tyres_per_axle})"


__all__ = ["MAGIC_FORMULA_61_FORMAT", "TIR_SECTIONS_61", "MagicFormula61Aligning", "MagicFormula61AxleTyre", "MagicFormula61Coefficients", "MagicFormula61Lateral",
           "MagicFormula61Operating", "MagicFormula61Scaling", "MagicFormula61Longitudinal", "MagicFormula61CombinedLateral"]
