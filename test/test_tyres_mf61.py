"""The Magic Formula 6.1 tyre (eps_sim.models.tyres.magic_formula_61) against published reference values.

The tyre is MFeval's MF-Tyre 6.1 sample file (test/data/tyres/MagicFormula61_Parameters.tir); the
expected values are MFeval.jl's (useMode 221: combined slip, here at zero longitudinal slip, where it
is pure side slip) at random loads, slip angles, inclinations and pressures
(test/data/tyres/mfeval61_reference.json, the kappa = 0 points of the set its header names), not
numbers of the code under test. Through the public interface too: a vehicle file naming the .tir, the
batch engine, the linear bicycle of the tyre's cornering stiffness.
"""
from __future__ import annotations

import dataclasses
import json
import math
import re
import shutil
from pathlib import Path

import pytest
import yaml

from eps_sim.batch.engine import BatchEngine
from eps_sim.models.tyres import (MagicFormula61AxleTyre, MagicFormula61Coefficients, load_magic_formula,
                                  magic_formula_axle_tyre, read_tir)
from eps_sim.params import ParameterError
from eps_sim.scenario import load_scenario
from helpers import DATA

TYRES = DATA / "tyres"
TIR = TYRES / "MagicFormula61_Parameters.tir"
REFERENCE = json.loads((TYRES / "mfeval61_reference.json").read_text())
POINTS = REFERENCE["points"]


@pytest.fixture(scope="module")
def sample() -> MagicFormula61Coefficients:
    return read_tir(TIR)


def at_pressure(coefficients: MagicFormula61Coefficients, pressure: float) -> MagicFormula61AxleTyre:
    """The tyre run at ``pressure`` (its file's INFLPRES)."""
    operating = dataclasses.replace(coefficients.operating, INFLPRES=pressure)
    return MagicFormula61AxleTyre(dataclasses.replace(coefficients, operating=operating))


def worst_error(sample, quantity: str, transform=lambda point, ours: ours) -> tuple[float, dict]:
    """The largest |ours - reference| of ``quantity`` over the points, relative to the largest
    |reference|, and the point where it is."""
    peak = max(abs(p[quantity]) for p in POINTS)
    worst, where = 0.0, POINTS[0]
    for point in POINTS:
        ours = at_pressure(sample, point["pressure"]).tyre(point["alpha"], point["fz"], point["gamma"])[quantity]
        error = abs(transform(point, ours) - point[quantity]) / peak
        if error > worst:
            worst, where = error, point
    return worst, where


def test_the_reference_set_covers_load_slip_camber_and_pressure() -> None:
    assert len(POINTS) >= 150
    assert sum(p["gamma"] != 0.0 for p in POINTS) >= 50 and sum(abs(p["alpha"]) > 0.2 for p in POINTS) >= 10
    loads, pressures = [p["fz"] for p in POINTS], [p["pressure"] for p in POINTS]
    assert min(loads) < 2000.0 < 11000.0 < max(loads) and min(pressures) < 2.2e5 < 3.0e5 < max(pressures)


@pytest.mark.parametrize("quantity, tolerance", [("Fy", 1e-9), ("Kya", 1e-12), ("muy", 1e-12),
                                                 ("t", 1e-6)])  # t: MFeval's cos'(alpha) = V_cx / (V_c + 1e-6)
def test_lateral_force_stiffness_friction_and_trail_are_mfevals(sample, quantity: str, tolerance: float) -> None:
    worst, where = worst_error(sample, quantity)
    assert worst < tolerance, (quantity, worst, where)


