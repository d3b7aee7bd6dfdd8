"""ISO 3888-1 and ISO 3888-2 courses and the cone verdict of `analyze` (eps_sim.driver.lane_change,
eps_sim.analysis.lane_change): the geometry against the standards' Table 1, the verdict against runs
whose answer is known, and the shipped closed-loop scenarios."""
import json
import math

import numpy as np
import pytest

from eps_sim import paths
from eps_sim.analysis.lane_change import lane_change_metrics
from eps_sim.analysis.metrics import analyze
from eps_sim.analysis.signals import RunSignals
from eps_sim.batch.engine import run_batch
from eps_sim.driver import make_driver_config
from eps_sim.driver.lane_change import DoubleLaneChangeCourse
from eps_sim.scenario import load_scenario

SCENARIOS = paths.config_dir() / "scenarios"
WIDTH = 1.8


def test_the_obstacle_avoidance_course_is_iso_3888_2_table_1():
    course = DoubleLaneChangeCourse(WIDTH, start_x=0.0, standard="ISO 3888-2:2011")
    assert [s.length for s in course.sections] == [12.0, 13.5, 11.0, 12.5, 12.0]
    assert course.length == 61.0                                       # §4.1: 61 m in all
    entry, side, exit_ = course.gates
    assert (entry.number, side.number, exit_.number) == (1, 3, 5)
    assert entry.width == pytest.approx(1.1 * WIDTH + 0.25)
    assert side.width == pytest.approx(WIDTH + 1.0)
    assert exit_.width == 3.0                                          # 1.3 b + 0.25 = 2.59 m: at least 3 m
    assert side.right_y - entry.left_y == pytest.approx(1.0)           # the 1 m offset of Figure 1
    assert exit_.right_y == entry.right_y                              # the exit lane shares the outer row
    wide = DoubleLaneChangeCourse(2.2, standard="ISO 3888-2:2011")
    assert wide.gates[2].width == pytest.approx(1.3 * 2.2 + 0.25)      # above 3 m: the formula
    mirrored = DoubleLaneChangeCourse(WIDTH, start_x=0.0, standard="ISO 3888-2:2011", direction="right")
    assert mirrored.gates[1].centre_y == -side.centre_y


def test_the_double_lane_change_offset_is_between_the_outer_rows():
    course = DoubleLaneChangeCourse(WIDTH, start_x=0.0)
    entry, side = course.gates[0], course.gates[1]
    assert course.standard == "ISO 3888-1:2018" and course.length == 125.0
    assert side.right_y - entry.right_y == pytest.approx(3.5)         # ISO 3888-1 Figure 1


def test_a_path_type_names_its_course_and_default_offset():
    config = make_driver_config({"mode": "angle", "speed": {"type": "constant", "value": 16.0},
                                 "path": {"type": "obstacle_avoidance", "vehicle_width": WIDTH, "wheelbase": 2.5}},
                                "test")
    assert config.path.STANDARD == "ISO 3888-2:2011" and config.path.lane_offset == 1.0


def synthetic_run(y_of_x, psi_of_x, speed=16.0, duration=6.0) -> RunSignals:
    t = np.arange(0.0, duration, 0.001)
    x = speed * t - 5.0
    y = np.array([y_of_x(v) for v in x])
    psi = np.array([psi_of_x(v) for v in x])
    signals = {"vehicle.x": x, "vehicle.y": y, "vehicle.psi": psi, "vehicle.speed": np.full_like(t, speed),
               "vehicle.a_y": np.zeros_like(t), "vehicle.r": np.zeros_like(t)}
    return RunSignals(source="synthetic", kind="trajectory", time=t, signals=signals, dt=0.001,
                      vehicle={"body": {"cg_to_front_axle": 1.2, "cg_to_rear_axle": 1.3}})


def path_params(kind="obstacle_avoidance"):
    return make_driver_config({"mode": "angle", "speed": {"type": "constant", "value": 16.0},
                               "path": {"type": kind, "vehicle_width": WIDTH, "wheelbase": 2.5, "start_x": 0.0}},
                              "test").path


def test_driving_straight_on_knocks_the_side_lanes_cones_down():
    m = lane_change_metrics(synthetic_run(lambda x: 0.0, lambda x: 0.0), path_params())
    assert m["completed"] and not m["passed"]
    down = m["first_cone_down"]
    assert down["section"] == 3 and down["side"] == "right" and down["point"] == "front left"
    side = DoubleLaneChangeCourse(WIDTH, start_x=0.0, standard="ISO 3888-2:2011").gates[1]
    assert down["outside_by_m"] == pytest.approx(side.right_y - 0.5 * WIDTH)   # the inner edge of the car
    assert [g["cone_down"] is None for g in m["gates"]] == [True, False, True]


def test_driving_the_reference_path_passes_with_the_clearances_of_the_lanes():
    course = DoubleLaneChangeCourse(WIDTH, start_x=0.0, standard="ISO 3888-2:2011")
    m = lane_change_metrics(synthetic_run(course.y_ref, lambda x: math.atan(course.y_ref_slope(x))), path_params())
    assert m["passed"] and m["first_cone_down"] is None
    clearances = [g["clearance_m"] for g in m["gates"]]
    # at most that of a centred straight car (the rear axle is still in a gate while the car turns out of it)
    assert all(0.0 < c <= 0.5 * (g["width_m"] - WIDTH) + 1e-12 for c, g in zip(clearances, m["gates"]))


def test_a_run_that_ends_before_the_course_does_is_not_completed():
    m = lane_change_metrics(synthetic_run(lambda x: 0.0, lambda x: 0.0, duration=1.5), path_params())
    assert not m["completed"] and not m["passed"] and m["gates"][1]["reached"] is False


@pytest.mark.parametrize("name, standard", [("iso3888_1_double_lane_change", "ISO 3888-1:2018"),
                                            ("iso3888_2_obstacle_avoidance", "ISO 3888-2:2011")])
def test_the_shipped_closed_loop_runs_pass_their_course(name, standard, tmp_path):
    scenario = load_scenario(SCENARIOS / f"{name}.yaml")
    run_batch(scenario, tmp_path / "run")
    document = analyze(tmp_path / "run" / "trajectory.npz", tmp_path / "analysis")
    m = document["metrics"]["lane_change"] if "metrics" in document else document["lane_change"]
    assert m["course"] == standard and m["completed"]
    assert m["passed"], m["first_cone_down"]
    assert min(g["clearance_m"] for g in m["gates"]) > 0.0
    assert m["peak_lateral_acceleration_m_s2"] > 3.0                  # a severe lane change, not a drift
    assert (tmp_path / "analysis" / "lane_change.png").stat().st_size > 10_000
    written = json.loads((tmp_path / "analysis" / "metrics.json").read_text())
    assert "lane_change" in json.dumps(written)
