"""eps_sim.analysis: metrics on synthetic signals with known answers, bag reading, bad inputs, and
one end-to-end run through the ROS nodes (recorded) whose analysis equals the batch engine's."""
from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy import signal

from eps_sim import paths
from eps_sim.analysis import AnalysisError, ManoeuvreInfo, RunSignals, analyze, load_signals
from eps_sim.analysis.eps import eps_metrics
from eps_sim.analysis.frequency import frequency_response, frequency_response_metrics, sine_response
from eps_sim.analysis.manoeuvre import manoeuvre_info
from eps_sim.analysis.steady_state import speed_sweep_metrics, steady_state_metrics
from eps_sim.analysis.step import step_steer_metrics
from eps_sim.analysis.swd import sine_with_dwell_metrics
from eps_sim.analysis.weave import weave_loop_metrics
from eps_sim.batch.engine import BatchEngine
from eps_sim.driver.manoeuvres import Chirp, ChirpParams, SineWithDwell, SineWithDwellParams
from eps_sim.scenario import load_scenario
from helpers import run_python_m

SCENARIOS = paths.config_dir() / "scenarios"
DT = 0.001


def synthetic(t: np.ndarray, **signals: np.ndarray) -> RunSignals:
    return RunSignals(source="synthetic", kind="trajectory", time=t, signals=dict(signals), dt=float(t[1] - t[0]),
                      vehicle={"body": {"cg_to_front_axle": 1.2, "cg_to_rear_axle": 1.3, "gravity": 9.81},
                               "steering": {"steering_ratio": 15.0}})


def step_input(t: np.ndarray, ts: float, amplitude: float = 0.4) -> np.ndarray:
    """An ideal step at ts whose sample at ts is exactly 50 % (so t0 = ts exactly)."""
    u = np.where(t > ts + 1e-12, amplitude, 0.0)
    u[np.argmin(np.abs(t - ts))] = 0.5 * amplitude
    return u


# ----------------------------------------------------------------------------------- ISO 7401 step
def test_first_order_step_response_time_is_tau_ln10_without_overshoot():
    t = np.arange(0.0, 5.0 + DT / 2, DT)
    ts, tau, gain = 1.0, 0.2, 0.45
    u = step_input(t, ts)
    tau_t = np.clip(t - ts, 0.0, None)
    r = gain * 0.4 * (1.0 - np.exp(-tau_t / tau))
    a_y = 10.0 * r
    m = step_steer_metrics(synthetic(t, **{"plant.theta_h": u, "vehicle.r": r, "vehicle.a_y": a_y}))
    assert m["t0_s"] == pytest.approx(ts, abs=1e-12)
    yr = m["yaw_rate"]
    assert yr["response_time_s"] == pytest.approx(tau * math.log(10.0), abs=2e-6)
    assert yr["rise_time_10_90_s"] == pytest.approx(tau * math.log(9.0), abs=2e-6)
    assert yr["overshoot_ratio"] == 0.0 and yr["peak_response_time_s"] is None and yr["peak_rad_s"] is None
    assert yr["gain_1_s"] == pytest.approx(gain, rel=1e-7)      # settled to exp(-17.5)
    assert m["lateral_acceleration"]["gain_mps2_per_rad"] == pytest.approx(10 * gain, rel=1e-7)


@pytest.mark.parametrize("zeta", [0.3, 0.6])
def test_second_order_step_overshoot_and_peak_time_are_exact(zeta):
    t = np.arange(0.0, 8.0 + DT / 2, DT)
    ts, wn = 0.5, 2 * math.pi * 1.2
    wd = wn * math.sqrt(1 - zeta ** 2)
    tau = np.clip(t - ts, 0.0, None)
    y = 1 - np.exp(-zeta * wn * tau) * (np.cos(wd * tau) + zeta / math.sqrt(1 - zeta ** 2) * np.sin(wd * tau))
    m = step_steer_metrics(synthetic(t, **{"plant.theta_h": step_input(t, ts), "vehicle.r": 0.2 * y,
                                           "vehicle.a_y": 4.0 * y}))
    for key in ("yaw_rate", "lateral_acceleration"):
        assert m[key]["overshoot_ratio"] == pytest.approx(math.exp(-zeta * math.pi / math.sqrt(1 - zeta ** 2)),
                                                          rel=1e-5)
        assert m[key]["peak_response_time_s"] == pytest.approx(math.pi / wd, abs=5e-6)   # dt / 200
    assert m["yaw_rate"]["peak_rad_s"] == pytest.approx(0.2 * (1 + m["yaw_rate"]["overshoot_ratio"]), rel=1e-7)


