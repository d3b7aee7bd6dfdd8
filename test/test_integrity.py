"""Lockstep integrity under the faults a user meets: a foreign publisher of each kind fails the run
loudly (exit 4, the topic, the step and the publisher named) instead of silently changing it, and
the bag never holds a sample the participants rejected; a participant or the recorder stopped
(SIGSTOP) for less than ``lockstep.timeout`` at a random step changes nothing: the identical bag."""
from __future__ import annotations

import json
import math
import os
import random
import re
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest

from eps_sim.bag import read_messages
from eps_sim.bag.errors import BagEmptyError
from eps_sim.nodes import topics
from eps_sim.runner import EXIT_LOCKSTEP_TIMEOUT, run_scenario
from eps_sim.scenario import load_scenario, write_variant
from helpers import DATA, by_topic, isolated_env, start_foreign, when_bag_grows

pytestmark = [pytest.mark.ros, pytest.mark.slow]

EXIT_INTEGRITY = 4


def scenario(tmp_path: Path, duration: float):
    return load_scenario(write_variant(DATA / "short_step.yaml", tmp_path, timing={"duration": duration},
                                       lockstep={"timeout": 10.0}))


# what the first reader to see the foreign sample calls it: a sample stamped ahead or with a NaN
# may land on a step already taken (the foreign node's own /clock reader lags), a duplicate then; one
# that reaches sim_clock before the controller's own completes the step, and the controller, ticked
# ahead of its output, names its output's second publisher ("foreign")
@pytest.mark.parametrize("args, kinds, midway", [
    (("motor", "same"), {"duplicate", "foreign"}, False),  # a leftover controller: stamped k*dt on /clock k
    (("motor", "same"), {"duplicate", "foreign"}, True),   # ... started in a second terminal during the run
    (("motor", "ahead"), {"future", "duplicate", "foreign"}, True),  # stamped a few steps ahead
    (("motor", "offgrid"), {"off_grid"}, True),
    (("motor", "nan"), {"invalid", "duplicate", "foreign"}, True),
    (("motor", "far"), {"future"}, True),               # 10^6 steps ahead: named as such, not as a stalled ack
    (("clock",), {"foreign tick"}, True),               # a second /clock publisher
])
def test_a_foreign_publisher_fails_the_run_naming_topic_step_and_publisher(tmp_path, args, kinds, midway):
    env = isolated_env()
    out = tmp_path / "out"
    foreign = []
    hook = when_bag_grows(out, lambda: foreign.append(start_foreign(env, *args))) if midway else None
    if not midway:
        foreign.append(start_foreign(env, *args))
    try:
        # every node its own process. One that joins midway starts once the bag grows and needs seconds to
        # start and be discovered on a busy machine (CI39: a 4 s run at 0.3x real time ended before its
        # first tick came): 30 s of sim time, which a run that names it ends long before
        # (test_composition has the same in the one process of `single`, over 10 s of sim time)
        result = run_scenario(scenario(tmp_path, 30.0 if midway else 4.0), out, env=env, wall_timeout_s=120,
                              on_started=hook, composition="processes")
    finally:
        for proc in foreign:
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
    assert foreign, "the foreign publisher never started"
    topic = "/clock" if args[0] == "clock" else topics.MOTOR_COMMAND
    assert result.returncode == EXIT_INTEGRITY, result.message
    line = result.message.splitlines()[0]
    assert "lockstep integrity:" in line and any(f"{kind} sample on {topic} at step" in line for kind in kinds), line
    assert f"/foreign_{args[0]}" in line, line                 # the foreign publisher, by node name
    assert "/recorder/ack" not in line
    run = json.loads((tmp_path / "out" / "run.json").read_text())
    assert run["returncode"] == EXIT_INTEGRITY
    assert any(stats.get("integrity") for stats in run["nodes"].values()) or run["sim_clock"].get("integrity")
    # nothing recorded is lost, and the bag holds no sample a participant rejected. A foreign node there
    # from the start may fail the run at the handshake (its step-0 copy differs): the bag, closed and
    # readable, may then hold nothing yet; one that joins midway comes after the bag's first chunks
    try:
        commands = [(t, m.effort[0]) for _, t, m in read_messages(out / "bag", [topics.MOTOR_COMMAND])]
    except BagEmptyError:
        commands = []
    assert len(commands) > 100 if midway else (out / "bag" / "metadata.yaml").is_file()
    assert not commands or commands[0][0] == 0
    assert all(t % 1_000_000 == 0 and math.isfinite(effort) for t, effort in commands)
    assert [t for t, _ in commands] == [k * 1_000_000 for k in range(len(commands))]


