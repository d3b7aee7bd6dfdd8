"""Tests of the linear stability analysis (eps_sim.stability): `eps-sim stability` and its library.

What is checked, and against what:

* the analytic A (model matrices + controller gains) equals the numerical Jacobian of the model
  derivative functions (bicycle_rates / roll3dof_rates, tyre lateral(), column_derivatives, the
  controller's own tables), for both vehicle models, both handwheel modes, both motor outputs;
* the seed-001 parameter set as printed: eigenvalues equal those of a matrix assembled by hand
  in this file from the printed numbers; no critical speed (manual and with assist); the
  paper's own system (2.2) is block triangular; what B_h does;
* a known answer: an oversteering bicycle's critical speed sqrt(-l/k_us) to 1e-6 relative;
* the linearisation against the simulator: the batch engine's free response after a handwheel
  release is reproduced exactly by the sampled-lockstep model, and a least-squares damped-sinusoid
  fit of it gives the predicted damping and frequency within 2 %;
* both Lyapunov tests; bad input gives StabilityError; the CLI writes its files.
"""
from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import eigvals, solve_continuous_lyapunov
from scipy.optimize import brentq

from eps_sim.batch.engine import BatchEngine
from eps_sim.control import AssistParams, BoostCurve, load_assist_params
from eps_sim.params.vehicle import VehicleParams
from eps_sim.scenario import load_scenario
from eps_sim.stability import (ControllerGains, StabilityError, StabilityOptions, analyse_stability, critical_speed,
                               critical_speeds, exact_lyapunov_test, linear_model, modes_of, seed_lyapunov_test,
                               spectral_abscissa, stability_map)
from eps_sim.stability.cli import main as stability_main
from eps_sim.stability.delay import pade_delay
from eps_sim.stability.fit import fit_damped_sinusoid, zero_crossing_estimate
from eps_sim.stability.gains import boost_curve_slope, controller_gains
from eps_sim.stability.model import LinearModel
from eps_sim.stability.seed001 import PAPER_CRITICAL_SPEED, printed_closed_form_speed, printed_system
from helpers import doc_golden

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config"
SPEEDS = np.linspace(1.0, 100.0, 100)


@pytest.fixture(scope="module")
def default_controller() -> AssistParams:
    return load_assist_params(CONFIG / "controllers" / "column_eps_default.yaml")


def steering_variant(vehicle: VehicleParams, **changes: float) -> VehicleParams:
    return dataclasses.replace(vehicle, steering=dataclasses.replace(vehicle.steering, **changes))


def tyre_variant(vehicle: VehicleParams, **changes: float) -> VehicleParams:
    return dataclasses.replace(vehicle, tyres=dataclasses.replace(vehicle.tyres, **changes))


def sorted_eigenvalues(matrix: np.ndarray) -> np.ndarray:
    values = eigvals(matrix)
    return values[np.lexsort((values.imag, values.real))]


# --------------------------------------------------------------------------------------------
# The hand-assembled seed-001 car (independent of eps_sim.stability): printed numbers, our frame
# --------------------------------------------------------------------------------------------
# 001 §2: m 2000, I_z 3000, L1 1.0, L2 1.8, K_f = K_r = 140000 (axle), J_h 0.0298, B_h 0.0261,
# K_s 115, J_c 0.0044, B_c 0.3, J_m 5e-5, B_m 0.02, G_a 30, G_b 15; d = 0.008 m read as the
# pneumatic trail t_p (vehicle file), no caster trail. State (v, r, theta_h, omega_h, theta_c, omega_c).

def hand_assembled_seed001(u: float, b_h: float = 0.0261, motor_damping: float = 0.02,
                           return_gain: float = 0.0, extra_column_damping: float = 0.0) -> np.ndarray:
    m, iz, a, b, cf, cr = 2000.0, 3000.0, 1.0, 1.8, 140000.0, 140000.0
    j_h, k_s, j_c, b_c, j_m, g_a, g_b, t_p = 0.0298, 115.0, 0.0044, 0.3, 5e-5, 30.0, 15.0, 0.008
    j_eq = j_c + g_a ** 2 * j_m                        # motor rigid with the column, theta_m = G_a theta_c
    b_eq = b_c + g_a ** 2 * motor_damping + extra_column_damping
    k_trail = t_p * cf                                 # M_sa = M_zf = -t_p C_F alpha_f
    out = np.zeros((6, 6))
    out[0, 0] = -(cf + cr) / (m * u)
    out[0, 1] = -(a * cf - b * cr) / (m * u) - u
    out[0, 4] = cf / (m * g_b)                        # delta = theta_c / G_b
    out[1, 0] = -(a * cf - b * cr) / (iz * u)
    out[1, 1] = -(a * a * cf + b * b * cr) / (iz * u)
    out[1, 4] = a * cf / (iz * g_b)
    out[2, 3] = 1.0
    out[3, 2], out[3, 3], out[3, 4] = -k_s / j_h, -b_h / j_h, k_s / j_h
    out[4, 5] = 1.0
    # alpha_f = theta_c/G_b - (v + a r)/u; the column sees M_sa / G_b
    out[5, 0] = k_trail / (u * g_b * j_eq)
    out[5, 1] = k_trail * a / (u * g_b * j_eq)
    out[5, 2] = k_s / j_eq
    out[5, 4] = -(k_s + k_trail / g_b ** 2 + return_gain) / j_eq
    out[5, 5] = -b_eq / j_eq
    return out


# --------------------------------------------------------------------------------------------
# Analytic assembly == numerical Jacobian of the simulator's model functions
# --------------------------------------------------------------------------------------------

def all_couplings(vehicle: VehicleParams) -> VehicleParams:
    """seed 000 (caster trail, roll steer, roll camber, camber stiffness) plus a roll-rate term."""
    kin = dataclasses.replace(vehicle.kinematics, roll_lateral_front=0.05, roll_lateral_rear=-0.03,
                              roll_steer_rear=0.02)
    return dataclasses.replace(vehicle, roll_kinematics=kin)


