"""Replay regression of a node: `eps-sim replay BAG --through CMD` and the `node_replay` fixture, with
scripts/external_eps_controller.py as the user's node and a recorded short step steer as the drive."""
from __future__ import annotations

import filecmp
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rclpy.node import Node

from helpers import isolated_env, start_foreign

from eps_sim.bag import read_messages
from eps_sim.runner import run_scenario
from eps_sim.scenario import load_scenario, write_variant
from eps_sim.testing.harness import isolated_context

pytestmark = [pytest.mark.ros, pytest.mark.slow]

DATA = Path(__file__).parent / "data"
REPO = Path(__file__).resolve().parents[1]
CONTROLLER = f"{sys.executable} {REPO / 'scripts' / 'external_eps_controller.py'}"
OUTPUT = "/eps/motor_command"


@pytest.fixture(scope="module")
def drive(tmp_path_factory) -> Path:
    """The short step steer with the built-in controller, recorded: the drive to replay."""
    out = tmp_path_factory.mktemp("drive")
    result = run_scenario(load_scenario(DATA / "short_step.yaml"), out, env=isolated_env(), wall_timeout_s=120)
    assert result.returncode == 0, result.message
    return out / "bag"


def replay(*args: str, env=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "eps_sim.cli", "replay", *args], env=env or isolated_env(),
                          capture_output=True, text=True, timeout=180)


def test_a_node_is_replayed_in_lockstep_and_its_first_difference_named(drive, tmp_path):
    # the external controller's law is not the built-in one: its command differs from the recorded one
    proc = replay(str(drive), "--through", CONTROLLER, "--outputs", OUTPUT, "--out", str(tmp_path / "a"))
    assert proc.returncode == 1, proc.stderr
    line = proc.stdout.strip().splitlines()[-1]
    assert "1001 steps of" in line and f"first difference to {drive}: {OUTPUT} at t = " in line, line
    assert "effort[0] = " in line and "reference " in line
    steps = [t for _, t, _ in read_messages(tmp_path / "a" / "bag", [OUTPUT])]
    assert steps == [k * 1_000_000 for k in range(1001)]             # one command per step, stamped on the grid


def test_a_foreign_publisher_of_an_output_fails_the_replay_naming_it(tmp_path):
    """A leftover node on the domain publishing /eps/motor_command (NaN currents on each /clock k): its
    samples are not the node's answers, so the replay fails (exit 4) naming it, instead of comparing
    them as the node's (a first difference "effort[0] = nan" that the node never sent; found in CI when
    the node came up only after the leftover had answered all 4001 steps). The replay sees it before it
    starts the node (a publisher of the output already discovered), as a second sample at a step, or as
    a second publisher of the output at the end."""
    env = isolated_env()
    long_drive = load_scenario(write_variant(DATA / "short_step.yaml", tmp_path, timing={"duration": 4.0}))
    assert run_scenario(long_drive, tmp_path / "drive", env=env, wall_timeout_s=120).returncode == 0
    foreign = start_foreign(env, "motor", "nan")
    try:
        # the leftover is on the graph before the replay starts (a node still starting up is not a leftover):
        # CI45, at the end of a busy suite, had the whole replay over before it was discovered
        with isolated_context(int(env["ROS_DOMAIN_ID"])) as ctx:
            probe = Node("probe", context=ctx)
            deadline = time.monotonic() + 20.0
            while probe.count_publishers(OUTPUT) == 0 and time.monotonic() < deadline:
                time.sleep(0.05)
            assert probe.count_publishers(OUTPUT) == 1, "the foreign publisher never appeared on the graph"
        proc = replay(str(tmp_path / "drive" / "bag"), "--through", CONTROLLER, "--outputs", OUTPUT,
                      "--out", str(tmp_path / "a"), env=env)
    finally:
        foreign.kill()
        foreign.communicate()
    assert proc.returncode == 4, proc.stdout + proc.stderr[-3000:]
    errors = [line for line in proc.stderr.splitlines() if line.startswith("eps-sim replay:")]
    assert len(errors) == 1 and "Traceback" not in proc.stderr, proc.stderr[-3000:]
    assert errors[0].startswith("eps-sim replay: error: lockstep integrity: replay_through: ")
    assert OUTPUT in errors[0] and "/foreign_motor" in errors[0], errors[0]
    assert errors[0].endswith("nothing was compared")
    assert any(why in errors[0] for why in (f"{OUTPUT} has a publisher before the node was started",
                                             f"sample on {OUTPUT} at step",
                                             f"{OUTPUT} has more than one publisher after")), errors[0]
    assert not (tmp_path / "a" / "bag").exists()


def test_a_replay_again_is_identical_byte_for_byte(drive, tmp_path):
    first = replay(str(drive), "--through", CONTROLLER, "--outputs", OUTPUT, "--out", str(tmp_path / "a"))
    assert first.returncode == 1, first.stdout + first.stderr[-3000:]
    again = replay(str(drive), "--through", CONTROLLER, "--outputs", OUTPUT, "--out", str(tmp_path / "b"),
                   "--compare", str(tmp_path / "a" / "bag"))
    assert again.returncode == 0, again.stdout + again.stderr[-3000:]     # the difference is on stdout
    assert "they match" in again.stdout
    assert filecmp.cmp(tmp_path / "a" / "bag" / "bag_0.mcap", tmp_path / "b" / "bag" / "bag_0.mcap", shallow=False)


def test_tolerances_decide_the_match(drive, tmp_path):
    loose = replay(str(drive), "--through", CONTROLLER, "--outputs", OUTPUT, "--out", str(tmp_path / "a"),
                   "--atol", "1e3")
    assert loose.returncode == 0, loose.stderr + loose.stdout


def test_a_node_that_exits_is_named_with_its_status(drive, tmp_path):
    proc = replay(str(drive), "--through", f"{sys.executable} -c 'raise SystemExit(4)'", "--outputs", OUTPUT,
                  "--out", str(tmp_path / "a"), "--discovery-timeout", "20")
    assert proc.returncode == 3, proc.stderr
    assert "exited with status 4" in proc.stderr and "node.log" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_an_output_the_reference_lacks_is_one_line(drive, tmp_path):
    proc = replay(str(drive), "--through", CONTROLLER, "--outputs", "/eps/nothing", "--out", str(tmp_path / "a"))
    assert proc.returncode == 2
    assert [line for line in proc.stderr.splitlines() if line.strip()] == [
        f"eps-sim replay: error: --outputs /eps/nothing: not in the reference bag {drive} (its topics: "
        + proc.stderr.split("(its topics: ", 1)[1].strip()]


def test_the_node_replay_fixture_compares_a_changed_node_with_a_reference(drive, node_replay):
    reference = node_replay(drive, CONTROLLER, [OUTPUT])
    assert reference.difference is not None and reference.steps == 1000       # not the built-in law
    same = node_replay(drive, CONTROLLER, [OUTPUT], compare=reference.bag)
    assert same.difference is None
    changed = node_replay(drive, f"{CONTROLLER} --ros-args -p assist_gain:=4.0", [OUTPUT], compare=reference.bag)
    assert changed.difference is not None
    assert changed.difference.topic == OUTPUT and changed.difference.field == "effort[0]"
    assert changed.difference.value != changed.difference.reference
