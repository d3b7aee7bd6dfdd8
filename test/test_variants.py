"""Many variants at once (eps_sim.batch.variants): the parts' own step code on arrays of variants gives
each variant its single run's trajectory; what it cannot run is refused by name, and the sweep then
runs those variants alone; the operations of eps_sim.models.ops agree between floats and arrays."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from eps_sim.batch.engine import BatchEngine, build_parts
from eps_sim.batch.variants import NotVectorisable, VariantEngine, array_copy
from eps_sim.models.ops import ARRAY, SCALAR
from eps_sim.scenario import load_scenario, write_variant

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = REPO / "config" / "scenarios"


def assert_same_trajectory(got, expected):
    """Every signal within 1e-12 of its scale (element-wise float64 arithmetic is IEEE arithmetic; only
    numpy's transcendental functions may round differently from math's)."""
    assert set(got.signals) == set(expected.signals)
    for name, values in expected.signals.items():
        scale = float(np.nanmax(np.abs(values), initial=0.0))
        assert np.allclose(got.signals[name], values, rtol=0.0, atol=1e-12 * scale, equal_nan=True), name


@pytest.mark.parametrize("scenario, overrides", [
    ("step_steer.yaml", {"vehicle.steering.torsion_bar_stiffness": (80.0, 115.0, 200.0),
                         "vehicle.tyres.front_cornering_stiffness": (35000.0, 50000.0, 65000.0),
                         "driver.speed.value": (15.0, 22.0, 35.0), "driver.manoeuvre.amplitude": (0.1, 0.3, 0.5)}),
    ("seed000_step_bicycle.yaml", {"vehicle.body.mass": (900.0, 1000.0, 1400.0),
                                   "vehicle.body.yaw_inertia": (1500.0, 1800.0, 2500.0)}),
    ("analysis_chirp.yaml", {"controller.assist_torque_limit": (10.0, 30.0, 45.0),
                             "vehicle.steering.motor_torque_constant": (0.03, 0.05, 0.07)}),
    ("torque_sine", {"vehicle.steering.column_damping": (0.05, 0.2, 0.5), "driver.speed.value": (10.0, 20.0, 30.0),
                     "driver.manoeuvre.amplitude": (1.0, 2.0, 3.0)}),
    # nonlinear bodies (RK4) on brush tyres, from the linear range into full sliding (alpha_f up to 0.68 rad)
    ("brush_bicycle", {"vehicle.tyres.friction_coefficient": (0.3, 0.6, 1.0), "driver.manoeuvre.amplitude": (0.5, 2.0, 3.0)}),
    ("brush_roll3dof", {"vehicle.tyres.friction_coefficient": (1.0, 0.6, 0.3), "vehicle.body.mass": (1200.0, 1500.0, 1800.0),
                        "driver.manoeuvre.amplitude": (0.5, 2.0, -3.0)}),
    ("analysis_swd.yaml", {"vehicle.tyres.friction_coefficient": (0.5, 0.7, 0.9)}),
    # g enters the roll rows of the ZOH matrices, not the output rows: the matrices per variant, the rows shared
    ("step_steer.yaml", {"vehicle.body.gravity": (9.7, 9.81, 9.9)}),
    # ... and on Magic Formula 5.2 tyres (config/tyres/passenger_205_55r16.yaml), past the force peak
    ("magic_formula_bicycle", {"vehicle.body.mass": (1200.0, 1500.0, 1800.0), "driver.manoeuvre.amplitude": (0.5, 2.0, 3.0)}),
    ("magic_formula_roll3dof", {"vehicle.steering.torsion_bar_stiffness": (80.0, 115.0, 200.0),
                                "driver.manoeuvre.amplitude": (0.5, -2.0, 3.0)}),
])
def test_each_variant_of_an_array_run_is_its_single_run(scenario, overrides, tmp_path):
    """Linear 3-DOF and bicycle bodies, nonlinear ones on brush and Magic Formula tyres, angle and torque mode, the assist law
    with every term, a chirp (the shipped one's 0.1-3 Hz sweep in 3 s instead of 24, in a 5 s run: before,
    in and after the sweep), a sine with dwell: three variants each, every signal against the variant run alone in the batch engine."""
    if scenario.startswith(("brush_", "magic_formula_")):   # a nonlinear body on these tyres
        tyre_model, dof = scenario.rsplit("_", 1)
        scenario = write_variant(SCENARIOS / "step_steer.yaml", tmp_path, timing={"duration": 3.0}, model={
            "dof": dof, "linear": False, "tyre_model": tyre_model})
    if scenario == "torque_sine":   # torque mode: the driver's hands put a 0.5 Hz sine on the handwheel
        scenario = write_variant(SCENARIOS / "stability_release_assist.yaml", tmp_path, driver={
            "manoeuvre": {"type": "sine", "amplitude": 2.0, "frequency": 0.5, "start_time": 0.5}})
    if scenario == "analysis_chirp.yaml":
        scenario = write_variant(SCENARIOS / scenario, tmp_path, timing={"duration": 5.0}, driver={
            "manoeuvre": {"type": "chirp", "amplitude": 0.1, "start_frequency": 0.1, "end_frequency": 3.0,
                          "sweep_duration": 3.0, "start_time": 1.0, "sweep": "logarithmic"}})
    names = list(overrides)
    scenarios = [load_scenario(SCENARIOS / scenario, {name: overrides[name][i] for name in names})
                 for i in range(3)]
    runs = VariantEngine(scenarios).run()
    assert len(runs) == 3
    for variant, run in zip(scenarios, runs):
        assert_same_trajectory(run, BatchEngine(variant).run())
    assert not np.array_equal(runs[0]["vehicle.r"], runs[2]["vehicle.r"])   # the variants did differ


def test_an_array_run_records_the_signals_asked_for_into_a_given_buffer():
    scenarios = [load_scenario(SCENARIOS / "step_steer.yaml", {"driver.speed.value": v}) for v in (20.0, 30.0)]
    engine = VariantEngine(scenarios)
    log = np.full((2, 2, engine.steps + 1), np.nan)     # (signal, variant, step)
    runs = engine.run(signals=["vehicle.r", "plant.torsion_bar_torque"], log=log)
    assert set(runs[1].signals) == {"vehicle.r", "plant.torsion_bar_torque"}
    assert np.shares_memory(runs[1]["vehicle.r"], log) and not np.isnan(log).any()
    assert runs[1]["vehicle.r"].flags.c_contiguous     # what the analysis reads several times
    assert np.array_equal(runs[1]["vehicle.r"], BatchEngine(scenarios[1]).run()["vehicle.r"])
    with pytest.raises(ValueError, match="no such signal: vehicle.yaw"):
        engine.run(signals=["vehicle.yaw"])
    with pytest.raises(ValueError, match=r"log buffer has shape \(3, 2, 2\) float64; needs \(2, 2, 6001\)"):
        engine.run(signals=["vehicle.r", "vehicle.v"], log=np.empty((3, 2, 2)))


def test_an_array_run_that_logs_no_pose_skips_it_and_every_logged_signal_is_the_same():
    """The pose (x, y, psi) feeds no part of an open-loop run: unlogged, the linear body's array form
    leaves it out; every signal logged is the same floats as in a run that logs everything."""
    scenarios = [load_scenario(SCENARIOS / "step_steer.yaml", {"driver.speed.value": v}) for v in (20.0, 30.0)]
    full = VariantEngine(scenarios).run()
    engine = VariantEngine(scenarios)
    some = ["vehicle.r", "vehicle.a_y", "vehicle.beta", "plant.torsion_bar_torque", "controller.assist_torque"]
    runs = engine.run(signals=some)
    body = engine.parts[3].body
    assert not body.pose_wanted and np.all(np.asarray(body.x) == 0.0)      # skipped, left at the start
    for run, reference in zip(runs, full):
        for name in some:
            assert np.array_equal(run[name], reference[name]), name
    engine = VariantEngine(scenarios)
    runs = engine.run(signals=["vehicle.y"])                                # logged: computed
    assert engine.parts[3].body.pose_wanted
    assert [run["vehicle.y"][-1] for run in runs] == [run["vehicle.y"][-1] for run in full] != [0.0, 0.0]


@pytest.mark.parametrize("scenario, overrides, reason", [
    # the path-following driver reads the car's yaw through the pose's quaternion (parts/frames.py, on floats)
    ("iso3888_1_double_lane_change.yaml", {"vehicle.tyres.friction_coefficient": (0.5, 0.9)},
     "only 0-dimensional arrays can be converted to Python scalars"),
    # the step's timing differs between the variants: the manoeuvre branches on it
    ("step_steer.yaml", {"driver.manoeuvre.start_time": (0.5, 1.0)}, "truth value of an array"),
])
def test_what_an_array_run_cannot_do_is_refused_by_name(scenario, overrides, reason):
    name, values = next(iter(overrides.items()))
    scenarios = [load_scenario(SCENARIOS / scenario, {name: value}) for value in values]
    with pytest.raises(NotVectorisable, match=reason):
        VariantEngine(scenarios).run()


def test_variants_of_different_durations_or_structure_are_refused(tmp_path):
    short = write_variant(SCENARIOS / "step_steer.yaml", tmp_path, timing={"duration": 2.0})
    with pytest.raises(NotVectorisable, match="differ in dt or duration"):
        VariantEngine([load_scenario(SCENARIOS / "step_steer.yaml"), load_scenario(short)])
    bicycle = write_variant(SCENARIOS / "step_steer.yaml", tmp_path, model={"dof": "bicycle", "linear": True})
    with pytest.raises(NotVectorisable, match=r"parts\[3\].body.dof: differs between the variants"):
        VariantEngine([load_scenario(SCENARIOS / "step_steer.yaml"), load_scenario(bicycle)])


def test_one_variant_runs_on_floats():
    scenario = load_scenario(SCENARIOS / "step_steer.yaml")
    engine = VariantEngine([scenario])
    assert engine.parts[2].column._ops is SCALAR
    assert_same_trajectory(engine.run()[0], BatchEngine(scenario).run())


def test_the_array_copy_shares_what_is_equal_and_stacks_what_differs():
    scenarios = [load_scenario(SCENARIOS / "step_steer.yaml", {"vehicle.steering.torsion_bar_stiffness": k})
                 for k in (100.0, 120.0, 140.0)]
    variants = [build_parts(s) for s in scenarios]
    driver, controller, plant, vehicle = array_copy(variants)
    column = plant.column
    assert column._ops is ARRAY and vehicle.body._ops is ARRAY and controller.controller._ops is ARRAY
    assert isinstance(column._ks, np.ndarray) and list(column._ks) == [100.0, 120.0, 140.0]
    assert type(column._g_a) is float                                # the same in every variant
    assert np.shape(column._ad) == (12, 3)                           # a tuple of numbers: (entries, variants)
    assert plant._column_step.__self__ is column                     # bound methods bound to the copy
    assert vehicle.body._cache == {} and variants[0][3].body._cache  # caches start empty
    assert variants[0][2].column._ops is SCALAR                      # the variants are untouched
    assert controller.controller._boost is not variants[0][1].controller._boost


@pytest.mark.parametrize("dof", ["roll3dof", "bicycle"])
def test_a_linear_body_copied_for_arrays_steps_as_one_product_with_the_unrolled_forms_floats(dof, tmp_path):
    """The array copy of a linear body steps with its ARRAY_FORMS form (the ZOH matrices and output rows
    as products over the variants); every output equals, bit for bit, the unrolled step run on arrays."""
    from eps_sim.models.vehicle.body import VehicleBody
    path = write_variant(SCENARIOS / "step_steer.yaml", tmp_path, model={"dof": dof, "linear": True})
    scenarios = [load_scenario(path, {"driver.speed.value": u, "vehicle.tyres.front_cornering_stiffness": c})
                 for u, c in ((15.0, 40000.0), (25.0, 50000.0), (35.0, 60000.0))]
    variants = [build_parts(s) for s in scenarios]
    product = array_copy(variants)[3]
    forms, VehicleBody.ARRAY_FORMS = VehicleBody.ARRAY_FORMS, {}
    try:
        unrolled = array_copy(variants)[3]
    finally:
        VehicleBody.ARRAY_FORMS = forms
    assert product._body_step.__func__ is VehicleBody._step_linear_arrays
    assert unrolled._body_step.__func__ is not VehicleBody._step_linear_arrays
    for part in (product, unrolled):
        part.road_wheel_angle = np.array([0.01, 0.02, -0.03])
        for k in range(1, 300):
            part.step(k)
    for name in VehicleBody.__slots__:
        if not name.startswith("_") and name not in ("dof", "linear", "dt"):
            assert np.array_equal(getattr(product.body, name), getattr(unrolled.body, name)), name
    assert np.all(product.body.r != 0.0)


def test_the_array_forms_of_the_operations_are_the_scalar_forms_element_wise():
    rng = np.random.default_rng(7)
    breakpoints = (0.0, 0.3, 1.0, 2.5, 6.0)
    values = np.r_[rng.uniform(-2.0, 8.0, 200), breakpoints, [-0.0, math.inf, -math.inf]]
    segment = ARRAY.segment(breakpoints, values)
    assert list(segment) == [SCALAR.segment(breakpoints, v) for v in values]
    clipped = ARRAY.clip(np.r_[values, math.nan], 0.3, 2.5)
    expected = [SCALAR.clip(v, 0.3, 2.5) for v in np.r_[values, math.nan]]
    assert np.array_equal(clipped, expected, equal_nan=True)
    table = rng.uniform(size=(4, 5))
    low, high, weight = rng.integers(0, 4, 50), rng.integers(0, 4, 50), rng.uniform(size=50)
    blended = ARRAY.blend(table, low, high, weight)                   # (columns, variants)
    assert blended.shape == (5, 50)
    for v in range(50):
        assert list(blended[:, v]) == list(SCALAR.blend(table.tolist(), low[v], high[v], weight[v]))
    stacked = np.stack([table] * 50, axis=-1)                         # the same table in every variant
    assert np.array_equal(ARRAY.blend(stacked, low, high, weight), blended)
    assert list(ARRAY.blend(table, 1, 2, 0.25)) == list(SCALAR.blend(table.tolist(), 1, 2, 0.25))
    columns = rng.integers(0, 5, 50)
    per_variant = rng.uniform(size=(5, 50))                          # one column per variant
    assert list(ARRAY.take(per_variant, columns)) == [per_variant[c, v] for v, c in enumerate(columns)]
    assert ARRAY.changed(np.array([1.0, 2.0]), np.array([1.0, 2.0])) is False
    assert ARRAY.changed(np.array([1.0, math.nan]), np.array([1.0, math.nan])) is True   # as NaN != NaN
    assert SCALAR.where(True, 1.0, 2.0) == 1.0 and list(ARRAY.where(np.array([True, False]), 1.0, 2.0)) == [1.0, 2.0]


def test_column_friction_runs_as_arrays_too(tmp_path):
    """The friction's RK4 steps column_derivatives, whose tanh goes through ops: arrays of variants (of one
    RK4 sub-step count: variants whose friction asks for different counts are refused). The step steer's
    first 2 s (the step at 1 s and its first 0.85 s), the array run costing a few 100 us a step."""
    short = write_variant(SCENARIOS / "step_steer.yaml", tmp_path, timing={"duration": 2.0})
    scenarios = [load_scenario(short, {"vehicle.steering.column_coulomb_friction": 0.4,
                                       "vehicle.steering.motor_torque_constant": k, "driver.manoeuvre.amplitude": a})
                 for k, a in ((0.04, 0.2), (0.05, 0.4), (0.07, 0.5))]
    runs = VariantEngine(scenarios).run()
    for variant, run in zip(scenarios, runs):
        assert_same_trajectory(run, BatchEngine(variant).run())
    substeps = [load_scenario(SCENARIOS / "step_steer.yaml", {"vehicle.steering.column_coulomb_friction": f})
                for f in (0.2, 1.0)]
    assert len({BatchEngine(s).plant.column.substeps for s in substeps}) == 2
    with pytest.raises(NotVectorisable, match="integer scalar arrays"):
        VariantEngine(substeps).run()


def test_the_exact_derivatives_of_the_dual_operations():
    from eps_sim.models.ops import DUAL, jacobian
    point = (0.3, -1.2, 0.7)

    def f(z):
        x, y, w = z
        return [DUAL.atan2(y, x) * w, DUAL.cos(x * y) - DUAL.sin(w) / x, DUAL.tanh(w - y) + 2.0 - x, 5.0,
                DUAL.tan(x * w)]
    x, y, w = point
    expected = [
        [-y / (x * x + y * y) * w, x / (x * x + y * y) * w, math.atan2(y, x)],
        [-math.sin(x * y) * y + math.sin(w) / (x * x), -math.sin(x * y) * x, -math.cos(w) / x],
        [-1.0, -(1.0 - math.tanh(w - y) ** 2), 1.0 - math.tanh(w - y) ** 2],
        [0.0, 0.0, 0.0],
        [w / math.cos(x * w) ** 2, 0.0, x / math.cos(x * w) ** 2],
    ]
    assert np.allclose(jacobian(f, point), expected, rtol=1e-14, atol=1e-15)


def test_the_dual_operations_on_arrays_of_variants_are_each_variants_own():
    """ARRAY_DUAL (numpy's functions) on constants that are arrays over variants: J[i, j, variant] is the
    Jacobian of each variant with DUAL (math's functions), to numpy's rounding of the functions; a
    function no variant changes is broadcast."""
    from eps_sim.models.ops import ARRAY_DUAL, DUAL, jacobian
    constants = np.array([0.5, 1.5, -2.0, 3.25])

    def f(ops, c):
        return lambda z: [ops.atan2(z[1], z[0]) * c, ops.cos(z[0] * c) - ops.sin(z[2]) / z[0],
                          ops.tanh(z[2] - z[1]) + c, 5.0, ops.tan(z[0] * z[2]) * ops.sqrt(c * c), ops.atan(z[1] / c)]
    point = (0.3, -1.2, 0.7)
    together = jacobian(f(ARRAY_DUAL, constants), point)
    assert together.shape == (6, 3, 4)
    for v, c in enumerate(constants):
        assert np.allclose(together[..., v], jacobian(f(DUAL, float(c)), point), rtol=1e-15, atol=1e-300)
    assert not np.array_equal(together[..., 0], together[..., 1])


def test_a_stack_of_systems_is_discretised_as_each_one_alone():
    from eps_sim.models.integrators import zoh_discretise
    rng = np.random.default_rng(3)
    a = rng.normal(size=(40, 5, 5)) * rng.choice([1e-3, 1.0, 30.0], size=(40, 1, 1))
    b = rng.normal(size=(40, 5, 2))
    ad, bd = zoh_discretise(a, b, 1e-3)
    assert ad.shape == (40, 5, 5) and bd.shape == (40, 5, 2)
    for k in range(40):
        alone = zoh_discretise(a[k], b[k], 1e-3)
        assert np.array_equal(ad[k], alone[0]) and np.array_equal(bd[k], alone[1])
    with pytest.raises(ValueError, match=r"shape mismatch: A \(40, 5, 5\), B \(39, 5, 2\)"):
        zoh_discretise(a, b[1:], 1e-3)


@pytest.mark.parametrize("dof", ["roll3dof", "bicycle"])
def test_the_linear_bodies_of_many_variants_are_linearised_together_each_as_alone(dof, tmp_path):
    """A VariantEngine's parts are built with the bodies' prepare() deferred and their linearisations done
    in one array evaluation (VehicleBody.prepare_together): each body's ZOH matrices and output rows are,
    bit for bit, those it gets alone; a body that selected a speed in between keeps its own."""
    from eps_sim.models.vehicle.body import VehicleBody, preparation_deferred
    path = write_variant(SCENARIOS / "step_steer.yaml", tmp_path, model={"dof": dof, "linear": True})
    values = [{"driver.speed.value": u, "vehicle.tyres.front_cornering_stiffness": c, "vehicle.body.mass": m}
              for u, c, m in ((15.0, 40000.0, 1200.0), (25.0, 50000.0, 1400.0), (35.0, 60000.0, 1500.0),
                              (35.0, 60000.0, 1500.0), (20.0, 45000.0, 1300.0))]
    scenarios = [load_scenario(path, v) for v in values]
    with preparation_deferred() as pending:
        bodies = [build_parts(s)[3].body for s in scenarios]
    assert [body for body, _ in pending] == bodies and [speed for _, speed in pending] == [15.0, 25.0, 35.0, 35.0, 20.0]
    assert all(not body._cache and body._coefficients == () for body in bodies)     # noted, not done
    bodies[4]._select_speed(30.0)                                                     # selected in between
    VehicleBody.prepare_together(pending, array_copy)
    for body, scenario in zip(bodies[:4], scenarios):
        alone = build_parts(scenario)[3].body
        assert (body._coefficients, body._output_rows) == (alone._coefficients, alone._output_rows)
        assert body._selected_speed == alone._selected_speed and body._cache == alone._cache
    assert bodies[4]._selected_speed == 30.0 and list(bodies[4]._cache) == [30.0]
    assert bodies[0]._coefficients != bodies[1]._coefficients
