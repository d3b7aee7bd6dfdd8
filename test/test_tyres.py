"""Tests of the axle tyre models (eps_sim.models.tyres).

Expected numbers are computed here from the closed-form equations (seed 000 eq. 11–14, 24, 29;
the brush formulas of 001 §1.2; Pacejka MF 5.2), not from the code under test.
"""
from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from eps_sim.params import ParameterError, load_vehicle
from eps_sim.params.yamlfile import read_yaml
from eps_sim.models.tyres import (AxleTyre, BrushAxleTyre, LinearAxleTyre, MagicFormulaAxleTyre,
                                  MagicFormulaCoefficients, load_magic_formula, make_axle_tyres, read_tir)

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / "config"
MF_FILE = CONFIG / "tyres" / "passenger_205_55r16.yaml"
SEED000 = CONFIG / "vehicles" / "seed000_luo2020.yaml"


def grid(start: float, stop: float, count: int) -> list[float]:
    return [start + (stop - start) * i / (count - 1) for i in range(count)]


# ----------------------------------------------------------------------------------- linear


def test_linear_force_and_moment_values() -> None:
    tyre = LinearAxleTyre(cornering_stiffness=50000.0, camber_stiffness=5000.0, pneumatic_trail=0.025)
    fy, mz = tyre.lateral(0.02, 4000.0, 0.01)
    assert fy == pytest.approx(50000.0 * 0.02 + 5000.0 * 0.01)  # 1050 N
    assert mz == pytest.approx(-0.025 * 50000.0 * 0.02)  # -25 N*m, camber adds no moment
    assert tyre.lateral(-0.02, 9000.0) == pytest.approx((-1000.0, 25.0))  # load-independent, odd
    assert tyre.cornering_stiffness(1000.0) == tyre.cornering_stiffness(9000.0) == 50000.0
    assert isinstance(tyre, AxleTyre)


@pytest.mark.parametrize("kwargs", [dict(cornering_stiffness=0.0), dict(cornering_stiffness=1e4, camber_stiffness=-1.0),
                                    dict(cornering_stiffness=1e4, pneumatic_trail=-0.01)])
def test_linear_rejects_impossible_parameters(kwargs: dict) -> None:
    with pytest.raises(ValueError, match=f"^{list(kwargs)[-1]} must be "):     # the last argument is the bad one
        LinearAxleTyre(**kwargs)


# ------------------------------------------------------------------------------------ brush

C_BRUSH, MU_BRUSH, A_BRUSH, FZ_BRUSH = 60000.0, 0.9, 0.09, 8000.0
#: full sliding from tan(alpha) = 3 mu F_z / C = 0.36 on (19.8 deg)
ALPHA_SLIDE = math.atan(3.0 * MU_BRUSH * FZ_BRUSH / C_BRUSH)


@pytest.fixture
def brush() -> BrushAxleTyre:
    return BrushAxleTyre(C_BRUSH, MU_BRUSH, A_BRUSH)


def test_brush_matches_linear_at_small_slip(brush: BrushAxleTyre) -> None:
    alpha = 1e-4
    fy, mz = brush.lateral(alpha, FZ_BRUSH)
    assert fy == pytest.approx(C_BRUSH * alpha, rel=1e-3)
    assert mz == pytest.approx(-(A_BRUSH / 3.0) * C_BRUSH * alpha, rel=1e-3)  # t_p = a/3
    # the trail falls at first order, t_p = (a/3)(1 - 3 theta alpha + ...): check that term too
    theta = C_BRUSH / (3.0 * MU_BRUSH * FZ_BRUSH)
    assert mz == pytest.approx(-(A_BRUSH / 3.0) * C_BRUSH * alpha * (1.0 - 3.0 * theta * alpha), rel=1e-6)
    linear = LinearAxleTyre(C_BRUSH, pneumatic_trail=A_BRUSH / 3.0)
    assert brush.lateral(alpha, FZ_BRUSH) == pytest.approx(linear.lateral(alpha, FZ_BRUSH), rel=1e-3)


def test_brush_half_way_to_sliding(brush: BrushAxleTyre) -> None:
    # theta sigma = 1/2: F_y = mu F_z (3/2 - 3/4 + 1/8) = 0.875 mu F_z; M_z = -mu F_z a (1/2)(1/2)^3
    alpha = math.atan(0.5 * 3.0 * MU_BRUSH * FZ_BRUSH / C_BRUSH)
    fy, mz = brush.lateral(alpha, FZ_BRUSH)
    assert fy == pytest.approx(0.875 * MU_BRUSH * FZ_BRUSH, rel=1e-12)
    assert mz == pytest.approx(-MU_BRUSH * FZ_BRUSH * A_BRUSH / 16.0, rel=1e-12)


@pytest.mark.parametrize("degrees", [30.0, 80.0])
def test_brush_saturates_to_mu_fz(brush: BrushAxleTyre, degrees: float) -> None:
    alpha = math.radians(degrees)
    assert brush.lateral(alpha, FZ_BRUSH) == (MU_BRUSH * FZ_BRUSH, 0.0)
    assert brush.lateral(-alpha, FZ_BRUSH) == (-MU_BRUSH * FZ_BRUSH, 0.0)


def test_brush_is_odd_in_slip(brush: BrushAxleTyre) -> None:
    for alpha in grid(0.0, 1.55, 157):
        fy_pos, mz_pos = brush.lateral(alpha, FZ_BRUSH)
        fy_neg, mz_neg = brush.lateral(-alpha, FZ_BRUSH)
        assert fy_neg == pytest.approx(-fy_pos, abs=1e-9)
        assert mz_neg == pytest.approx(-mz_pos, abs=1e-12)