def test_step_without_a_step_is_an_analysis_error():
    t = np.arange(0.0, 2.0, DT)
    z = np.zeros_like(t)
    with pytest.raises(AnalysisError, match="does not change"):
        step_steer_metrics(synthetic(t, **{"plant.theta_h": z, "vehicle.r": z, "vehicle.a_y": z}))


# ----------------------------------------------------------------------------------- ISO 7401 frequency
def chirp_info(sweep: str = "linear") -> ManoeuvreInfo:
    shape = Chirp(ChirpParams(amplitude=0.05, start_frequency=0.1, end_frequency=4.0, sweep_duration=30.0,
                              start_time=1.0, sweep=sweep))
    return ManoeuvreInfo(type="chirp", shape=shape, start_time=1.0, completion_time=shape.completion_time)


SYSTEMS = {
    "first order": signal.lti([0.4], [0.15, 1.0]),
    "second order": signal.lti([0.3 * (2 * math.pi * 1.5) ** 2], [1.0, 2 * 0.3 * 2 * math.pi * 1.5,
                                                                    (2 * math.pi * 1.5) ** 2]),
}


@pytest.mark.parametrize("name", sorted(SYSTEMS))
@pytest.mark.parametrize("sweep", ["linear", "logarithmic"])
def test_chirp_through_known_lti_gives_its_gain_and_phase_at_1hz(name, sweep):
    system = SYSTEMS[name]
    info = chirp_info(sweep)
    t = np.arange(0.0, info.completion_time + 5.0, DT)
    x = np.array([info.shape.value(v) for v in t])
    _, y, _ = signal.lsim(system, x, t)
    h = system.freqresp([2 * math.pi * 1.0])[1][0]
    run = synthetic(t, **{"plant.theta_h": x, "vehicle.r": y, "vehicle.a_y": 5.0 * y})
    m, responses = frequency_response_metrics(run, info)
    for key, scale in (("yaw_rate", 1.0), ("lateral_acceleration", 5.0)):
        assert m[key]["gain_at_1hz"] == pytest.approx(scale * abs(h), rel=0.01)
        assert m[key]["phase_at_1hz_deg"] == pytest.approx(math.degrees(np.angle(h)), abs=1.0)
        assert m[key]["min_coherence_in_band"] > 0.9
    fr = responses["yaw_rate"]
    if name == "second order":     # resonance of a zeta = 0.3 system: wn sqrt(1 - 2 zeta^2)
        assert m["yaw_rate"]["resonance_frequency_hz"] == pytest.approx(1.5 * math.sqrt(1 - 2 * 0.09), rel=0.02)
        assert m["yaw_rate"]["peak_gain"] == pytest.approx(0.3 / (2 * 0.3 * math.sqrt(1 - 0.09)), rel=0.01)
    else:
        assert m["yaw_rate"]["resonance_frequency_hz"] is None
        assert fr.gain[0] == pytest.approx(abs(system.freqresp([2 * math.pi * fr.frequency_hz[0]])[1][0]), rel=0.01)


def test_welch_h1_on_a_log_chirp_is_within_two_percent():
    system, info = SYSTEMS["second order"], chirp_info("logarithmic")
    t = np.arange(0.0, info.completion_time + 5.0, DT)
    x = np.array([info.shape.value(v) for v in t])
    _, y, _ = signal.lsim(system, x, t)
    fr = frequency_response(t, x, y, band=(0.1, 4.0), segment_s=10.0)
    gain, phase = fr.at(1.0)
    h = system.freqresp([2 * math.pi])[1][0]
    assert gain == pytest.approx(abs(h), rel=0.02)
    assert phase == pytest.approx(math.degrees(np.angle(h)), abs=2.0)


def test_sinusoid_pair_gives_exact_gain_and_phase():
    t = np.arange(0.0, 10.0, DT)
    f, gain, phase = 1.0, 0.37, math.radians(-52.0)
    x = 0.1 * np.sin(2 * math.pi * f * t)
    y = gain * 0.1 * np.sin(2 * math.pi * f * t + phase)
    g, p = sine_response(t, x, y, f, 1.0, 9.0)
    assert g == pytest.approx(gain, rel=1e-9) and p == pytest.approx(-52.0, abs=1e-7)


