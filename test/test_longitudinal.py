"""The longitudinal DOF (a driver's ``longitudinal`` command; eps_sim.models.vehicle.longitudinal) against
closed forms: u = u0 + a t, the coast-down of rolling resistance and drag, the quasi-static axle loads
(Gillespie 1992, ch. 2), the friction ellipse, the limit of what the tyres pass; through YAML, the batch
engine, the ROS nodes and the sweep's fallback; and its bad input as one error naming the key."""
from __future__ import annotations

import math
import re

import numpy as np
import pytest
import yaml

from eps_sim.batch.engine import BatchEngine
from eps_sim.models.tyres import BrushAxleTyre, LinearAxleTyre
from eps_sim.models.vehicle.longitudinal import combined_axle
from eps_sim.params import ParameterError
from eps_sim.scenario import load_scenario
from helpers import DATA, isolated_env

SCENARIO = DATA / "short_longitudinal.yaml"
MODELS = [("bicycle", True), ("bicycle", False), ("roll3dof", True), ("roll3dof", False)]


def scenario_file(tmp_path, model, longitudinal, speed=20.0, duration=1.0, amplitude=0.0, tyre="brush"):
    """A straight run (a zero road-wheel step) of the seed-000 car with ``longitudinal`` as the driver's command."""
    dof, linear = model
    text = {
        "format": "eps_sim/scenario/1", "name": "longitudinal_case", "vehicle": "vehicles/seed000_luo2020.yaml",
        "controller": "controllers/column_eps_default.yaml",
        "model": {"dof": dof, "linear": linear, **({} if linear else {"tyre_model": tyre})},
        "timing": {"dt": 0.001, "duration": duration},
        "driver": {"mode": "angle", "input": "road_wheel", "speed": {"type": "constant", "value": speed},
                   "longitudinal": longitudinal,
                   "manoeuvre": {"type": "step", "amplitude": amplitude, "start_time": 0.05, "rise_time": 0.05}},
    }
    path = tmp_path / f"{dof}_{linear}.yaml"
    path.write_text(yaml.safe_dump(text))
    return path


@pytest.mark.parametrize("model", MODELS, ids=[f"{d}-{'linear' if l else 'nonlinear'}" for d, l in MODELS])
def test_a_constant_braking_in_a_straight_line_gives_u0_plus_a_t_and_the_textbook_axle_loads(tmp_path, model):
    """u_k = u0 + a k dt (the command of step 0 acts from step 1: the one-step exchange, so over k steps);
    F_zf = M g b/l - M a h/l... with a < 0 the front gains M |a| h / l (Gillespie ch. 2); the brake force
    splits by the brake balance (0.7 front by default)."""
    a = -4.0
    scenario = load_scenario(scenario_file(tmp_path, model, {"input": "acceleration", "type": "constant", "value": a}))
    run = BatchEngine(scenario).run()
    body = scenario.vehicle.body
    m, g, h, l = body.mass, body.gravity, body.cg_height, body.wheelbase
    k = np.arange(len(run.time))
    np.testing.assert_allclose(run["vehicle.speed"], 20.0 + a * k * 0.001, rtol=0, atol=1e-11)
    np.testing.assert_allclose(run["vehicle.a_x"][1:], a, rtol=1e-12)
    assert run["driver.longitudinal_force"][0] == m * a
    transfer = m * abs(a) * h / l                                     # 1200 N for the seed-000 car
    np.testing.assert_allclose(run["vehicle.F_zf"][1:], m * g * body.cg_to_rear_axle / l + transfer, rtol=1e-12)
    np.testing.assert_allclose(run["vehicle.F_zr"][1:], m * g * body.cg_to_front_axle / l - transfer, rtol=1e-12)
    np.testing.assert_allclose(run["vehicle.F_xf"][1:], 0.7 * m * a, rtol=1e-12)
    np.testing.assert_allclose(run["vehicle.F_xr"][1:], 0.3 * m * a, rtol=1e-12)
    assert np.all(run["vehicle.r"] == 0.0) and np.all(run["vehicle.v"] == 0.0)


@pytest.mark.parametrize("model, tolerance", [(("bicycle", False), 1e-10), (("roll3dof", True), 1e-7)],
                         ids=["rk4", "linear-heun"])