def test_brush_aligning_moment_keeps_sign_until_full_sliding(brush: BrushAxleTyre) -> None:
    for alpha in grid(1e-5, ALPHA_SLIDE * (1.0 - 1e-6), 400):
        assert brush.lateral(alpha, FZ_BRUSH)[1] < 0.0  # restoring, no sign change before sliding
    for alpha in grid(ALPHA_SLIDE * (1.0 + 1e-9), 1.5, 100):
        assert brush.lateral(alpha, FZ_BRUSH)[1] == 0.0
    assert brush.sliding_slip_angle(FZ_BRUSH) == pytest.approx(ALPHA_SLIDE, rel=1e-12)


def test_brush_force_rises_monotonically_to_saturation(brush: BrushAxleTyre) -> None:
    forces = [brush.lateral(alpha, FZ_BRUSH)[0] for alpha in grid(0.0, ALPHA_SLIDE * (1.0 - 1e-6), 500)]
    assert all(b > a for a, b in zip(forces, forces[1:]))
    assert forces[-1] < MU_BRUSH * FZ_BRUSH
    assert forces[-1] == pytest.approx(MU_BRUSH * FZ_BRUSH, rel=1e-9)  # continuous at the sliding point


@pytest.mark.parametrize("load", [0.0, -250.0])
def test_brush_lifted_axle_gives_no_force(brush: BrushAxleTyre, load: float) -> None:
    assert brush.lateral(0.1, load, 0.05) == (0.0, 0.0)
    assert brush.cornering_stiffness(load) == 0.0
    assert brush.cornering_stiffness(FZ_BRUSH) == C_BRUSH


def test_brush_beyond_ninety_degrees_is_full_sliding(brush: BrushAxleTyre) -> None:
    assert brush.lateral(math.pi / 2, FZ_BRUSH) == (MU_BRUSH * FZ_BRUSH, 0.0)
    assert brush.lateral(2.0, FZ_BRUSH) == (MU_BRUSH * FZ_BRUSH, 0.0)  # sin(2) > 0: wheel rolling backwards
    assert brush.lateral(-2.5, FZ_BRUSH) == (-MU_BRUSH * FZ_BRUSH, 0.0)


def test_brush_camber_thrust_is_linear_then_saturates() -> None:
    camber_stiffness = 30000.0  # equivalent slip C_g / C_a = 0.5 per rad of camber
    tyre = BrushAxleTyre(C_BRUSH, MU_BRUSH, A_BRUSH, camber_stiffness)
    fy, mz = tyre.lateral(0.0, FZ_BRUSH, 1e-4)
    assert fy == pytest.approx(camber_stiffness * 1e-4, rel=1e-3)  # 000 eq. 24
    assert mz == 0.0  # camber thrust acts at the contact centre
    assert tyre.lateral(0.0, FZ_BRUSH, 1.0)[0] == MU_BRUSH * FZ_BRUSH  # sigma_eff = 0.5 > 0.36: sliding
    # slip and camber share the friction limit: tan(alpha) = 0.25 and 0.5 * 0.3 = 0.15 each adhere
    # partly on their own, together (0.40 > 0.36) they slide
    alpha = math.atan(0.25)
    assert 0.0 < tyre.lateral(alpha, FZ_BRUSH)[0] < MU_BRUSH * FZ_BRUSH
    assert 0.0 < tyre.lateral(0.0, FZ_BRUSH, 0.3)[0] < MU_BRUSH * FZ_BRUSH
    assert tyre.lateral(alpha, FZ_BRUSH, 0.3) == (MU_BRUSH * FZ_BRUSH, 0.0)
    assert tyre.sliding_slip_angle(FZ_BRUSH, 0.3) == pytest.approx(math.atan(0.36 - 0.15), rel=1e-12)


@pytest.mark.parametrize("alpha", [0.01, 0.1, 0.4], ids=lambda a: f"alpha={a:g}")
def test_brush_axle_equals_two_half_tyres(brush: BrushAxleTyre, alpha: float) -> None:
    half = BrushAxleTyre(C_BRUSH / 2, MU_BRUSH, A_BRUSH)
    fy_half, mz_half = half.lateral(alpha, FZ_BRUSH / 2)
    assert brush.lateral(alpha, FZ_BRUSH) == pytest.approx((2 * fy_half, 2 * mz_half), rel=1e-12)


def test_brush_on_arrays_of_variants_is_the_float_form_element_by_element() -> None:
    """One statement for floats and arrays (eps_sim.batch.variants): each regime (adhesion, partial and
    full sliding, sideways, backwards, a lifted axle, camber alone saturating) in one array call."""
    from eps_sim.models.ops import ARRAY
    tyres = BrushAxleTyre(C_BRUSH, MU_BRUSH, A_BRUSH, 30000.0)
    on_arrays = BrushAxleTyre(C_BRUSH, MU_BRUSH, A_BRUSH, 30000.0)
    on_arrays._ops = ARRAY        # what array_copy does to the tyre of a sweep's variants
    cases = [(alpha, load, camber) for alpha in (0.0, 1e-4, -0.05, 0.15, ALPHA_SLIDE, -0.5, 1.2, math.pi / 2,
                                                 -math.pi / 2, 2.0, -2.5, math.pi)
             for load in (FZ_BRUSH, 800.0, 0.0, -250.0) for camber in (0.0, -0.04, 1.0)]
    alphas, loads, cambers = (np.array(column) for column in zip(*cases))
    fy, mz = on_arrays.lateral(alphas, loads, cambers)
    for i, case in enumerate(cases):
        expected = tyres.lateral(*case)
        assert (fy[i], mz[i]) == pytest.approx(expected, rel=1e-12, abs=1e-9), case   # np.tan may round apart
    assert np.count_nonzero(np.abs(fy) == MU_BRUSH * loads.clip(0.0)) > 40    # full sliding was among them


# ---------------------------------------------------------------------------- magic formula


