"""The scenario's ``initial`` section: a run that starts in a given state, or in the steady state of
the inputs of t = 0 (eps_sim.scenario, eps_sim.batch.engine.build_parts), checked against the closed
form of the linear bicycle (seed 000 eq. 20) and the ROS run."""
import subprocess
import sys

import numpy as np
import pytest
import yaml

from eps_sim import paths
from eps_sim.batch.engine import BatchEngine
from eps_sim.models import handling
from eps_sim.params.errors import ParameterError
from eps_sim.scenario import load_scenario, write_variant
from helpers import DATA, EPS_SIM, isolated_env

ROAD_WHEEL = DATA / "short_road_wheel_step.yaml"
DELTA = 0.02      # rad at the road wheels


def eps_sim(*args, env=None) -> subprocess.CompletedProcess:
    return subprocess.run([str(EPS_SIM), *map(str, args)], capture_output=True, text=True, env=env, timeout=300)


def constant_road_wheel(tmp_path, initial, name="constant.yaml"):
    """The vehicle alone (rigid steering) at a constant road-wheel angle from t = 0."""
    data = yaml.safe_load(write_variant(ROAD_WHEEL, tmp_path, file_name=name).read_text())
    data["driver"]["manoeuvre"] = {"type": "constant", "value": DELTA}
    data["driver"].pop("rate_limit")
    if initial is not None:
        data["initial"] = initial
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_a_steady_start_is_the_closed_form_steady_turn_and_stays_there(tmp_path):
    scenario = load_scenario(constant_road_wheel(tmp_path, {"steady_state": True}))
    traj = BatchEngine(scenario).run()
    body, tyres = scenario.vehicle.body, scenario.vehicle.tyres
    u = scenario.driver["speed"]["value"]
    k_us = handling.understeer_gradient(body, tyres)
    r_ss = handling.yaw_rate_gain(body.wheelbase, k_us, u) * DELTA
    beta_ss = handling.sideslip_gain(body, tyres, u) * DELTA
    r = traj.signals["vehicle.r"]
    assert r[0] == pytest.approx(r_ss, rel=1e-9)
    assert traj.signals["vehicle.v"][0] / u == pytest.approx(beta_ss, rel=1e-9)
    assert traj.signals["vehicle.a_y"][0] == pytest.approx(u * r_ss, rel=1e-9)
    assert np.max(np.abs(r - r[0])) < 1e-12 * abs(r_ss)              # already steady: it stays there
    assert traj.signals["vehicle.x"][0] == traj.signals["vehicle.y"][0] == traj.signals["vehicle.psi"][0] == 0.0
    # without the initial section the same run starts at rest and only reaches the steady turn
    plain = BatchEngine(load_scenario(constant_road_wheel(tmp_path, None, "plain.yaml"))).run()
    assert plain.signals["vehicle.r"][0] == 0.0 and plain.signals["vehicle.r"][-1] == pytest.approx(r_ss, rel=0.01)


def test_the_coupled_steering_starts_steady_too(tmp_path):
    """Nonlinear 3-DOF body, brush tyres, column, motor and the assist law at a constant handwheel angle."""
    base = paths.config_dir() / "scenarios" / "step_steer.yaml"
    path = write_variant(base, tmp_path, file_name="steady.yaml", timing={"duration": 1.0},
                         model={"dof": "roll3dof", "linear": False, "tyre_model": "brush"},
                         driver={"manoeuvre": {"type": "constant", "value": 0.5}})
    data = yaml.safe_load(path.read_text())
    data["initial"] = {"steady_state": True}
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    traj = BatchEngine(load_scenario(path)).run()
    for name in ("vehicle.r", "vehicle.phi", "vehicle.a_y", "plant.theta_c", "plant.torsion_bar_torque",
                 "controller.motor_command", "plant.motor_current"):
        x = traj.signals[name]
        assert abs(x[0]) > 1e-6, name                                   # a turn, with assist
        assert np.max(np.abs(x - x[0])) <= 1e-9 * abs(x[0]), name       # held from step 0 on