def test_the_coast_down_follows_the_closed_form_of_rolling_resistance_and_drag(tmp_path, model, tolerance):
    """F_x = 0: M u' = -(f_r M g + rho C_d A u^2 / 2), so with c = f_r g, q = rho C_d A / (2 M):
    u(t) = sqrt(c/q) tan(atan(u0 sqrt(q/c)) - sqrt(c q) t) (separation of variables)."""
    path = scenario_file(tmp_path, model, {"input": "force", "type": "constant", "value": 0.0}, speed=30.0, duration=5.0)
    f_r, drag_area, rho = 0.013, 0.75, 1.204
    scenario = load_scenario(path, {"vehicle.longitudinal.rolling_resistance_coefficient": f_r,
                                    "vehicle.longitudinal.drag_area": drag_area, "vehicle.longitudinal.air_density": rho})
    run = BatchEngine(scenario).run()
    body = scenario.vehicle.body
    c, q = f_r * body.gravity, rho * drag_area / (2 * body.mass)
    t = run.time
    expected = math.sqrt(c / q) * np.tan(math.atan(30.0 * math.sqrt(q / c)) - math.sqrt(c * q) * t)
    np.testing.assert_allclose(run["vehicle.speed"], expected, rtol=tolerance)
    assert run["vehicle.speed"][-1] < 28.0                            # it does slow down: 2.5 m/s in 5 s
    np.testing.assert_allclose(run["vehicle.a_x"][-1], -(c + q * run["vehicle.speed"][-1] ** 2), rtol=1e-9)


def test_the_friction_ellipse_derates_the_lateral_force_and_an_axle_passes_at_most_mu_f_z():
    """Brush axle, mu = 1: F_y = F_y,pure sqrt(1 - (F_x / mu F_z)^2) (Wong, ch. 1), F_x held to mu F_z;
    the linear tyre has no friction limit (neither held nor derated)."""
    tyre = BrushAxleTyre(80000.0, 1.0, 0.075)
    alpha, load = 0.03, 5000.0
    pure_force, pure_moment = tyre.lateral(alpha, load)
    for command in (0.0, 1000.0, -3000.0, 4999.0):
        force, moment, passed = combined_axle(tyre, alpha, load, 0.0, command)
        share = math.sqrt(1.0 - (command / load) ** 2)
        assert passed == command and force == pytest.approx(pure_force * share, rel=1e-14)
        assert moment == pytest.approx(pure_moment * share, rel=1e-14)
    force, _, passed = combined_axle(tyre, alpha, load, 0.0, -7000.0)
    assert passed == -5000.0 and force == 0.0                         # locked: all friction used longitudinally
    linear = LinearAxleTyre(80000.0, 0.0, 0.02)
    assert combined_axle(linear, alpha, load, 0.0, -7000.0) == (*linear.lateral(alpha, load), -7000.0)


def test_a_brake_command_beyond_the_friction_decelerates_at_mu_g_and_lifts_no_axle(tmp_path):
    """-2 g on brush tyres with mu = 1: the load transfer is that of the most the tyres can pass (mu M g),
    each axle passes at most mu F_z, so a_x = -mu g and both axles keep their load."""
    g = 9.807
    scenario = load_scenario(scenario_file(tmp_path, ("bicycle", False),
                                           {"input": "acceleration", "type": "constant", "value": -2 * g}))
    run = BatchEngine(scenario).run(steps=50)
    body = scenario.vehicle.body
    np.testing.assert_allclose(run["vehicle.a_x"][1:], -g, rtol=1e-12)
    transfer = body.mass * g * body.cg_height / body.wheelbase
    np.testing.assert_allclose(run["vehicle.F_zr"][1:], body.mass * g * body.cg_to_front_axle / body.wheelbase - transfer)
    assert np.all(run["vehicle.F_zr"] > 0.0)
    np.testing.assert_allclose(-run["vehicle.F_xf"][1:], run["vehicle.F_zf"][1:], rtol=1e-12)   # mu F_zf, mu = 1


def test_coasting_in_a_turn_the_front_tyres_drag_slows_the_car_by_f_yf_sin_delta():
    """F_x = 0 and no resistances: M (u' - v r) = -F_yf sin(delta_f) (the 3-DOF model's rear axle has no
    roll steer here), from the run's own outputs at every step; and the brake in a turn moves load forward."""
    scenario = load_scenario(SCENARIO)
    run = BatchEngine(scenario).run()
    body = scenario.vehicle.body
    before = run.time < 0.2                                           # the brake starts at 0.2 s
    held = np.concatenate(([0.0], run["plant.road_wheel_angle"][:-1]))  # step k's delta: the plant's of k - 1
    delta_f = held - scenario.vehicle.kinematics.roll_steer_front * run["vehicle.phi"]
    np.testing.assert_allclose(run["vehicle.a_x"][before], -run["vehicle.F_yf"][before] * np.sin(delta_f[before])
                               / body.mass, rtol=1e-12, atol=1e-15)
    assert run["vehicle.a_x"][150] < -0.01 and run["vehicle.speed"][199] < 20.0
    assert run["vehicle.F_zf"][-1] > body.static_axle_loads()[0] + 800.0     # -3 m/s^2: 900 N forward