@pytest.fixture(scope="module")
def shipped() -> MagicFormulaCoefficients:
    return load_magic_formula(MF_FILE)


@pytest.fixture(scope="module")
def symmetric(shipped: MagicFormulaCoefficients) -> MagicFormulaCoefficients:
    """The shipped set with every shift and asymmetry term zeroed."""
    lateral = dataclasses.replace(shipped.lateral, PHY1=0.0, PHY2=0.0, PHY3=0.0, PVY1=0.0, PVY2=0.0, PVY3=0.0,
                                  PVY4=0.0, PEY3=0.0, PEY4=0.0)
    aligning = dataclasses.replace(shipped.aligning, QHZ1=0.0, QHZ2=0.0, QHZ3=0.0, QHZ4=0.0, QDZ6=0.0, QDZ7=0.0,
                                   QDZ8=0.0, QDZ9=0.0, QEZ4=0.0, QEZ5=0.0, QBZ4=0.0)
    return dataclasses.replace(shipped, lateral=lateral, aligning=aligning)


def test_shipped_file_loads(shipped: MagicFormulaCoefficients) -> None:
    assert shipped.vertical.FNOMIN == 4000.0
    assert shipped.dimension.UNLOADED_RADIUS == 0.313
    assert shipped.lateral.PKY1 == -14.95 and shipped.lateral.PDY1 == 0.990
    assert shipped.aligning.QBZ1 == 8.964 and shipped.aligning.QDZ4 == 13.05
    assert dataclasses.astuple(shipped.scaling) == (1.0,) * 21       # 11 lateral, 10 longitudinal / combined
    assert shipped.longitudinal is None and shipped.combined is None  # the file has pure side slip only


@pytest.mark.parametrize("alpha", [0.01, 0.05, 0.15, -0.3], ids=lambda a: f"alpha={a:g}")
def test_mf_matches_hand_formula_at_nominal_load(symmetric: MagicFormulaCoefficients, alpha: float) -> None:
    lat, alg = symmetric.lateral, symmetric.aligning
    fz0 = 4000.0  # per tyre, dfz = 0
    peak = lat.PDY1 * fz0
    stiffness = -lat.PKY1 * fz0 * math.sin(2.0 * math.atan(1.0 / lat.PKY2))  # |K_y|, eps_sim sign
    b, c, e = stiffness / (lat.PCY1 * peak), lat.PCY1, lat.PEY1
    trail_peak = alg.QDZ1 * symmetric.dimension.UNLOADED_RADIUS  # D_t = F_z QDZ1 R0 / F_z0
    tyre = MagicFormulaAxleTyre(symmetric)
    x = b * alpha
    fy = 2.0 * peak * math.sin(c * math.atan(x - e * (x - math.atan(x))))
    xt = alg.QBZ1 * abs(alpha)
    trail = trail_peak * math.cos(alg.QCZ1 * math.atan(xt - alg.QEZ1 * (xt - math.atan(xt)))) * math.cos(alpha)
    assert tyre.lateral(alpha, 2.0 * fz0) == pytest.approx((fy, -trail * fy), rel=1e-12)


@pytest.mark.parametrize("load", [3000.0, 8000.0, 13000.0], ids=lambda load: f"load={load:g}")
def test_mf_symmetric_set_is_odd_in_slip(symmetric: MagicFormulaCoefficients, load: float) -> None:
    tyre = MagicFormulaAxleTyre(symmetric)
    for alpha in grid(0.0, 1.2, 61):
        fy_pos, mz_pos = tyre.lateral(alpha, load)
        fy_neg, mz_neg = tyre.lateral(-alpha, load)
        assert fy_neg == pytest.approx(-fy_pos, abs=1e-9)
        assert mz_neg == pytest.approx(-mz_pos, abs=1e-9)


@pytest.mark.parametrize("tyre_load", [2000.0, 4000.0, 6000.0])
def test_mf_peak_force_is_mu_y_fz(shipped: MagicFormulaCoefficients, symmetric: MagicFormulaCoefficients,
                                  tyre_load: float) -> None:
    dfz = (tyre_load - 4000.0) / 4000.0
    # D = |mu_y| F_z with Pacejka's Table A3.1 mu_y = -0.990 + 0.145 dfz (ISO sign): falls with load
    peak_axle = 2.0 * (0.990 - 0.145 * dfz) * tyre_load
    alphas = grid(-0.6, 0.6, 2401)
    forces = [MagicFormulaAxleTyre(symmetric).lateral(a, 2.0 * tyre_load)[0] for a in alphas]
    assert max(forces) == pytest.approx(peak_axle, rel=1e-3)
    assert -min(forces) == pytest.approx(peak_axle, rel=1e-3)
    # the shipped set's vertical shift S_Vy = F_z (PVY1 + PVY2 dfz) > 0, a leftward force offset in
    # both sign conventions (same y axis), moves both peaks: +-D + S_Vy
    shift_axle = 2.0 * (0.045 - 0.024 * dfz) * tyre_load
    forces = [MagicFormulaAxleTyre(shipped).lateral(a, 2.0 * tyre_load)[0] for a in alphas]
    assert max(forces) == pytest.approx(peak_axle + shift_axle, rel=1e-3)
    assert min(forces) == pytest.approx(-peak_axle + shift_axle, rel=1e-3)
    assert max(forces) == pytest.approx(peak_axle, rel=0.08)  # within a few % of D