def voltage_controller(params: AssistParams) -> AssistParams:
    return dataclasses.replace(params, output="voltage")


@pytest.mark.parametrize("dof", ["bicycle", "roll3dof"])
@pytest.mark.parametrize("handwheel", ["free", "held"])
@pytest.mark.parametrize("controller_kind, torque", [("manual", 0.0), ("default", 0.0), ("default", 2.5),
                                                     ("default", 0.65), ("voltage", 3.5), ("voltage_inductance", 3.5)])
def test_analytic_assembly_equals_numerical_jacobian(seed000, default_controller, dof, handwheel, controller_kind,
                                                     torque) -> None:
    vehicle = all_couplings(seed000)
    controller: AssistParams | None = None
    if controller_kind == "default":
        controller = default_controller
    elif controller_kind.startswith("voltage"):
        controller = voltage_controller(default_controller)
        if controller_kind == "voltage_inductance":
            vehicle = steering_variant(vehicle, motor_inductance=2e-4)
    options = StabilityOptions(dof=dof, handwheel=handwheel, operating_torque=torque)
    analytic = linear_model(vehicle, controller, 25.0, options)
    numerical = linear_model(vehicle, controller, 25.0, dataclasses.replace(options, method="numerical"))
    assert analytic.state_names == numerical.state_names
    scale = np.max(np.abs(analytic.matrix), axis=1, keepdims=True)   # per row: rows differ by 1e6
    assert np.allclose(analytic.matrix / scale, numerical.matrix / scale, rtol=0.0, atol=1e-7)
    if controller is not None and torque > 0.3:  # outside the deadband the boost loop is closed
        k_b = controller_gains(controller, 25.0, torque).boost
        assert k_b > 0.1
        j = analytic.index("torque_filter")
        assert np.any(analytic.matrix[:, j] != 0.0)


def test_numerical_jacobian_with_brush_tyres_matches(seed001, default_controller) -> None:
    """The brush tyre's small-slip limit is the linear tyre (trail a/3 = 0.024/3 = t_p = 0.008 m)."""
    for controller in (None, default_controller):
        analytic = linear_model(seed001, controller, 30.0).matrix
        brush = linear_model(seed001, controller, 30.0, StabilityOptions(method="numerical", tyre_model="brush")).matrix
        scale = np.max(np.abs(analytic), axis=1, keepdims=True)
        assert np.allclose(analytic / scale, brush / scale, atol=1e-6)


def test_analytic_and_numerical_disagree_when_the_model_changes(seed000) -> None:
    """The comparison can fail: the numerical Jacobian sees a caster trail the analytic model is told is absent."""
    vehicle = all_couplings(seed000)
    analytic = linear_model(tyre_variant(vehicle, front_mechanical_trail=0.0), None, 25.0).matrix
    numerical = linear_model(vehicle, None, 25.0, StabilityOptions(method="numerical")).matrix
    assert not np.allclose(analytic, numerical, rtol=1e-6, atol=1e-9)


def test_boost_slope_from_the_table(default_controller) -> None:
    curve = default_controller.boost_curve
    assert boost_curve_slope(curve, 0.0, 30.0) == 0.0                      # deadband 0.3 N*m
    assert boost_curve_slope(curve, 0.2, 0.0) == 0.0
    # 0 m/s row, between 2 and 3 N*m: (20.0 - 10.5) / 1 = 9.5 (the curve file's 'steepest slope')
    assert boost_curve_slope(curve, 2.5, 0.0) == pytest.approx(9.5)
    # 25 m/s: halfway between the 20 and 30 m/s rows, segment 1.5-2 N*m: ((2.8-1.5) + (1.6-0.8)) / 2 / 0.5
    assert boost_curve_slope(curve, -1.75, 25.0) == pytest.approx(((2.8 - 1.5) + (1.6 - 0.8)) / 2 / 0.5)
    h = 1e-6
    for torque, speed in ((0.65, 10.0), (3.5, 30.0), (4.5, 12.0)):
        numeric = (curve.assist_torque(torque + h, speed) - curve.assist_torque(torque - h, speed)) / (2 * h)
        assert boost_curve_slope(curve, torque, speed) == pytest.approx(numeric, rel=1e-6)


# --------------------------------------------------------------------------------------------
# The seed-001 parameter set as printed
# --------------------------------------------------------------------------------------------

#: Our model's eigenvalues of the printed seed-001 set at 30 m/s, manual steering (docs/STABILITY.md).
SEED001_30MS = [-363.9506, -5.5904 - 5.7023j, -5.5904 + 5.7023j, -3.5469 - 62.5801j, -3.5469 + 62.5801j, -0.3582]


@pytest.mark.parametrize("u", [5.0, 30.0, 33.14, 60.0], ids=lambda u: f"u={u:g}")
def test_seed001_eigenvalues_equal_the_hand_assembled_matrix(seed001, u) -> None:
    ours = linear_model(seed001, None, u)
    assert ours.state_names == ("v", "r", "theta_h", "omega_h", "theta_c", "omega_c")
    assert np.allclose(sorted_eigenvalues(ours.matrix), sorted_eigenvalues(hand_assembled_seed001(u)),
                       rtol=1e-9, atol=1e-9)


def test_seed001_eigenvalues_at_30_m_s_are_the_documented_ones(seed001) -> None:
    at30 = sorted_eigenvalues(linear_model(seed001, None, 30.0).matrix)
    assert np.allclose(at30, sorted_eigenvalues(np.diag(SEED001_30MS)), atol=1e-4)


