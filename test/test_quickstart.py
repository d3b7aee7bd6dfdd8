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
    assert (tmp_path / "step_steer.png").stat().st_size > 10_000
    assert (tmp_path / "bag" / "metadata.yaml").exists()
