"""README's "EPS faults" and "EPS supervision" figures, read from README.md (the one place they are
written) and checked against the commands it names: the printed line of `eps-sim faults` on the shipped
examples, the assist loss's handwheel torques, the fault matrix's steps, and ``--controllability FILE``."""
from __future__ import annotations

import json
import re

import numpy as np
import pytest
import yaml

from eps_sim.batch.engine import BatchEngine
from eps_sim.scenario import load_scenario, write_variant
from helpers import REPO, run_python_m

README = (REPO / "README.md").read_text(encoding="utf-8")
SCENARIOS = REPO / "config" / "scenarios"


def faults_cli(*args):
    return run_python_m("eps_sim.cli", "faults", *map(str, args), timeout=300)


def printed_under(command: str) -> str:
    """The line README shows under ``command`` in a code block (the command's printed result)."""
    found = re.search(re.escape(command) + r"\n(.+)\n", README)
    assert found, f"README shows no output under {command!r}"
    return found.group(1)


@pytest.mark.parametrize("scenario", ["faults/assist_loss.yaml", "supervised_assist_loss.yaml"])
def test_eps_sim_faults_prints_the_readmes_line(tmp_path, scenario):
    if scenario.startswith("faults/"):
        expected = next(line for line in README.splitlines() if line.startswith("0_assist_loss: ") and
                        "safe state" not in line)
    else:
        expected = printed_under(f"eps-sim faults config/scenarios/{scenario} --out out/supervised")
        assert "safe state 210 ms after the start" in expected
    proc = faults_cli(SCENARIOS / scenario, "--out", tmp_path / "out", "--jobs", "1")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines()[0] == expected


def test_the_assist_loss_raises_the_handwheel_torque_to_the_manual_cars_as_the_readme_says(tmp_path):
    """"rises from 2.39 to 5.61 N·m, the manual car's": the steady torques before the loss and at the
    end, and the manual car (controller: none, no fault) in the same steady turn."""
    from eps_sim import paths
    before, after = (float(v) for v in re.search(r"feels rises from ([\d.]+) to ([\d.]+) N·m, the manual car's",
                                                 README).groups())
    example = SCENARIOS / "faults" / "assist_loss.yaml"
    faulted = BatchEngine(load_scenario(example)).run()
    torque, t = faulted["plant.handwheel_torque"], faulted.time
    assert round(float(torque[np.searchsorted(t, 1.99)]), 2) == before
    assert round(float(torque[-1]), 2) == after
    data = yaml.safe_load(example.read_text())
    data.update(controller="none", vehicle=str(paths.resolve(data["vehicle"], example)))
    del data["faults"]
    manual = tmp_path / "manual_turn.yaml"
    manual.write_text(yaml.safe_dump(data))
    assert round(float(BatchEngine(load_scenario(manual)).run()["plant.handwheel_torque"][-1]), 2) == after


def test_the_fault_matrix_gives_the_readmes_steps_at_two_speeds(tmp_path):
    """"at 25 m/s its handwheel-torque step is 3.85 N·m, at 15 m/s 1.67 N·m", whenever it comes."""
    at_25, at_15 = (float(v) for v in re.search(
        r"at\s+25 m/s its handwheel-torque step is ([\d.]+) N·m, at 15 m/s ([\d.]+) N·m", README).groups())
    short = write_variant(SCENARIOS / "faults" / "assist_loss.yaml", tmp_path, file_name="assist_loss.yaml")
    proc = faults_cli(short, "--out", tmp_path / "out", "--start-times", "1,2", "--speeds", "15,25", "--jobs", "1")
    assert proc.returncode == 0, proc.stderr
    results = json.loads((tmp_path / "out" / "faults.json").read_text())["faults"]
    steps = {(r["speed_m_s"], r["start_time_s"]): r["metrics"]["handwheel_torque_step_Nm"] for r in results}
    assert {round(steps[(25.0, t)], 2) for t in (1.0, 2.0)} == {at_25}
    assert {round(steps[(15.0, t)], 2) for t in (1.0, 2.0)} == {at_15}


def test_another_controllability_criterion_file_gives_its_own_classes(tmp_path):
    """``--controllability FILE``: a stricter criterion (C2 only below 0.1 m) classes the README's assist
    loss (0.310 m within 2 s) C3, and the criterion's file is in faults.json."""
    criterion = yaml.safe_load((REPO / "config" / "controllability" / "lane_margin.yaml").read_text())
    criterion["name"] = "strict"
    for level, metres in (("C0", 0.01), ("C1", 0.05), ("C2", 0.1)):
        criterion[level]["lateral_deviation"]["value"] = metres
    strict = tmp_path / "strict.yaml"
    strict.write_text(yaml.safe_dump(criterion, sort_keys=False))
    proc = faults_cli(SCENARIOS / "faults" / "assist_loss.yaml", "--out", tmp_path / "out", "--jobs", "1",
                      "--controllability", strict)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines()[0].endswith("; C3 (strict)")
    summary = json.loads((tmp_path / "out" / "faults.json").read_text())
    assert summary["controllability_criterion"] == str(strict)
    assert summary["faults"][0]["controllability"]["class"] == "C3"