def test_without_a_foreign_publisher_the_same_scenario_passes_and_rejects_nothing(tmp_path):
    """The control of the test above: the same run, no foreign node."""
    result = run_scenario(scenario(tmp_path, 2.0), tmp_path / "out", env=isolated_env(), wall_timeout_s=120)
    assert result.returncode == 0, result.message
    run = json.loads((tmp_path / "out" / "run.json").read_text())
    assert set(run["nodes"]) >= {"driver_input", "eps_controller", "steering_plant", "vehicle_body", "recorder"}
    for name, stats in run["nodes"].items():
        assert stats["rejected"] == {} and stats["integrity"] == [], name
    assert run["sim_clock"]["rejected"] == {}


#: each node as its own process (`processes`), and the one process of `single` (all nodes at once)
VICTIMS = ("driver_input", "eps_controller", "steering_plant", "vehicle_body", "recorder", "sim_clock", "composed")


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("reference")
    sc = scenario(tmp, 3.0)
    result = run_scenario(sc, tmp / "out", env=isolated_env(), wall_timeout_s=120)
    assert result.returncode == 0, result.message
    return sc, by_topic(tmp / "out" / "bag")


@pytest.mark.parametrize("victim", VICTIMS)
@pytest.mark.parametrize("trial", range(2))
def test_a_node_stopped_for_less_than_the_timeout_changes_nothing(reference, tmp_path, victim, trial):
    sc, expected = reference
    rng = random.Random(f"{victim}-{trial}")
    pause_s = rng.uniform(1.0, 4.0)          # lockstep.timeout is 10 s
    composition = "single" if victim == "composed" else "processes"
    # after the bag's first chunk: a random step of the run (`single` steps 2-3 times faster)
    delay_s = rng.uniform(0.0, 0.4 if composition == "single" else 1.2)
    out = tmp_path / "out"
    paused = threading.Event()
    procs = {}

    def stop_and_continue():
        time.sleep(delay_s)
        pid = procs[victim].pid
        os.kill(pid, signal.SIGSTOP)
        paused.set()
        time.sleep(pause_s)
        os.kill(pid, signal.SIGCONT)
    wait_then_pause = when_bag_grows(out, stop_and_continue)

    def hook(started):
        procs.update(started)
        wait_then_pause(started)
    result = run_scenario(sc, out, env=isolated_env(), wall_timeout_s=120, on_started=hook, composition=composition)
    assert result.returncode == 0, result.message
    assert paused.is_set()
    stepping_s = result.stats["us_per_step"] * result.stats["step"] * 1e-6
    assert stepping_s > pause_s, "the pause did not fall inside the stepping"
    got = by_topic(out / "bag")
    assert got.keys() == expected.keys()
    for topic in expected:
        assert got[topic] == expected[topic], f"{topic} differs after {victim} was stopped for {pause_s:.1f} s"


@pytest.mark.parametrize("victim", ["vehicle_body", "recorder"])
def test_a_node_stopped_for_longer_than_the_timeout_is_sim_clocks_timeout_quoting_the_publishers_logs(tmp_path,
                                                                                                     victim):
    """Stopped (SIGSTOP) for good midway, `processes`: exit 3, sim_clock's stall, with the log of the
    node publishing each topic it names (vehicle_body's /vehicle/odom among them when it is stopped) --
    not "recorder exited early": on its end-of-run signal the recorder closes its bag and exits 0 while
    sim_clock still waits for that signal's acknowledgements. (With the recorder stopped, the stall may
    name the participants' topics: under load their writers can stall on the stopped reader too.)"""
    from eps_sim.recorder.node import ACK_TOPIC
    sc = load_scenario(write_variant(DATA / "short_step.yaml", tmp_path, timing={"duration": 3.0},
                                     lockstep={"timeout": 2.0}))
    out = tmp_path / "out"
    procs = {}

    def stop():
        os.kill(procs[victim].pid, signal.SIGSTOP)
    wait_then_stop = when_bag_grows(out, stop)

    def hook(started):
        procs.update(started)
        wait_then_stop(started)
    try:
        result = run_scenario(sc, out, env=isolated_env(), wall_timeout_s=120, on_started=hook,
                              composition="processes")
    finally:
        if victim in procs and procs[victim].poll() is None:
            os.kill(procs[victim].pid, signal.SIGCONT)
    assert result.returncode == EXIT_LOCKSTEP_TIMEOUT and result.failed == ["sim_clock"], result.message
    stall = next(line for line in result.message.splitlines() if "lockstep stalled at step" in line)
    named = re.findall(r"(/[\w/]+) \(", stall)
    assert named and (victim != "vehicle_body" or topics.ODOM in named), stall
    publisher_of = dict({t: node for t, _, node in topics.EVERY_TOPIC}, **{ACK_TOPIC: "recorder"})
    for topic in named:
        assert f"\n{publisher_of[topic]} log {out / 'logs' / publisher_of[topic]}.log:" in result.message, topic
