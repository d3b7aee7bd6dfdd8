"""The whole simulator as separate OS processes: lossless recording, determinism, lockstep ≡ batch,
failures reported by name."""
from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from eps_sim.batch.engine import BatchEngine
from eps_sim.nodes import topics
from eps_sim.runner import run_scenario
from eps_sim.scenario import load_scenario, write_variant
from helpers import DATA, SUITE_CPUS, by_topic, isolated_env, on_all_cpus, signals_from_bag


def run(scenario_file: str, out: Path, **kwargs):
    scenario = load_scenario(DATA / scenario_file)
    kwargs.setdefault("composition", "processes")
    result = run_scenario(scenario, out, env=isolated_env(), wall_timeout_s=120, **kwargs)
    return scenario, result


@pytest.fixture(scope="module")
def step_runs(tmp_path_factory):
    """The short step steer run twice as processes (recorded), and once in the batch engine."""
    runs = []
    for i in range(2):
        out = tmp_path_factory.mktemp(f"run{i}")
        with on_all_cpus():      # the placement below is that of the suite's CPUs, not one worker's
            scenario, result = run("short_step.yaml", out)
        assert result.returncode == 0, result.message
        runs.append(out)
    return scenario, runs, BatchEngine(scenario).run()


def test_the_lockstep_runs_where_the_os_puts_it_or_on_one_cpu_with_the_recorder_elsewhere(step_runs, tmp_path):
    """lockstep.cpu: none (the default): the OS places every process, sim_clock and the participants under
    SCHED_BATCH; cpu: auto: sim_clock and the participants on the launcher's last CPU, the recorder on the
    others; a variable set by the user wins."""
    import json
    from eps_sim.runner import placement
    scenario, runs, _ = step_runs
    ran = json.loads((runs[0] / "run.json").read_text())["sim_clock"]["placement"]
    assert ran["sched_batch"] is True and set(ran["cpus"]) <= set(SUITE_CPUS)
    assert placement("vehicle_body", scenario, [0, 1], {}) == {"EPS_SIM_SCHED_BATCH": "1"}
    assert placement("recorder", scenario, [0, 1, 2], {}) == {}
    pinned = load_scenario(write_variant(DATA / "short_step.yaml", tmp_path, file_name="auto.yaml",
                                         lockstep=dict(cpu="auto")))
    assert placement("vehicle_body", pinned, [0, 1], {}) == {"EPS_SIM_CPUS": "1", "EPS_SIM_SCHED_BATCH": "1"}
    assert placement("recorder", pinned, [0, 1, 2], {}) == {"EPS_SIM_CPUS": "0,1"}
    assert placement("sim_clock", pinned, [0], {}) == {"EPS_SIM_SCHED_BATCH": "1"}
    assert placement("sim_clock", pinned, [0, 1], {"EPS_SIM_CPUS": "0", "EPS_SIM_SCHED_BATCH": "0"}) == {}
    manual = load_scenario(write_variant(DATA / "short_step.yaml", tmp_path,
                                         lockstep=dict(cpu="none", sched_batch=False)))
    assert placement("sim_clock", manual, [0, 1], {}) == {}


def test_bad_lockstep_keys_name_the_file_and_key(tmp_path):
    from eps_sim.params.errors import ParameterError
    for key, value, why in [("transport", "udp", "must be one of"), ("cpu", 3, "must be one of"),
                            ("repair_after", 0, "must be > 0"), ("sched_batch", "yes", "true or false")]:
        path = write_variant(DATA / "short_step.yaml", tmp_path, lockstep={key: value})
        with pytest.raises(ParameterError, match=why) as err:
            load_scenario(path)
        assert f"lockstep.{key}" in str(err.value) and path.name in str(err.value)