@pytest.mark.parametrize("axle_load", [3000.0, 8000.0, 12000.0])
def test_mf_cornering_stiffness_is_the_slope_at_zero(shipped: MagicFormulaCoefficients,
                                                     symmetric: MagicFormulaCoefficients, axle_load: float) -> None:
    h = 1e-6
    for coefficients in (shipped, symmetric):
        tyre = MagicFormulaAxleTyre(coefficients)
        slope = (tyre.lateral(h, axle_load)[0] - tyre.lateral(-h, axle_load)[0]) / (2.0 * h)
        assert tyre.cornering_stiffness(axle_load) == pytest.approx(slope, rel=1e-6)
    # without shifts: -n K_y = -2 PKY1 F_z0 sin(2 atan(F_z / (PKY2 F_z0)))
    expected = -2.0 * -14.95 * 4000.0 * math.sin(2.0 * math.atan(axle_load / 2.0 / (2.130 * 4000.0)))
    assert MagicFormulaAxleTyre(symmetric).cornering_stiffness(axle_load) == pytest.approx(expected, rel=1e-12)
    assert MagicFormulaAxleTyre(shipped).cornering_stiffness(axle_load) > 0.0


def test_mf_aligning_moment_is_restoring(shipped: MagicFormulaCoefficients,
                                         symmetric: MagicFormulaCoefficients) -> None:
    sym = MagicFormulaAxleTyre(symmetric)
    assert sym.lateral(0.02, 8000.0)[1] < 0.0 < sym.lateral(-0.02, 8000.0)[1]
    tyre = MagicFormulaAxleTyre(shipped)
    h = 1e-5
    slope = (tyre.lateral(h, 8000.0)[1] - tyre.lateral(-h, 8000.0)[1]) / (2 * h)
    # about -t_0 C_alpha with t_0 = QDZ1 R0 at the nominal load (the shifts move it a little)
    assert slope == pytest.approx(-0.100 * 0.313 * tyre.cornering_stiffness(8000.0), rel=0.15)
    for alpha in (0.01, 0.03, 0.08):
        assert tyre.lateral(alpha, 8000.0)[1] < 0.0 < tyre.lateral(-alpha, 8000.0)[1]


def test_mf_camber_thrust_is_leftward_for_positive_camber(shipped: MagicFormulaCoefficients) -> None:
    tyre = MagicFormulaAxleTyre(shipped)
    gamma = 0.005
    thrust_stiffness = (tyre.lateral(0.0, 8000.0, gamma)[0] - tyre.lateral(0.0, 8000.0, -gamma)[0]) / (2 * gamma)
    # the book's K_ygamma0 = F_z0 PKY6 = -3680 N/rad per tyre in ISO signs -> +7360 N/rad per axle here
    assert thrust_stiffness == pytest.approx(2 * 3680.0, rel=0.03)


def test_mf_lifted_axle_and_tyre_count(shipped: MagicFormulaCoefficients) -> None:
    tyre = MagicFormulaAxleTyre(shipped)
    assert tyre.lateral(0.1, 0.0) == (0.0, 0.0)
    assert tyre.lateral(0.1, -100.0, 0.02) == (0.0, 0.0)
    assert tyre.cornering_stiffness(0.0) == 0.0
    single = MagicFormulaAxleTyre(shipped, tyres_per_axle=1)
    fy1, mz1 = single.lateral(0.07, 4500.0, 0.01)
    assert tyre.lateral(0.07, 9000.0, 0.01) == pytest.approx((2 * fy1, 2 * mz1), rel=1e-12)
    with pytest.raises(ValueError, match=r"tyres_per_axle must be an integer >= 1 \(got 0\)"):
        MagicFormulaAxleTyre(shipped, tyres_per_axle=0)


def test_mf_on_arrays_of_variants_is_the_float_form_element_by_element(shipped: MagicFormulaCoefficients) -> None:
    """One statement for floats and arrays (eps_sim.batch.variants): small and large slip past the
    peak, both signs, camber, light to three times nominal loads, a lifted axle, in one array call."""
    from eps_sim.models.ops import ARRAY
    tyre = MagicFormulaAxleTyre(shipped)
    on_arrays = MagicFormulaAxleTyre(shipped)
    on_arrays._ops = ARRAY        # what array_copy does to the tyre of a sweep's variants
    cases = [(alpha, load, camber) for alpha in (0.0, 1e-4, -0.03, 0.12, -0.4, 1.2, math.pi / 2, -3.0)
             for load in (9000.0, 2500.0, 30000.0, 0.0, -100.0) for camber in (0.0, 0.04, -0.3)]
    alphas, loads, cambers = (np.array(column) for column in zip(*cases))
    fy, mz = on_arrays.lateral(alphas, loads, cambers)
    for i, case in enumerate(cases):
        assert (fy[i], mz[i]) == pytest.approx(tyre.lateral(*case), rel=1e-12, abs=1e-9), case
    assert np.all(fy[loads <= 0.0] == 0.0) and np.all(mz[loads <= 0.0] == 0.0)


# -------------------------------------------------------------------- coefficient file errors


def write_modified(tmp_path: Path, edit) -> Path:
    data = yaml.safe_load(MF_FILE.read_text())
    edit(data)
    path = tmp_path / "bad_tyre.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _delete_pdy1(d: dict) -> None:
    del d["lateral"]["PDY1"]


@pytest.mark.parametrize("edit, key", [
    (_delete_pdy1, "lateral.PDY1"),
    (lambda d: d["lateral"].update(PDY9=1.0), "lateral.PDY9"),
    (lambda d: d["lateral"].update(PKY1="-14.95 per rad"), "lateral.PKY1"),
    (lambda d: d["aligning"].update(QBZ1=float("nan")), "aligning.QBZ1"),
    (lambda d: d["vertical"].update(FNOMIN=0.0), "vertical.FNOMIN"),
    (lambda d: d["dimension"].update(UNLOADED_RADIUS={"value": -0.3, "unit": "m"}), "dimension.UNLOADED_RADIUS"),
    (lambda d: d["lateral"].update(PDY1=0.0), "lateral"),        # (PDY1 < 0 is read: see the .tir tests)
    (lambda d: d["lateral"].update(PCY1=0.0), "lateral.PCY1"),
    (lambda d: d["lateral"].update(PKY1=14.95), "lateral.PKY1"),  # wrong (non-ISO) sign
    (lambda d: d["vertical"].update(FNOMIN={"value": 4.0, "unit": "kN"}), "vertical.FNOMIN"),
    (lambda d: d.update(format="eps_sim/vehicle/1"), "format"),
])
def test_bad_coefficient_files_name_file_and_key(tmp_path: Path, edit, key: str) -> None:
    path = write_modified(tmp_path, edit)
    with pytest.raises(ParameterError, match=re.escape(f"{path}: {key}: ")) as info:
        load_magic_formula(path)
    assert info.value.key == key
    assert str(path) in str(info.value) and key in str(info.value)