# ----------------------------------------------------------------------------------- ISO 13674-1 weave
def test_weave_of_a_linear_plus_hysteresis_relation():
    f, amplitude, k, t_hyst, c = 0.2, 2.0, 0.8, 0.3, 0.05
    t = np.arange(0.0, 15.0, DT)
    w = 2 * math.pi * f
    a_y = amplitude * np.sin(w * t)
    torque = k * a_y + t_hyst * np.cos(w * t)       # an elliptical loop: width 2*t_hyst at a_y = 0
    angle = c * a_y                                  # no angle hysteresis
    m = weave_loop_metrics(t, a_y, torque, angle, gravity=9.81)
    assert m["torque_gradient_at_zero_ay_Nm_per_mps2"] == pytest.approx(k, rel=1e-3)
    assert m["torque_at_zero_ay_Nm"] == pytest.approx(t_hyst, rel=1e-6)
    assert m["torque_hysteresis_Nm"] == pytest.approx(2 * t_hyst, rel=1e-6)
    assert m["torque_offset_at_zero_ay_Nm"] == pytest.approx(0.0, abs=1e-9)
    ratio = t_hyst / (k * amplitude)
    assert m["ay_at_zero_torque_mps2"] == pytest.approx(t_hyst / k / math.sqrt(1 + ratio ** 2), rel=1e-6)
    assert m["steering_sensitivity_mps2_per_rad"] == pytest.approx(1 / c, rel=1e-9)
    assert m["steering_wheel_angle_hysteresis_deg"] == pytest.approx(0.0, abs=1e-9)
    assert m["torque_gradient_at_zero_ay_Nm_per_g"] == pytest.approx(k * 9.81, rel=1e-3)


# ----------------------------------------------------------------------------------- FMVSS 126
def test_sine_with_dwell_yaw_rate_ratios_and_displacement():
    amplitude, start, tau, peak = math.radians(120.0), 1.0, 0.5, 0.6
    shape = SineWithDwell(SineWithDwellParams(amplitude=amplitude, start_time=start))
    t = np.arange(0.0, 6.0 + DT / 2, DT)
    angle = np.array([shape.value(v) for v in t])
    t_peak = start + 1.5                               # inside the dwell, on a sample
    first = 0.8 * peak * np.exp(-((t - (start + 0.4)) / 0.2) ** 2)
    second = np.where(t <= t_peak, -peak * np.exp(-((t - t_peak) / 0.3) ** 2), -peak * np.exp(-(t - t_peak) / tau))
    r = first + second
    y = 0.9 * np.clip(t - 1.0, 0.0, None) ** 2
    m = sine_with_dwell_metrics(synthetic(t, **{"plant.theta_h": angle, "vehicle.r": r, "vehicle.y": y}))
    cos = shape.completion_time
    bos = start + math.asin(math.radians(5.0) / amplitude) / (2 * math.pi * 0.7)
    assert m["cos_s"] == pytest.approx(cos, abs=1e-6)
    assert m["bos_s"] == pytest.approx(bos, abs=1e-5)
    assert m["yaw_rate_peak_rad_s"] == pytest.approx(-peak, rel=1e-12)
    assert m["yaw_rate_peak_time_s"] == pytest.approx(t_peak, abs=1e-9)
    assert m["yaw_rate_ratio_1_00s"] == pytest.approx(math.exp(-(cos + 1.0 - t_peak) / tau), rel=1e-4)
    assert m["yaw_rate_ratio_1_75s"] == pytest.approx(math.exp(-(cos + 1.75 - t_peak) / tau), rel=1e-4)
    assert m["fmvss126_yaw_stability_pass"] is True
    expected = 0.9 * ((bos + 1.07 - 1.0) ** 2 - (bos - 1.0) ** 2)
    assert m["lateral_displacement_1_07s_m"] == pytest.approx(expected, rel=1e-5)


# ----------------------------------------------------------------------------------- EPS
def test_eps_assist_share_and_current():
    t = np.arange(0.0, 4.0, DT)
    torsion = 2.0 * np.sin(2 * math.pi * 0.5 * t)
    current = 20.0 * np.sin(2 * math.pi * 0.5 * t)
    run = synthetic(t, **{"plant.torsion_bar_torque": torsion, "controller.assist_torque": 3.0 * torsion,
                          "plant.motor_current": current, "vehicle.a_y": 2.5 * torsion})
    m = eps_metrics(run)
    assert m["assist_share_mean"] == pytest.approx(0.75) and m["assist_share_at_peak_load"] == pytest.approx(0.75)
    assert m["motor_current_max_abs_A"] == pytest.approx(20.0, rel=1e-6)
    assert m["motor_current_rms_A"] == pytest.approx(20.0 / math.sqrt(2), rel=1e-6)
    assert m["torsion_bar_torque_gradient_Nm_per_mps2"] == pytest.approx(0.4, rel=1e-9)


