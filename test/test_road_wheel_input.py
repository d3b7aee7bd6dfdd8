"""driver.input: road_wheel -- the vehicle alone: the manoeuvre's angle is the road-wheel angle and the
steering rigid (SteeringColumn rigid), so the linear bicycle follows its textbook equations exactly."""
from __future__ import annotations

import re

import numpy as np
import pytest
import yaml
from scipy.signal import cont2discrete

from eps_sim.batch.engine import BatchEngine
from eps_sim.driver import make_driver_config
from eps_sim.params import ParameterError
from eps_sim.runner import run_scenario
from eps_sim.scenario import load_scenario
from helpers import DATA, isolated_env, signals_from_bag

SCENARIO = DATA / "short_road_wheel_step.yaml"


def bicycle_zoh(scenario, speed: float, dt: float):
    """The linear bicycle of the textbooks (Genta; Milliken & Milliken; seed 000 eq. 18) in v, r with
    axle cornering stiffnesses, x' = A x + B delta, discretised exactly with delta held over a step."""
    car = scenario.vehicle
    m, i_z = car.body.mass, car.body.yaw_inertia
    a, b = car.body.cg_to_front_axle, car.body.cg_to_rear_axle
    cf, cr, u = car.tyres.front_cornering_stiffness, car.tyres.rear_cornering_stiffness, speed
    matrix = np.array([[-(cf + cr) / (m * u), -u - (a * cf - b * cr) / (m * u)],
                       [-(a * cf - b * cr) / (i_z * u), -(a * a * cf + b * b * cr) / (i_z * u)]])
    ad, bd, *_ = cont2discrete((matrix, np.array([[cf / m], [a * cf / i_z]]), np.eye(2), np.zeros((2, 1))), dt)
    return ad, bd[:, 0]


def test_a_road_wheel_step_steers_the_textbook_bicycle_exactly():
    scenario = load_scenario(SCENARIO)
    run = BatchEngine(scenario).run()
    delta, r, v = run["plant.road_wheel_angle"], run["vehicle.r"], run["vehicle.v"]
    ad, bd = bicycle_zoh(scenario, 22.222, scenario.timing.dt)
    x, expected = np.zeros(2), [np.zeros(2)]
    for k in range(1, len(delta)):        # step k holds the road-wheel angle of step k-1 (the exchange)
        x = ad @ x + bd * delta[k - 1]
        expected.append(x)
    expected = np.array(expected)
    assert np.max(np.abs(v - expected[:, 0])) < 1e-12 and np.max(np.abs(r - expected[:, 1])) < 1e-12
    assert delta[-1] == 0.02                                   # the manoeuvre's road-wheel angle
    ratio = scenario.vehicle.steering.steering_ratio
    assert np.array_equal(run["plant.theta_h"], run["plant.theta_c"])
    assert np.allclose(run["plant.road_wheel_angle"], run["plant.theta_c"] / ratio, rtol=1e-15, atol=0)
    assert not np.any(run["plant.torsion_bar_torque"]) and not np.any(run["plant.assist_torque_column"])
    # the handwheel torque holds the road load: T_h = -M_sa / G_b
    assert np.allclose(run["plant.handwheel_torque"][1:], -run["vehicle.steering_axis_moment"][:-1] / ratio,
                       rtol=1e-15, atol=0)


def test_its_steady_yaw_gain_is_u_over_l_plus_k_us_u2():
    """Steady state of a longer run: r/delta = u / (l + K_us u^2), K_us = (m/l)(b/C_f - a/C_r)."""
    data = yaml.safe_load(SCENARIO.read_text())
    data["timing"]["duration"] = 8.0
    data["vehicle"] = str((DATA.parents[1] / "config" / "vehicles" / "seed000_luo2020.yaml").resolve())
    data["controller"] = "none"
    scenario = load_scenario(_write(data))
    run = BatchEngine(scenario).run()
    car = scenario.vehicle
    l = car.body.cg_to_front_axle + car.body.cg_to_rear_axle
    k_us = car.body.mass / l * (car.body.cg_to_rear_axle / car.tyres.front_cornering_stiffness
                                - car.body.cg_to_front_axle / car.tyres.rear_cornering_stiffness)
    assert run["vehicle.r"][-1] / run["plant.road_wheel_angle"][-1] == pytest.approx(22.222 / (l + k_us * 22.222 ** 2),
                                                                                     rel=1e-6)


def _write(data) -> "Path":
    import tempfile
    from pathlib import Path
    path = Path(tempfile.mkdtemp()) / "scenario.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize("change, key, why", [
    ({"mode": "torque", "manoeuvre": {"type": "step", "amplitude": 1.0, "start_time": 0.2}}, "driver.input",
     "road_wheel needs mode angle"),
    ({"input": "rack"}, "driver.input", "must be one of ['handwheel', 'road_wheel']"),
])
def test_a_road_wheel_input_the_model_cannot_take_is_one_error(change, key, why):
    driver = dict(yaml.safe_load(SCENARIO.read_text())["driver"], **change)
    with pytest.raises(ParameterError, match=re.escape(f"my.yaml: {key}: ") + ".*" + re.escape(why)) as caught:
        make_driver_config(driver, "my.yaml")
    assert caught.value.key == key and why in caught.value.reason and caught.value.file == "my.yaml"