def test_nan_written_as_yaml_nan_is_refused(tmp_path: Path) -> None:
    text = MF_FILE.read_text().replace("  PEY2: -0.537", "  PEY2: .nan")
    path = tmp_path / "nan_tyre.yaml"
    path.write_text(text)
    with pytest.raises(ParameterError, match=r"lateral\.PEY2: not finite"):
        load_magic_formula(path)


def test_missing_file_is_a_parameter_error(tmp_path: Path) -> None:
    with pytest.raises(ParameterError, match="no such file"):
        load_magic_formula(tmp_path / "none.yaml")


# ------------------------------------------------------------------------------ .tir reader


def write_tir(coefficients: MagicFormulaCoefficients, path: Path, fittyp: object = 6) -> None:
    sections = {"DIMENSION": coefficients.dimension, "VERTICAL": coefficients.vertical,
                "SCALING_COEFFICIENTS": coefficients.scaling, "LATERAL_COEFFICIENTS": coefficients.lateral,
                "ALIGNING_COEFFICIENTS": coefficients.aligning}
    version = [f"FITTYP = {fittyp}   $Magic Formula version"] if fittyp is not None else []
    lines = ["[MDI_HEADER]", "FILE_TYPE ='tir'", "$---------------------------------model", "[MODEL]", *version,
             "TYRESIDE = 'LEFT'", "[SHAPE]", "{radial width}", " 1.0    0.0"]
    for name, block in sections.items():
        lines.append(f"$------------------------------------------------{name.lower()}")
        lines.append(f"[{name}]")
        for field in dataclasses.fields(block):
            lines.append(f"{field.name:<24} = {getattr(block, field.name)!r:<20} $ {field.name} comment")
        lines.append("PTY1                     = 2.1439    $not used by pure lateral slip")
    path.write_text("\n".join(lines) + "\n")


def test_read_tir_round_trip(tmp_path: Path, shipped: MagicFormulaCoefficients) -> None:
    path = tmp_path / "example.tir"
    write_tir(shipped, path)
    read = read_tir(path)
    for part in ("dimension", "vertical", "scaling", "lateral", "aligning"):
        assert getattr(read, part) == getattr(shipped, part)
    assert read.name == "example"


@pytest.mark.parametrize("fittyp", [6, 21, None], ids=["FITTYP 6", "FITTYP 21", "no FITTYP"])
def test_read_tir_reads_an_mf52_file_by_its_fittyp_or_without_one(tmp_path: Path, shipped: MagicFormulaCoefficients,
                                                                   fittyp) -> None:
    path = tmp_path / "mf52.tir"
    write_tir(shipped, path, fittyp=fittyp)
    assert read_tir(path).lateral == shipped.lateral


@pytest.mark.parametrize("fittyp, shown", [(52, "52"), (0, "0"), (5, "5"), ("'PAC2002'", "'PAC2002'")])
def test_read_tir_refuses_an_unknown_fittyp_naming_it(tmp_path: Path, shipped: MagicFormulaCoefficients,
                                                       fittyp, shown) -> None:
    """MFeval knows 6 and 21 (MF 5.2), 61 and 62 (MF 6.x); any other value: which equations apply is unknown."""
    path = tmp_path / "unknown.tir"
    write_tir(shipped, path, fittyp=fittyp)
    with pytest.raises(ParameterError, match=re.escape(f"{path}: MODEL.FITTYP: FITTYP {shown} is not a Magic Formula "
                                                       "this reader implements (MF 5.2: FITTYP 6 or 21, and MF 6.1")):
        read_tir(path)


def test_read_tir_refuses_other_mf6_files_an_mf52_set_called_mf61_and_bad_values(
        tmp_path: Path, shipped: MagicFormulaCoefficients) -> None:
    path = tmp_path / "mf62.tir"
    write_tir(shipped, path, fittyp=62)
    with pytest.raises(ParameterError, match=re.escape(f"{path}: MODEL.FITTYP: FITTYP 62 is not a Magic Formula")):
        read_tir(path)
    path = tmp_path / "mf61.tir"       # MF 6.1 reads its own sections (test_tyres_mf61.py): an MF 5.2 set lacks them
    write_tir(shipped, path, fittyp=61)
    with pytest.raises(ParameterError, match=re.escape(f"{path}: OPERATING_CONDITIONS.INFLPRES: missing")):
        read_tir(path)
    bad = tmp_path / "bad.tir"
    write_tir(shipped, bad)
    bad.write_text(bad.read_text().replace("PCY1                     = 1.193", "PCY1                     = 'x'"))
    with pytest.raises(ParameterError, match=re.escape(f"{bad}: LATERAL_COEFFICIENTS.PCY1: not a number: 'x'")) as info:
        read_tir(bad)
    assert info.value.key == "LATERAL_COEFFICIENTS.PCY1" and str(bad) in str(info.value)