# ----------------------------------------------------------------------------------- batch runs of the model
def batch_run(tmp_path: Path, name: str, **changes) -> RunSignals:
    data = yaml.safe_load((SCENARIOS / f"{name}.yaml").read_text())
    for key, value in changes.items():
        data[key] = value
    tmp_path.mkdir(parents=True, exist_ok=True)
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data))
    BatchEngine(load_scenario(path)).run().save(tmp_path / "trajectory.npz")
    return load_signals(tmp_path / "trajectory.npz", scenario=path)


@pytest.mark.parametrize("dof", ["bicycle", "roll3dof"])
def test_understeer_gradient_of_a_steer_ramp_equals_the_linear_model(tmp_path, dof):
    from eps_sim.models import handling
    from eps_sim.models.suspension import roll_parameters
    run = batch_run(tmp_path, "analysis_sis", model={"dof": dof, "linear": True})
    m = steady_state_metrics(run, manoeuvre_info(run))
    v = load_scenario(SCENARIOS / "analysis_sis.yaml").vehicle
    k = handling.understeer_gradient(v.body, v.tyres)
    if dof == "roll3dof":
        k += handling.roll_understeer_gradient(v.body, v.tyres, v.kinematics, roll_parameters(v))
        assert m["roll_gradient"]["deg_per_g"] == pytest.approx(5.0, rel=2e-3)     # the file's roll gradient
    assert m["understeer_gradient"]["rad_per_mps2"] == pytest.approx(k, rel=2e-3)
    assert m["understeer_gradient"]["deg_per_g"] == pytest.approx(handling.to_deg_per_g(k, v.body.gravity), rel=2e-3)
    # the steering-wheel (ISO 4138) gradient adds the steering compliance: more understeer
    assert m["understeer_gradient_steering_wheel"]["rad_per_mps2"] > m["understeer_gradient"]["rad_per_mps2"]


def test_chirp_yaw_rate_to_road_wheel_matches_the_3dof_transfer_function(tmp_path):
    from eps_sim.models.suspension import roll_parameters
    from eps_sim.models.vehicle.roll3dof import roll3dof_matrices
    run = batch_run(tmp_path, "analysis_chirp")
    info = manoeuvre_info(run)
    assert info.type == "chirp"
    m, _ = frequency_response_metrics(run, info)
    assert m["yaw_rate"]["gain_low_frequency"] > 0 and m["lateral_acceleration"]["phase_at_1hz_deg"] < 0
    v = load_scenario(SCENARIOS / "analysis_chirp.yaml").vehicle
    a, b = roll3dof_matrices(v.body, v.tyres, v.kinematics, roll_parameters(v), 22.222)
    s = 2j * math.pi
    h = np.linalg.solve(s * np.eye(4) - a, np.asarray(b, dtype=float))[1]       # r / delta at 1 Hz
    fr = frequency_response(run.time, run["plant.road_wheel_angle"], run["vehicle.r"], band=(0.1, 3.0))
    gain, phase = fr.at(1.0)
    assert gain == pytest.approx(abs(h), rel=0.01)
    assert phase == pytest.approx(math.degrees(np.angle(h)) - 360 * DT, abs=0.5)   # one-step lockstep delay


def test_weave_and_sine_with_dwell_scenarios_analyse(tmp_path):
    weave = analyze(batch_run(tmp_path / "w", "analysis_weave").source, scenario=SCENARIOS / "analysis_weave.yaml")
    w = weave["metrics"]["weave"]
    assert weave["manoeuvre"] == "weave" and w["zero_crossings"]["a_y"] >= 4
    assert w["torque_gradient_at_zero_ay_Nm_per_mps2"] > 0 and w["torque_at_zero_ay_Nm"] > 0
    swd = analyze(batch_run(tmp_path / "s", "analysis_swd").source, scenario=SCENARIOS / "analysis_swd.yaml")
    s = swd["metrics"]["sine_with_dwell"]
    assert swd["standard"].startswith("FMVSS 126")
    assert s["cos_s"] == pytest.approx(1.0 + 1 / 0.7 + 0.5, abs=2e-3)
    assert abs(s["yaw_rate_ratio_1_00s"]) < 0.35 and s["lateral_displacement_1_07s_m"] > 1.0


