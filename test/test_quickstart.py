"""README's first command: `eps-sim quickstart` through the ROS nodes, key results, plot, bag."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import isolated_env

DATA = Path(__file__).parent / "data"
pytestmark = [pytest.mark.ros, pytest.mark.slow]


def test_quickstart_runs_the_nodes_prints_key_results_and_writes_a_plot(tmp_path):
    env = isolated_env()
    proc = subprocess.run([sys.executable, "-m", "eps_sim.cli", "quickstart", "--scenario", str(DATA / "short_step.yaml"),
                           "--out", str(tmp_path)], env=env, capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr
    assert "every node its own process" in proc.stdout and "yaw rate" in proc.stdout
    results = json.loads((tmp_path / "key_results.json").read_text())
    assert results["lockstep_vs_batch_max_abs_difference"] < 1e-12
    assert results["processes_same_bag"] is True and results["processes_real_time_factor"] > 0.0
    assert "every node in one process" in proc.stdout and "(the same bag: yes)" in proc.stdout
    assert results["yaw_rate_dps"] > 5.0
    # README: "prints the steady-state yaw rate, lateral acceleration, sideslip, roll, torsion-bar and assist
    # torque and motor current (the yaw rate and lateral acceleration next to the linear model's analytic values)"
    printed = {line[2:26].strip(): line[26:].split() for line in proc.stdout.splitlines() if line.startswith("  ")}
    for row, key in (("yaw rate", "yaw_rate_dps"), ("lateral acceleration", "lateral_acceleration_mps2"),
                     ("sideslip angle", "sideslip_deg"), ("roll angle", "roll_angle_deg"),
                     ("torsion-bar torque", "torsion_bar_torque_Nm"), ("assist torque (column)", "assist_torque_Nm"),
                     ("motor current", "motor_current_A")):
        assert printed[row][0] == f"{results[key]:.4f}", (row, printed.get(row))
    assert printed["yaw rate"][2] == f"{results['yaw_rate_analytic_dps']:.4f}"
    assert printed["lateral acceleration"][2] == f"{results['lateral_acceleration_analytic_mps2']:.4f}"
    assert len(printed["sideslip angle"]) == 2               # (value and unit: no analytic value)
    assert (tmp_path / "step_steer.png").stat().st_size > 10_000
    assert (tmp_path / "bag" / "metadata.yaml").exists()


def test_the_plot_draws_the_linear_models_steady_values_the_terminal_prints(tmp_path, monkeypatch):
    from matplotlib.figure import Figure
    from eps_sim.batch.engine import BatchEngine
    from eps_sim.quickstart import key_results, plot_step_steer
    from eps_sim.scenario import load_scenario
    from helpers import DATA
    scenario = load_scenario(DATA / "short_step.yaml")
    traj = BatchEngine(scenario).run()
    results = key_results(scenario, traj, 1.0)
    figures = []
    monkeypatch.setattr(Figure, "savefig", lambda fig, *a, **k: figures.append(fig))
    plot_step_steer(traj, tmp_path / "p.png", "t", {"vehicle.r": results["yaw_rate_analytic_dps"],
                                                    "vehicle.a_y": results["lateral_acceleration_analytic_mps2"]})
    (fig,) = figures
    dashed = {ax.get_ylabel(): [(line.get_ydata()[0], line.get_label()) for line in ax.get_lines()
                                if line.get_linestyle() == "--"] for ax in fig.axes}
    assert dashed["yaw rate [deg/s]"] == [(results["yaw_rate_analytic_dps"],
                                           f"linear model, steady state: {results['yaw_rate_analytic_dps']:.3g}")]
    assert dashed["lateral acceleration [m/s²]"][0][0] == results["lateral_acceleration_analytic_mps2"]
    assert sum(len(v) for v in dashed.values()) == 2
