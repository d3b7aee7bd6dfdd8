"""What the long commands show while they work: --quiet, --verbose, progress bars, sim_clock's
progress (its INFO lines, its progress file and `eps-sim run --verbose`)."""
from __future__ import annotations

import io
import json
import re
import sys

import pytest

from eps_sim import paths, progress
from eps_sim.scenario import write_variant
from helpers import DATA, eps_sim, isolated_env

SCENARIO = str(paths.config_dir() / "scenarios" / "step_steer.yaml")


@pytest.mark.parametrize("where", ["before the command", "after it"])
def test_quiet_prints_nothing_and_still_writes_the_files(where, tmp_path):
    args = ["batch", SCENARIO, "--out", tmp_path / "out"]
    done = eps_sim(*(["-q", *args] if where == "before the command" else [*args, "--quiet"]))
    assert done.returncode == 0, done.stderr
    assert done.stdout == "" and done.stderr == ""
    assert (tmp_path / "out" / "trajectory.npz").stat().st_size > 0


def test_without_quiet_the_result_line_is_printed(tmp_path):
    done = eps_sim("batch", SCENARIO, "--out", tmp_path / "out")
    assert done.returncode == 0 and "6000 steps of 1 ms" in done.stdout


def test_quiet_still_reports_an_error(tmp_path):
    done = eps_sim("-q", "batch", tmp_path / "missing.yaml", "--out", tmp_path / "out")
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr == f"eps-sim: error: scenario file not found: {tmp_path / 'missing.yaml'}\n"


def test_quiet_and_verbose_together_are_refused_in_one_line(tmp_path):
    done = eps_sim("batch", SCENARIO, "--out", tmp_path / "out", "-q", "-v")
    assert done.returncode == 2
    assert done.stderr.splitlines()[-1].endswith("argument -v/--verbose: not allowed with argument -q/--quiet")
    assert not (tmp_path / "out").exists()


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.mark.parametrize("level, terminal, shown", [(progress.NORMAL, True, True), (progress.NORMAL, False, False),
                                                    (progress.QUIET, True, False), (progress.VERBOSE, True, True)])
def test_a_bar_shows_rate_and_eta_on_a_terminal_unless_quiet(level, terminal, shown, monkeypatch):
    stream = Terminal() if terminal else io.StringIO()
    monkeypatch.setattr(sys, "stderr", stream)
    monkeypatch.setattr(progress, "_level", level)
    with progress.bar(total=10, desc="demo", unit="step") as bar:
        for _ in range(10):
            bar.update(1)
    text = stream.getvalue()
    assert ("demo: 100%" in text and "10/10" in text and "step/s" in text) is shown, text
    progress.detail("a detail")
    assert ("a detail" in stream.getvalue()) is (level == progress.VERBOSE)


@pytest.mark.parametrize("report, line", [
    ({"state": "discovery", "step": -1, "steps": 6000, "paused": False, "waiting_for": ["/vehicle/odom", "/x"],
      "real_time_factor": 0.0}, "waiting for a publisher of /vehicle/odom, /x"),
    ({"state": "handshake", "step": -1, "steps": 6000, "paused": False, "waiting_for": ["/eps/motor_command"],
      "real_time_factor": 0.0}, "step 0: waiting for /eps/motor_command (the participants' first answer)"),
    ({"state": "running", "step": 1500, "steps": 6000, "paused": False, "waiting_for": ["/vehicle/odom"],
      "real_time_factor": 1.234}, "step 1500/6000 (25 %), 1.23x real time, waiting for /vehicle/odom"),
    ({"state": "running", "step": 1500, "steps": 6000, "paused": True, "waiting_for": [],
      "real_time_factor": 0.0}, "step 1500/6000 (25 %), paused (~/resume or ~/step)"),
    ({"state": "done", "step": 6000, "steps": 6000, "paused": False, "waiting_for": [],
      "real_time_factor": 2.0}, "step 6000/6000 (100 %), 2.00x real time"),
])
def test_sim_clocks_progress_line_says_what_it_waits_for(report, line):
    assert progress.describe_lockstep(report) == line


@pytest.mark.ros
@pytest.mark.slow
def test_run_verbose_reports_the_lockstep_every_second_and_sim_clock_logs_it(tmp_path):
    # 12 s of sim time: about 3 s of stepping in `single` here, time for reports a second apart
    scenario = write_variant(DATA / "short_step.yaml", tmp_path, timing={"duration": 12.0})
    out = tmp_path / "out"
    done = eps_sim("run", scenario, "--out", out, "--verbose", env=isolated_env())
    assert done.returncode == 0, done.stderr
    pattern = re.compile(r"^eps-sim run: step (\d+)/12000 \(\d+ %\), \d+\.\d\dx real time")
    steps = [int(m.group(1)) for m in map(pattern.match, done.stderr.splitlines()) if m]
    assert steps and steps == sorted(steps) and 0 < steps[-1] <= 12000, done.stderr
    assert "lockstep steps of 1 ms" in done.stdout
    logs = "".join(p.read_text() for p in (out / "logs").glob("*.log"))   # sim_clock's, or the composed one's
    assert re.search(r"\[sim_clock\]: step \d+/12000 \(\d+ %\)", logs), logs[-2000:]
    last = json.loads((out / "sim_clock_progress.json").read_text())
    assert last["steps"] == 12000 and last["state"] in ("running", "done") and 0 < last["step"] <= 12000