def test_residual_torque_is_mfevals_but_for_its_cos_of_tan_alpha(sample) -> None:
    """M_zr: MFeval multiplies D_r cos(atan(B_r alpha_r)) by cos(tan alpha) where the book (4.E47 with
    4.E6) and this model have cos'(alpha) = V_cx / V_c = cos(alpha); with that one factor exchanged the
    two agree, and without it they differ by up to 0.4 % at 0.33 rad of slip (docs/MODEL.md §2.5)."""
    exchanged = lambda point, ours: ours * math.cos(math.tan(point["alpha"])) / math.cos(point["alpha"])  # noqa: E731
    worst, where = worst_error(sample, "Mzr", exchanged)
    assert worst < 1e-6, (worst, where)
    as_is, _ = worst_error(sample, "Mzr")
    assert 1e-5 < as_is < 1e-4          # the difference is real, and small against the peak |M_zr| of 58 N*m


def test_aligning_moment_is_mfevals_to_1e_5_of_its_peak(sample) -> None:
    worst, where = worst_error(sample, "Mz")
    assert worst < 1e-5, (worst, where)


def test_the_trail_acts_on_the_uncambered_lateral_force(sample) -> None:
    """M_z = -t F'_y + M_zr with F'_y the force at zero inclination (4.E74), on every cambered point."""
    for point in (p for p in POINTS if p["gamma"] != 0.0):
        tyre = at_pressure(sample, point["pressure"])
        out = tyre.tyre(point["alpha"], point["fz"], point["gamma"])
        uncambered = tyre.tyre(point["alpha"], point["fz"], 0.0)["Fy"]
        assert out["Mz"] == pytest.approx(-out["t"] * uncambered + out["Mzr"], rel=1e-12, abs=1e-9)
        assert (point["Mzr"] - point["Mz"]) / point["t"] == pytest.approx(uncambered, rel=1e-6)


def test_an_axle_is_two_tyres_in_eps_sims_signs(sample) -> None:
    """lateral(alpha, F_z, gamma) = 2 x the ISO tyre at (-alpha, F_z/2, -gamma) (magic_formula.py signs)."""
    axle = MagicFormula61AxleTyre(sample)
    for alpha, load, camber in ((0.05, 9000.0, 0.0), (-0.12, 13000.0, 0.03), (0.2, 4000.0, -0.05)):
        tyre = axle.tyre(-alpha, load / 2.0, -camber)
        assert axle.lateral(alpha, load, camber) == (2.0 * tyre["Fy"], 2.0 * tyre["Mz"])
    fy, mz = axle.lateral(0.05, 9000.0)
    assert fy > 0.0 and mz < 0.0                     # a left slip pushes left; the moment restores
    assert axle.lateral(0.05, 0.0) == (0.0, 0.0)     # a lifted axle


@pytest.mark.parametrize("load", [3000.0, 9000.0, 16000.0])
def test_cornering_stiffness_is_the_slope_at_zero_slip(sample, load: float) -> None:
    axle = MagicFormula61AxleTyre(sample)
    h = 1e-6                     # a central difference: its error, h^2/6 of the third derivative, ~1e-10 here
    slope = (axle.lateral(h, load)[0] - axle.lateral(-h, load)[0]) / (2.0 * h)
    assert axle.cornering_stiffness(load) == pytest.approx(slope, rel=1e-9)
    # without shifts it is -2 K_ya at F_z/2 (the reference's Kya is the ISO tyre's, negative)
    assert axle.cornering_stiffness(load) == pytest.approx(-2.0 * axle.tyre(0.0, load / 2.0, 0.0)["Kya"], rel=2e-3)


def test_pressure_changes_the_tyre_as_the_file_says(sample) -> None:
    """dp_i enters K_ya by (1 + PPY1 dp_i) and the peak-load location by (1 + PPY2 dp_i): at the rated
    load a 20 % higher pressure changes the cornering stiffness as the closed form of 4.E25 says."""
    lat, nominal = sample.lateral, sample.vertical.FNOMIN
    def k_ya(dpi: float) -> float:
        return lat.PKY1 * nominal * (1 + lat.PPY1 * dpi) * math.sin(lat.PKY4 * math.atan(1.0 / (lat.PKY2 * (1 + lat.PPY2 * dpi))))
    base = at_pressure(sample, sample.operating.NOMPRES).tyre(0.0, nominal, 0.0)["Kya"]
    high = at_pressure(sample, 1.2 * sample.operating.NOMPRES).tyre(0.0, nominal, 0.0)["Kya"]
    assert (base, high) == (pytest.approx(k_ya(0.0), rel=1e-14), pytest.approx(k_ya(0.2), rel=1e-14))
    assert high != base