def test_seed001_has_no_critical_speed(seed001, default_controller) -> None:
    """The printed set: stable at every speed up to 100 m/s, manual and with the default assist;
    the paper's 33.14 m/s is not a stability boundary of this model."""
    for controller in (None, default_controller):
        for delay in ("none", "discrete"):
            options = StabilityOptions(delay=delay)
            assert critical_speeds(seed001, controller, options, grid=SPEEDS) == []
            assert max(spectral_abscissa(seed001, controller, u, options) for u in SPEEDS) < 0.0
    # independent: the hand-assembled matrix is Hurwitz at the paper's speed and around it
    for u in (PAPER_CRITICAL_SPEED - 1.0, PAPER_CRITICAL_SPEED, PAPER_CRITICAL_SPEED + 1.0):
        assert np.max(eigvals(hand_assembled_seed001(u)).real) < -0.3
    # the slowest mode is the column returning under the aligning moment: -> 0 as u -> 0
    slow = [modes_of(linear_model(seed001, None, u))[0] for u in (1.0, 30.0)]
    assert slow[0].name == "column" and slow[0].eigenvalue.real == pytest.approx(-0.000887, rel=2e-3)
    assert slow[1].eigenvalue.real == pytest.approx(-0.3582, abs=1e-4)


def test_seed001_reflected_motor_damping_is_60_times_b_c(seed001) -> None:
    s = seed001.steering
    assert s.motor_gear_ratio ** 2 * s.motor_damping == pytest.approx(18.0)
    assert s.motor_gear_ratio ** 2 * s.motor_damping / s.column_damping == pytest.approx(60.0)
    a = linear_model(seed001, None, 30.0)
    j_eq = s.column_inertia + s.motor_gear_ratio ** 2 * s.motor_inertia
    assert a.matrix[a.index("omega_c"), a.index("omega_c")] == pytest.approx(-18.3 / j_eq)


def test_seed001_printed_system_is_block_triangular_and_stable(seed001) -> None:
    """Eq. (2.2) drops T_z and T_a: eigenvalues = bicycle (beta form) + handwheel/column (J_c, B_c, no
    road load) + -B_m/J_m."""
    from eps_sim.models.vehicle import bicycle_matrices_beta
    s = seed001.steering
    k, j_h, j_c = s.torsion_bar_stiffness, s.handwheel_inertia, s.column_inertia
    column = np.array([[0, 1, 0, 0], [-k / j_h, -s.handwheel_damping / j_h, k / j_h, 0],
                       [0, 0, 0, 1], [k / j_c, 0, -k / j_c, -s.column_damping / j_c]])
    for u in SPEEDS:
        printed = printed_system(seed001, u).matrix
        bicycle, _ = bicycle_matrices_beta(seed001.body, seed001.tyres, u)
        expected = np.concatenate([eigvals(bicycle), eigvals(column), [-s.motor_damping / s.motor_inertia]])
        assert np.allclose(sorted_eigenvalues(printed), sorted_eigenvalues(np.diag(expected)), rtol=1e-9, atol=1e-9)
        # without T_z nothing ties the handwheel + column to the ground: one zero eigenvalue (free
        # rotation), the rest stable -- marginally stable at every speed, no critical speed
        values = eigvals(printed)
        assert np.sum(np.abs(values) < 1e-9) == 1
        assert np.max(values[np.abs(values) >= 1e-9].real) < 0.0
    # the printed closed-form speed condition, evaluated as printed, is not 33.14 m/s either
    assert printed_closed_form_speed(seed001) == doc_golden("printed_closed_form_speed")


def handwheel_mode(vehicle: VehicleParams, controller, speed: float, options: StabilityOptions | None = None):
    return next(m for m in modes_of(linear_model(vehicle, controller, speed, options)) if m.name == "handwheel")


def test_effect_of_handwheel_damping_on_the_printed_set(seed001) -> None:
    """B_h does not create or move a critical speed here: it damps the 10 Hz handwheel mode."""
    zetas = []
    for b_h in (0.0, 0.0261, 0.1, 0.5, 1.0):
        vehicle = steering_variant(seed001, handwheel_damping=b_h)
        assert critical_speeds(vehicle, None, grid=SPEEDS) == []
        mode = handwheel_mode(vehicle, None, 30.0)
        expected = [s for s in eigvals(hand_assembled_seed001(30.0, b_h=b_h)) if s.imag > 50.0][0]
        assert mode.eigenvalue == pytest.approx(expected, rel=1e-9)
        zetas.append(mode.damping_ratio)
    assert zetas == doc_golden("handwheel_mode_zeta")          # docs/STABILITY.md §5.3, each to its rounding
    # the handwheel mode needs a negative B_h to go unstable, at about -0.185 N*m*s/rad at any speed
    mp = stability_map(seed001, None, None, [1.0, 30.0, 60.0], "damping", np.linspace(-0.3, 0.1, 21))
    for _, values in mp.boundary:
        assert values == pytest.approx((-0.185,), abs=2e-3)


def test_motor_damping_at_the_column_gives_a_critical_speed_raised_by_b_h(seed001) -> None:
    """If B_m were already referred to the column (G_a^2 B_m = 0.02, not 18 N*m*s/rad), the free-control
    steer/yaw mode (about 1.1 Hz) goes unstable near the paper's speed, and B_h raises that speed,
    as seed 001 §2 says. Checked against brentq on the hand-assembled matrix."""
    found = []
    for b_h in (0.0, 0.0261, 0.1):
        vehicle = steering_variant(seed001, motor_damping=0.02 / 900.0, handwheel_damping=b_h)
        crit = critical_speed(vehicle, None, speed_range=(1.0, 100.0), samples=100)
        assert crit is not None and crit.loses_stability_with_speed

        def abscissa(u: float, b_h: float = b_h) -> float:
            return float(np.max(eigvals(hand_assembled_seed001(u, b_h=b_h, motor_damping=0.02 / 900.0)).real))

        assert crit.speed == pytest.approx(brentq(abscissa, 20.0, 60.0, xtol=1e-12), rel=1e-8)
        assert crit.mode.frequency_hz == pytest.approx(1.08, abs=0.01)
        assert abs(crit.mode.eigenvalue.real) < 1e-8
        found.append(crit.speed)
    assert found == pytest.approx([34.79, 36.17, 40.07], abs=0.01)
    # the speed x B_h map finds the same critical speeds along its speed axis
    mp = stability_map(steering_variant(seed001, motor_damping=0.02 / 900.0), None, None, np.linspace(20, 60, 9),
                       "damping", [0.0, 0.0261, 0.1])
    assert [speeds[0] for _, speeds in mp.critical] == pytest.approx(found, rel=1e-8)


