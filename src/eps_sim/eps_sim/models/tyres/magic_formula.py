"""Pacejka Magic Formula 5.2 pure lateral slip: F_y0 and M_z0 of a tyre, lumped per axle.

Equations: H. B. Pacejka, "Tyre and Vehicle Dynamics" (2002, §4.3.2, eq. 4.E19–4.E49; the
MF-Tyre 5.2 / PAC2002 set), pure side slip, no turn slip, no combined slip, no pressure terms.
Per tyre, with F'_z0 = FNOMIN LFZO and df_z = (F_z - F'_z0)/F'_z0, in the *ISO tyre* signs of
the coefficient file (alpha_iso, gamma_iso, see "Sign convention" below):

  gamma_y = gamma LGAY                                   S_Hy = (PHY1 + PHY2 df_z) LHY + PHY3 gamma_y
  alpha_y = alpha + S_Hy                                  C_y  = PCY1 LCY
  mu_y = (PDY1 + PDY2 df_z)(1 - PDY3 gamma_y^2) LMUY      D_y  = mu_y F_z
  E_y = (PEY1 + PEY2 df_z)(1 - (PEY3 + PEY4 gamma_y) sgn(alpha_y)) LEY   (E_y <= 1)
  K_y = PKY1 F'_z0 sin(2 atan(F_z / (PKY2 F'_z0))) (1 - PKY3 |gamma_y|) LKY      B_y = K_y / (C_y D_y)
  S_Vy = F_z ((PVY1 + PVY2 df_z) LVY + (PVY3 + PVY4 df_z) gamma_y) LMUY
  F_y0 = D_y sin(C_y atan(B_y alpha_y - E_y (B_y alpha_y - atan(B_y alpha_y)))) + S_Vy

  gamma_z = gamma LGAZ                                    S_Ht = QHZ1 + QHZ2 df_z + (QHZ3 + QHZ4 df_z) gamma_z
  alpha_t = alpha + S_Ht                                  C_t  = QCZ1
  B_t = (QBZ1 + QBZ2 df_z + QBZ3 df_z^2)(1 + QBZ4 gamma_z + QBZ5 |gamma_z|) LKY / LMUY
  D_t = F_z (QDZ1 + QDZ2 df_z)(1 + QDZ3 gamma_z + QDZ4 gamma_z^2)(R0 / F'_z0) LTR
  E_t = (QEZ1 + QEZ2 df_z + QEZ3 df_z^2)(1 + (QEZ4 + QEZ5 gamma_z)(2/pi) atan(B_t C_t alpha_t))   (E_t <= 1)
  t = D_t cos(C_t atan(B_t alpha_t - E_t (B_t alpha_t - atan(B_t alpha_t)))) cos(alpha)
  S_Hf = S_Hy + S_Vy / K_y                                alpha_r = alpha + S_Hf
  B_r = QBZ9 LKY / LMUY + QBZ10 B_y C_y
  D_r = F_z ((QDZ6 + QDZ7 df_z) LRES + (QDZ8 + QDZ9 df_z) gamma_z) R0 LMUY
  M_zr = D_r cos(atan(B_r alpha_r)) cos(alpha)
  M_z0 = -t F_y0 + M_zr

alpha is the slip angle itself (MF 5.2), not tan(alpha) as in MF 6.x; the two differ by 1 %
at 10 deg. QBZ4 and QBZ5 (camber terms of B_t in MF 5.2) are accepted as optional extras.

Sign convention. Coefficient files (.tir and ours) use the ISO / TYDEX W-axis tyre convention:
x forward, y left, z up, slip angle alpha_iso = angle from the wheel heading to its velocity,
so a positive alpha_iso gives a *negative* F_y (PKY1 < 0, PDY1 > 0), and the inclination
angle gamma_iso is a rotation about +x, i.e. positive with the wheel top to the *right*.
eps_sim's axes are the same ISO 8855 axes, but its slip angle and camber are the opposites
(base.py: alpha = heading minus velocity direction; camber positive leaning left). So

  F_y(alpha, gamma) = F_y0,iso(-alpha, -gamma),   M_z(alpha, gamma) = M_z0,iso(-alpha, -gamma),

forces and moments needing no flip. Then a positive alpha gives a positive F_y and a negative,
restoring M_z, and a positive camber a leftward thrust (PVY3 < 0, PHY3 > 0 in ISO data).

Per axle: the axle load is shared equally by ``tyres_per_axle`` identical tyres, one is evaluated
at F_z / n and the result multiplied by n. Both tyres use the same coefficients unmirrored, so a
file's asymmetry terms (PHY1, PVY1, QHZ1, QDZ6 ... : ply steer and conicity) add up over the axle
instead of cancelling between a left and a right tyre.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from ...params.errors import ParameterError
from ...params.schema import load_section, quantity, section, text
from ...params.yamlfile import read_yaml
from ..inline import scalar_inlined
from ..ops import SCALAR
from .combined_slip import CombinedSlipInputs, CombinedSlipTyre, check_pair

#: The ``format`` tag of a Magic Formula coefficient YAML file.
MAGIC_FORMULA_FORMAT = "eps_sim/magic_formula/1"

_DIMENSIONLESS = "1"


def _coefficient(doc: str, **bounds: float) -> Any:
    """A required dimensionless MF coefficient."""
    return quantity(_DIMENSIONLESS, doc, **bounds)


def _scale(doc: str, **bounds: float) -> Any:
    """A dimensionless MF scaling factor, default 1 (the .tir default)."""
    return quantity(_DIMENSIONLESS, doc, default=1.0, **bounds)


@dataclass(frozen=True, kw_only=True)
class MagicFormulaDimension:
    """[DIMENSION] of a .tir file."""

    UNLOADED_RADIUS: float = quantity("m", "R0: free tyre radius (D_t, D_r)", gt=0)


@dataclass(frozen=True, kw_only=True)
class MagicFormulaVertical:
    """[VERTICAL] of a .tir file."""

    FNOMIN: float = quantity("N", "F_z0: nominal (rated) wheel load, per tyre", gt=0)


@dataclass(frozen=True, kw_only=True)
class MagicFormulaScaling:
    """[SCALING_COEFFICIENTS] of a .tir file used by pure lateral slip (all default 1)."""

    LFZO: float = _scale("scale factor of nominal (rated) load", gt=0)
    LMUY: float = _scale("scale factor of F_y peak friction coefficient", gt=0)
    LKY: float = _scale("scale factor of F_y cornering stiffness", gt=0)
    LCY: float = _scale("scale factor of F_y shape factor", gt=0)
    LEY: float = _scale("scale factor of F_y curvature factor", ge=0)
    LHY: float = _scale("scale factor of F_y horizontal shift", ge=0)
    LVY: float = _scale("scale factor of F_y vertical shift", ge=0)
    LGAY: float = _scale("scale factor of camber for F_y", ge=0)
    LTR: float = _scale("scale factor of peak of pneumatic trail", ge=0)
    LRES: float = _scale("scale factor for offset of residual torque", ge=0)
    LGAZ: float = _scale("scale factor of camber for M_z", ge=0)
    LCX: float = _scale("scale factor of F_x shape factor", gt=0)
    LMUX: float = _scale("scale factor of F_x peak friction coefficient", gt=0)
    LEX: float = _scale("scale factor of F_x curvature factor", ge=0)
    LKX: float = _scale("scale factor of F_x slip stiffness", gt=0)
    LHX: float = _scale("scale factor of F_x horizontal shift", ge=0)
    LVX: float = _scale("scale factor of F_x vertical shift", ge=0)
    LGAX: float = _scale("scale factor of camber for F_x (MF 5.2)", ge=0)
    LXAL: float = _scale("scale factor of alpha influence on F_x (combined slip)", ge=0)
    LYKA: float = _scale("scale factor of kappa influence on F_y (combined slip)", ge=0)
    LVYKA: float = _scale("scale factor of kappa-induced F_y (combined slip)", ge=0)


@dataclass(frozen=True, kw_only=True)
class MagicFormulaLateral:
    """[LATERAL_COEFFICIENTS] of a .tir file used by pure lateral slip (ISO signs)."""

    PCY1: float = _coefficient("shape factor C_fy for lateral forces", gt=0)
    PDY1: float = _coefficient("lateral friction mu_y at F_z0 (ISO .tir: positive; a negative one is read "
                               "with PDY2 negated: the same F_y, see __post_init__)")
    PDY2: float = _coefficient("variation of friction mu_y with load")
    PDY3: float = _coefficient("variation of friction mu_y with squared camber")
    PEY1: float = _coefficient("lateral curvature E_fy at F_z0")
    PEY2: float = _coefficient("variation of curvature E_fy with load")
    PEY3: float = _coefficient("zero order camber dependency of curvature E_fy")
    PEY4: float = _coefficient("variation of curvature E_fy with camber")
    PKY1: float = _coefficient("maximum of cornering stiffness K_fy/F_z0; negative in ISO signs "
                               "(positive alpha_iso gives negative F_y)", lt=0)
    PKY2: float = _coefficient("load at which K_fy reaches its maximum, in units of F_z0", gt=0)

    def __post_init__(self) -> None:
        """Some sources print mu_y negative (PDY1 < 0, PDY2 of the opposite sense). F_y0 is odd in
        D_y through B_y = K_y / (C_y D_y) as well (4.E22-4.E26: D -> -D, B -> -B leaves D sin(C atan(B
        alpha ...)) unchanged), so such a file is the same tyre: read as mu_y = -(PDY1 + PDY2 df_z),
        which also keeps B_y's sign in the residual torque's B_r (4.E45) as in the positive form."""
        if self.PDY1 == 0.0:
            raise ValueError("PDY1 must not be 0 (mu_y at F_z0: no lateral force)")
        if self.PDY1 < 0.0:
            object.__setattr__(self, "PDY1", -self.PDY1)
            object.__setattr__(self, "PDY2", -self.PDY2)
    PKY3: float = _coefficient("variation of K_fy/F_z0 with camber")
    PHY1: float = _coefficient("horizontal shift S_hy at F_z0")
    PHY2: float = _coefficient("variation of shift S_hy with load")
    PHY3: float = _coefficient("variation of shift S_hy with camber")
    PVY1: float = _coefficient("vertical shift S_vy/F_z at F_z0")
    PVY2: float = _coefficient("variation of shift S_vy/F_z with load")
    PVY3: float = _coefficient("variation of shift S_vy/F_z with camber")
    PVY4: float = _coefficient("variation of shift S_vy/F_z with camber and load")


@dataclass(frozen=True, kw_only=True)
class MagicFormulaAligning:
    """[ALIGNING_COEFFICIENTS] of a .tir file used by pure lateral slip (ISO signs)."""

    QBZ1: float = _coefficient("trail slope factor B_pt at F_z0", gt=0)
    QBZ2: float = _coefficient("variation of slope B_pt with load")
    QBZ3: float = _coefficient("variation of slope B_pt with load squared")
    QBZ4: float = quantity(_DIMENSIONLESS, "variation of slope B_pt with camber (MF 5.2; default 0)", default=0.0)
    QBZ5: float = quantity(_DIMENSIONLESS, "variation of slope B_pt with absolute camber (MF 5.2; default 0)",
                           default=0.0)
    QBZ9: float = _coefficient("slope factor B_r of residual torque M_zr")
    QBZ10: float = _coefficient("slope factor B_r of residual torque M_zr, times B_y C_y")
    QCZ1: float = _coefficient("shape factor C_pt for pneumatic trail", gt=0)
    QDZ1: float = _coefficient("peak trail D_pt = D_t F_z0 / (F_z R0) at F_z0; positive (restoring)", gt=0)
    QDZ2: float = _coefficient("variation of peak trail with load")
    QDZ3: float = _coefficient("variation of peak trail with camber")
    QDZ4: float = _coefficient("variation of peak trail with camber squared")
    QDZ6: float = _coefficient("peak residual torque D_mr/(F_z R0) at F_z0")
    QDZ7: float = _coefficient("variation of peak residual torque with load")
    QDZ8: float = _coefficient("variation of peak residual torque with camber")
    QDZ9: float = _coefficient("variation of peak residual torque with camber and load")
    QEZ1: float = _coefficient("trail curvature E_pt at F_z0")
    QEZ2: float = _coefficient("variation of curvature E_pt with load")
    QEZ3: float = _coefficient("variation of curvature E_pt with load squared")
    QEZ4: float = _coefficient("variation of curvature E_pt with sign of alpha_t")
    QEZ5: float = _coefficient("variation of E_pt with camber and sign of alpha_t")
    QHZ1: float = _coefficient("trail horizontal shift S_ht at F_z0")
    QHZ2: float = _coefficient("variation of shift S_ht with load")
    QHZ3: float = _coefficient("variation of shift S_ht with camber")
    QHZ4: float = _coefficient("variation of shift S_ht with camber and load")


@dataclass(frozen=True, kw_only=True)
class MagicFormulaLongitudinal:
    """[LONGITUDINAL_COEFFICIENTS] of a .tir file: pure longitudinal slip (4.E9–4.E18) and the combined-slip
    weighting of F_x (4.E50–4.E57); optional (without it a car's longitudinal force derates F_y by the
    friction ellipse, eps_sim.models.vehicle.longitudinal)."""

    PCX1: float = _coefficient("shape factor C_fx for longitudinal force", gt=0)
    PDX1: float = _coefficient("longitudinal friction mu_x at F_z0")
    PDX2: float = _coefficient("variation of friction mu_x with load")
    PDX3: float = _coefficient("variation of friction mu_x with camber squared")
    PEX1: float = _coefficient("longitudinal curvature E_fx at F_z0")
    PEX2: float = _coefficient("variation of curvature E_fx with load")
    PEX3: float = _coefficient("variation of curvature E_fx with load squared")
    PEX4: float = _coefficient("factor in curvature E_fx while driving")
    PKX1: float = _coefficient("longitudinal slip stiffness K_fx/F_z at F_z0")
    PKX2: float = _coefficient("variation of slip stiffness K_fx/F_z with load")
    PKX3: float = _coefficient("exponent in slip stiffness K_fx/F_z with load")
    PHX1: float = _coefficient("horizontal shift S_hx at F_z0")
    PHX2: float = _coefficient("variation of shift S_hx with load")
    PVX1: float = _coefficient("vertical shift S_vx/F_z at F_z0")
    PVX2: float = _coefficient("variation of shift S_vx/F_z with load")
    RBX1: float = _coefficient("slope factor for combined slip F_x reduction")
    RBX2: float = _coefficient("variation of slope F_x reduction with kappa")
    RCX1: float = _coefficient("shape factor for combined slip F_x reduction")
    REX1: float = _coefficient("curvature factor of combined F_x")
    REX2: float = _coefficient("curvature factor of combined F_x with load")
    RHX1: float = _coefficient("shift factor for combined slip F_x reduction")


@dataclass(frozen=True, kw_only=True)
class MagicFormulaCombinedLateral:
    """The combined-slip coefficients of F_y in [LATERAL_COEFFICIENTS] (4.E58–4.E67); optional, read with
    [LONGITUDINAL_COEFFICIENTS]."""

    RBY1: float = _coefficient("slope factor for combined F_y reduction")
    RBY2: float = _coefficient("variation of slope F_y reduction with alpha")
    RBY3: float = _coefficient("shift term for alpha in slope F_y reduction")
    RCY1: float = _coefficient("shape factor for combined F_y reduction")
    REY1: float = _coefficient("curvature factor of combined F_y")
    REY2: float = _coefficient("curvature factor of combined F_y with load")
    RHY1: float = _coefficient("shift factor for combined F_y reduction")
    RHY2: float = _coefficient("shift factor for combined F_y reduction with load")
    RVY1: float = _coefficient("kappa-induced side force S_vyk/(mu_y F_z) at F_z0")
    RVY2: float = _coefficient("variation of S_vyk/(mu_y F_z) with load")
    RVY3: float = _coefficient("variation of S_vyk/(mu_y F_z) with camber")
    RVY4: float = _coefficient("variation of S_vyk/(mu_y F_z) with alpha")
    RVY5: float = _coefficient("variation of S_vyk/(mu_y F_z) with kappa")
    RVY6: float = _coefficient("variation of S_vyk/(mu_y F_z) with atan(kappa)")


@dataclass(frozen=True, kw_only=True)
class MagicFormulaCoefficients:
    """One tyre's MF 5.2 pure-lateral coefficient set, named and grouped as in a .tir file."""

    name: str = text("short identifier of this tyre")
    source: str = text("where the coefficients come from", default="-")
    dimension: MagicFormulaDimension = section(MagicFormulaDimension, "[DIMENSION]")
    vertical: MagicFormulaVertical = section(MagicFormulaVertical, "[VERTICAL]")
    scaling: MagicFormulaScaling = section(MagicFormulaScaling, "[SCALING_COEFFICIENTS], all default 1",
                                           optional=True)
    lateral: MagicFormulaLateral = section(MagicFormulaLateral, "[LATERAL_COEFFICIENTS]")
    aligning: MagicFormulaAligning = section(MagicFormulaAligning, "[ALIGNING_COEFFICIENTS]")
    longitudinal: MagicFormulaLongitudinal = section(
        MagicFormulaLongitudinal, "[LONGITUDINAL_COEFFICIENTS]: pure and combined longitudinal slip", optional=True)
    combined: MagicFormulaCombinedLateral = section(
        MagicFormulaCombinedLateral, "combined-slip F_y (RBY*, RCY1, REY*, RHY*, RVY* of [LATERAL_COEFFICIENTS])",
        optional=True)

    def __post_init__(self) -> None:
        if self.scaling is None:  # an absent scaling section means all factors 1 (of this set's scaling class)
            scaling_class = next(f.metadata["cls"] for f in fields(self) if f.name == "scaling")
            object.__setattr__(self, "scaling", scaling_class())
        check_pair(self.longitudinal, self.combined)