def test_bag_holds_exactly_one_message_per_topic_per_step(step_runs):
    scenario, runs, _ = step_runs
    n = scenario.timing.steps + 1
    messages = by_topic(runs[0] / "bag")
    assert sorted(messages) == sorted(t for t, _, _ in topics.ALL_TOPICS)
    for topic, items in messages.items():
        stamps = [t for t, _ in items]
        assert stamps == [k * scenario.timing.dt_ns for k in range(n)], topic


def test_the_bags_custom_data_holds_the_scenario_the_vehicle_and_the_version(step_runs):
    """README (Bags): custom_data holds the scenario, the vehicle parameters and the eps_sim version --
    read back from metadata.yaml as any rosbag2 tool reads it, each equal to its source."""
    import json

    import yaml

    import eps_sim
    from eps_sim.params.schema import to_plain
    scenario, runs, _ = step_runs
    custom = yaml.safe_load((runs[0] / "bag" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]["custom_data"]
    assert custom["eps_sim_version"] == eps_sim.__version__
    assert custom["scenario"] == (DATA / "short_step.yaml").read_text(encoding="utf-8")
    assert Path(custom["scenario_file"]) == scenario.path
    as_text = lambda plain: json.dumps(plain, sort_keys=True)       # noqa: E731 - NaN (no anti-roll bar) == NaN
    assert as_text(json.loads(custom["vehicle"])) == as_text(to_plain(scenario.vehicle))
    assert custom["controller"] == scenario.controller_path.read_text(encoding="utf-8")
    assert int(custom["dt_ns"]) == scenario.timing.dt_ns


def test_two_runs_give_identical_bags(step_runs):
    _, runs, _ = step_runs
    a, b = by_topic(runs[0] / "bag"), by_topic(runs[1] / "bag")  # raw bytes: our encoders zero the padding
    assert a.keys() == b.keys()
    for topic in a:
        assert a[topic] == b[topic], f"{topic} differs between two runs"


def test_the_reliable_transport_without_placement_gives_the_same_bag(step_runs, tmp_path):
    """lockstep.transport: reliable (no repair: for participants that cannot answer repeated
    ticks), sched_batch: false -- the same bag byte for byte as the defaults."""
    _, runs, _ = step_runs
    variant = write_variant(DATA / "short_step.yaml", tmp_path, lockstep=dict(
        transport="reliable", cpu="none", sched_batch=False))
    result = run_scenario(load_scenario(variant), tmp_path / "out", env=isolated_env(), wall_timeout_s=120,
                          composition="processes")
    assert result.returncode == 0, result.message
    assert result.stats["transport"] == "reliable" and result.stats["repairs"] == 0
    assert result.stats["placement"]["sched_batch"] is False
    a, b = by_topic(runs[0] / "bag"), by_topic(tmp_path / "out" / "bag")
    assert a.keys() == b.keys()
    for topic in a:
        assert a[topic] == b[topic], f"{topic} differs between the transports"


def test_a_zstd_compressed_bag_holds_the_same_messages_for_every_reader(step_runs, tmp_path):
    """``compression="zstd"`` (``eps-sim run --compression``): every chunk zstd-compressed, the bag
    smaller, and our reader, rosbags and mcap all give the uncompressed run's messages byte for byte."""
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader
    _, runs, _ = step_runs
    _, result = run("short_step.yaml", tmp_path / "out", composition="single", compression="zstd")
    assert result.returncode == 0, result.message
    plain, zstd = runs[0] / "bag", tmp_path / "out" / "bag"
    expected = by_topic(plain)
    assert by_topic(zstd) == expected
    with AnyReader([zstd]) as reader:
        assert {c.topic: [] for c in reader.connections}.keys() == expected.keys()
        got = {t: [] for t in expected}
        for connection, stamp, raw in reader.messages():
            got[connection.topic].append((stamp, bytes(raw)))
    assert got == expected
    (mcap_path,) = zstd.glob("*.mcap")
    with open(mcap_path, "rb") as f:
        summary = make_reader(f).get_summary()
        assert {c.compression for c in summary.chunk_indexes} == {"zstd"}
        f.seek(0)
        got = {t: [] for t in expected}
        for _schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
            got[channel.topic].append((message.log_time, bytes(message.data)))
    assert got == expected
    size = lambda bag: sum(p.stat().st_size for p in bag.glob("*.mcap"))  # noqa: E731
    assert size(zstd) < size(plain) / 3


def test_run_json_gives_the_whole_runs_wall_time_sim_time_and_start_up(step_runs):
    import json
    scenario, runs, _ = step_runs
    run = json.loads((runs[0] / "run.json").read_text())
    assert run["composition"] == "processes"
    assert run["sim_s"] == scenario.timing.steps * scenario.timing.dt_ns / 1e9
    stepping_s = run["sim_clock"]["us_per_step"] * run["sim_clock"]["step"] * 1e-6
    assert 0.0 < run["startup_s"] and run["startup_s"] + stepping_s < run["wall_s"]
    assert run["real_time_factor"] == pytest.approx(run["sim_s"] / run["wall_s"], rel=1e-3)
    assert run["real_time_factor"] < run["sim_clock"]["rtf"]          # start-up and shut-down count here


def assert_equal_to_batch(bag_signals, traj, tolerance=0.0):
    for name, values in bag_signals.items():
        ref = traj[name]
        assert values.shape == ref.shape, name
        err = float(np.max(np.abs(values - ref)))
        assert err <= tolerance, f"{name}: lockstep and batch differ by {err:g}"


def test_lockstep_equals_batch_bit_for_bit(step_runs):
    _, runs, traj = step_runs
    sig = signals_from_bag(runs[0] / "bag")
    assert np.max(np.abs(sig["vehicle.r"])) > 0.05  # the car really turned
    assert_equal_to_batch(sig, traj)


@pytest.mark.ros
@pytest.mark.slow
def test_lockstep_equals_batch_torque_mode_nonlinear_brush(tmp_path):
    scenario, result = run("short_torque_brush.yaml", tmp_path)
    assert result.returncode == 0, result.message
    sig = signals_from_bag(tmp_path / "bag")
    traj = BatchEngine(scenario).run()
    assert np.max(np.abs(sig["plant.theta_h"])) > 0.01
    assert_equal_to_batch(sig, traj)


@pytest.mark.ros
@pytest.mark.slow
def test_cli_run_prints_real_time_factor(tmp_path):
    env = isolated_env()
    proc = subprocess.run([sys.executable, "-m", "eps_sim.cli", "run", str(DATA / "short_step.yaml"), "--out",
                           str(tmp_path)], env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "lockstep steps of 1 ms" in proc.stdout and "real time" in proc.stdout
    assert (tmp_path / "bag" / "metadata.yaml").exists()


@pytest.mark.ros
@pytest.mark.slow
def test_killed_node_is_reported_by_name(tmp_path):
    # a minute long, in the file the nodes read (a Scenario changed in memory only would leave the nodes
    # running the 1 s file: the run could end before the kill)
    scenario = load_scenario(write_variant(DATA / "short_step.yaml", tmp_path, timing={"duration": 60.0}))
    killed = threading.Event()

    def kill_vehicle_body_soon(procs):
        def kill():
            stats = tmp_path / "bag" / "metadata.yaml"
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline and not (tmp_path / "bag").exists():
                time.sleep(0.05)
            time.sleep(2.0)  # well into the run
            procs["vehicle_body"].send_signal(signal.SIGKILL)
            killed.set()
            _ = stats
        threading.Thread(target=kill, daemon=True).start()

    result = run_scenario(scenario, tmp_path, env=isolated_env(), wall_timeout_s=120,
                          on_started=kill_vehicle_body_soon, composition="processes")
    assert killed.is_set()
    assert result.returncode != 0
    assert "vehicle_body" in result.failed and "vehicle_body" in result.message


@pytest.mark.ros
@pytest.mark.slow
def test_hung_participant_times_out_naming_topic_and_step(tmp_path):
    scenario = load_scenario(DATA / "short_step.yaml")
    # the eps_controller is not started: sim_clock must report its topic, not continue silently
    result = run_scenario(scenario, tmp_path, participants=("driver_input", "steering_plant", "vehicle_body"),
                          extra_required=[topics.MOTOR_COMMAND], record=False, env=isolated_env(),
                          wall_timeout_s=120, sim_clock_params=["discovery_timeout:=3.0"])
    assert result.returncode == 3, result.message          # lockstep timeout (sim_clock), not just non-zero
    assert "sim_clock" in result.failed
    assert topics.MOTOR_COMMAND in result.message


@pytest.mark.parametrize("replaced, required, waited, optional", [
    ("eps_controller", [topics.MOTOR_COMMAND], [topics.MOTOR_COMMAND], ["/eps/assist_torque", "/eps/status"]),
    ("vehicle_body", [topics.ODOM, f"{topics.STEERING_AXIS_MOMENT}:lag=1"], [topics.ODOM, topics.STEERING_AXIS_MOMENT],
     ["/vehicle/imu", "/vehicle/slip", "/vehicle/understeer"]),
], ids=["external_controller", "own_vehicle_model"])
def test_a_replaced_nodes_topics_are_waited_for_only_where_required_of_its_stand_in(tmp_path, replaced, required,
                                                                                    waited, optional):
    """A user's node in place of a built-in one: the recorder waits (lossless, acked) for the topics sim_clock
    requires of it, and takes the built-in node's other topics as they come if the stand-in publishes them;
    waiting for those made a run stall at discovery when the stand-in did not (the built-in controller's
    /eps/assist_torque)."""
    import re
    import yaml
    from eps_sim.runner import PARTICIPANTS, run_plan
    scenario = load_scenario(DATA / "short_step.yaml")
    plan = run_plan(scenario, tmp_path, participants=[p for p in PARTICIPANTS if p != replaced],
                    extra_required=required, composition="processes")
    (recorder,) = [p for p in plan.processes if p.name == "recorder"]
    listed = yaml.safe_load(next(a for a in recorder.arguments if a.startswith("topics:="))[len("topics:="):])
    regex = next(a for a in recorder.arguments if a.startswith("topic_regex:="))[len("topic_regex:="):]
    others = [t for t, _, publisher in topics.ALL_TOPICS if publisher != replaced]
    assert set(listed) == set(others) | set(waited)
    assert all(re.search(regex, t) for t in optional) and not any(re.search(regex, t) for t in listed)
    whole = run_plan(scenario, tmp_path, composition="processes")
    (recorder,) = [p for p in whole.processes if p.name == "recorder"]
    assert not [a for a in recorder.arguments if a.startswith(("topics:=", "topic_regex:="))]


@pytest.mark.parametrize("given, expected", [
    ({"PYTHONDONTWRITEBYTECODE": "1"}, {"PYTHONPYCACHEPREFIX": str(Path(sys.prefix) / "pycache")}),
    ({"PYTHONDONTWRITEBYTECODE": "1", "PYTHONPYCACHEPREFIX": "/elsewhere"},
     {"PYTHONDONTWRITEBYTECODE": "1", "PYTHONPYCACHEPREFIX": "/elsewhere"}),
    ({}, {}),
], ids=["told not to write beside the sources", "a cache of the user's own", "nothing said"])
def test_a_runs_processes_cache_their_compiled_modules_in_the_venv_unless_told_where(given, expected):
    """cache_bytecode_in_venv: never beside the sources, never over the user's own cache (this suite runs
    from .venv, which it may write to)."""
    from eps_sim.runner import cache_bytecode_in_venv
    assert sys.prefix != sys.base_prefix
    environ = dict(given, HOME="/root")
    cache_bytecode_in_venv(environ)
    assert environ == dict(expected, HOME="/root")