# --------------------------------------------------------------------------------------------
# Known answer: the oversteering bicycle
# --------------------------------------------------------------------------------------------

def oversteering(vehicle: VehicleParams) -> VehicleParams:
    """seed 001 with the axle distances swapped: a = 1.8, b = 1.0 -> k_us = -0.00408 rad/(m/s^2)."""
    body = dataclasses.replace(vehicle.body, cg_to_front_axle=1.8, cg_to_rear_axle=1.0)
    return dataclasses.replace(vehicle, body=body)


def test_oversteering_bicycle_critical_speed(seed001) -> None:
    vehicle = oversteering(seed001)
    m, l, a, b = 2000.0, 2.8, 1.8, 1.0
    cf = cr = 140000.0
    k_us = m * (b * cr - a * cf) / (l * cf * cr)           # 000 eq. 18, rad/(m/s^2)
    expected = math.sqrt(-l / k_us)                         # 000 §2.1.3
    assert expected == pytest.approx(26.19160, rel=1e-6)
    crit = critical_speed(vehicle, None, StabilityOptions(subsystem="vehicle"), speed_range=(1.0, 60.0), samples=60)
    assert crit is not None and crit.loses_stability_with_speed
    assert crit.speed == pytest.approx(expected, rel=1e-6)
    assert crit.mode.name in ("sideslip+yaw", "yaw+sideslip")
    assert crit.mode.frequency_hz == 0.0                    # a real eigenvalue crosses zero (divergence)
    # with the steering coupled but no aligning moment, the column cannot feed the vehicle back:
    # with active return centring the column the car loses stability at the same speed
    no_trail = tyre_variant(vehicle, pneumatic_trail=0.0, front_mechanical_trail=0.0)
    centring = ControllerGains(name="return_only", output="current", boost=0.0, damping=0.0, return_gain=5.0,
                               inertia=0.0, torque_filter_cutoff=math.inf, acceleration_filter_cutoff=math.inf)
    coupled = critical_speed(no_trail, centring, speed_range=(1.0, 60.0), samples=60)
    assert coupled is not None and coupled.speed == pytest.approx(expected, rel=1e-6)
    # the same holds for the 3-DOF model without roll steer / camber (roll does not reach the tyres)
    three = critical_speed(vehicle, None, StabilityOptions(dof="roll3dof", subsystem="vehicle"),
                           speed_range=(1.0, 60.0), samples=60)
    assert three is not None and three.speed == pytest.approx(expected, rel=1e-6)
    # and the coupled car with its aligning-moment feedback has a different critical speed
    feedback = critical_speed(vehicle, None, speed_range=(1.0, 60.0), samples=60)
    assert feedback is not None and abs(feedback.speed / expected - 1.0) > 1e-3


def test_free_column_without_road_load_has_a_zero_eigenvalue(seed001) -> None:
    """Torque mode, no vehicle: the column rotates freely (zero eigenvalue); coupled, M_sa closes it."""
    steering_only = linear_model(seed001, None, 30.0, StabilityOptions(subsystem="steering"))
    assert np.min(np.abs(eigvals(steering_only.matrix))) < 1e-9
    assert steering_only.spectral_abscissa() == pytest.approx(0.0, abs=1e-9)
    assert critical_speeds(seed001, None, StabilityOptions(subsystem="steering"), grid=[10.0, 20.0, 30.0]) == []
    assert linear_model(seed001, None, 30.0).spectral_abscissa() < -0.3


# --------------------------------------------------------------------------------------------
# The linearisation against the simulator (batch engine)
# --------------------------------------------------------------------------------------------

THETA_0 = 1e-3  # rad of handwheel offset: 0.115 N*m of torsion, inside the 0.3 N*m boost deadband


def release(scenario_name: str, steps: int, theta_0: float = THETA_0, **overrides):
    """Batch-engine run of a stability_release_* scenario with the handwheel let go from theta_0."""
    scenario = load_scenario(CONFIG / "scenarios" / f"{scenario_name}.yaml")
    if overrides:
        scenario = dataclasses.replace(scenario, **overrides)
    engine = BatchEngine(scenario)
    engine.plant.column.reset(theta_h=theta_0)
    return scenario, engine.run(steps)


def controller_of(scenario) -> AssistParams | None:
    return load_assist_params(scenario.controller_path) if scenario.controller_path is not None else None


def propagate(model: LinearModel, x0: np.ndarray, steps: int) -> np.ndarray:
    out = np.empty((steps + 1, model.size))
    out[0] = x0
    for k in range(steps):
        out[k + 1] = model.matrix @ out[k]
    return out


@pytest.mark.parametrize("name", ["stability_release_manual", "stability_release_assist"])
def test_sampled_lockstep_model_reproduces_the_batch_engine(name) -> None:
    scenario, traj = release(name, 2000)
    model = linear_model(scenario.vehicle, controller_of(scenario), 30.0,
                         StabilityOptions(delay="discrete", controller_dt=scenario.timing.dt))
    x0 = np.zeros(model.size)
    x0[model.index("theta_h")] = THETA_0
    states = propagate(model, x0, 2000)
    for signal, state in (("plant.theta_h", "theta_h"), ("plant.theta_c", "theta_c"), ("plant.omega_c", "omega_c"),
                          ("vehicle.v", "v"), ("vehicle.r", "r")):
        sim = traj[signal]
        assert np.max(np.abs(sim - states[:, model.index(state)])) < 1e-10 * np.max(np.abs(sim))


