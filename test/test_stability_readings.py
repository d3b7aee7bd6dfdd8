"""The readings of seed 001's motor (docs/STABILITY.md §5.2, its table the one source of the numbers):
each row's parameters give the critical speed the row states, or none from 1 to 150 m/s."""
from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest

from eps_sim.stability.analysis import critical_speed

REPO = Path(__file__).resolve().parents[1]
DOC = REPO / "docs" / "STABILITY.md"


def _number(text: str) -> float:
    """A cell's value: a number, a quotient (0.02/900) or a sum (0.3 + 2.4)."""
    if not re.fullmatch(r"[0-9eE.+\-/ ]+", text):
        raise ValueError(f"not a number: {text!r}")
    return float(eval(text, {"__builtins__": {}}))  # noqa: S307 - digits and + - / only (checked above)


def readings() -> list[tuple[str, dict[str, float], float | None]]:
    block = DOC.read_text(encoding="utf-8").split("<!-- readings: begin -->")[1].split("<!-- readings: end -->")[0]
    rows = [line for line in block.strip().splitlines() if line.startswith("|")][2:]
    out = []
    for row in rows:
        name, inertia, damping, column, speed = (cell.strip() for cell in row.strip("|").split("|"))
        expected = None if speed == "none" else float(speed.removesuffix(" m/s"))
        out.append((name, {"motor_inertia": _number(inertia), "motor_damping": _number(damping),
                           "column_damping": _number(column)}, expected))
    return out


def test_the_table_has_the_four_readings_two_of_them_with_a_critical_speed():
    """(the speeds themselves are the table's: each row's is checked below, read from the doc alone)"""
    found = readings()
    assert len(found) == 4 and [expected is None for _, _, expected in found] == [True, False, False, True]


@pytest.mark.parametrize("name, steering, expected", readings(), ids=lambda v: v if isinstance(v, str) else None)
def test_each_reading_gives_the_critical_speed_the_table_states(name, steering, expected, seed001):
    variant = dataclasses.replace(seed001, steering=dataclasses.replace(seed001.steering, **steering))
    found = critical_speed(variant, None, speed_range=(1.0, 150.0), samples=300)
    if expected is None:
        assert found is None, (name, found.speed)
    else:
        assert found is not None and found.loses_stability_with_speed, name
        assert found.speed == pytest.approx(expected, abs=0.005), name


def test_the_shorted_reading_is_the_back_emf_damping_of_the_file(seed001_steering):
    # the 2.4 of the table's last row is K_a K_e G_a^2 / R of the vehicle file, not a number of its own
    s = seed001_steering
    shorted = readings()[3][1]["column_damping"] - s.column_damping
    assert shorted == pytest.approx(s.motor_torque_constant * s.motor_back_emf_constant * s.motor_gear_ratio ** 2
                                    / s.motor_resistance, rel=1e-12)
