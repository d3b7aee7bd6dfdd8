"""eps_sim.models.inline: a step's float form with the ops calls written in place.

The float form must give the same floats as the step as written (bit for bit), fall back to
the step as written for other ops, keep the source's file and lines, and leave a call alone
where writing it in place could evaluate a compound argument twice or in a branch.
"""
from __future__ import annotations

import inspect
import math
import random
import traceback

import pytest

from eps_sim.control import AssistController
from eps_sim.control.tables import BoostCurve, SpeedSchedule
from eps_sim.models.inline import INLINED_OPERATIONS, scalar_inlined
from eps_sim.models.ops import ARRAY, DUAL, SCALAR, Dual
from eps_sim.models.vehicle.body import VehicleBody


def _clip_twice(x, g, ops=SCALAR):
    return ops.clip(x * g, 0.0, 1.0) + ops.where(x > 0.0, x * g, -x), ops.changed(x, g)


def _compound_high(x, g, ops=SCALAR):
    # high is compound and used twice, first in a branch: must stay a call
    return ops.clip(x, 0.0, g * 2.0)


def _counted(x, counter, ops=SCALAR):
    return ops.clip(counter(x), -1.0, 1.0)


def _fails(x, ops=SCALAR):
    y = ops.clip(x, 0.0, 1.0)
    raise ValueError(f"from the line a reader sees ({y})")


def test_the_float_form_equals_the_written_one_bit_for_bit():
    inlined = scalar_inlined(_clip_twice)
    rng = random.Random(7)
    values = [rng.uniform(-3, 3) for _ in range(2000)] + [0.0, -0.0, math.inf, -math.inf, math.nan]
    for x in values:
        for g in (0.5, -2.0, 0.0, math.nan):
            a, b = inlined(x, g), _clip_twice(x, g)
            assert (repr(a[0]), a[1]) == (repr(b[0]), b[1]), (x, g)


def test_the_calls_of_single_expression_operations_are_gone_and_the_others_stay():
    code = scalar_inlined(_clip_twice).__code__
    names = set(code.co_names)
    assert {"clip", "where", "changed"}.isdisjoint(names), names
    assert "_clip_value_" in " ".join(code.co_varnames)   # the compound value, evaluated once
    kept = scalar_inlined(_compound_high).__code__
    assert "clip" in kept.co_names   # g * 2.0 would be evaluated twice, in a branch: left a call


def test_a_compound_argument_is_evaluated_once():
    calls = []

    def counter(x):
        calls.append(x)
        return x

    assert scalar_inlined(_counted)(0.5, counter) == 0.5
    assert calls == [0.5]


def test_other_ops_run_the_function_as_written():
    inlined = scalar_inlined(_clip_twice)
    import numpy as np
    x = np.array([-1.0, 0.5, 3.0])
    result = inlined(x, 1.0, ARRAY)
    np.testing.assert_array_equal(result[0], _clip_twice(x, 1.0, ARRAY)[0])
    dual = inlined(Dual(0.5, 1.0), 1.0, DUAL)[0]
    assert isinstance(dual, Dual) and dual.slope == 2.0   # d/dx (clip(x) + x) at 0.5


def test_a_traceback_names_the_source_file_and_line():
    inlined = scalar_inlined(_fails)
    with pytest.raises(ValueError, match="from the line a reader sees") as info:
        inlined(0.5)
    frame = traceback.extract_tb(info.tb)[-1]
    assert frame.filename == __file__
    assert frame.line.strip().startswith('raise ValueError(f"from the line a reader sees')


def test_closures_and_functions_without_ops_are_refused():
    captured = 1.0

    def closure(x, ops=SCALAR):
        return ops.clip(x, 0.0, captured)

    with pytest.raises(TypeError, match="no closures"):
        scalar_inlined(closure)

    def no_ops(x):
        return x

    with pytest.raises(TypeError, match="needs an ops parameter"):
        scalar_inlined(no_ops)


@pytest.mark.parametrize("function", [AssistController.step, AssistController._schedule,
                                      AssistController._voltage_command, BoostCurve.assist_torque,
                                      SpeedSchedule.value, VehicleBody._step_linear_bicycle,
                                      VehicleBody._step_linear_roll3dof], ids=lambda f: f.__qualname__)
def test_the_models_steps_run_inlined_from_their_own_source(function):
    written = function.__wrapped__
    assert set(written.__code__.co_names) & INLINED_OPERATIONS, "nothing to inline: why decorated?"
    assert not set(function.__code__.co_names) & INLINED_OPERATIONS
    assert function.__code__.co_filename == written.__code__.co_filename
    assert inspect.getsourcefile(function) == inspect.getsourcefile(written)


def test_the_boost_curve_float_form_equals_the_written_one():
    curve = BoostCurve(torque_breakpoints=(0.5, 1.0, 2.0, 4.0), speed_breakpoints=(0.0, 10.0, 30.0),
                       assist=((0.0, 1.0, 4.0, 9.0), (0.0, 0.8, 3.0, 7.0), (0.0, 0.5, 2.0, 5.0)), deadband=0.5)
    rng = random.Random(3)
    for _ in range(3000):
        torque, speed = rng.uniform(-6, 6), rng.choice([0.0, 5.0, 10.0, rng.uniform(0, 40)])
        assert repr(curve.assist_torque(torque, speed)) == repr(curve.assist_torque.__wrapped__(curve, torque, speed))


def _not_over_zip(x, y):
    return [a * 2.0 for a in x], [a + b for a, b in zip(x, y) if a > 0.0]


def test_an_unrolled_integrator_gives_the_same_numbers_without_its_comprehensions():
    import numpy as np
    from eps_sim.models.integrators import rk4_sequence_step
    from eps_sim.models.inline import unrolled

    def rates(t, x):   # a nonlinear rate of every entry, time-dependent
        return [math.sin(xi) * 1.3 - 0.7 * xi + t for xi in x] if isinstance(x[0], float) else \
            [np.sin(xi) * 1.3 - 0.7 * xi + t for xi in x]

    rng = random.Random(5)
    for length in (2, 3, 5):
        step = unrolled(rk4_sequence_step, length)
        assert not any(inspect.iscode(c) for c in step.__code__.co_consts), "a comprehension is left"
        for _ in range(200):
            x = [rng.uniform(-2, 2) for _ in range(length)]
            assert step(rates, 0.3, x, 1e-3) == rk4_sequence_step(rates, 0.3, x, 1e-3)
        arrays = [np.array([rng.uniform(-2, 2) for _ in range(4)]) for _ in range(length)]
        for a, b in zip(step(rates, 0.3, arrays, 1e-3), rk4_sequence_step(rates, 0.3, arrays, 1e-3)):
            np.testing.assert_array_equal(a, b)
    assert unrolled(rk4_sequence_step, 5) is unrolled(rk4_sequence_step, 5)   # made once per length


def test_comprehensions_not_over_zip_or_filtered_stay():
    from eps_sim.models.inline import unrolled
    kept = unrolled(_not_over_zip, 3)
    assert sum(inspect.iscode(c) for c in kept.__code__.co_consts) == 2
    assert kept([1.0, -1.0, 2.0], [1.0, 1.0, 1.0]) == _not_over_zip([1.0, -1.0, 2.0], [1.0, 1.0, 1.0])