def fitted_handwheel_mode(traj):
    """LSQ damped sinusoid on the torsion-bar twist theta_h - theta_c, 20 ms .. 1.5 s after release."""
    t = traj.time
    twist = traj["plant.theta_h"] - traj["plant.theta_c"]
    window = (t > 0.02) & (t < 1.5)
    return fit_damped_sinusoid(t[window], twist[window]), zero_crossing_estimate(t[window], twist[window])


def assert_mode_close(fitted, predicted, tolerance: float = 0.02) -> None:
    assert fitted.damping_ratio == pytest.approx(predicted.damping_ratio, rel=tolerance)
    assert fitted.omega == pytest.approx(predicted.eigenvalue.imag, rel=tolerance)


@pytest.mark.parametrize("name", ["stability_release_manual", "stability_release_manual_brush"])
def test_release_oscillates_at_the_predicted_handwheel_mode(name, seed001) -> None:
    """Manual steering, linear and nonlinear (brush tyres, RK4) bodies: the continuous model's
    10 Hz handwheel mode (zeta 0.0566) is what the simulated handwheel does."""
    scenario, traj = release(name, 1500)
    fitted, rough = fitted_handwheel_mode(traj)
    predicted = handwheel_mode(scenario.vehicle, None, 30.0)
    assert predicted.eigenvalue == pytest.approx(-3.5469 + 62.5801j, abs=1e-3)
    assert fitted.rms_residual < 1e-3
    assert_mode_close(fitted, predicted)
    assert_mode_close(rough, predicted, tolerance=0.05)     # zero crossings + log decrement, coarser
    # the check can fail: the model without handwheel damping predicts zeta 0.0496 (docs/STABILITY.md: 14 % off)
    wrong = handwheel_mode(steering_variant(seed001, handwheel_damping=0.0), None, 30.0)
    assert abs(fitted.damping_ratio / wrong.damping_ratio - 1.0) > 0.05


def test_release_with_assist_matches_the_delay_models() -> None:
    scenario, traj = release("stability_release_assist", 1500)
    fitted, _ = fitted_handwheel_mode(traj)
    controller = controller_of(scenario)
    for delay in ("none", "pade", "discrete"):
        assert_mode_close(fitted, handwheel_mode(scenario.vehicle, controller, 30.0, StabilityOptions(delay=delay)))
    exact = handwheel_mode(scenario.vehicle, controller, 30.0, StabilityOptions(delay="discrete"))
    assert fitted.damping_ratio == pytest.approx(exact.damping_ratio, rel=1e-3)


def weave_variant(vehicle: VehicleParams) -> VehicleParams:
    """Seed 001 with B_m referred to the column: the lightly damped 1 Hz steer/yaw mode."""
    return steering_variant(vehicle, motor_damping=0.02 / 900.0)


def test_lightly_damped_steer_yaw_mode_and_its_critical_speed_in_the_simulator(seed001) -> None:
    """r(t) after release: the ~1.05 Hz mode with zeta ~0.064 (docs/STABILITY.md §6: 1.048 Hz, 0.0636), as the
    sampled-lockstep model predicts; the continuous model is ~5 % more damped (the one-step exchange costs phase), so
    for this lightly damped mode the comparison needs delay='discrete'. Below the critical speed the
    simulation decays, above it grows."""
    vehicle = weave_variant(seed001)
    scenario, traj = release("stability_release_manual", 9000, vehicle=vehicle)
    t, r = traj.time, traj["vehicle.r"]
    window = t > 3.0   # after the 12.5 Hz handwheel/column mode (zeta 0.019) has died out
    fitted = fit_damped_sinusoid(t[window], r[window])
    sampled = modes_of(linear_model(vehicle, None, 30.0, StabilityOptions(delay="discrete")))[0]
    continuous = modes_of(linear_model(vehicle, None, 30.0))[0]
    assert sampled.name == "column" and sampled.frequency_hz == doc_golden("steer_yaw_mode_hz")
    assert_mode_close(fitted, sampled, tolerance=0.01)
    assert abs(fitted.damping_ratio / continuous.damping_ratio - 1.0) > 0.03
    crit = critical_speed(vehicle, None, StabilityOptions(delay="discrete"), speed_range=(20.0, 50.0), samples=31)
    assert crit is not None and crit.speed == pytest.approx(35.79, abs=0.01)
    for speed, grows in ((crit.speed - 3.0, False), (crit.speed + 3.0, True)):
        driver = dict(scenario.driver, speed={"type": "constant", "value": speed})
        _, run = release("stability_release_manual", 7000, vehicle=vehicle, driver=driver)
        late = run.time > 3.0
        growth = fit_damped_sinusoid(run.time[late], run["vehicle.r"][late]).sigma
        predicted = modes_of(linear_model(vehicle, None, speed, StabilityOptions(delay="discrete")))[0]
        assert (growth > 0.0) == grows
        assert growth == pytest.approx(predicted.eigenvalue.real, abs=0.02 * abs(predicted.eigenvalue))


def linear_boost_controller(gain: float) -> AssistParams:
    """An assist law that is only a straight boost line T_a = gain * T_f (no deadband, no other terms)."""
    curve = BoostCurve(torque_breakpoints=(0.0, 10.0), speed_breakpoints=(0.0,), assist=((0.0, 10.0 * gain),))
    return AssistParams(name=f"boost_{gain:g}", mode="assist", output="current", torque_sensor_cutoff_frequency=200.0,
                        assist_torque_limit=1e6, current_limit=1e6, boost_curve=curve)