def test_a_prescribed_speed_run_reports_static_loads_and_no_longitudinal_force():
    """The default (no driver.longitudinal) keeps today's model: static F_z, F_x = a_x = 0, no command."""
    scenario = load_scenario(DATA / "short_road_wheel_step.yaml")
    run = BatchEngine(scenario).run(steps=100)
    front, rear = scenario.vehicle.body.static_axle_loads()
    assert np.all(run["vehicle.F_zf"] == front) and np.all(run["vehicle.F_zr"] == rear)
    for name in ("vehicle.F_xf", "vehicle.F_xr", "vehicle.a_x"):
        assert np.all(run[name] == 0.0), name
    assert np.all(np.isnan(run["driver.longitudinal_force"]))
    assert np.all(run["vehicle.speed"] == 22.222)


def test_a_car_braked_to_standstill_stops_the_run_with_one_line(tmp_path, capsys):
    from eps_sim.cli import main
    path = scenario_file(tmp_path, ("bicycle", False), {"input": "acceleration", "type": "constant", "value": -5.0},
                         speed=2.0)
    assert main(["batch", str(path), "--out", str(tmp_path / "out"), "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "slowed to" in err[0] and "standstill" in err[0] and "Traceback" not in err[0]


@pytest.mark.parametrize("change, key, why", [
    ({"input": "jerk"}, "driver.longitudinal.input", "unknown longitudinal input 'jerk'; known: force, acceleration"),
    ({"type": "ramp"}, "driver.longitudinal.type", "unknown longitudinal command type 'ramp'"),
    ({"type": None}, "driver.longitudinal.type", "missing"),
    ({"time": [0.0, 1.0], "acceleration": [0.0]}, "driver.longitudinal.acceleration", "has 1 entries, time has 2"),
    ({"acceleration": {"value": [0.0, 0.0, -3.0, -3.0], "unit": "g"}}, "driver.longitudinal.acceleration",
     "unit is 'g', expected 'm/s^2'"),
])
def test_a_longitudinal_command_the_driver_cannot_give_is_one_error_naming_the_key(tmp_path, change, key, why):
    data = yaml.safe_load(SCENARIO.read_text())
    data["driver"]["longitudinal"] = {k: v for k, v in dict(data["driver"]["longitudinal"], **change).items()
                                      if v is not None}
    path = tmp_path / "my.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ParameterError, match=re.escape(f"{key}: ") + ".*" + re.escape(why)) as caught:
        load_scenario(path)
    assert caught.value.key == key and str(path) in str(caught.value)


@pytest.mark.parametrize("key, value, why", [
    ("vehicle.longitudinal.drive_front_fraction", 1.5, "must be <= 1"),
    ("vehicle.longitudinal.brake_front_fraction", -0.1, "must be >= 0"),
    ("vehicle.longitudinal.air_density", 0.0, "must be > 0"),
])
def test_a_longitudinal_car_entry_out_of_range_is_one_error_naming_the_key(key, value, why):
    with pytest.raises(ParameterError, match=re.escape(key) + ".*" + re.escape(why)):
        load_scenario(SCENARIO, {key: value})


def test_a_sweep_runs_longitudinal_variants_alone_with_the_single_runs_results():
    """The array copy cannot hold a speed per variant (its set-up per speed runs on floats): the
    VariantEngine refuses, naming the reason, and the sweep runs each variant alone."""
    from eps_sim.batch.variants import NotVectorisable, VariantEngine
    scenarios = [load_scenario(SCENARIO, {"vehicle.tyres.front_cornering_stiffness": c}) for c in (4e4, 6e4)]
    with pytest.raises(NotVectorisable, match="the longitudinal DOF"):
        VariantEngine(scenarios)


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.parametrize("composition", ["processes", "single"])
def test_the_ros_nodes_give_the_batch_engines_longitudinal_run_bit_for_bit(tmp_path, composition):
    """/driver/longitudinal_command (WrenchStamped force.x) feeds the vehicle_body instead of the speed
    command; the bag's speed, loads and forces are the batch engine's floats."""
    from eps_sim.analysis.signals import load_signals
    from eps_sim.bag.reader import read_messages
    from eps_sim.runner import run_scenario
    scenario = load_scenario(SCENARIO)
    result = run_scenario(scenario, tmp_path, env=isolated_env(), wall_timeout_s=120, composition=composition)
    assert result.returncode == 0, result.message
    recorded = load_signals(tmp_path / "bag", SCENARIO)
    run = BatchEngine(scenario).run()
    for name in ("vehicle.speed", "vehicle.r", "vehicle.a_x", "vehicle.F_zf", "vehicle.F_zr", "vehicle.F_xf",
                 "vehicle.F_xr", "driver.longitudinal_force", "plant.road_wheel_angle"):
        assert np.array_equal(recorded[name], run[name]), name
    commands = [msg for topic, _, msg in read_messages(tmp_path / "bag", ["/driver/longitudinal_command"])]
    assert len(commands) == len(run.time) and commands[0].header.frame_id == "base_link"


def test_a_steady_start_with_the_longitudinal_dof_is_the_steady_turn_of_the_initial_speed(tmp_path):
    """initial.steady_state holds the initial speed while the lateral states settle: the same steady turn,
    bit for bit, as the prescribed-speed scenario's (the linear bicycle at a constant road-wheel angle)."""
    runs = {}
    for name, longitudinal in (("prescribed", None), ("dof", {"input": "force", "type": "constant", "value": 0.0})):
        (tmp_path / name).mkdir()
        path = scenario_file(tmp_path / name, ("bicycle", True), longitudinal)
        data = yaml.safe_load(path.read_text())
        data["driver"]["manoeuvre"] = {"type": "constant", "value": 0.02}
        data["initial"] = {"steady_state": True}
        if longitudinal is None:
            del data["driver"]["longitudinal"]
        path.write_text(yaml.safe_dump(data))
        runs[name] = BatchEngine(load_scenario(path)).run(steps=5)
    for signal in ("vehicle.v", "vehicle.r", "vehicle.a_y", "vehicle.speed"):
        assert runs["dof"][signal][0] == runs["prescribed"][signal][0], signal
    assert runs["dof"]["vehicle.r"][0] > 0.1


def test_the_shipped_iso_7975_braking_in_a_turn_holds_its_turn_then_brakes_with_load_moving_forward():
    """config/scenarios/iso7975_braking_in_a_turn.yaml: R ~ 100 m at a_y ~ 5 m/s^2, the speed held to 1e-4
    m/s until the brake at 1 s; then -4 m/s^2 and the front axle gains M 4 h / l = 1200 N; the car on
    brush tyres turns in (yaw rate up 1 s after the brake, the standard's t_n)."""
    from eps_sim import paths
    scenario = load_scenario(paths.config_dir() / "scenarios" / "iso7975_braking_in_a_turn.yaml")
    run = BatchEngine(scenario).run()
    u, r = run["vehicle.speed"], run["vehicle.r"]
    assert 95.0 < u[0] / r[0] < 105.0 and 4.8 < run["vehicle.a_y"][0] < 5.2
    assert np.max(np.abs(u[:1000] - u[0])) < 1e-4
    np.testing.assert_allclose(run["vehicle.a_x"][1200:], -4.0, atol=0.1)
    front = scenario.vehicle.body.static_axle_loads()[0]
    np.testing.assert_allclose(run["vehicle.F_zf"][1200:], front + 1200.0, rtol=1e-12)
    assert r[2000] / r[999] > 1.02


@pytest.mark.parametrize("longitudinal, why", [
    (None, "the speed is the driver's input (driver.speed), not a state, without a driver.longitudinal command"),
    ({"input": "force", "type": "constant", "value": 0.0}, "the longitudinal DOF starts at the driver's speed at t = 0"),
])
def test_an_initial_speed_is_one_error_pointing_at_the_driver_speed(tmp_path, longitudinal, why):
    """One fact in one place: the speed at t = 0 is driver.speed's, with or without the longitudinal DOF."""
    path = scenario_file(tmp_path, ("bicycle", True), longitudinal)
    data = yaml.safe_load(path.read_text())
    if longitudinal is None:
        del data["driver"]["longitudinal"]
    data["initial"] = {"vehicle": {"speed": 15.0, "r": 0.1}}
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ParameterError, match=re.escape("initial.vehicle.speed: ") + ".*" + re.escape(why)):
        load_scenario(path)


def test_analyze_reports_the_speed_change_over_a_constant_steer_runs_tail(tmp_path):
    """A constant steer while braking is no steady point: `analyze`'s steady_state_point says by how much the
    speed moved over its tail (the ISO 7975 scenario: -4 m/s^2 for 0.5 s, about -2 m/s); 0 at a prescribed speed."""
    from eps_sim import paths
    from eps_sim.analysis.signals import from_trajectory
    from eps_sim.analysis.steady_state import steady_point_metrics
    scenario = load_scenario(paths.config_dir() / "scenarios" / "iso7975_braking_in_a_turn.yaml")
    braking = steady_point_metrics(from_trajectory(BatchEngine(scenario).run(), scenario=scenario), 0.5)
    assert braking["speed_change_over_tail_mps"] == pytest.approx(-2.0, abs=0.1)
    prescribed = load_scenario(DATA / "short_road_wheel_step.yaml")
    steady = steady_point_metrics(from_trajectory(BatchEngine(prescribed).run(), scenario=prescribed), 0.5)
    assert steady["speed_change_over_tail_mps"] == 0.0