def test_given_states_start_the_run_and_its_outputs_are_those_of_the_state(tmp_path):
    scenario = load_scenario(constant_road_wheel(tmp_path, {"vehicle": {"v": 0.3, "r": 0.2, "psi": 1.0}}))
    traj = BatchEngine(scenario).run()
    s = traj.signals
    assert (s["vehicle.v"][0], s["vehicle.r"][0], s["vehicle.psi"][0]) == (0.3, 0.2, 1.0)
    body, tyres = scenario.vehicle.body, scenario.vehicle.tyres
    u = scenario.driver["speed"]["value"]
    # the linear bicycle's front slip angle and a_y of that state (seed 000 eq. 9-14), at the road-wheel
    # angle the plant reports at step 0 (what the body's step 1 is given): not zero, not stale
    delta = s["plant.road_wheel_angle"][0]
    alpha_f = delta - (0.3 + body.cg_to_front_axle * 0.2) / u
    assert s["vehicle.alpha_f"][0] == pytest.approx(alpha_f, rel=1e-12)
    f_y = tyres.front_cornering_stiffness * alpha_f + tyres.rear_cornering_stiffness * (
        -(0.3 - body.cg_to_rear_axle * 0.2) / u)
    assert s["vehicle.a_y"][0] == pytest.approx(f_y / body.mass, rel=1e-9)
    assert s["vehicle.r"][1] != 0.2                                      # and the dynamics go on from it


@pytest.mark.parametrize("initial, key, why", [
    ({"vehicle": {"phi": 0.1}}, "initial.vehicle.phi", "not a state of the bicycle body"),
    ({"steering": {"theta_c": 0.1}}, "initial.steering.theta_c", "the steering is rigid"),
    ({"steady_state": True, "vehicle": {"r": 0.1}}, "initial.steady_state", "either steady_state or states"),
    ({"steady_state": "yes"}, "initial.steady_state", "must be true or false"),
    ({"vehicle": {"r": "fast"}}, "initial.vehicle.r", "must be a finite number"),
    ({"vehicle": {"r": float("nan")}}, "initial.vehicle.r", "must be a finite number"),
    ({"speed": 3}, "initial.speed", "unknown key"),
    ([1, 2], "initial", "expected a mapping"),
])
def test_an_initial_state_the_model_does_not_have_is_refused_naming_the_key(tmp_path, initial, key, why):
    path = constant_road_wheel(tmp_path, initial)
    with pytest.raises(ParameterError, match=why) as err:
        load_scenario(path)
    assert err.value.key == key and str(path) in str(err.value)


def test_in_angle_mode_the_handwheel_is_the_drivers_not_an_initial_state(tmp_path):
    base = paths.config_dir() / "scenarios" / "step_steer.yaml"
    data = yaml.safe_load(write_variant(base, tmp_path, file_name="s.yaml").read_text())
    data["initial"] = {"steering": {"theta_h": 0.1}}
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    with pytest.raises(ParameterError, match="in angle mode the handwheel is the driver's input") as err:
        load_scenario(path)
    assert err.value.key == "initial.steering.theta_h"
    data["initial"] = {"steering": {"theta_c": 0.1, "omega_c": 0.0}}    # the column's own states are fine
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    traj = BatchEngine(load_scenario(path)).run(steps=2)
    assert traj.signals["plant.theta_c"][0] == 0.1


@pytest.mark.ros     # (the CLI's process)
def test_a_steady_state_that_does_not_settle_is_one_line(tmp_path):
    """Above the critical speed of an oversteering car there is no stable steady turn."""
    path = constant_road_wheel(tmp_path, {"steady_state": True})
    data = yaml.safe_load(path.read_text())
    data["parameters"] = {"vehicle.tyres.rear_cornering_stiffness": {"value": 20000.0, "unit": "N/rad",
                                                                     "source": "test: an oversteering car"}}
    data["driver"]["speed"]["value"] = 60.0
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    for command in ("batch", "run"):         # `run` says it before any node starts
        done = eps_sim(command, path, "--out", tmp_path / command, env=isolated_env())
        assert done.returncode == 2, done.stderr
        lines = done.stderr.strip().splitlines()
        assert len(lines) == 1 and "initial.steady_state" in lines[0] and "does not settle" in lines[0], done.stderr
        assert str(path) in lines[0] and not (tmp_path / command).exists()