def test_boost_gain_limit_depends_on_the_delay_model_and_the_simulator_agrees(tmp_path, seed001) -> None:
    """Continuous: k_b up to ~231; Padé 1.5 dt: ~72; exact sampled lockstep: ~86 (seed-001 steering,
    200 Hz torque filter, 1 ms). The batch engine with a straight boost line follows the sampled model."""
    base = load_assist_params(CONFIG / "controllers" / "column_eps_default.yaml")
    limits = {}
    for delay in ("none", "pade", "discrete"):
        mp = stability_map(seed001, base, StabilityOptions(delay=delay), [30.0], "assist", np.linspace(0, 300, 61))
        (_, values), = mp.boundary
        limits[delay] = values[0]
    assert limits["pade"] < limits["discrete"] < limits["none"]
    assert limits == pytest.approx({"none": 231.2, "pade": 71.8, "discrete": 86.4}, abs=0.1)
    # straight boost line, no other terms: the sampled model's limit, and the simulator on either side of it
    lines = {k: linear_boost_controller(k) for k in (60.0, 110.0)}
    boundary = stability_map(seed001, lines[60.0], StabilityOptions(delay="discrete"), [30.0], "assist",
                             np.linspace(0, 300, 61)).boundary[0][1][0]
    assert 60.0 < boundary < 110.0
    for gain, controller in lines.items():
        path = tmp_path / f"boost_{gain:g}.yaml"
        path.write_text(json.dumps({
            "format": "eps_sim/controller/1", "name": controller.name, "mode": "assist", "output": "current",
            "torque_sensor_cutoff_frequency": 200.0, "assist_torque_limit": 1e6, "current_limit": 1e6,
            "boost_curve": {"torque_breakpoints": [0.0, 10.0], "speed_breakpoints": [0.0],
                            "assist_torque": [[0.0, 10.0 * gain]]}}), encoding="utf-8")
        scenario, traj = release("stability_release_manual", 400, theta_0=1e-6, controller_path=path)
        model = linear_model(scenario.vehicle, load_assist_params(path), 30.0, StabilityOptions(delay="discrete"))
        x0 = np.zeros(model.size)
        x0[model.index("theta_h")] = 1e-6
        predicted = propagate(model, x0, 400)[:, model.index("theta_c")]
        sim = traj["plant.theta_c"]
        assert np.max(np.abs(sim - predicted)) < 1e-9 * np.max(np.abs(sim))
        late = np.max(np.abs(sim[300:]))
        assert (late > 10.0 * np.max(np.abs(sim[:100]))) == (gain > boundary)


@pytest.mark.parametrize("order", [1, 2, 4], ids=lambda order: f"order={order}")
def test_pade_block_is_an_all_pass_delay(order) -> None:
    tau = 1.5e-3
    a, b, c, d = pade_delay(tau, order)
    for w in (1.0, 100.0, 500.0):
        h = (c @ np.linalg.solve(1j * w * np.eye(order) - a, b) + d)[0, 0]
        assert abs(h) == pytest.approx(1.0, rel=1e-9)
        assert np.angle(h) == pytest.approx(-w * tau, abs=(w * tau) ** (2 * order + 1) + 1e-12)


# --------------------------------------------------------------------------------------------
# Lyapunov tests
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("assisted", [False, True], ids=["manual", "default-controller"])
def test_seed_lyapunov_never_certifies_the_car_and_the_exact_one_certifies_every_stable_speed(
        seed001, default_controller, assisted) -> None:
    controller = default_controller if assisted else None
    report = analyse_stability(seed001, controller, np.linspace(1, 60, 12))
    summary = report.lyapunov_summary()
    assert summary["stable_speeds"] == 12
    assert summary["seed_certified"] == 0            # V = ½Σx² certifies nothing ...
    assert {"theta_h", "theta_c"} <= set(summary["zero_diagonal_states"])   # ... because B_ii = A_ii = 0
    assert summary["exact_certified"] == 12          # P > 0 at every stable speed
    assert report.exact_lyapunov_intervals() == [(1.0, 60.0)]


@pytest.mark.parametrize("u", [10.0, 19.0, 20.5, 40.0], ids=lambda u: f"u={u:g}")
def test_exact_lyapunov_matches_the_eigenvalues_across_a_critical_speed(seed001, u) -> None:
    model = linear_model(oversteering(seed001), None, u, StabilityOptions(subsystem="vehicle"))
    exact = exact_lyapunov_test(model)
    assert exact.certified == (model.spectral_abscissa() < 0.0)
    if exact.certified:
        p = solve_continuous_lyapunov(model.matrix.T, -np.eye(2))
        assert exact.smallest_eigenvalue == pytest.approx(np.min(np.linalg.eigvalsh(p)), rel=1e-9)
    assert not seed_lyapunov_test(model).certified or model.spectral_abscissa() < 0.0


def test_seed_lyapunov_depends_on_the_units_of_the_states(seed001) -> None:
    """On the bicycle alone, (a) certifies a speed band in (v, r) and a different one in 001's (beta, r)."""
    def certified(coordinates: str) -> list[float]:
        from eps_sim.models.vehicle import bicycle_matrices_beta
        out = []
        for u in np.linspace(0.5, 60.0, 120):
            if coordinates == "v":
                model = linear_model(seed001, None, u, StabilityOptions(subsystem="vehicle"))
            else:
                a, _ = bicycle_matrices_beta(seed001.body, seed001.tyres, u)
                model = LinearModel(a, ("beta", "r"), u, "continuous", None, "beta form")
            if seed_lyapunov_test(model).certified:
                out.append(float(u))
        return out
    in_v, in_beta = certified("v"), certified("beta")
    assert in_beta and max(in_beta) == pytest.approx(9.0, abs=0.5)    # the paper's S_2 >= 0 band
    assert in_v != in_beta