def load_magic_formula(path: str | Path) -> Any:
    """Read and validate a Magic Formula coefficient YAML file: format ``eps_sim/magic_formula/1``
    (MF 5.2, :class:`MagicFormulaCoefficients`; the default without a ``format``) or
    ``eps_sim/magic_formula_61/1`` (MF 6.1, magic_formula_61.MagicFormula61Coefficients).

    Raises :class:`ParameterError` naming the file, the key and the reason for a missing,
    unknown, non-numeric, non-finite or impossible value (e.g. FNOMIN <= 0, PDY1 = 0, PKY1 >= 0).
    """
    from .magic_formula_61 import MAGIC_FORMULA_61_FORMAT, MagicFormula61Coefficients
    data = read_yaml(path)
    coefficients_class: type = MagicFormulaCoefficients
    if isinstance(data, dict) and "format" in data:
        data = dict(data)
        tag = data.pop("format")
        if tag == MAGIC_FORMULA_61_FORMAT:
            coefficients_class = MagicFormula61Coefficients
        elif tag != MAGIC_FORMULA_FORMAT:
            raise ParameterError(path, "format", f"expected {MAGIC_FORMULA_FORMAT!r} or {MAGIC_FORMULA_61_FORMAT!r} "
                                                 f"(got {tag!r})")
    return load_section(coefficients_class, data, path)