def test_a_yaml_mirror_is_the_same_tyre(sample, tmp_path: Path) -> None:
    sections = {"dimension": sample.dimension, "operating": sample.operating, "vertical": sample.vertical,
                "scaling": sample.scaling, "lateral": sample.lateral, "aligning": sample.aligning}
    data = {"format": "eps_sim/magic_formula_61/1", "name": "mirror",
            **{name: dataclasses.asdict(block) for name, block in sections.items()}}
    path = tmp_path / "mirror.yaml"
    path.write_text(yaml.safe_dump(data))
    mirror = load_magic_formula(path)
    assert isinstance(mirror, MagicFormula61Coefficients)
    assert magic_formula_axle_tyre(mirror).lateral(0.07, 8000.0, 0.02) == \
        magic_formula_axle_tyre(sample).lateral(0.07, 8000.0, 0.02)


def _tir_without(path: Path, name: str) -> Path:
    lines = [line for line in TIR.read_text().splitlines() if line.split("=")[0].strip() != name]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize("name, key", [("PKY4", "LATERAL_COEFFICIENTS.PKY4"), ("NOMPRES", "OPERATING_CONDITIONS.NOMPRES"),
                                       ("QDZ10", "ALIGNING_COEFFICIENTS.QDZ10"), ("PPY1", "LATERAL_COEFFICIENTS.PPY1")])
def test_an_mf61_file_without_one_of_its_coefficients_is_one_error(tmp_path: Path, name: str, key: str) -> None:
    path = _tir_without(tmp_path / "short.tir", name)
    with pytest.raises(ParameterError, match=f"{key}: missing") as caught:
        read_tir(path)
    assert caught.value.key == key and str(path) in str(caught.value)


def test_a_coefficient_given_twice_in_its_section_is_one_error_naming_both_lines(tmp_path: Path) -> None:
    """A section repeated further down (or a line pasted twice) would leave the reader to pick one value."""
    text = TIR.read_text()
    path = tmp_path / "twice.tir"
    path.write_text(text + "[LATERAL_COEFFICIENTS]\nPKY1                     = -20.0\n")
    first = next(i for i, line in enumerate(text.splitlines(), start=1) if line.startswith("PKY1 "))
    last = len(text.splitlines()) + 2
    with pytest.raises(ParameterError, match=re.escape(f"{path}: LATERAL_COEFFICIENTS.PKY1: given twice "
                                                       f"(lines {first} and {last})")):
        read_tir(path)
    elsewhere = tmp_path / "elsewhere.tir"     # the same name in another section is another entry
    elsewhere.write_text(text + "[USER_NOTES]\nPKY1                     = -20.0\n")
    assert read_tir(elsewhere).lateral == read_tir(TIR).lateral


def test_an_mf62_file_is_refused_naming_fittyp(tmp_path: Path) -> None:
    path = tmp_path / "mf62.tir"
    path.write_text(TIR.read_text().replace("FITTYP                   = 61", "FITTYP                   = 62"))
    with pytest.raises(ParameterError, match=r"MODEL\.FITTYP: FITTYP 62 is not a Magic Formula this reader "
                                             r"implements \(MF 5\.2: FITTYP 6 or 21, and MF 6\.1: FITTYP 61\)"):
        read_tir(path)


