"""FMVSS 126 as one procedure (eps_sim.analysis.fmvss126): SIS -> A, the sine-with-dwell series from
1.5 A, every run judged, one verdict; `eps-sim fmvss126` exits 0 on a pass, 1 on a fail, 2 on bad input."""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from eps_sim.analysis.errors import AnalysisError
from eps_sim.analysis.fmvss126 import a_from_sis, run_procedure, series_multiples
from eps_sim.analysis.swd import DISPLACEMENT_LIMIT_M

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


@pytest.mark.slow
def test_the_linear_car_passes_and_the_brush_tyred_car_without_esc_fails_at_large_amplitudes():
    linear = run_procedure(CONFIG / "scenarios" / "step_steer.yaml")
    assert linear["pass"] and linear["failed_runs"] == []
    assert linear["A_deg"] == pytest.approx(math.degrees(0.5 * sum(math.radians(v) for v in linear["sis_A_deg"].values())),
                                            abs=0.05)
    assert [r["multiple_of_A"] for r in linear["runs"][::2]] == pytest.approx(series_multiples(linear["A_deg"]))
    assert {r["direction"] for r in linear["runs"]} == {"left", "right"}
    judged = [r for r in linear["runs"] if r["multiple_of_A"] >= 5.0]
    assert judged and all(r["responsiveness_pass"] and r["lateral_displacement_1_07s_m"] >= DISPLACEMENT_LIMIT_M
                          for r in judged)
    assert all(r["responsiveness_pass"] is None for r in linear["runs"] if r["multiple_of_A"] < 5.0)
    brush = run_procedure(CONFIG / "scenarios" / "analysis_swd.yaml")
    assert not brush["pass"] and brush["failed_runs"]
    first = next(r for r in brush["runs"] if not r["pass"])
    assert first["yaw_rate_ratio_1_00s"] > 0.35 or first["yaw_rate_ratio_1_75s"] > 0.20
    assert all(r["pass"] for r in brush["runs"] if r["multiple_of_A"] < first["multiple_of_A"])


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "eps_sim.cli", "fmvss126", *map(str, args)], capture_output=True,
                          text=True, timeout=300)


@pytest.mark.slow
def test_the_command_writes_the_result_and_exits_with_the_verdict(tmp_path):
    done = cli(CONFIG / "scenarios" / "analysis_swd.yaml", "--out", tmp_path)
    assert done.returncode == 1, done.stderr
    assert "verdict: FAIL" in done.stdout and "A = " in done.stdout
    result = json.loads((tmp_path / "fmvss126.json").read_text())
    assert result["pass"] is False and len(result["runs"]) == 2 * len(series_multiples(result["A_deg"]))
    missing = cli(tmp_path / "nope.yaml", "--out", tmp_path / "x")
    assert missing.returncode == 2 and missing.stderr.strip().splitlines() == [
        f"eps-sim fmvss126: error: {tmp_path / 'nope.yaml'}: no such file"]