#: our section field -> (its .tir section, its dataclass); two fields may read one .tir section.
TIR_SECTIONS: dict[str, tuple[str, type]] = {
    "dimension": ("DIMENSION", MagicFormulaDimension),
    "vertical": ("VERTICAL", MagicFormulaVertical),
    "scaling": ("SCALING_COEFFICIENTS", MagicFormulaScaling),
    "lateral": ("LATERAL_COEFFICIENTS", MagicFormulaLateral),
    "aligning": ("ALIGNING_COEFFICIENTS", MagicFormulaAligning),
    "longitudinal": ("LONGITUDINAL_COEFFICIENTS", MagicFormulaLongitudinal),
    "combined": ("LATERAL_COEFFICIENTS", MagicFormulaCombinedLateral),
}


def _tir_value(raw: str) -> float | str:
    """A .tir right-hand side as a float, or as the bare string when it is not a number."""
    value = raw.strip().strip("'\"")
    try:
        return float(value)
    except ValueError:
        return value


#: the FITTYP values of an MF 5.2 (PAC2002) property file, as MFeval reads them (a file without FITTYP: MF 5.2 too)
MF52_FITTYPS = (6.0, 21.0)


def read_tir(path: str | Path) -> Any:
    """Read the pure-lateral coefficients from a text .tir property file: MF 5.2 / PAC2002
    (:class:`MagicFormulaCoefficients`), or MF 6.1 for FITTYP 61 (its [OPERATING_CONDITIONS] too:
    eps_sim.models.tyres.magic_formula_61.MagicFormula61Coefficients).

    Keeps the names this model uses from [DIMENSION], [VERTICAL], [SCALING_COEFFICIENTS],
    [LATERAL_COEFFICIENTS] and [ALIGNING_COEFFICIENTS], and [LONGITUDINAL_COEFFICIENTS] with the
    combined-slip coefficients of the lateral section where the file has them, and ignores every other
    entry (relaxation, overturning, rolling, ...). Values are validated as by :func:`load_magic_formula`; error
    keys read ``SECTION.NAME``. Any other FITTYP (MF 6.2: 62, an unknown value) is refused: its
    equations differ, or nobody knows which apply.
    """
    p = Path(path)
    try:
        lines = p.read_text(encoding="utf-8", errors="replace").splitlines()
    except FileNotFoundError:
        raise ParameterError(p, "<file>", "no such file") from None
    except OSError as exc:
        raise ParameterError(p, "<file>", f"cannot read: {exc.strerror or exc}") from None
    entries: dict[str, dict[str, float | str]] = {}
    current = ""
    first_line: dict[tuple[str, str], int] = {}   # (section, name) -> the line that gave it
    for number, line in enumerate(lines, start=1):
        stripped = line.strip()
        if not stripped or stripped[0] in "!$":
            continue
        if stripped.startswith("[") and "]" in stripped:
            current = stripped[1:stripped.index("]")].strip().upper()
            continue
        if "=" not in stripped:
            continue  # table rows such as [SHAPE]
        name, _, rhs = stripped.partition("=")
        name = name.strip().upper()
        if (current, name) in first_line:   # which of the two counts is not for the reader to guess
            raise ParameterError(p, f"{current}.{name}" if current else name,
                                 f"given twice (lines {first_line[current, name]} and {number})")
        first_line[current, name] = number
        entries.setdefault(current, {})[name] = _tir_value(rhs.split("$", 1)[0])
    fittyp = entries.get("MODEL", {}).get("FITTYP")
    coefficients_class, sections = MagicFormulaCoefficients, TIR_SECTIONS
    if fittyp == 61:
        from .magic_formula_61 import TIR_SECTIONS_61, MagicFormula61Coefficients
        coefficients_class, sections = MagicFormula61Coefficients, TIR_SECTIONS_61
    elif fittyp is not None and fittyp not in MF52_FITTYPS:
        shown = f"{fittyp:g}" if isinstance(fittyp, float) else repr(fittyp)
        raise ParameterError(p, "MODEL.FITTYP", f"FITTYP {shown} is not a Magic Formula this reader implements "
                                                f"(MF 5.2: FITTYP 6 or 21, and MF 6.1: FITTYP 61)")
    built: dict[str, Any] = {}
    optional = {f.name for f in fields(coefficients_class) if f.default is None}
    for field_name, (tir_section, cls) in sections.items():
        names = {f.name for f in fields(cls)}
        values = {k: v for k, v in entries.get(tir_section, {}).items() if k in names}
        if field_name in optional and field_name != "scaling" and not values:
            continue      # a set the file does not have (MF 6.1 longitudinal, combined slip): left out
        built[field_name] = load_section(cls, values, p, f"{tir_section}.")
    try:
        return coefficients_class(name=p.stem, source=f"read from {p.name}", **built)
    except ValueError as exc:          # a check across sections (the longitudinal and combined-slip sets)
        raise ParameterError(p, "LONGITUDINAL_COEFFICIENTS", str(exc)) from None