def _tir_with(shipped: MagicFormulaCoefficients, path: Path, **lateral: float) -> Path:
    """A .tir of ``shipped`` with these [LATERAL_COEFFICIENTS] entries written as given."""
    write_tir(shipped, path)
    lines = []
    for line in path.read_text().splitlines():
        name = line.split("=")[0].strip()
        lines.append(f"{name:<24} = {lateral[name]!r}" if name in lateral and "=" in line else line)
    path.write_text("\n".join(lines) + "\n")
    return path


def test_a_tir_that_prints_mu_y_negative_is_the_same_tyre(tmp_path: Path, shipped: MagicFormulaCoefficients) -> None:
    """PDY1 < 0 with PDY2 of the opposite sense, as Pacejka's Table A3.1 prints them: D_y -> -D_y
    leaves F_y0 unchanged (B_y = K_y/(C_y D_y) flips with it: D sin(C atan(B a)) is even in the pair),
    so the file reads as mu_y = -(PDY1 + PDY2 df_z), the positive form; PDY1 = 0 is refused."""
    lat = shipped.lateral
    read = read_tir(_tir_with(shipped, tmp_path / "negative.tir", PDY1=-lat.PDY1, PDY2=-lat.PDY2))
    assert (read.lateral.PDY1, read.lateral.PDY2) == (lat.PDY1, lat.PDY2) and read.lateral == lat
    plain, flipped = MagicFormulaAxleTyre(shipped), MagicFormulaAxleTyre(read)
    for alpha in (-0.2, -0.03, 0.0, 0.01, 0.08, 0.3):
        for load in (5000.0, 8000.0, 13000.0):
            assert flipped.lateral(alpha, load, 0.01) == plain.lateral(alpha, load, 0.01)
    # the invariance itself, on the formula's core: D sin(C atan(B alpha)), B = K / (C D)
    c, k, alpha = lat.PCY1, -15.0 * 4000.0, 0.05
    core = lambda d: d * math.sin(c * math.atan(k / (c * d) * alpha))   # noqa: E731
    assert core(-lat.PDY1 * 4000.0) == pytest.approx(core(lat.PDY1 * 4000.0), rel=1e-14)
    with pytest.raises(ParameterError, match="PDY1 must not be 0"):
        read_tir(_tir_with(shipped, tmp_path / "zero.tir", PDY1=0.0))


# ------------------------------------------------------------------------------ make_axle_tyres


def vehicle_with(model: str, **tyre_changes):
    vehicle = load_vehicle(SEED000)
    return dataclasses.replace(vehicle, tyres=dataclasses.replace(vehicle.tyres, model=model, **tyre_changes))


def test_make_linear_axle_tyres_for_seed000() -> None:
    front, rear = make_axle_tyres(vehicle_with("linear"), CONFIG)
    assert isinstance(front, LinearAxleTyre) and isinstance(rear, LinearAxleTyre)
    # seed000: C_aF = C_aR = 50000 N/rad, C_g = 5000 N/rad, t_p = 0.025 m
    assert front.lateral(0.01, 5000.0, 0.02) == pytest.approx((500.0 + 100.0, -0.025 * 500.0))
    assert rear.cornering_stiffness(4700.0) == 50000.0


def test_make_brush_axle_tyres_for_seed000() -> None:
    front, rear = make_axle_tyres(vehicle_with("brush"), CONFIG)
    assert isinstance(front, BrushAxleTyre) and isinstance(rear, BrushAxleTyre)
    fy, mz = front.lateral(1e-4, 5100.0)
    assert fy == pytest.approx(50000.0 * 1e-4, rel=1e-3)
    assert mz == pytest.approx(-(0.075 / 3.0) * 50000.0 * 1e-4, rel=1e-3)
    assert rear.lateral(math.radians(40.0), 4700.0) == (1.0 * 4700.0, 0.0)  # mu = 1


def test_make_magic_formula_axle_tyres_for_seed000(tmp_path: Path, shipped: MagicFormulaCoefficients) -> None:
    front, rear = make_axle_tyres(vehicle_with("magic_formula"), CONFIG)
    assert isinstance(front, MagicFormulaAxleTyre) and isinstance(rear, MagicFormulaAxleTyre)
    assert front.coefficients == shipped
    reference = MagicFormulaAxleTyre(shipped)
    assert front.lateral(0.05, 5100.0, 0.01) == reference.lateral(0.05, 5100.0, 0.01)
    # an absolute path is used as it is; a .tir file is read with the .tir reader
    tir = tmp_path / "mine.tir"
    write_tir(shipped, tir)
    front, _ = make_axle_tyres(vehicle_with("magic_formula", magic_formula_file=str(tir)), CONFIG)
    assert front.lateral(0.05, 5100.0) == reference.lateral(0.05, 5100.0)
    with pytest.raises(ParameterError, match="no such file"):
        make_axle_tyres(vehicle_with("magic_formula", magic_formula_file="tyres/none.yaml"), CONFIG)


# ------------------------------------------------------------------------------ simple B, C, D, E Magic Formula
SIMPLE = {"B": 10.0, "C": 1.9, "D": 1.0, "E": 0.97}     # Pacejka's dry-tarmac example set (2006, §4.3.1)


def test_simple_magic_formula_is_the_four_coefficient_formula() -> None:
    from eps_sim.models.tyres import SimpleMagicFormulaAxleTyre
    tyre = SimpleMagicFormulaAxleTyre(**SIMPLE, camber_stiffness=2000.0, pneumatic_trail=0.04)
    load = 8000.0
    for alpha in (-0.3, -0.05, 0.0, 0.02, 0.1, 0.6):
        x = 10.0 * alpha
        fy = 1.0 * load * math.sin(1.9 * math.atan(x - 0.97 * (x - math.atan(x))))
        assert tyre.lateral(alpha, load) == (fy, -0.04 * fy)
    assert tyre.lateral(0.01, load, 0.02)[0] == pytest.approx(tyre.lateral(0.01, load)[0] + 2000.0 * 0.02, rel=1e-15)
    # cornering stiffness B C D F_z (the derivative at 0) and peak D F_z
    h = 1e-7
    assert (tyre.lateral(h, load)[0] - tyre.lateral(-h, load)[0]) / (2 * h) == pytest.approx(10 * 1.9 * load, rel=1e-9)
    assert tyre.cornering_stiffness(load) == 10 * 1.9 * 1.0 * load
    peak = max(tyre.lateral(a, load)[0] for a in grid(0.0, 0.6, 6001))
    assert peak == pytest.approx(1.0 * load, rel=1e-6)
    assert tyre.lateral(0.1, 0.0) == (0.0, 0.0) and tyre.lateral(0.1, -10.0) == (0.0, 0.0)