def test_seed_lyapunov_on_the_printed_system(seed001) -> None:
    """001's own leading minors of B = sym(A): S_3 = B_33 S_2 = 0 (B_33 = 0, theta_h decoupled from
    beta, omega) and S_4 = -B_34^2 S_2 with B_34 = (1 - K_s/J_h)/2, so S_1 < 0, S_2 > 0, S_3 < 0, S_4 > 0
    can never hold; S_4 = 0 needs K_s = J_h numerically -- the paper's case '1/2 - A33/(2 A31) = 0'."""
    s = seed001.steering
    for u in (5.0, 30.0):
        result = seed_lyapunov_test(printed_system(seed001, u))
        assert not result.certified and "theta_h" in result.zero_diagonal_states
        s1, s2, s3, s4 = result.leading_minors[:4]
        assert s3 == pytest.approx(0.0, abs=1e-9 * abs(s2))
        b34 = 0.5 * (1.0 - s.torsion_bar_stiffness / s.handwheel_inertia)
        assert s4 == pytest.approx(-b34 ** 2 * s2, rel=1e-9)
    ks_equals_jh = steering_variant(seed001, torsion_bar_stiffness=s.handwheel_inertia)
    assert seed_lyapunov_test(printed_system(ks_equals_jh, 30.0)).leading_minors[3] == pytest.approx(0.0, abs=1e-9)


# --------------------------------------------------------------------------------------------
# Bad input, report, CLI
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("speed", [0.0, -5.0, math.nan, math.inf, "fast"])
def test_bad_speed_is_a_stability_error(seed001, speed) -> None:
    with pytest.raises(StabilityError, match="speed"):
        linear_model(seed001, None, speed)  # type: ignore[arg-type]
    with pytest.raises(StabilityError, match="speed"):
        analyse_stability(seed001, None, [10.0, speed])  # type: ignore[list-item]


@pytest.mark.parametrize("changes, match", [
    ({"column_inertia": 0.0, "motor_inertia": 0.0}, "column_inertia .* singular"),
    ({"handwheel_inertia": 0.0}, "handwheel_inertia .* singular"),
    ({"steering_ratio": 0.0}, "steering_ratio"),
    ({"torsion_bar_stiffness": math.nan}, "torsion_bar_stiffness is not finite"),
    ({"handwheel_damping": math.inf}, "handwheel_damping is not finite"),
])
def test_singular_or_non_finite_parameter_set_is_a_stability_error(seed001, changes, match) -> None:
    with pytest.raises(StabilityError, match=match):
        linear_model(steering_variant(seed001, **changes), None, 30.0)
    with pytest.raises(StabilityError, match=match):
        linear_model(steering_variant(seed001, **changes), None, 30.0, StabilityOptions(method="numerical"))


def test_bad_body_and_options_are_stability_errors(seed001) -> None:
    with pytest.raises(StabilityError, match="mass"):
        linear_model(dataclasses.replace(seed001, body=dataclasses.replace(seed001.body, mass=0.0)), None, 30.0)
    with pytest.raises(StabilityError, match="yaw_inertia is not finite"):
        linear_model(dataclasses.replace(seed001, body=dataclasses.replace(seed001.body, yaw_inertia=math.nan)),
                     None, 30.0)
    with pytest.raises(StabilityError, match="delay"):
        StabilityOptions(delay="zoh")
    with pytest.raises(StabilityError, match="boost_gain"):
        StabilityOptions(boost_gain=math.nan)
    with pytest.raises(StabilityError, match="map parameter"):
        stability_map(seed001, None, None, [10.0], "caster")


def test_report_json_and_summary(seed001, tmp_path) -> None:
    report = analyse_stability(seed001, None, np.linspace(5, 60, 12), maps=("damping",),
                               map_values={"damping": [0.0, 0.05, 0.1]}, reference_critical_speed=PAPER_CRITICAL_SPEED)
    files = report.write(tmp_path)
    assert {f.name for f in files} == {"stability.json", "summary.txt", "root_locus.png", "spectral_abscissa.png",
                                       "map_damping.png"}
    data = json.loads((tmp_path / "stability.json").read_text())
    assert data["critical_speed"] is None and data["reference_critical_speed"] == 33.14
    assert data["states"] == ["v", "r", "theta_h", "omega_h", "theta_c", "omega_c"]
    point = data["points"][report.speeds.index(30.0)]
    eig = sorted((complex(m["eigenvalue"]["real"], m["eigenvalue"]["imag"]) for m in point["modes"]),
                 key=lambda z: z.real)
    assert eig[-1] == pytest.approx(-0.3582, abs=1e-4)
    assert len(data["maps"][0]["spectral_abscissa"]) == 3
    text = report.summary()
    assert "no critical speed" in text and "33.14" in text and "handwheel" in text


def test_cli_runs_and_writes_outputs(tmp_path, capsys) -> None:
    out = tmp_path / "stab"
    code = stability_main(["--vehicle", "vehicles/seed001_ning2013.yaml", "--controller", "none", "--speeds",
                           "5:60:12", "--map", "stiffness", "--map-range", "stiffness=50:300:6", "--out", str(out)])
    assert code == 0
    printed = capsys.readouterr().out
    assert "seed001_ning2013" in printed and "reference critical speed 33.14" in printed
    assert (out / "map_stiffness.png").stat().st_size > 1000
    data = json.loads((out / "stability.json").read_text())
    assert data["options"]["delay"] == "none" and len(data["speeds"]) == 12