def test_the_weave_scenario_draws_a_steering_feel_curve_and_the_seeds_damping_would_not(tmp_path):
    """analysis_weave.yaml states a typical EPS motor damping (docs/MODEL.md §9.2): the loop's torque
    at zero a_y is a fraction of its peak, with a torque gradient through 0 a_y. The same weave with
    seed 001's B_m (18 N*m*s/rad at the column) is almost all damping: a loop nearly as wide as high."""
    path = SCENARIOS / "analysis_weave.yaml"
    feel = analyze(batch_run(tmp_path / "feel", "analysis_weave").source, scenario=path)["metrics"]["weave"]
    assert 1.8 < feel["peak_lateral_acceleration_mps2"] < 2.6
    assert 1.5 < feel["peak_torque_Nm"] < 2.5
    assert 0.15 < feel["torque_at_zero_ay_Nm"] / feel["peak_torque_Nm"] < 0.5
    assert 0.3 < feel["torque_gradient_at_zero_ay_Nm_per_mps2"] < 3.0
    seed_damping = load_scenario(path, {"vehicle.steering.motor_damping": 0.02})
    BatchEngine(seed_damping).run().save(tmp_path / "seed.npz")
    seed = analyze(load_signals(tmp_path / "seed.npz", scenario=path).source, scenario=path)["metrics"]["weave"]
    assert seed["torque_at_zero_ay_Nm"] / seed["peak_torque_Nm"] > 0.9


def test_the_linear_sideslip_is_v_over_u_and_equals_the_bicycles_closed_form(tmp_path):
    """step metrics give both sideslips: atan2(v, u) (vehicle.beta) and the linear references' v/u,
    which for the linear bicycle is the steady state of m(v' + u r) = F_yf + F_yr, I r' = a F_yf - b F_yr
    (Genta / Milliken): x = -A^-1 B delta."""
    run = batch_run(tmp_path, "analysis_step_short", model={"dof": "bicycle", "linear": True},
                    timing={"dt": 0.001, "duration": 6.0})
    m = step_steer_metrics(run)
    from eps_sim.params.vehicle import load_vehicle
    car = load_vehicle(SCENARIOS.parent / "vehicles" / "seed000_luo2020.yaml")
    mass, inertia = car.body.mass, car.body.yaw_inertia
    a, b = car.body.cg_to_front_axle, car.body.cg_to_rear_axle
    cf, cr, u = car.tyres.front_cornering_stiffness, car.tyres.rear_cornering_stiffness, m["speed_mps"]
    matrix = np.array([[-(cf + cr) / (mass * u), -u - (a * cf - b * cr) / (mass * u)],
                       [-(a * cf - b * cr) / (inertia * u), -(a * a * cf + b * b * cr) / (inertia * u)]])
    v_per_delta = -np.linalg.solve(matrix, np.array([cf / mass, a * cf / inertia]))[0]
    delta = m["road_wheel_angle_steady_rad"]
    assert m["sideslip_steady_linear_rad"] == pytest.approx(v_per_delta / u * delta, rel=1e-4)
    assert m["sideslip_steady_rad"] == pytest.approx(math.atan(m["sideslip_steady_linear_rad"]), rel=1e-6)
    assert m["sideslip_steady_rad"] != m["sideslip_steady_linear_rad"]


def test_speed_sweep_points_equal_the_bicycle_yaw_rate_gain(tmp_path):
    speeds = [10.0, 25.0, 40.0]
    times, table = [0.0], [speeds[0]]
    for i, u in enumerate(speeds):
        if i:
            times.append(times[-1] + 0.5)
            table.append(u)
        times.append(times[-1] + 6.0)
        table.append(u)
    run = batch_run(tmp_path, "analysis_step_short", model={"dof": "bicycle", "linear": True},
                    timing={"dt": 0.005, "duration": times[-1]},
                    driver={"mode": "angle", "speed": {"type": "table", "time": times, "speed": table},
                            "manoeuvre": {"type": "step", "amplitude": 0.1, "start_time": 0.1}})
    m = speed_sweep_metrics(run, manoeuvre_info(run))
    assert [p["speed_mps"] for p in m["points"]] == pytest.approx(speeds)
    for p in m["points"]:
        assert p["yaw_rate_gain_road_wheel_1_s"] == pytest.approx(p["speed_mps"] / (2.5 + 8e-4 * p["speed_mps"] ** 2),
                                                                  rel=1e-4)
    assert m["understeer_gradient"]["rad_per_mps2"] == pytest.approx(8e-4, rel=1e-3)


# ----------------------------------------------------------------------------------- bags
def _stamp(msg, k: int) -> None:
    ns = int(round(k * DT * 1e9))
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)