def test_a_car_on_the_mf61_tyre_steers_as_the_linear_bicycle_of_its_cornering_stiffness(tmp_path: Path) -> None:
    """Through the vehicle file (the .tir named relative to it) and the batch engine: the nonlinear
    bicycle on the MF 6.1 tyre, steered by +-0.002 rad at the road wheels, has the steady yaw gain of the
    linear bicycle whose axle stiffnesses are the tyre's at the static axle loads (the +- pair cancels
    the tyre's ply-steer and conicity drift)."""
    config = DATA.parents[1] / "config"
    car = yaml.safe_load((config / "vehicles" / "seed000_luo2020.yaml").read_text())
    car["tyres"]["model"] = "magic_formula"
    car["tyres"]["magic_formula_file"] = "tyres/sample61.tir"
    (tmp_path / "tyres").mkdir()
    shutil.copy(TIR, tmp_path / "tyres" / "sample61.tir")
    (tmp_path / "car.yaml").write_text(yaml.safe_dump(car, sort_keys=False))
    yaw_rate = {}
    for amplitude in (0.002, -0.002):
        data = yaml.safe_load((DATA / "short_road_wheel_step.yaml").read_text())
        data.update(vehicle=str(tmp_path / "car.yaml"), controller="none", timing={"dt": 0.001, "duration": 6.0},
                    model={"dof": "bicycle", "linear": False, "tyre_model": "magic_formula"})
        data["driver"]["manoeuvre"]["amplitude"] = amplitude
        path = tmp_path / f"scenario_{amplitude}.yaml"
        path.write_text(yaml.safe_dump(data, sort_keys=False))
        scenario = load_scenario(path)
        yaw_rate[amplitude] = BatchEngine(scenario).run()["vehicle.r"][-1]
    body = scenario.vehicle.body
    front, rear = (MagicFormula61AxleTyre(read_tir(TIR)).cornering_stiffness(load) for load in body.static_axle_loads())
    a, b, l, u = body.cg_to_front_axle, body.cg_to_rear_axle, body.wheelbase, data["driver"]["speed"]["value"]
    k_us = body.mass / l * (b / front - a / rear)
    gain = (yaw_rate[0.002] - yaw_rate[-0.002]) / 0.004
    assert gain == pytest.approx(u / (l + k_us * u * u), rel=2e-3)


def test_on_arrays_of_variants_the_tyre_is_its_float_form_element_by_element() -> None:
    """One statement for floats and arrays (eps_sim.batch.variants): small and large slip past the peak,
    both signs, camber (F'_y at gamma = 0 evaluated again) and none (the shortcut), light to four times
    nominal loads, a lifted axle, in one array call."""
    import numpy as np

    from eps_sim.models.ops import ARRAY
    tyre = MagicFormula61AxleTyre(read_tir(TIR))
    on_arrays = MagicFormula61AxleTyre(read_tir(TIR))
    on_arrays._ops = ARRAY        # what array_copy does to the tyre of a sweep's variants
    for cambers in ((0.0,), (0.0, 0.04, -0.3)):
        cases = [(alpha, load, camber) for alpha in (0.0, 1e-4, -0.03, 0.12, -0.4, 1.2, -1.5)
                 for load in (9000.0, 2500.0, 30000.0, 0.0, -100.0) for camber in cambers]
        alphas, loads, camber_values = (np.array(column) for column in zip(*cases))
        fy, mz = on_arrays.lateral(alphas, loads, camber_values)
        for i, case in enumerate(cases):
            assert (fy[i], mz[i]) == pytest.approx(tyre.lateral(*case), rel=1e-12, abs=1e-9), case
        assert np.all(fy[loads <= 0.0] == 0.0) and np.all(mz[loads <= 0.0] == 0.0)


