"""Bag as oracle (eps_sim.testing.oracle), used as a user would: bags written with eps_sim.bag.BagWriter
from rclpy messages, compared with ``first_difference`` and ``assert_bags_match``. No ROS graph.

Each check passes on equal bags and fails on bags that differ in one message, naming topic, time and
field with both values.
"""
from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from eps_sim.testing.oracle import BagMismatch, Difference, assert_bags_match, first_difference
from helpers import DT_NS, JOINTS, SPEED, STEPS, Edit, at, set_position_1, write_bag

@pytest.fixture
def reference(tmp_path) -> Path:
    return write_bag(tmp_path / "reference")


def test_equal_bags_match(reference, tmp_path):
    run = write_bag(tmp_path / "run")                     # written again: equal content, not the same file
    assert first_difference(run, reference) is None
    assert_bags_match(run, reference)
    assert first_difference(run, reference, [JOINTS]) is None


def test_one_differing_field_is_named_with_topic_time_and_both_values(reference, tmp_path):
    run = write_bag(tmp_path / "run", at(JOINTS, 3, set_position_1(0.601)))
    diff = first_difference(run, reference)
    assert diff == Difference(JOINTS, 3 * DT_NS, "position[1]", 0.601, 0.6)
    expected = re.escape(f"{JOINTS} at t = 0.003000 s: position[1] = 0.601, reference 0.6")
    with pytest.raises(BagMismatch, match=expected) as excinfo:
        assert_bags_match(run, reference)
    assert isinstance(excinfo.value, AssertionError)       # pytest reports it as a failed assertion
    assert excinfo.value.difference == diff


@pytest.mark.parametrize("change, field, value, ref", [
    pytest.param(lambda m: setattr(m.header, "frame_id", "other"), "header.frame_id", "other", "steering",
                 id="string"),
    pytest.param(lambda m: setattr(m, "name", ["handwheel", "pinion"]), "name[1]", "pinion", "column",
                 id="string-array"),
    pytest.param(lambda m: setattr(m, "velocity", [1.0, 2.0, 3.0]), "len(velocity)", 3, 2, id="array-longer"),
    pytest.param(lambda m: setattr(m, "effort", [1.0]), "len(effort)", 1, 2, id="last-array-shorter"),
])
def test_every_kind_of_field_is_compared(reference, tmp_path, change, field, value, ref):
    run = write_bag(tmp_path / "run", at(JOINTS, 2, change))
    assert first_difference(run, reference) == Difference(JOINTS, 2 * DT_NS, field, value, ref)
    with pytest.raises(BagMismatch, match=rf"{JOINTS} at t = 0\.002000 s: {re.escape(field)} = "):
        assert_bags_match(run, reference)


# position[1] at step 3 is 0.6 in the reference, 0.601 in the run: |difference| 1e-3, relative 1/600
@pytest.mark.parametrize("kw, passes", [
    pytest.param(dict(atol=2e-3), True, id="atol-inside"),
    pytest.param(dict(atol=5e-4), False, id="atol-outside"),
    pytest.param(dict(rtol=2e-3), True, id="rtol-inside"),
    pytest.param(dict(rtol=1e-3), False, id="rtol-outside"),
    pytest.param(dict(rtol=1e-3, atol=5e-4), True, id="rtol-plus-atol-inside"),
    pytest.param(dict(tolerances={JOINTS: (0.0, 2e-3)}), True, id="per-topic-inside"),
    pytest.param(dict(atol=2e-3, tolerances={JOINTS: (0.0, 5e-4)}), False, id="per-topic-overrides"),
    pytest.param(dict(tolerances={SPEED: (0.0, 1.0)}), False, id="other-topic-tolerance"),
])
def test_tolerances(reference, tmp_path, kw, passes):
    run = write_bag(tmp_path / "run", at(JOINTS, 3, set_position_1(0.601)))
    if passes:
        assert first_difference(run, reference, **kw) is None
        assert_bags_match(run, reference, **kw)
    else:
        with pytest.raises(BagMismatch, match=rf"{JOINTS} at t = 0\.003000 s: position\[1\] = 0\.601, reference 0\.6"):
            assert_bags_match(run, reference, **kw)