def make_messages(k: int) -> dict:
    """One step of every simulator topic, with distinct values (field -> value known to the test)."""
    from geometry_msgs.msg import TwistStamped, WrenchStamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu, JointState

    from eps_sim.parts.frames import quaternion_from_roll_yaw
    x = 1e-3 * k
    msgs = {}
    js = JointState(name=["handwheel", "column", "assist_motor", "road_wheel"],
                    position=[x, 0.9 * x, 27 * x, 0.06 * x], velocity=[1.0, 0.9, 27.0, 0.06],
                    effort=[2.0 + x, 1.5 + x, 0.3, -4.0])
    msgs["/steering/joint_states"] = js
    msgs["/driver/handwheel_command"] = JointState(name=["handwheel"], position=[x], velocity=[1.0])
    msgs["/eps/assist_torque"] = JointState(name=["assist_total", "boost", "damping", "active_return",
                                                  "inertia_compensation"], effort=[3 * x, 2 * x, x, 0.0, 0.0])
    msgs["/eps/motor_command"] = JointState(name=["assist_motor"], effort=[10 * x])
    odom = Odometry()
    odom.pose.pose.position.x, odom.pose.pose.position.y = 20 * x, x * x
    q = quaternion_from_roll_yaw(0.02 * x, 0.5 * x)
    o = odom.pose.pose.orientation
    o.x, o.y, o.z, o.w = q
    odom.twist.twist.linear.x, odom.twist.twist.linear.y = 22.0, -0.1 * x
    odom.twist.twist.angular.x, odom.twist.twist.angular.z = 0.01, 0.5
    msgs["/vehicle/odom"] = odom
    imu = Imu()
    imu.linear_acceleration.y, imu.linear_acceleration.z = 11.0 * x, 9.807
    msgs["/vehicle/imu"] = imu
    msgs["/vehicle/slip"] = JointState(name=["front_slip_angle", "rear_slip_angle", "sideslip_angle"],
                                       position=[0.03 * x, 0.02 * x, -0.01 * x])
    msgs["/vehicle/understeer"] = JointState(name=["understeer_angle", "road_wheel_angle", "kinematic_steer_angle"],
                                             position=[0.004 * x, 0.06 * x, 0.056 * x])
    msgs["/steering/motor"] = JointState(name=["motor_current", "motor_voltage", "assist_torque_column"],
                                         effort=[10 * x, 1.0, 6 * x])
    for topic, fy in (("/vehicle/front_axle/wrench", 100 * x), ("/vehicle/rear_axle/wrench", 90 * x),
                      ("/vehicle/steering_axis_moment", 100 * x)):
        w = WrenchStamped()
        w.wrench.force.y, w.wrench.torque.z = fy, -0.045 * fy
        msgs[topic] = w
    sp = TwistStamped()
    sp.twist.linear.x = 22.0
    msgs["/driver/speed_command"] = sp
    for m in msgs.values():
        _stamp(m, k)
    return msgs


def write_bag(path: Path, n: int, topics=None, scenario_text: str | None = None, skip=()) -> Path:
    from rclpy.serialization import serialize_message

    from eps_sim.bag import BagWriter
    custom = {"dt_ns": str(int(DT * 1e9))}
    if scenario_text is not None:
        custom["scenario"] = scenario_text
    with BagWriter(path, custom_data=custom) as w:
        first = make_messages(0)
        wanted = [t for t in first if topics is None or t in topics]
        for topic in wanted:
            w.add_topic(topic, type(first[topic]).__module__.split(".")[0] + "/msg/" + type(first[topic]).__name__)
        for k in range(n):
            msgs = make_messages(k)
            for topic in wanted:
                if (topic, k) in skip:
                    continue
                w.write(topic, int(round(k * DT * 1e9)), serialize_message(msgs[topic]))
    return path


STEP_SCENARIO = (SCENARIOS / "analysis_step_short.yaml").read_text()


def test_bag_fields_map_to_trajectory_names(tmp_path):
    run = load_signals(write_bag(tmp_path / "b", 50, scenario_text=STEP_SCENARIO,
                                 skip={("/vehicle/imu", 7)}))
    x = 1e-3 * np.arange(50)
    assert run.kind == "bag" and run.dt == pytest.approx(DT) and run.time[-1] == pytest.approx(49 * DT)
    expected = {
        "plant.theta_h": x, "plant.theta_c": 0.9 * x, "plant.road_wheel_angle": 0.06 * x,
        "plant.torsion_bar_torque": 1.5 + x, "plant.handwheel_torque": 2.0 + x, "driver.handwheel_angle": x,
        "controller.assist_torque": 3 * x, "controller.boost_component": 2 * x, "controller.motor_command": 10 * x,
        "plant.motor_current": 10 * x, "plant.assist_torque_column": 6 * x, "vehicle.x": 20 * x, "vehicle.y": x * x,
        "vehicle.speed": np.full(50, 22.0), "vehicle.v": -0.1 * x, "vehicle.r": np.full(50, 0.5),
        "vehicle.phi_dot": np.full(50, 0.01), "vehicle.phi": 0.02 * x, "vehicle.psi": 0.5 * x,
        "vehicle.a_y": 11.0 * x, "vehicle.alpha_f": 0.03 * x, "vehicle.alpha_r": 0.02 * x, "vehicle.beta": -0.01 * x,
        "vehicle.understeer_angle": 0.004 * x, "vehicle.F_yf": 100 * x, "vehicle.F_yr": 90 * x,
        "vehicle.steering_axis_moment": -4.5 * x, "driver.speed": np.full(50, 22.0),
    }
    for name, values in expected.items():
        np.testing.assert_allclose(run[name], values, atol=1e-12, err_msg=name)
    assert run.interpolated == {"vehicle.a_x": 1, "vehicle.a_y": 1}   # the missing step: interpolated, counted
    assert run.scenario["name"] == "analysis_step_short" and manoeuvre_info(run).type == "step"