def simple_mf_vehicle(tmp_path: Path, **front) -> Path:
    data = read_yaml(SEED000)
    data["tyres"].update(model="simple_magic_formula", front_simple_magic_formula={**SIMPLE, **front},
                         rear_simple_magic_formula=dict(SIMPLE))
    path = tmp_path / "car.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_a_vehicle_with_simple_magic_formula_tyres_builds_them_from_its_file(tmp_path: Path) -> None:
    from eps_sim.models.tyres import SimpleMagicFormulaAxleTyre
    vehicle = load_vehicle(simple_mf_vehicle(tmp_path, D=0.9))
    front, rear = make_axle_tyres(vehicle, CONFIG)
    assert isinstance(front, SimpleMagicFormulaAxleTyre) and (front.D, rear.D) == (0.9, 1.0)


@pytest.mark.parametrize("edit, key, why", [
    ({"C": 2.5}, "tyres.front_simple_magic_formula.C", "must be < 2"),
    ({"E": 1.2}, "tyres.front_simple_magic_formula.E", "must be <= 1"),
    ({"B": {"value": 10.0, "unit": "1/deg"}}, "tyres.front_simple_magic_formula.B", "unit"),
    ({"F": 1.0}, "tyres.front_simple_magic_formula.F", "unknown key"),
])
def test_a_bad_simple_magic_formula_coefficient_names_file_and_key(tmp_path: Path, edit, key, why) -> None:
    path = simple_mf_vehicle(tmp_path, **edit)
    with pytest.raises(ParameterError, match=re.escape(f"{path}: {key}: ") + ".*" + re.escape(why)) as info:
        load_vehicle(path)
    assert info.value.key == key and why in info.value.reason and str(path) in str(info.value), info.value


def test_simple_magic_formula_without_its_coefficients_is_refused(tmp_path: Path) -> None:
    data = read_yaml(SEED000)
    data["tyres"]["model"] = "simple_magic_formula"
    path = tmp_path / "car.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    with pytest.raises(ParameterError, match="needs front_simple_magic_formula and rear_simple_magic_formula"):
        load_vehicle(path)


# ------------------------------------------------------------------ stiffness per tyre or per axle
def per_tyre_vehicle(tmp_path: Path, per: str = "tyre") -> Path:
    """The seed-000 car with its cornering and camber stiffnesses given per tyre (half the axle values)."""
    seed = (REPO / "config" / "vehicles" / "seed000_luo2020.yaml").read_text(encoding="utf-8")
    text = (seed.replace("  model: linear\n", f"  model: linear\n  per: {per}\n", 1)
            .replace("value: 50000.0, unit: N/rad", "value: 25000.0, unit: N/rad")
            .replace("value: 5000.0, unit: N/rad", "value: 2500.0, unit: N/rad"))
    assert text.count("25000.0") == 2 and text.count("2500.0, unit") == 2
    path = tmp_path / "vehicles" / "per_tyre.yaml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return path


def test_stiffnesses_given_per_tyre_are_the_axles_halves_and_drive_the_same_car(tmp_path, seed000):
    from eps_sim.batch.engine import BatchEngine
    from eps_sim.scenario import load_scenario
    per_tyre = load_vehicle(per_tyre_vehicle(tmp_path))
    assert per_tyre.tyres == seed000.tyres and per_tyre.tyres.per == "axle"     # converted once, to per axle
    assert per_tyre.tyres.front_cornering_stiffness == 50000.0 and per_tyre.tyres.rear_camber_stiffness == 5000.0
    assert dataclasses.replace(per_tyre.tyres, model="brush").front_cornering_stiffness == 50000.0   # not twice
    scenario_text = (REPO / "config" / "scenarios" / "step_steer.yaml").read_text(encoding="utf-8")
    (tmp_path / "step.yaml").write_text(scenario_text.replace("vehicle: vehicles/seed000_luo2020.yaml",
                                                              "vehicle: vehicles/per_tyre.yaml"), encoding="utf-8")
    (tmp_path / "controllers").symlink_to(REPO / "config" / "controllers")
    got = BatchEngine(load_scenario(tmp_path / "step.yaml")).run()
    expected = BatchEngine(load_scenario(REPO / "config" / "scenarios" / "step_steer.yaml")).run()
    for name, values in expected.signals.items():
        assert np.array_equal(got.signals[name], values, equal_nan=True), name   # bit for bit


def test_an_override_of_a_per_tyre_file_is_per_tyre(tmp_path):
    from eps_sim.scenario import load_scenario
    scenario_text = (REPO / "config" / "scenarios" / "step_steer.yaml").read_text(encoding="utf-8")
    per_tyre_vehicle(tmp_path)
    (tmp_path / "step.yaml").write_text(scenario_text.replace("vehicle: vehicles/seed000_luo2020.yaml",
                                                              "vehicle: vehicles/per_tyre.yaml"), encoding="utf-8")
    (tmp_path / "controllers").symlink_to(REPO / "config" / "controllers")
    override = {"vehicle.tyres.front_cornering_stiffness": 30000.0}
    assert load_scenario(tmp_path / "step.yaml", override).vehicle.tyres.front_cornering_stiffness == 60000.0
    seed_scenario = REPO / "config" / "scenarios" / "step_steer.yaml"
    assert load_scenario(seed_scenario, override).vehicle.tyres.front_cornering_stiffness == 30000.0