@pytest.mark.parametrize("run_value, ref_value, same", [
    pytest.param(math.nan, math.nan, True, id="nan-nan"),
    pytest.param(math.inf, math.inf, True, id="inf-inf"),
    pytest.param(-math.inf, math.inf, False, id="-inf-inf"),
    pytest.param(math.nan, 0.6, False, id="nan-number"),
    pytest.param(0.6, math.nan, False, id="number-nan"),
])
def test_non_finite_values(tmp_path, run_value, ref_value, same):
    run = write_bag(tmp_path / "run", at(JOINTS, 1, set_position_1(run_value)))
    ref = write_bag(tmp_path / "ref", at(JOINTS, 1, set_position_1(ref_value)))
    diff = first_difference(run, ref, atol=1.0)
    if same:
        assert diff is None
    else:
        assert (diff.topic, diff.time_ns, diff.field) == (JOINTS, DT_NS, "position[1]")


def drop(topic: str, k: int) -> Edit:
    return lambda t, i, msg: None if (t, i) == (topic, k) else msg


@pytest.mark.parametrize("edit, steps, expected", [
    pytest.param(drop(SPEED, 2), STEPS, Difference(SPEED, 2 * DT_NS, "<log time>", 3 * DT_NS, 2 * DT_NS),
                 id="missing-in-the-middle"),
    pytest.param(None, STEPS - 1, Difference(SPEED, 4 * DT_NS, "<message count>", 4, 5), id="missing-at-the-end"),
    pytest.param(None, STEPS + 1, Difference(SPEED, 5 * DT_NS, "<message count>", 6, 5), id="one-extra"),
    pytest.param(lambda t, i, msg: None if t == SPEED else msg, STEPS,
                 Difference(SPEED, 0, "<message count>", 0, 5), id="topic-missing"),
])
def test_a_missing_or_extra_message(reference, tmp_path, edit, steps, expected):
    run = write_bag(tmp_path / "run", edit, steps)
    assert first_difference(run, reference) == expected
    with pytest.raises(BagMismatch, match=rf"{expected.topic} at t = {expected.time_ns / 1e9:.6f} s: "
                                          rf"{expected.field} = {expected.value}, reference {expected.reference}"):
        assert_bags_match(run, reference)


def test_only_the_topics_asked_for_are_compared(reference, tmp_path):
    run = write_bag(tmp_path / "run", at(JOINTS, 3, set_position_1(0.601)))
    assert first_difference(run, reference, [SPEED]) is None
    assert_bags_match(run, reference, [SPEED])
    assert first_difference(run, reference, [JOINTS]).field == "position[1]"
    with pytest.raises(BagMismatch, match=r"position\[1\]"):
        assert_bags_match(run, reference, topics=[JOINTS, SPEED])


def test_the_difference_reported_is_the_first_of_its_topic(reference, tmp_path):
    def two_changes(t, i, msg):
        if t == JOINTS and i in (1, 3):
            msg.effort = [msg.effort[0] + 1.0, msg.effort[1]]
        return msg
    run = write_bag(tmp_path / "run", two_changes)
    diff = first_difference(run, reference)
    assert (diff.time_ns, diff.field, diff.value, diff.reference) == (DT_NS, "effort[0]", 1.5, 0.5)


def test_the_first_difference_is_the_earliest_in_time_over_every_topic(tmp_path, reference):
    # /steering/joint_states (first by name) differs at step 3, /driver/speed_command at step 1: step 1 is first
    def two_changes(topic, k, msg):
        if (topic, k) == (JOINTS, 3):
            msg.effort = [99.0, -1.0]
        if (topic, k) == (SPEED, 1):
            msg.twist.linear.x = 30.0
        return msg
    d = first_difference(write_bag(tmp_path / "bag", two_changes), reference)
    assert (d.topic, d.time_ns, d.field, d.value, d.reference) == (SPEED, 1 * DT_NS, "twist.linear.x", 30.0, 22.222)
    # at equal times the topic first by name
    def same_step(topic, k, msg):
        if k == 2:
            if topic == JOINTS:
                msg.effort = [99.0, -1.0]
            else:
                msg.twist.linear.x = 30.0
        return msg
    assert first_difference(write_bag(tmp_path / "bag2", same_step), reference).topic == SPEED