def cli(*args: str) -> subprocess.CompletedProcess:
    return run_python_m("eps_sim.analysis.cli", *args, timeout=120)


def test_analyze_says_on_one_line_when_a_bag_lacks_steps_and_not_otherwise(tmp_path):
    """A bag with lost samples (a recovered one, a foreign recorder's) is analysed on filled-in steps:
    the command says so on stderr, naming the signal that lacks most; a whole bag gets no warning."""
    whole = cli(str(write_bag(tmp_path / "whole", 400, scenario_text=STEP_SCENARIO)), "--out", str(tmp_path / "a"),
                "--no-plots", "--manoeuvre", "none")
    assert whole.returncode == 0 and whole.stderr == "", whole.stderr
    gap = {("/vehicle/imu", k) for k in range(100, 130)} | {("/vehicle/odom", 200)}
    holed = cli(str(write_bag(tmp_path / "holed", 400, scenario_text=STEP_SCENARIO, skip=gap)),
                "--out", str(tmp_path / "b"), "--no-plots", "--manoeuvre", "none")
    assert holed.returncode == 0, holed.stderr
    warning = holed.stderr.strip().splitlines()
    assert len(warning) == 1 and warning[0].startswith("eps-sim analyze: warning: "), holed.stderr
    assert "lack steps of the run (vehicle.a_" in warning[0] and ": 30 of 400)" in warning[0], warning[0]
    gaps = json.loads((tmp_path / "b" / "metrics.json").read_text())["interpolated_samples"]
    assert gaps["vehicle.a_y"] == 30 and gaps["vehicle.speed"] == 1


def assert_clean_error(proc: subprocess.CompletedProcess, *fragments: str) -> None:
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("eps-sim analyze: error: "), proc.stderr
    assert "Traceback" not in proc.stderr
    for f in fragments:
        assert f in lines[0], lines[0]