def test_a_stiffness_basis_other_than_tyre_or_axle_is_one_clear_error(tmp_path):
    with pytest.raises(ParameterError, match=r"per_tyre\.yaml: tyres\.per.*(axle|tyre)"):
        load_vehicle(per_tyre_vehicle(tmp_path, per="wheel"))


# ------------------------------------------------------- MF 5.2 longitudinal and combined slip

#: Longitudinal and combined-slip coefficients for the tests of the MF 5.2 path: MFeval's sample MF 6.1 tyre's
#: (test/data/tyres/MagicFormula61_Parameters.tir) without its 6.1-only terms; not a published MF 5.2 set, so
#: the checks below are the equations' own closed forms.
LONGITUDINAL_52 = dict(PCX1=1.5482, PDX1=1.1632, PDX2=-0.11154, PDX3=0.94173, PEX1=0.27, PEX2=0.011693, PEX3=0.053303,
                       PEX4=0.59223, PKX1=32.9102, PKX2=12.7911, PKX3=-0.11254, PHX1=-0.0017527, PHX2=0.00068824,
                       PVX1=0.068079, PVX2=0.0023429, RBX1=18.3369, RBX2=18.2559, RCX1=0.96372, REX1=-1.2699,
                       REX2=-0.14323, RHX1=0.0037359)
COMBINED_52 = dict(RBY1=25.972, RBY2=-16.0345, RBY3=-0.012821, RCY1=0.93848, REY1=0.47225, REY2=0.089042,
                   RHY1=-0.0062355, RHY2=0.0044985, RVY1=0.013748, RVY2=0.012074, RVY3=0.47896, RVY4=-97.0538,
                   RVY5=-1.7992, RVY6=-27.5155)


@pytest.fixture(scope="module")
def combined_52(tmp_path_factory) -> MagicFormulaAxleTyre:
    """The shipped MF 5.2 file with the longitudinal and combined-slip sections added (through its loader)."""
    data = yaml.safe_load(MF_FILE.read_text())
    data.update(longitudinal=dict(LONGITUDINAL_52), combined=dict(COMBINED_52))
    path = tmp_path_factory.mktemp("mf52") / "combined.yaml"
    path.write_text(yaml.safe_dump(data))
    return MagicFormulaAxleTyre(load_magic_formula(path))


def test_mf52_pure_longitudinal_slip_has_its_closed_form_shift_slope_and_peak(combined_52) -> None:
    """At alpha = 0 (G_xa = 1): F_x0(-S_Hx) = S_Vx, dF_x0/dkappa there = K_xk = B_x C_x D_x (4.E15-16), and the
    peak over kappa is D_x + S_Vx = mu_x F_z + S_Vx (4.E12)."""
    lon, fz = combined_52.coefficients.longitudinal, 4000.0
    dfz = (fz - 4000.0) / 4000.0
    shift_h, shift_v = lon.PHX1 + lon.PHX2 * dfz, fz * (lon.PVX1 + lon.PVX2 * dfz)
    fx = lambda kappa: combined_52.tyre_combined(0.0, kappa, fz, 0.0)["Fx"]   # noqa: E731
    assert fx(-shift_h) == pytest.approx(shift_v, abs=1e-9)
    stiffness = fz * lon.PKX1                                           # K_xk at df_z = 0
    h = 1e-7
    assert (fx(-shift_h + h) - fx(-shift_h - h)) / (2 * h) == pytest.approx(stiffness, rel=1e-6)
    kappas = np.linspace(0.0, 0.5, 20001)
    assert max(fx(k) for k in kappas) == pytest.approx(lon.PDX1 * fz + shift_v, rel=1e-7)


def test_mf52_combined_slip_is_pure_lateral_at_zero_slip_and_takes_side_force_when_braking(combined_52) -> None:
    """kappa = 0: G_yk = 1 and S_Vyk = 0, so F_y is the pure F_y0 exactly; braking at the slip of a commanded
    force gives that force and less side force; the axle form through the vehicle's signs."""
    fz = 4000.0
    for alpha in (0.02, -0.1, 0.2):
        pure = combined_52.lateral(-alpha, 2 * fz, 0.0)[0] / 2          # eps_sim signs: alpha_iso = -slip
        assert combined_52.tyre_combined(alpha, 0.0, fz, 0.0)["Fy"] == pure
        most = combined_52.tyre_combined(alpha, combined_52.longitudinal_slip_for(-1e6, alpha, fz, 0.0), fz, 0.0)["Fx"]
        kappa = combined_52.longitudinal_slip_for(0.6 * most, alpha, fz, 0.0)     # 60 % of what it can brake
        braked = combined_52.tyre_combined(alpha, kappa, fz, 0.0)
        assert braked["Fx"] == pytest.approx(0.6 * most, abs=1e-6) and abs(braked["Fy"]) < abs(pure)
    fy, mz, fx = combined_52.combined(0.05, 2 * fz, 0.0, -5000.0)
    assert fx == pytest.approx(-5000.0, abs=1e-5) and 0.0 < fy < combined_52.lateral(0.05, 2 * fz, 0.0)[0]


def test_an_mf52_file_with_longitudinal_coefficients_but_no_combined_ones_is_one_error(tmp_path: Path) -> None:
    data = yaml.safe_load(MF_FILE.read_text())
    data["longitudinal"] = dict(LONGITUDINAL_52)
    path = tmp_path / "half.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ParameterError, match="combined slip needs .LONGITUDINAL_COEFFICIENTS. and the RBY1"):
        load_magic_formula(path)