@pytest.mark.parametrize("speed", [10.0, 30.0, 55.0])
def test_cli_subsystem_vehicle_is_the_bicycle_with_its_steering_locked(tmp_path, capsys, speed, seed001) -> None:
    """--subsystem vehicle: the states v, r and the eigenvalues of the closed-form bicycle (locked
    steering, delta = 0: Genta/Milliken) s^2 - tr(A) s + det(A) = 0 with
    A = [[-(Cf+Cr)/(m u), -u - (a Cf - b Cr)/(m u)], [-(a Cf - b Cr)/(I u), -(a^2 Cf + b^2 Cr)/(I u)]]."""
    code = stability_main(["--vehicle", "vehicles/seed001_ning2013.yaml", "--controller", "none", "--subsystem",
                           "vehicle", "--speeds", f"{speed}:{speed}:1", "--no-plots", "--out", str(tmp_path)])
    assert code == 0 and "subsystem vehicle" in capsys.readouterr().out
    data = json.loads((tmp_path / "stability.json").read_text())
    assert data["states"] == ["v", "r"] and data["options"]["subsystem"] == "vehicle"
    body, tyres = seed001.body, seed001.tyres
    m, i_z, a, b = body.mass, body.yaw_inertia, body.cg_to_front_axle, body.cg_to_rear_axle
    cf, cr, u = tyres.front_cornering_stiffness, tyres.rear_cornering_stiffness, speed
    matrix = np.array([[-(cf + cr) / (m * u), -u - (a * cf - b * cr) / (m * u)],
                       [-(a * cf - b * cr) / (i_z * u), -(a * a * cf + b * b * cr) / (i_z * u)]])
    expected = sorted((z for z in np.linalg.eigvals(matrix) if z.imag >= 0.0), key=lambda z: (z.real, z.imag))  # a mode a pair
    got = sorted((complex(mode["eigenvalue"]["real"], mode["eigenvalue"]["imag"]) for mode in data["points"][0]["modes"]),
                 key=lambda z: (z.real, z.imag))
    assert np.allclose(got, expected, rtol=1e-9, atol=1e-12), (got, expected)


def test_cli_subsystem_steering_has_the_column_states_only(tmp_path, capsys) -> None:
    code = stability_main(["--vehicle", "vehicles/seed001_ning2013.yaml", "--controller", "controllers/column_eps_default.yaml",
                           "--subsystem", "steering", "--handwheel", "held", "--speeds", "10:40:4", "--no-plots",
                           "--out", str(tmp_path)])
    captured = capsys.readouterr()
    assert code == 0 and "subsystem steering" in captured.out and captured.err == ""
    data = json.loads((tmp_path / "stability.json").read_text())
    assert not {"v", "r"} & set(data["states"]) and {"theta_c", "omega_c"} <= set(data["states"])
    assert all(point["stable"] for point in data["points"])


def test_cli_with_scenario_and_discrete_delay(tmp_path, capsys) -> None:
    code = stability_main(["--scenario", str(CONFIG / "scenarios" / "stability_release_assist.yaml"), "--speeds",
                           "10:40:4", "--delay", "discrete", "--no-plots", "--out", str(tmp_path)])
    assert code == 0
    assert "column_eps_default" in capsys.readouterr().out
    assert json.loads((tmp_path / "stability.json").read_text())["options"]["controller_dt"] == 0.001


@pytest.mark.parametrize("argv, message", [
    (["--vehicle", "vehicles/seed001_ning2013.yaml", "--speeds", "0:10:5"], "speed must be > 0"),
    (["--vehicle", "vehicles/no_such_car.yaml"], "file not found"),
    (["--vehicle", "vehicles/seed001_ning2013.yaml", "--speeds", "fast"], "--speeds"),
    (["--speeds", "1:2:2"], "--vehicle FILE or --scenario FILE"),
])
def test_cli_bad_input_prints_one_error_line(tmp_path, capsys, argv, message) -> None:
    code = stability_main([*argv, "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err and "Traceback" not in err


def drawn(monkeypatch, draw) -> "object":
    """The matplotlib Figure a plot function draws (its save replaced), drawn on the Agg canvas."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from eps_sim.stability import plots
    figures = []
    monkeypatch.setattr(plots, "_save", lambda fig, path: figures.append(fig) or path)
    draw(plots)
    (fig,) = figures
    FigureCanvasAgg(fig).draw()
    return fig


def inside_the_figure(fig, artist) -> bool:
    box, page = artist.get_window_extent(), fig.bbox
    return page.x0 <= box.x0 and box.x1 <= page.x1 and page.y0 <= box.y0 and box.y1 <= page.y1


def test_the_root_locus_names_each_mode(seed001, monkeypatch, tmp_path) -> None:
    report = analyse_stability(seed001, None, np.linspace(5, 60, 12))
    fig = drawn(monkeypatch, lambda plots: plots.root_locus(report, tmp_path / "rl.png"))
    labels = {t.get_text().split(" (")[0] for ax in fig.axes[:2] for t in ax.texts}
    assert labels == {m.name for m in report.points[-1].modes}, labels
    assert "handwheel" in " ".join(labels)


def test_the_stability_maps_title_fits_and_its_legend_reads_as_a_quantity(seed001, monkeypatch, tmp_path) -> None:
    controller = load_assist_params(CONFIG / "controllers" / "column_eps_default.yaml")
    report = analyse_stability(seed001, controller, np.linspace(5, 60, 6), maps=("assist", "damping"),
                               map_values={"assist": [0.0, 1.0, 2.0], "damping": [0.0, 0.05, 0.1]})
    by_parameter = {m.parameter: m for m in report.maps}
    assist, damping = by_parameter["assist"], by_parameter["damping"]
    assert assist.unit == "1" and assist.nominal is not None                  # a dimensionless parameter
    for mp, legend in [(assist, f"nominal: {assist.symbol} = {assist.nominal:g}"),
                       (damping, f"nominal: {damping.symbol} = {seed001.steering.handwheel_damping:g} {damping.unit}")]:
        fig = drawn(monkeypatch, lambda plots: plots.stability_map_plot(mp, tmp_path / "m.png"))
        assert inside_the_figure(fig, fig._suptitle) and all(inside_the_figure(fig, ax.title) for ax in fig.axes)
        texts = {t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()}
        assert texts == {legend}, texts