def test_a_sweep_of_cars_on_the_mf61_tyre_runs_as_arrays_each_variant_its_single_run(tmp_path: Path) -> None:
    import numpy as np

    from eps_sim.batch.variants import VariantEngine
    config = DATA.parents[1] / "config"
    car = yaml.safe_load((config / "vehicles" / "seed000_luo2020.yaml").read_text())
    car["tyres"]["magic_formula_file"] = str(TIR)
    (tmp_path / "car.yaml").write_text(yaml.safe_dump(car, sort_keys=False))
    data = yaml.safe_load((config / "scenarios" / "step_steer.yaml").read_text())
    data.update(vehicle=str(tmp_path / "car.yaml"), controller=str(config / "controllers" / "column_eps_default.yaml"),
                timing={"dt": 0.001, "duration": 3.0}, model={"dof": "roll3dof", "linear": False, "tyre_model": "magic_formula"})
    (tmp_path / "scenario.yaml").write_text(yaml.safe_dump(data, sort_keys=False))
    scenarios = [load_scenario(tmp_path / "scenario.yaml", {"driver.manoeuvre.amplitude": a, "vehicle.body.mass": m})
                 for a, m in ((0.5, 1200.0), (-2.0, 1500.0), (3.0, 1800.0))]
    runs = VariantEngine(scenarios).run()
    for scenario, run in zip(scenarios, runs):
        single = BatchEngine(scenario).run()
        for name, values in single.signals.items():
            scale = float(np.nanmax(np.abs(values), initial=0.0))
            assert np.allclose(run[name], values, rtol=0.0, atol=1e-12 * scale, equal_nan=True), name
    assert float(np.max(np.abs(runs[2]["vehicle.alpha_f"]))) > 0.3        # past the force peak


COMBINED = json.loads((TYRES / "mfeval61_combined_reference.json").read_text())["points"]


def test_combined_slip_forces_slip_stiffness_and_friction_are_mfevals(sample) -> None:
    """F_x = G_xa F_x0 and F_y = G_yk F_y0 + S_Vyk (Pacejka 2012, 4.E9-4.E18, 4.E50-4.E67) against MFeval.jl's
    combined-slip points: braking and driving slip to 0.4, slip angles to 0.29 rad, camber, pressure."""
    assert sum(p["kappa"] != 0.0 and p["alpha"] != 0.0 for p in COMBINED) >= 10
    assert sum(p["kappa"] != 0.0 and p["gamma"] != 0.0 for p in COMBINED) >= 5
    peak = {q: max(abs(p[q]) for p in COMBINED) for q in ("Fx", "Fy")}
    for point in COMBINED:
        ours = at_pressure(sample, point["pressure"]).tyre_combined(point["alpha"], point["kappa"], point["fz"],
                                                                    point["gamma"])
        for quantity in ("Fx", "Fy"):
            assert abs(ours[quantity] - point[quantity]) < 1e-10 * peak[quantity], (quantity, point, ours)
        assert ours["Kxk"] == pytest.approx(point["Kxk"], rel=1e-13) and ours["mux"] == pytest.approx(point["mux"], rel=1e-13)


def test_the_slip_of_a_commanded_force_gives_that_force_and_beyond_the_peak_the_peaks(sample) -> None:
    """longitudinal_slip_for inverts F_x(kappa) of combined slip: for forces up to near the peak, both signs,
    with slip angle and camber, F_x at the slip found is the force asked for; beyond the peak the tyre gives
    its peak force, no more, and the axle form shares the force among its two tyres."""
    tyre = MagicFormula61AxleTyre(sample)
    fz = 4000.0
    for alpha, gamma in ((0.0, 0.0), (0.08, 0.02), (-0.15, -0.03)):
        top = tyre.tyre_combined(alpha, tyre.longitudinal_slip_for(1e6, alpha, fz, gamma), fz, gamma)["Fx"]
        bottom = tyre.tyre_combined(alpha, tyre.longitudinal_slip_for(-1e6, alpha, fz, gamma), fz, gamma)["Fx"]
        assert 0.5 * fz < top and bottom < -0.5 * fz                  # the peaks: about mu_x F_z G_xa
        for share in (-0.95, -0.5, -0.05, 0.0, 0.3, 0.9):
            force = share * (top if share > 0 else -bottom)
            kappa = tyre.longitudinal_slip_for(force, alpha, fz, gamma)
            assert tyre.tyre_combined(alpha, kappa, fz, gamma)["Fx"] == pytest.approx(force, abs=1e-6), (alpha, force)
        assert tyre.tyre_combined(alpha, tyre.longitudinal_slip_for(3 * top, alpha, fz, gamma), fz, gamma)["Fx"] == top
    fy, mz, fx = tyre.combined(-0.08, 2 * fz, -0.02, -3000.0)           # eps_sim signs, the axle of two tyres
    single = tyre.tyre_combined(0.08, tyre.longitudinal_slip_for(-1500.0, 0.08, fz, 0.02), fz, 0.02)
    assert fx == pytest.approx(-3000.0, abs=1e-5) and fy == pytest.approx(2 * single["Fy"], rel=1e-12)
    assert abs(fy) < abs(tyre.lateral(-0.08, 2 * fz, -0.02)[0])           # braking takes lateral force
    assert tyre.combined(0.1, 0.0, 0.0, -3000.0) == (0.0, 0.0, 0.0)       # a lifted axle