def test_bad_inputs_give_one_line_errors_and_exit_2(tmp_path):
    out = tmp_path / "out"
    assert_clean_error(cli(tmp_path / "missing", "--out", out), "no such bag directory")
    (tmp_path / "notes.txt").write_text("not a bag")
    assert_clean_error(cli(tmp_path / "notes.txt", "--out", out), "not a bag")
    (tmp_path / "plain").mkdir()
    assert_clean_error(cli(tmp_path / "plain", "--out", out), "not a bag")
    # an empty bag (topics, no messages)
    empty = write_bag(tmp_path / "empty", 0, scenario_text=STEP_SCENARIO)
    assert_clean_error(cli(empty, "--out", out), "no messages")
    # a truncated file: bytes cut off the end of the MCAP file
    bag = write_bag(tmp_path / "trunc", 300, scenario_text=STEP_SCENARIO)
    mcap = next(bag.glob("*.mcap"))
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) * 2 // 3])
    assert_clean_error(cli(bag, "--out", out), "truncated")
    # a bag without the topics the step metrics need
    partial = write_bag(tmp_path / "partial", 50, topics={"/vehicle/odom", "/vehicle/imu"}, scenario_text=STEP_SCENARIO)
    assert_clean_error(cli(partial, "--out", out), "plant.theta_h", "/steering/joint_states")
    # a bag with none of the simulator's topics
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock

    from eps_sim.bag import BagWriter
    with BagWriter(tmp_path / "clock") as w:
        w.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        w.write("/clock", 0, serialize_message(Clock()))
    assert_clean_error(cli(tmp_path / "clock", "--out", out), "none of the simulator's topics")
    # a bag without a scenario: the manoeuvre is unknown unless --manoeuvre is given
    anonymous = write_bag(tmp_path / "anon", 50)
    assert_clean_error(cli(anonymous, "--out", out), "--manoeuvre")
    # a truncated trajectory.npz
    np.savez_compressed(tmp_path / "t.npz", time=np.arange(100) * DT, vehicle__r=np.zeros(100))
    raw = (tmp_path / "t.npz").read_bytes()
    (tmp_path / "trajectory.npz").write_bytes(raw[: len(raw) // 2])
    assert_clean_error(cli(tmp_path / "trajectory.npz", "--out", out), "not a readable trajectory.npz")
    assert not (out / "metrics.json").exists()


def test_manoeuvre_override_and_json_output(tmp_path):
    bag = write_bag(tmp_path / "anon", 400)
    proc = cli(bag, "--out", tmp_path / "out", "--manoeuvre", "constant", "--no-plots")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert doc["manoeuvre"] == "constant" and doc["manoeuvre_source"] == "--manoeuvre"
    assert doc["metrics"]["steady_state_point"]["yaw_rate_rad_s"] == pytest.approx(0.5)
    assert doc["metrics"]["eps"]["motor_current_max_abs_A"] == pytest.approx(10 * 0.399)


# ----------------------------------------------------------------------------------- end to end (ROS)
@pytest.mark.ros
@pytest.mark.slow
def test_recorded_step_steer_analysis_equals_the_batch_engine(tmp_path):
    from eps_sim.runner import run_scenario
    from helpers import isolated_env
    scenario = load_scenario(SCENARIOS / "analysis_step_short.yaml")
    traj = BatchEngine(scenario).run()
    bag = tmp_path / "run" / "bag"
    result = run_scenario(scenario, tmp_path / "run", env=isolated_env(), wall_timeout_s=180)
    assert result.returncode == 0, result.message
    proc = cli(bag, "--out", tmp_path / "an")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((tmp_path / "an" / "metrics.json").read_text())
    assert doc["manoeuvre"] == "step" and doc["standard"].startswith("ISO 7401")
    assert {"time_histories.png", "step_response.png", "eps.png"} <= set(doc["plots"])
    assert all((tmp_path / "an" / p).stat().st_size > 1000 for p in doc["plots"])
    traj.save(tmp_path / "trajectory.npz")
    ref = analyze(tmp_path / "trajectory.npz", scenario=scenario.path)
    bag_step, ref_step = doc["metrics"]["step_steer"], ref["metrics"]["step_steer"]
    assert bag_step["yaw_rate"]["gain_1_s"] == pytest.approx(ref_step["yaw_rate"]["gain_1_s"], abs=1e-9)
    assert bag_step["yaw_rate_gain_road_wheel_1_s"] == pytest.approx(ref_step["yaw_rate_gain_road_wheel_1_s"],
                                                                     abs=1e-9)
    assert bag_step["yaw_rate"]["steady_state_rad_s"] == pytest.approx(
        float(np.mean(traj["vehicle.r"][-500:])), abs=1e-12)
    run = load_signals(bag)
    for name, values in run.signals.items():      # the bag carries the batch trajectory, field by field
        if name in traj.signals:
            np.testing.assert_allclose(values, traj[name], rtol=0, atol=1e-12, err_msg=name)
    from eps_sim.nodes import topics
    every_run = {t for t, _, _ in topics.ALL_TOPICS}     # not the topics only some scenarios add (faults, supervision)
    carried = {f"{part}.{output}" for part, output, topic, _ in topics.CARRIERS
               if topic in every_run} - {"driver.handwheel_torque"}  # angle mode
    assert carried <= set(run.signals), carried - set(run.signals)     # every carried output read, and
    assert carried - set(traj.signals) == {"vehicle.road_wheel_angle"}   # the rest compared above (the body's copy of its input)


@pytest.mark.parametrize("seconds", [0.0, 1e-13, 0.001, 0.5, 0.5 + 1e-10, 3.0, 1e9, -1.0],
                         ids=["zero", "under-a-sample", "one-step", "half-second", "just-over", "whole", "huge",
                              "negative"])
@pytest.mark.parametrize("strided", [False, True], ids=["contiguous", "strided"])
def test_a_tail_mean_is_the_mean_of_the_samples_in_its_window(seconds, strided):
    """tail_mean (every steady value of the analysis): the mean of the samples with t >= t_end - seconds
    (1e-12 s of slack), at least the last one, bit for bit as numpy's mean of those samples."""
    from eps_sim.analysis._numeric import tail_mean
    t = np.arange(3001) * 1e-3
    values = np.random.default_rng(7).standard_normal(2 * t.size) * 1e3 + 5.0
    y = values[::2] if strided else values[:t.size]
    inside = t >= t[-1] - seconds + 1e-12
    expected = float(np.mean(y[inside])) if inside.any() else float(y[-1])
    assert tail_mean(t, y, seconds) == expected