@pytest.mark.ros
def test_a_ros_run_starts_in_the_same_steady_state_as_the_batch_engine(tmp_path):
    """Every node builds its part through build_parts: the bag equals the batch trajectory."""
    from eps_sim.analysis.signals import load_signals
    from eps_sim.runner import run_scenario
    path = constant_road_wheel(tmp_path, {"steady_state": True})
    scenario = load_scenario(path)
    result = run_scenario(scenario, tmp_path / "out", env=isolated_env(), wall_timeout_s=120)
    assert result.returncode == 0, result.message
    recorded = load_signals(tmp_path / "out" / "bag")
    traj = BatchEngine(scenario).run()
    for name in ("vehicle.r", "vehicle.v", "vehicle.a_y", "plant.road_wheel_angle"):
        assert np.array_equal(recorded.signals[name], traj.signals[name]), name
    assert recorded.signals["vehicle.r"][0] != 0.0


def _steady_coupled(tmp_path):
    path = write_variant(paths.config_dir() / "scenarios" / "step_steer.yaml", tmp_path, file_name="steady.yaml",
                         driver={"manoeuvre": {"type": "constant", "value": 0.5}})
    data = yaml.safe_load(path.read_text())
    data["initial"] = {"steady_state": True}
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _given_column_and_body(tmp_path):
    path = write_variant(paths.config_dir() / "scenarios" / "step_steer.yaml", tmp_path, file_name="given.yaml")
    data = yaml.safe_load(path.read_text())
    data["initial"] = {"steering": {"theta_c": 0.05, "omega_c": 0.1}, "vehicle": {"v": 0.3, "r": 0.2}}
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.mark.parametrize("scenario_file", [
    lambda tmp_path: paths.config_dir() / "scenarios" / "step_steer.yaml",
    _given_column_and_body,
    _steady_coupled,
], ids=["at rest", "given column and body states", "steady state"])
@pytest.mark.parametrize("upto", ["driver", "controller", "plant"])
def test_a_nodes_own_part_built_alone_is_the_part_of_the_whole_build(tmp_path, scenario_file, upto):
    """build_parts(upto=...) (what the driver's, controller's and plant's nodes start from) gives each
    part it builds in the very state and outputs of the whole build's, None for the rest -- except
    in a steady state, which settles all four together."""
    from eps_sim.batch.engine import PART_CLASSES, PARTS, build_parts, output_holder
    scenario = load_scenario(scenario_file(tmp_path))
    whole, alone = build_parts(scenario), build_parts(scenario, upto=upto)
    built = len(PARTS) if scenario.initial.steady_state else PARTS.index(upto) + 1
    assert [part is not None for part in alone] == [i < built for i in range(len(PARTS))]
    for name, cls, expected, got in zip(PARTS, PART_CLASSES, whole, alone):
        if got is None:
            continue
        for output in cls.OUTPUTS:      # bit for bit (an output a mode does not have is NaN in both)
            want, have = getattr(output_holder(expected, name), output), getattr(output_holder(got, name), output)
            assert np.array_equal(want, have, equal_nan=True), (name, output, want, have)
    if alone[2] is not None:
        assert list(alone[2].column.state) == list(whole[2].column.state)
        assert any(alone[2].column.state) == bool(scenario.initial.steering or scenario.initial.steady_state)


def test_the_driver_and_controller_built_alone_need_no_scipy():
    """Their nodes build no ZOH matrix: scipy's import (~0.3 s of CPU) is not paid by them at a run's start."""
    code = ("import sys; from eps_sim.batch.engine import build_parts; from eps_sim.scenario import load_scenario; "
            "s = load_scenario(sys.argv[1]); build_parts(s, upto='controller'); print('scipy.linalg' in sys.modules); "
            "build_parts(s, upto='plant'); print('scipy.linalg' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", code, str(paths.config_dir() / "scenarios" / "step_steer.yaml")],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["False", "True"]      # the plant's column is a ZOH of its own