def test_a_car_on_the_mf61_tyre_brakes_at_the_command_and_loses_side_force_by_its_combined_slip(tmp_path: Path) -> None:
    """Through the vehicle file and the longitudinal DOF: a straight brake at -4 m/s^2 on the MF 6.1 tyre is
    -4 m/s^2 (the tyres give the commanded force at their slip); one beyond what they pass is their peak."""
    car = yaml.safe_load((DATA.parents[1] / "config" / "vehicles" / "seed000_luo2020.yaml").read_text())
    car["tyres"].update(model="magic_formula", magic_formula_file=str(TIR))
    (tmp_path / "car.yaml").write_text(yaml.safe_dump(car, sort_keys=False))
    runs = {}
    for a in (-4.0, -30.0):
        data = yaml.safe_load((DATA / "short_longitudinal.yaml").read_text())
        data.update(vehicle=str(tmp_path / "car.yaml"), model={"dof": "bicycle", "linear": False, "tyre_model": "magic_formula"})
        data["driver"]["longitudinal"] = {"input": "acceleration", "type": "constant", "value": a}
        data["driver"]["manoeuvre"]["amplitude"] = 0.0
        path = tmp_path / f"brake_{-a:g}.yaml"
        path.write_text(yaml.safe_dump(data, sort_keys=False))
        runs[a] = BatchEngine(load_scenario(path)).run(steps=200)
    import numpy as np
    assert np.allclose(runs[-4.0]["vehicle.a_x"][1:], -4.0, rtol=0, atol=1e-7)   # the ~0.1 N drift of F_y0 aside
    assert -13.0 < runs[-30.0]["vehicle.a_x"][-1] < -9.0                        # about mu_x g (mu_x ~ 1.1)


def test_a_tir_with_longitudinal_coefficients_but_not_all_of_them_is_one_error(tmp_path: Path) -> None:
    text = TIR.read_text()
    broken = tmp_path / "no_pcx1.tir"
    broken.write_text(re.sub(r"(?m)^PCX1 .*\n", "", text))
    with pytest.raises(ParameterError, match=r"no_pcx1.tir: LONGITUDINAL_COEFFICIENTS\.PCX1: missing"):
        read_tir(broken)
    no_combined = tmp_path / "no_rby.tir"
    no_combined.write_text(re.sub(r"(?m)^R[BCEHV]Y\d .*\n", "", text))
    with pytest.raises(ParameterError, match=r"no_rby.tir: LONGITUDINAL_COEFFICIENTS: combined slip needs "
                                             r"\[LONGITUDINAL_COEFFICIENTS\] and the RBY1"):
        read_tir(no_combined)
    lateral_only = tmp_path / "lateral_only.tir"
    lateral_only.write_text(re.sub(r"(?ms)^\[LONGITUDINAL_COEFFICIENTS\].*?(?=^\$)", "",
                                   re.sub(r"(?m)^R[BCEHV]Y\d .*\n", "", text)))
    assert read_tir(lateral_only).longitudinal is None and not MagicFormula61AxleTyre(read_tir(lateral_only)).has_combined_slip
