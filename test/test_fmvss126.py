"""FMVSS 126 as one procedure (eps_sim.analysis.fmvss126): SIS -> A, the sine-with-dwell series from
1.5 A, every run judged, one verdict; `eps-sim fmvss126` exits 0 on a pass, 1 on a fail, 2 on bad input."""
from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from eps_sim.analysis.errors import AnalysisError
from eps_sim.analysis.fmvss126 import a_from_sis, run_procedure, series_multiples
from eps_sim.analysis.swd import DISPLACEMENT_LIMIT_M
from helpers import eps_sim

CONFIG = Path(__file__).resolve().parents[1] / "config"


@pytest.mark.parametrize("a_deg, expected", [
    (45.0, [1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0, 5.5, 6.0, 6.5]),          # 6.5 A = 292.5 deg <= 300
    (50.0, [1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0, 5.5, 6.0]),               # 6.5 A > 300 deg: stop at 300
    (23.4, [1.5 + 0.5 * i for i in range(21)] + [270.0 / 23.4]),               # on to 270 deg (> 6.5 A)
])
def test_the_series_runs_from_1_5_a_in_half_a_steps_to_6_5_a_or_270_deg_at_most_300(a_deg, expected):
    """S7.9.4: from 1.5 A in 0.5 A steps to 6.5 A or 270 deg, whichever is greater, never over 300 deg."""
    assert series_multiples(a_deg) == pytest.approx(expected)
    assert max(series_multiples(a_deg)) * a_deg <= 300.0 + 1e-9


def test_a_is_the_regression_angle_at_0_3_g():
    g = 9.81
    a_y = np.linspace(0.0, 0.5 * g, 500)
    angle = math.radians(10.0) + math.radians(40.0) * a_y / g + 1e-4 * np.sin(np.arange(500))   # 22 deg at 0.3 g
    assert math.degrees(a_from_sis(angle, a_y, g)) == pytest.approx(22.0, abs=0.01)
    assert math.degrees(a_from_sis(-angle, -a_y, g)) == pytest.approx(22.0, abs=0.01)           # to the right
    with pytest.raises(AnalysisError, match="never reached 0.375 g"):
        a_from_sis(angle[:300], a_y[:300], g)


#: The procedure's step here [s]: its ~46 runs a car (SIS 12 s, SWD 5.5 s each) at the cars' 1 ms took most of
#: this module's time. At 10 ms (as at 5 and 2.5 ms) each car's verdicts are those of 1 ms: A 22.5 deg for the
#: linear car (1 ms: 22.5), 23.5 for the brush-tyred one (1 ms: 23.4); the linear car passes every run (its
#: displacements within 1.1 % of 1 ms'), the brush-tyred one fails from 4 A on, yaw-rate ratios within 0.03.
STEP_S = 0.01


@pytest.fixture(scope="module")
def procedures(tmp_path_factory) -> dict:
    """The shipped linear car (step_steer.yaml) and brush-tyred car (analysis_swd.yaml) at STEP_S: the file
    and run_procedure's result of each, made once for the two tests below."""
    from eps_sim.scenario import write_variant
    directory = tmp_path_factory.mktemp("fmvss126")
    out = {}
    for car, name in (("linear", "step_steer.yaml"), ("brush", "analysis_swd.yaml")):
        path = write_variant(CONFIG / "scenarios" / name, directory, file_name=f"{car}.yaml",
                             timing={"dt": STEP_S})
        out[car] = (path, run_procedure(path))
    return out


@pytest.mark.slow
def test_the_linear_car_passes_and_the_brush_tyred_car_without_esc_fails_at_large_amplitudes(procedures):
    """The two shipped cars, each at STEP_S (module fixture ``procedures``)."""
    linear = procedures["linear"][1]
    assert linear["pass"] and linear["failed_runs"] == []
    assert linear["A_deg"] == pytest.approx(math.degrees(0.5 * sum(math.radians(v) for v in linear["sis_A_deg"].values())),
                                            abs=0.05)
    assert [r["multiple_of_A"] for r in linear["runs"][::2]] == pytest.approx(series_multiples(linear["A_deg"]))
    assert {r["direction"] for r in linear["runs"]} == {"left", "right"}
    judged = [r for r in linear["runs"] if r["multiple_of_A"] >= 5.0]
    assert judged and all(r["responsiveness_pass"] and r["lateral_displacement_1_07s_m"] >= DISPLACEMENT_LIMIT_M
                          for r in judged)
    assert all(r["responsiveness_pass"] is None for r in linear["runs"] if r["multiple_of_A"] < 5.0)
    brush = procedures["brush"][1]
    assert not brush["pass"] and brush["failed_runs"]
    first = next(r for r in brush["runs"] if not r["pass"])
    assert first["yaw_rate_ratio_1_00s"] > 0.35 or first["yaw_rate_ratio_1_75s"] > 0.20
    assert all(r["pass"] for r in brush["runs"] if r["multiple_of_A"] < first["multiple_of_A"])


def cli(*args) -> subprocess.CompletedProcess:
    return eps_sim("fmvss126", *args)


@pytest.mark.slow
def test_the_command_writes_the_result_and_exits_with_the_verdict(tmp_path, procedures):
    """The brush-tyred car at STEP_S fails: exit 1, the verdict printed, and fmvss126.json is run_procedure's
    result for the same file, figure for figure."""
    path, brush = procedures["brush"]
    done = cli(path, "--out", tmp_path)
    assert done.returncode == 1, done.stderr
    assert "verdict: FAIL" in done.stdout and "A = " in done.stdout
    result = json.loads((tmp_path / "fmvss126.json").read_text())
    assert result["pass"] is False and len(result["runs"]) == 2 * len(series_multiples(result["A_deg"]))
    assert result == json.loads(json.dumps(brush))
    missing = cli(tmp_path / "nope.yaml", "--out", tmp_path / "x")
    assert missing.returncode == 2 and missing.stderr.strip().splitlines() == [
        f"eps-sim fmvss126: error: {tmp_path / 'nope.yaml'}: no such file"]


@pytest.mark.slow
def test_a_coasting_scenario_holds_80_kmh_in_the_sis_and_coasts_through_each_sine_with_dwell(tmp_path, procedures):
    """The linear car with a zero longitudinal force (the throttle released, S7.9; the longitudinal DOF): its
    SIS and so A are those of the prescribed 80 km/h, bit for bit; every SWD run slows by the tyres' drag,
    more the larger its amplitude, and ends below 80 km/h; the prescribed car's runs end at 80 km/h."""
    from eps_sim.scenario import write_variant
    path, prescribed = procedures["linear"]
    coasting = run_procedure(write_variant(path, tmp_path, file_name="coasting.yaml",
                                           driver={"longitudinal": {"input": "force", "type": "constant", "value": 0.0}}))
    assert coasting["sis_A_deg"] == prescribed["sis_A_deg"] and coasting["A_deg"] == prescribed["A_deg"]
    assert all(r["speed_at_end_m_s"] == pytest.approx(80 / 3.6, abs=1e-12) for r in prescribed["runs"])
    ends = [r["speed_at_end_m_s"] for r in coasting["runs"] if r["direction"] == "left"]
    assert all(end < 80 / 3.6 - 0.05 for end in ends) and ends == sorted(ends, reverse=True)
    assert coasting["pass"] and len(coasting["runs"]) == len(prescribed["runs"])
