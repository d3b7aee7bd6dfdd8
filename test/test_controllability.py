"""The controllability proxy of eps-sim faults (eps_sim.analysis.controllability): each class against its limits
(the first that both figures meet; none: C3), a bad criterion file refused naming the key, and the class of the
shipped assist loss against its printed figures."""
from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import yaml

from eps_sim.analysis.controllability import classify, load_criterion
from eps_sim.params.errors import ParameterError
from helpers import run_python_m

REPO = Path(__file__).resolve().parents[1]
CRITERION = REPO / "config" / "controllability" / "lane_margin.yaml"


def reaction(deviation: float, torque: float) -> dict:
    return {"handwheel_torque_step_Nm": torque, "deviations": [{"window_s": 2.0, "lateral_position_m": deviation}]}


@pytest.mark.parametrize("deviation, torque, expected", [
    (0.04, 0.4, "C0"),
    (0.05, 0.5, "C0"),        # at the limits: still the class
    (0.2, 0.4, "C1"),         # the deviation decides
    (0.04, 2.9, "C1"),        # the torque step decides
    (0.5, 1.0, "C2"),
    (0.1, 7.0, "C3"),
    (0.9, 0.1, "C3"),
])
def test_a_reaction_gets_the_first_class_whose_limits_both_figures_meet(deviation, torque, expected):
    got = classify(reaction(deviation, torque), load_criterion(CRITERION), str(CRITERION))
    assert got["class"] == expected and got["criterion"] == "lane_margin"


@pytest.mark.parametrize("change, key, reason", [
    ({"C1": {"lateral_deviation": 0.01, "handwheel_torque_step": 3.0}}, "<top level>", "C1.lateral_deviation is below C0"),
    ({"C2": {"lateral_deviation": -1.0, "handwheel_torque_step": 6.0}}, "C2.lateral_deviation", "> 0"),
    ({"format": "eps_sim/controllability/9"}, "format", "must be"),
])
def test_a_bad_criterion_file_is_refused_naming_the_key(tmp_path, change, key, reason):
    data = {**yaml.safe_load(CRITERION.read_text(encoding="utf-8")), **change}
    path = tmp_path / "criterion.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    with pytest.raises(ParameterError, match=re.escape(f"{path}: {key}: ") + ".*" + re.escape(reason)) as caught:
        load_criterion(path)
    assert caught.value.key == key and reason in caught.value.reason, str(caught.value)


def test_eps_sim_faults_classes_each_fault_by_its_own_figures(tmp_path):
    """The shipped assist loss: 0.31 m and 3.31 N*m are beyond C1's 0.3 m and 3 N*m and within C2's: C2."""
    proc = run_python_m("eps_sim.cli", "faults", REPO / "config" / "scenarios" / "faults" / "assist_loss.yaml",
                        "--out", tmp_path / "out", timeout=300)
    assert proc.returncode == 0, proc.stderr
    result = json.loads((tmp_path / "out" / "faults.json").read_text())["faults"][0]
    figures = result["controllability"]
    assert figures["class"] == "C2" and "; C2 (lane_margin)" in proc.stdout
    assert figures["lateral_deviation_m"] == result["metrics"]["deviations"][-1]["lateral_position_m"]
    assert 0.3 < figures["lateral_deviation_m"] <= 0.7 and 3.0 < figures["handwheel_torque_step_Nm"] <= 6.0
