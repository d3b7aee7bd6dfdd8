"""The batch engine reproduces the golden trajectories (test/data/golden) within 1e-12 relative: the
check that a change of how the physics is stated or executed leaves the results as they were."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from eps_sim.testing.golden import compute, differences, read_cases

GOLDEN = Path(__file__).parent / "data" / "golden"
EVERY, CASES = read_cases(GOLDEN / "cases.yaml")
REL = 1e-12


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_batch_engine_reproduces_the_golden_trajectory(case):
    with np.load(GOLDEN / f"{case}.npz") as data:
        golden = {name: data[name] for name in data.files}
    got = compute(CASES[case], EVERY)
    assert differences(got, golden, REL) == []


def test_the_cases_cover_the_model_variants_and_the_check_can_fail():
    """linear/nonlinear, bicycle/3-DOF, brush/Magic Formula, angle/torque, column friction; and a
    difference of 1e-11 relative in one signal is reported."""
    kinds = " ".join(CASES)
    for kind in ("linear", "brush", "magic_formula", "bicycle", "roll3dof", "angle", "torque", "friction"):
        assert kind in kinds, kind
    with np.load(GOLDEN / f"{sorted(CASES)[0]}.npz") as data:
        golden = {name: data[name] for name in data.files}
    moved = dict(golden, **{"vehicle.r": golden["vehicle.r"] * (1 + 1e-11)})
    assert [d.split(":")[0] for d in differences(moved, golden, REL)] == ["vehicle.r"]
    assert differences({k: v for k, v in golden.items() if k != "time"}, golden, REL) == ["time: missing"]
    holed = golden["vehicle.a_y"].copy()
    holed[5] = np.nan
    assert [d.split(":")[0] for d in differences(dict(golden, **{"vehicle.a_y": holed}), golden, REL)] == ["vehicle.a_y"]
