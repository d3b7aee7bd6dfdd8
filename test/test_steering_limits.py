"""The limits on automated steering (eps_sim.analysis.steering_limits, ``analyze --steering-limits``): UN R79's
measurement rule against hand values (a constant passes the filter unchanged; a ramp's jerk is its slope once
the filter has settled, with the 4th-order Butterworth's 10.8 % step overshoot on the way), the verdicts of a
recorded run against its own signals, and a check the run cannot make said so."""
from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml

from eps_sim.analysis.steering_limits import filtered_lateral_acceleration, lateral_jerk

from helpers import REPO, fault_scenario, run_python_m

DT = 0.001


def test_a_constant_lateral_acceleration_passes_the_filter_unchanged():
    a_y = np.full(3000, 2.75)
    np.testing.assert_allclose(filtered_lateral_acceleration(a_y, DT), 2.75, rtol=1e-9)   # a 0.5 Hz corner at 1 kHz


def test_the_jerk_of_a_ramp_is_its_slope_after_the_filters_overshoot():
    """a_y = 2 m/s^3 t: the filtered ramp's slope is the filter's step response times 2, which overshoots by
    10.8 % (4th-order Butterworth) and settles to 2; the 0.5 s moving average smooths it, so its peak is
    between 2 and 2.22 and its end 2 to 1e-3."""
    t = DT * np.arange(20001)
    jerk = lateral_jerk(filtered_lateral_acceleration(2.0 * t, DT), DT)
    assert np.all(np.isnan(jerk[:499])) and np.isfinite(jerk[499])      # whole 0.5 s windows only
    peak = np.nanmax(jerk)
    assert 2.0 < peak < 2.0 * 1.108 + 1e-3
    assert jerk[-1] == pytest.approx(2.0, rel=1e-3)


def test_a_moving_average_of_a_derivative_spike_spreads_it_over_half_a_second():
    filtered = np.zeros(2000)
    filtered[1000:] = 1.0                     # a 1 m/s^2 jump: the gradient is 500 m/s^3 at two samples
    jerk = lateral_jerk(filtered, DT)
    assert np.nanmax(jerk) == pytest.approx(1.0 / 0.5, rel=1e-9)        # the jump over the 0.5 s window
    assert np.count_nonzero(np.nan_to_num(jerk) > 0.0) == 501


def analyze(run: Path, out: Path) -> subprocess.CompletedProcess:
    return run_python_m("eps_sim.cli", "analyze", run, "--out", out, "--steering-limits", "--no-plots",
                        timeout=300)


def batch(scenario: Path, out: Path):
    from eps_sim.analysis.signals import load_signals
    proc = run_python_m("eps_sim.cli", "batch", scenario, "--out", out, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return load_signals(out / "trajectory.npz").signals


def test_a_runs_verdicts_are_its_own_signals_against_the_limits(tmp_path):
    """The 80 km/h steady turn (3.7 m/s^2): lateral acceleration fails, jerk and override effort pass; each
    value is the run's own (the override effort: the largest handwheel torque over the 0.19 m rim)."""
    trajectory = batch(fault_scenario(tmp_path, None), tmp_path / "run")
    proc = analyze(tmp_path / "run" / "trajectory.npz", tmp_path / "out")
    assert proc.returncode == 0, proc.stderr
    limits = json.loads((tmp_path / "out" / "metrics.json").read_text())["metrics"]["steering_limits"]
    assert limits["passed"] is False and "steering_limits: FAIL" in proc.stdout
    assert limits["lateral_acceleration"]["passed"] is False
    assert limits["lateral_acceleration"]["value"] == pytest.approx(np.max(np.abs(trajectory["vehicle.a_y"])),
                                                                    rel=1e-6)   # a steady turn: the filter keeps it
    assert limits["lateral_jerk"]["passed"] is True and limits["lateral_jerk"]["limit"] == 5.0
    assert limits["override_effort"]["value"] == pytest.approx(
        np.max(np.abs(trajectory["plant.handwheel_torque"])) / 0.19, rel=1e-12)
    assert "UN R79" in limits["override_effort"]["source"] and "ISO 11270" in limits["lateral_acceleration"]["source"]


def test_a_run_without_a_rim_radius_is_not_checked_for_the_override_effort(tmp_path):
    data = yaml.safe_load((REPO / "config" / "vehicles" / "seed000_luo2020.yaml").read_text(encoding="utf-8"))
    del data["steering"]["handwheel_radius"]
    vehicle = tmp_path / "vehicle.yaml"
    vehicle.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    batch(fault_scenario(tmp_path, None, vehicle=str(vehicle), timing={"dt": 0.001, "duration": 1.0}),
          tmp_path / "run")
    proc = analyze(tmp_path / "run" / "trajectory.npz", tmp_path / "out")
    assert proc.returncode == 0, proc.stderr
    limits = json.loads((tmp_path / "out" / "metrics.json").read_text())["metrics"]["steering_limits"]
    assert limits["override_effort"] == {**limits["override_effort"], "checked": False}
    assert "handwheel_radius" in limits["override_effort"]["why"] and "not checked" in proc.stdout