@pytest.mark.ros
@pytest.mark.slow
def test_the_ros_nodes_give_the_batch_engines_road_wheel_run(tmp_path):
    scenario = load_scenario(SCENARIO)
    result = run_scenario(scenario, tmp_path, env=isolated_env(), wall_timeout_s=120)
    assert result.returncode == 0, result.message
    sig = signals_from_bag(tmp_path / "bag")
    run = BatchEngine(scenario).run()
    for name in ("vehicle.r", "vehicle.v", "plant.road_wheel_angle", "plant.torsion_bar_torque"):
        assert np.array_equal(sig[name], run[name]), name


def test_variants_of_a_road_wheel_run_as_arrays_equal_their_single_runs():
    from eps_sim.batch.variants import VariantEngine
    scenarios = [load_scenario(SCENARIO, {"vehicle.tyres.front_cornering_stiffness": c}) for c in (4e4, 5e4, 6e4)]
    names = ["vehicle.r", "vehicle.v", "plant.road_wheel_angle", "plant.handwheel_torque"]
    for scenario, trajectory in zip(scenarios, VariantEngine(scenarios).run(signals=names)):
        single = BatchEngine(scenario).run()
        for name in names:
            assert np.array_equal(trajectory[name], single[name]), name


def test_the_rate_limit_caps_the_commanded_angle_rate_and_reaches_the_manoeuvres_angle():
    scenario = load_scenario(SCENARIO)                     # 0.02 rad in 0.01 s, limited to 0.5 rad/s
    run = BatchEngine(scenario).run()
    delta, dt = run["plant.road_wheel_angle"], scenario.timing.dt
    rates = np.diff(delta) / dt
    assert np.max(rates) == pytest.approx(0.5, rel=1e-12) and np.min(rates) >= 0.0
    assert np.count_nonzero(rates > 0.4999) in (39, 40)       # 0.02 rad at 0.5 rad/s: 40 steps (the last rounded)
    assert np.count_nonzero(rates) <= 41
    assert delta[-1] == pytest.approx(0.02, abs=1e-17)
    # a limit never reached: the road wheels follow the manoeuvre's angle at every step (the limiter
    # commands the rate to the next step's angle, so even the ramp's kinks are met exactly)
    free = load_scenario(SCENARIO, {"driver.rate_limit.value": 1e6})
    manoeuvre = make_driver_config(free.driver, str(free.path)).manoeuvre
    wanted = np.array([manoeuvre.value(k * dt) for k in range(free.timing.steps + 1)])
    assert np.allclose(BatchEngine(free).run()["plant.road_wheel_angle"], wanted, rtol=0, atol=1e-17)


@pytest.mark.parametrize("change, key, why", [
    ({"mode": "torque", "input": "handwheel", "manoeuvre": {"type": "step", "amplitude": 1.0, "start_time": 0.2}},
     "driver.rate_limit", "needs mode angle and a manoeuvre"),
    ({"rate_limit": {"value": -1.0, "unit": "rad/s"}}, "driver.rate_limit.value", "must be > 0"),
    ({"rate_limit": {"value": 30.0, "unit": "deg/s"}}, "driver.rate_limit.value", "unit"),
])
def test_a_rate_limit_the_driver_cannot_apply_is_one_error(change, key, why):
    driver = dict(yaml.safe_load(SCENARIO.read_text())["driver"], **change)
    with pytest.raises(ParameterError, match=re.escape(f"my.yaml: {key}: ") + ".*" + re.escape(why)) as caught:
        make_driver_config(driver, "my.yaml")
    assert caught.value.key == key and why in caught.value.reason, caught.value