def load_tyre_coefficients(path: str | Path) -> MagicFormulaCoefficients:
    """:func:`read_tir` for a ``.tir`` file, :func:`load_magic_formula` for anything else."""
    return read_tir(path) if Path(path).suffix.lower() == ".tir" else load_magic_formula(path)


_TWO_OVER_PI = 2.0 / math.pi


class MagicFormulaAxleTyre(CombinedSlipTyre):
    """MF 5.2 pure-lateral axle tyre: ``tyres_per_axle`` identical tyres sharing the axle load.

    ``lateral`` maps eps_sim's slip angle and camber onto the file's ISO tyre signs (module
    docstring), evaluates one tyre at F_z / n and returns n times its (F_y0, M_z0).
    """

    def __init__(self, coefficients: MagicFormulaCoefficients, tyres_per_axle: int = 2) -> None:
        if isinstance(tyres_per_axle, bool) or not isinstance(tyres_per_axle, int) or tyres_per_axle < 1:
            raise ValueError(f"tyres_per_axle must be an integer >= 1 (got {tyres_per_axle!r})")
        self.coefficients = coefficients
        self.tyres_per_axle = tyres_per_axle
        scale = coefficients.scaling
        lat = coefficients.lateral
        alg = coefficients.aligning
        radius = coefficients.dimension.UNLOADED_RADIUS
        self._count = float(tyres_per_axle)
        self._per_tyre = 1.0 / tyres_per_axle
        nominal_load = coefficients.vertical.FNOMIN * scale.LFZO  # F'_z0
        self._nominal_load = nominal_load
        self._inv_nominal_load = 1.0 / nominal_load
        self._gamma_y_scale = scale.LGAY
        self._gamma_z_scale = scale.LGAZ
        # F_y0 (4.E19–4.E29)
        self._shy_0 = lat.PHY1 * scale.LHY
        self._shy_dfz = lat.PHY2 * scale.LHY
        self._shy_gamma = lat.PHY3
        self._cy = lat.PCY1 * scale.LCY
        self._mu_0 = lat.PDY1 * scale.LMUY
        self._mu_dfz = lat.PDY2 * scale.LMUY
        self._mu_gamma2 = lat.PDY3
        self._ey_0 = lat.PEY1 * scale.LEY
        self._ey_dfz = lat.PEY2 * scale.LEY
        self._ey_sign = lat.PEY3
        self._ey_sign_gamma = lat.PEY4
        self._ky_peak = lat.PKY1 * nominal_load * scale.LKY
        self._ky_inv_load = 1.0 / (lat.PKY2 * nominal_load)
        self._ky_gamma = lat.PKY3
        self._svy_0 = lat.PVY1 * scale.LVY * scale.LMUY
        self._svy_dfz = lat.PVY2 * scale.LVY * scale.LMUY
        self._svy_gamma = lat.PVY3 * scale.LMUY
        self._svy_gamma_dfz = lat.PVY4 * scale.LMUY
        # M_z0 (4.E31–4.E49)
        self._sht_0 = alg.QHZ1
        self._sht_dfz = alg.QHZ2
        self._sht_gamma = alg.QHZ3
        self._sht_gamma_dfz = alg.QHZ4
        stiffness_over_friction = scale.LKY / scale.LMUY
        self._bt_0 = alg.QBZ1 * stiffness_over_friction
        self._bt_dfz = alg.QBZ2 * stiffness_over_friction
        self._bt_dfz2 = alg.QBZ3 * stiffness_over_friction
        self._bt_gamma = alg.QBZ4
        self._bt_abs_gamma = alg.QBZ5
        self._ct = alg.QCZ1
        trail_scale = radius * self._inv_nominal_load * scale.LTR  # (R0 / F'_z0) LTR
        self._dt_0 = alg.QDZ1 * trail_scale
        self._dt_dfz = alg.QDZ2 * trail_scale
        self._dt_gamma = alg.QDZ3
        self._dt_gamma2 = alg.QDZ4
        self._et_0 = alg.QEZ1
        self._et_dfz = alg.QEZ2
        self._et_dfz2 = alg.QEZ3
        self._et_sign = alg.QEZ4 * _TWO_OVER_PI
        self._et_sign_gamma = alg.QEZ5 * _TWO_OVER_PI
        self._br_0 = alg.QBZ9 * stiffness_over_friction
        self._br_bycy = alg.QBZ10
        residual_scale = radius * scale.LMUY  # R0 LMUY
        self._dr_0 = alg.QDZ6 * scale.LRES * residual_scale
        self._dr_dfz = alg.QDZ7 * scale.LRES * residual_scale
        self._dr_gamma = alg.QDZ8 * residual_scale
        self._dr_gamma_dfz = alg.QDZ9 * residual_scale
        self._ops = SCALAR  # floats; an array copy of the tyre (eps_sim.batch.variants) has ARRAY

    @scalar_inlined
    def lateral(self, slip_angle: float, vertical_load: float, camber: float = 0.0) -> tuple[float, float]:
        """(F_y, M_z) of the axle; eps_sim signs in and out (module docstring).

        Floats, or arrays of variants through ``ops`` (eps_sim.batch.variants): the limits E <= 1 and
        the lifted axle (F_z <= 0: no force) are ``ops.where``; a quotient whose divisor is 0 (B_y at
        D_y = 0, S_Vy / K_y at K_y = 0) is 0 (``ops.quotient_or_zero``)."""
        ops = self._ops
        atan = ops.atan
        lifted = vertical_load <= 0.0
        fz = ops.where(lifted, 0.0, vertical_load * self._per_tyre)
        alpha = -slip_angle  # alpha_iso
        dfz = (fz - self._nominal_load) * self._inv_nominal_load
        # --- lateral force F_y0 (4.E19–4.E29), gamma_iso = -camber
        gamma_y = -camber * self._gamma_y_scale
        shift_h = self._shy_0 + self._shy_dfz * dfz + self._shy_gamma * gamma_y  # S_Hy
        alpha_y = alpha + shift_h
        peak = (self._mu_0 + self._mu_dfz * dfz) * (1.0 - self._mu_gamma2 * gamma_y * gamma_y) * fz  # D_y
        sign_alpha_y = ops.sign(alpha_y)
        curvature = ((self._ey_0 + self._ey_dfz * dfz)
                     * (1.0 - (self._ey_sign + self._ey_sign_gamma * gamma_y) * sign_alpha_y))  # E_y
        curvature = ops.where(curvature > 1.0, 1.0, curvature)  # E_y <= 1
        stiffness = (self._ky_peak * ops.sin(2.0 * atan(fz * self._ky_inv_load))
                     * (1.0 - self._ky_gamma * abs(gamma_y)))  # K_y
        shape_times_peak = self._cy * peak
        stiffness_factor = ops.quotient_or_zero(stiffness, shape_times_peak)  # B_y = K_y / (C_y D_y)
        shift_v = fz * (self._svy_0 + self._svy_dfz * dfz
                        + (self._svy_gamma + self._svy_gamma_dfz * dfz) * gamma_y)  # S_Vy
        x = stiffness_factor * alpha_y
        force = peak * ops.sin(self._cy * atan(x - curvature * (x - atan(x)))) + shift_v  # F_y0
        # --- aligning moment M_z0 (4.E31–4.E49)
        gamma_z = -camber * self._gamma_z_scale
        alpha_t = alpha + self._sht_0 + self._sht_dfz * dfz + (self._sht_gamma + self._sht_gamma_dfz * dfz) * gamma_z
        trail_b = ((self._bt_0 + (self._bt_dfz + self._bt_dfz2 * dfz) * dfz)
                   * (1.0 + self._bt_gamma * gamma_z + self._bt_abs_gamma * abs(gamma_z)))  # B_t
        trail_d = (fz * (self._dt_0 + self._dt_dfz * dfz)
                   * (1.0 + (self._dt_gamma + self._dt_gamma2 * gamma_z) * gamma_z))  # D_t
        trail_e = ((self._et_0 + (self._et_dfz + self._et_dfz2 * dfz) * dfz)
                   * (1.0 + (self._et_sign + self._et_sign_gamma * gamma_z) * atan(trail_b * self._ct * alpha_t)))
        trail_e = ops.where(trail_e > 1.0, 1.0, trail_e)  # E_t <= 1
        cos_alpha = ops.cos(alpha)
        xt = trail_b * alpha_t
        trail = trail_d * ops.cos(self._ct * atan(xt - trail_e * (xt - atan(xt)))) * cos_alpha  # t
        alpha_r = alpha_y + ops.quotient_or_zero(shift_v, stiffness)  # alpha + S_Hy + S_Vy/K_y
        residual_b = self._br_0 + self._br_bycy * stiffness_factor * self._cy  # B_r
        residual_d = fz * (self._dr_0 + self._dr_dfz * dfz
                           + (self._dr_gamma + self._dr_gamma_dfz * dfz) * gamma_z)  # D_r
        u = residual_b * alpha_r
        residual = residual_d * cos_alpha / ops.sqrt(1.0 + u * u)  # D_r cos(atan(B_r alpha_r)) cos(alpha)
        moment = residual - trail * force  # M_z0 = -t F_y0 + M_zr
        count = ops.where(lifted, 0.0, self._count)
        return count * force, count * moment

    def cornering_stiffness(self, vertical_load: float) -> float:
        """Exact dF_y/dalpha (N/rad, axle) at alpha = 0, camber 0, including the shifts S_Hy, S_Vy.

        dF_y0,iso/dalpha = D_y C_y B_y cos(C_y atan phi) / (1 + phi^2) * (1 - E_y x^2/(1 + x^2)) with
        x = B_y S_Hy, phi = x - E_y (x - atan x); eps_sim's is its negative (alpha = -alpha_iso).
        Equals -n K_y when the file has no horizontal shift. 0 for a lifted axle.
        """
        if vertical_load <= 0.0:
            return 0.0
        fz = vertical_load * self._per_tyre
        dfz = (fz - self._nominal_load) * self._inv_nominal_load
        alpha_y = self._shy_0 + self._shy_dfz * dfz
        peak = (self._mu_0 + self._mu_dfz * dfz) * fz
        sign_alpha_y = 1.0 if alpha_y > 0.0 else (-1.0 if alpha_y < 0.0 else 0.0)
        curvature = min(1.0, (self._ey_0 + self._ey_dfz * dfz) * (1.0 - self._ey_sign * sign_alpha_y))
        stiffness = self._ky_peak * math.sin(2.0 * math.atan(fz * self._ky_inv_load))
        shape_times_peak = self._cy * peak
        if shape_times_peak == 0.0:
            return 0.0
        stiffness_factor = stiffness / shape_times_peak
        x = stiffness_factor * alpha_y
        phi = x - curvature * (x - math.atan(x))
        dphi_dx = 1.0 - curvature * x * x / (1.0 + x * x)
        slope_iso = (peak * self._cy * math.cos(self._cy * math.atan(phi)) / (1.0 + phi * phi)
                     * dphi_dx * stiffness_factor)
        return -self._count * slope_iso

    def _combined_inputs(self, alpha: float, gamma: float) -> CombinedSlipInputs:
        """MF 5.2's (PAC2002's) inputs of the shared combined-slip equations (eps_sim.models.tyres.combined_slip):
        the angles themselves, gamma_x = gamma LGAX in mu_x, gamma_y = gamma LGAY in D_Vyk, no pressure."""
        scale = self.coefficients.scaling
        return CombinedSlipInputs(alpha=alpha, gamma_mu=gamma * scale.LGAX, gamma_weights=0.0,
                                  gamma_induced=gamma * scale.LGAY, pressure=(0.0, 0.0), mu_prime_scale=scale.LMUX)

    def _pure_lateral(self, alpha: float, fz: float, gamma: float) -> tuple[float, float, float]:
        """(F_y0, M_z0, mu_y) of one tyre, ISO signs: :meth:`lateral` of one tyre (its eps_sim signs turned)."""
        force, moment = self.lateral(-alpha, fz * self._count, -gamma)
        dfz = (fz - self._nominal_load) * self._inv_nominal_load
        gamma_y = gamma * self._gamma_y_scale
        mu = (self._mu_0 + self._mu_dfz * dfz) * (1.0 - self._mu_gamma2 * gamma_y * gamma_y)
        return force * self._per_tyre, moment * self._per_tyre, mu

    def friction_limit(self, vertical_load: float) -> float:
        """The lateral peak D_y = mu_y F_z of the axle at zero camber (N), the friction ellipse's radius
        (eps_sim.models.vehicle.longitudinal); 0 lifted."""
        ops = self._ops
        lifted = vertical_load <= 0.0
        fz = ops.where(lifted, 0.0, vertical_load * self._per_tyre)
        dfz = (fz - self._nominal_load) * self._inv_nominal_load
        return self._count * abs(self._mu_0 + self._mu_dfz * dfz) * fz

    def __repr__(self) -> str:
        return f"MagicFormulaAxleTyre({self.coefficients.name!r}, tyres_per_axle={self.tyres_per_axle})"


__all__ = [
    "MAGIC_FORMULA_FORMAT", "MagicFormulaAligning", "MagicFormulaAxleTyre", "MagicFormulaCoefficients",
    "MagicFormulaCombinedLateral", "MagicFormulaLongitudinal",
    "MagicFormulaDimension", "MagicFormulaLateral", "MagicFormulaScaling", "MagicFormulaVertical",
    "load_magic_formula", "load_tyre_coefficients", "read_tir",
]