def test_simple_magic_formula_tyres_at_small_slip_give_the_linear_bicycle_of_their_b_c_d_f_z(tmp_path):
    """The nonlinear bicycle on B, C, D, E tyres, steered by a small road-wheel angle, turns with the
    steady yaw gain of the linear bicycle whose axle cornering stiffness is B C D F_z (static load)."""
    config = DATA.parents[1] / "config"
    car = yaml.safe_load((config / "vehicles" / "seed000_luo2020.yaml").read_text())
    car["tyres"]["front_simple_magic_formula"] = {"B": 10.0, "C": 1.9, "D": 1.0, "E": 0.97}
    car["tyres"]["rear_simple_magic_formula"] = {"B": 12.0, "C": 1.9, "D": 1.0, "E": 0.97}
    (tmp_path / "car.yaml").write_text(yaml.safe_dump(car, sort_keys=False))
    data = yaml.safe_load(SCENARIO.read_text())
    data.update(vehicle=str(tmp_path / "car.yaml"), controller="none", timing={"dt": 0.001, "duration": 6.0},
                model={"dof": "bicycle", "linear": False, "tyre_model": "simple_magic_formula"})
    data["driver"]["manoeuvre"]["amplitude"] = 0.002
    path = tmp_path / "scenario.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    scenario = load_scenario(path)
    run = BatchEngine(scenario).run()
    body = scenario.vehicle.body
    front_load, rear_load = body.static_axle_loads()
    cf, cr = 10.0 * 1.9 * front_load, 12.0 * 1.9 * rear_load
    a, b, l, u = body.cg_to_front_axle, body.cg_to_rear_axle, body.wheelbase, 22.222
    k_us = body.mass / l * (b / cf - a / cr)
    gain = run["vehicle.r"][-1] / run["plant.road_wheel_angle"][-1]
    assert gain == pytest.approx(u / (l + k_us * u * u), rel=2e-3)


def _frequency_response(tmp_path, dt: float, frequency: float = 1.0) -> tuple[complex, complex, complex, complex]:
    """(r/delta, a_y/delta) of the linear bicycle at ``frequency`` from a run's samples (a least-squares
    sine fit over the last 6 s of 12), and the textbook's continuous H(j omega) of each."""
    data = yaml.safe_load(SCENARIO.read_text())
    data["vehicle"] = str(DATA.parents[1] / "config" / "vehicles" / "seed000_luo2020.yaml")
    data.update(controller="none", timing={"dt": dt, "duration": 12.0}, model={"dof": "bicycle", "linear": True})
    data["driver"].pop("rate_limit")
    data["driver"]["manoeuvre"] = {"type": "sine", "amplitude": 0.01, "frequency": frequency, "start_time": 0.0}
    path = tmp_path / f"sine_{dt}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    scenario = load_scenario(path)
    run = BatchEngine(scenario).run()
    kept = run.time >= 6.0
    omega_t = 2.0 * np.pi * frequency * run.time[kept]
    basis = np.column_stack([np.sin(omega_t), np.cos(omega_t), np.ones(kept.sum())])

    def phasor(signal):
        sine, cosine, _ = np.linalg.lstsq(basis, run[signal][kept], rcond=None)[0]
        return sine + 1j * cosine
    delta = phasor("plant.road_wheel_angle")
    car = scenario.vehicle
    m, i_z = car.body.mass, car.body.yaw_inertia
    a, b = car.body.cg_to_front_axle, car.body.cg_to_rear_axle
    cf, cr, u = car.tyres.front_cornering_stiffness, car.tyres.rear_cornering_stiffness, 22.222
    matrix = np.array([[-(cf + cr) / (m * u), -u - (a * cf - b * cr) / (m * u)],
                       [-(a * cf - b * cr) / (i_z * u), -(a * a * cf + b * b * cr) / (i_z * u)]])
    s = 2j * np.pi * frequency
    v, r = np.linalg.solve(s * np.eye(2) - matrix, np.array([cf / m, a * cf / i_z]))
    return phasor("vehicle.r") / delta, phasor("vehicle.a_y") / delta, r, s * v + u * r


def test_the_exchange_delays_the_yaw_rate_half_a_step_and_a_ys_error_is_first_order_in_dt(tmp_path):
    """docs/MODEL.md §8.2: the body holds the plant's delta of step k-1 over its step k (ZOH): its states
    lag the recorded delta by half a step (r: gain exact, phase -omega dt/2), while a_y's direct term
    C_f delta / m is the held delta_{k-1} at t_k, a full step: the two delays mix, and a_y/delta errs in
    gain and phase by amounts proportional to dt (+0.35 %, -0.25 deg at 1 Hz and 1 ms)."""
    errors = {}
    for dt in (0.001, 0.0005):
        r_measured, a_y_measured, r_exact, a_y_exact = _frequency_response(tmp_path, dt)
        half_step = -np.degrees(np.pi * dt)           # -omega dt / 2 at 1 Hz, in degrees
        assert abs(r_measured / r_exact) == pytest.approx(1.0, abs=1e-5)
        assert np.degrees(np.angle(r_measured / r_exact)) == pytest.approx(half_step, abs=0.002)
        errors[dt] = (abs(a_y_measured / a_y_exact) - 1.0, np.degrees(np.angle(a_y_measured / a_y_exact)))
    gain, phase = errors[0.001]
    assert 0.003 < gain < 0.004 and -0.27 < phase < -0.23
    assert errors[0.001][0] / errors[0.0005][0] == pytest.approx(2.0, rel=0.02)   # first order in dt
    assert errors[0.001][1] / errors[0.0005][1] == pytest.approx(2.0, rel=0.02)
