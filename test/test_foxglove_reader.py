"""The bags we write, read by the stack Foxglove itself uses (test/foxglove/decode.mjs: @mcap/core's
indexed reader with CRC validation, Foxglove's zstd and lz4 decompressors, @foxglove/rosmsg and
@foxglove/rosmsg2-serialization): every kind of bag -- plain, zstd, lz4, recovered after a cut,
recorded while re-simulating from a replayed bag -- decodes completely, to the values rosbags reads."""
from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from eps_sim.bag import read_bag
from eps_sim.bag.reader import deserialize, typestore_for
from eps_sim.nodes import topics
from eps_sim.runner import run_scenario
from eps_sim.scenario import load_scenario

from helpers import DATA, isolated_env, run_python_m

FOXGLOVE = Path(__file__).parent / "foxglove"
PLAYER = [sys.executable, "-m", "eps_sim.player.node"]
DRIVER = [topics.HANDWHEEL_COMMAND, topics.SPEED_COMMAND]


def foxglove_decode(bag: Path) -> list[dict]:
    node = shutil.which("node")
    if node is None or not (FOXGLOVE / "node_modules" / "@mcap" / "core").is_dir():
        pytest.fail("the Foxglove reader test needs Node.js and test/foxglove's npm packages "
                    "(./scripts/test installs them with npm ci)")
    done = subprocess.run([node, str(FOXGLOVE / "decode.mjs"), *map(str, sorted(bag.glob("*.mcap")))],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return [json.loads(line) for line in done.stdout.splitlines()]


def as_plain(value):
    """A rosbags message as the JSON decode.mjs writes (arrays as lists, fields by name)."""
    if dataclasses.is_dataclass(value):
        return {f.name: as_plain(getattr(value, f.name)) for f in dataclasses.fields(value)
                if not f.name.startswith("__")}                 # rosbags' __msgtype__
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [as_plain(v) for v in value]
    return value


def rosbags_decode(bag: Path) -> list[dict]:
    store = typestore_for(bag)
    return [{"topic": topic, "schema": msgtype, "log_time": str(t),
             "message": as_plain(deserialize(store, bytes(data), msgtype))}
            for topic, t, msgtype, data in read_bag(bag)]


def ordered(messages: list[dict]) -> list[tuple]:
    """(log time, topic, type, message) by log time and topic (one message per topic and step);
    values compare as numbers (JSON's 0 is the double 0.0)."""
    return sorted(((int(m["log_time"]), m["topic"], m["schema"], m["message"]) for m in messages),
                  key=lambda m: m[:2])


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    root = tmp_path_factory.mktemp("foxglove")
    scenario = load_scenario(DATA / "short_step.yaml")
    out = {}
    for compression in ("none", "zstd", "lz4"):
        result = run_scenario(scenario, root / compression, env=isolated_env(), wall_timeout_s=120,
                              compression=compression)
        assert result.returncode == 0, result.message
        out[compression] = root / compression / "bag"
    cut = root / "cut"                                   # a bag cut off mid-file, then recovered
    shutil.copytree(out["zstd"], cut)
    (mcap,) = cut.glob("*.mcap")
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) * 2 // 3])
    done = run_python_m("eps_sim.cli", "bag", "recover", cut, "--out", root / "recovered", timeout=120)
    assert done.returncode == 1 and "lost" in done.stdout, done.stderr     # 1: repaired, messages lost
    out["recovered"] = root / "recovered"
    cmd = PLAYER + [str(out["none"]), "--lockstep", "--topics", *DRIVER]   # re-simulated from a replay
    result = run_scenario(scenario, root / "replayed", participants=("eps_controller", "steering_plant", "vehicle_body"),
                          extra_nodes=[("bag_player", cmd)], extra_required=[topics.SPEED_COMMAND],
                          env=isolated_env(), wall_timeout_s=120)
    assert result.returncode == 0, result.message
    out["replayed"] = root / "replayed" / "bag"
    return scenario, out


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.parametrize("kind", ["none", "zstd", "lz4", "recovered", "replayed"])
def test_foxglove_decodes_every_message_of_every_kind_of_bag_to_rosbags_values(bags, kind):
    scenario, paths = bags
    foxglove = foxglove_decode(paths[kind])
    assert ordered(foxglove) == ordered(rosbags_decode(paths[kind]))
    counts = {}
    for m in foxglove:
        counts[m["topic"]] = counts.get(m["topic"], 0) + 1
    if kind == "recovered":             # what survived the cut: a prefix of the run, every topic
        assert 0 < min(counts.values()) < scenario.timing.steps + 1
    else:
        assert counts == {t: scenario.timing.steps + 1 for t, _, _ in topics.ALL_TOPICS}
    odom = [m["message"] for m in foxglove if m["topic"] == topics.ODOM]
    assert odom[-1]["header"]["frame_id"] == topics.ODOM_FRAME and odom[-1]["child_frame_id"] == topics.BASE_FRAME
    if kind != "recovered":
        assert odom[-1]["twist"]["twist"]["angular"]["z"] > 0.05          # the car turned


@pytest.mark.ros
@pytest.mark.slow
def test_a_damaged_chunk_is_an_error_in_foxglove_too(bags, tmp_path):
    """The CRC check is on (the test above would not notice a reader that skipped it): one flipped
    byte inside a chunk of a plain bag makes the reader fail."""
    _, paths = bags
    damaged = tmp_path / "damaged"
    shutil.copytree(paths["none"], damaged)
    (mcap,) = damaged.glob("*.mcap")
    data = bytearray(mcap.read_bytes())
    data[len(data) // 3] ^= 0xFF
    mcap.write_bytes(bytes(data))
    done = subprocess.run([shutil.which("node") or "node", str(FOXGLOVE / "decode.mjs"), str(mcap)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 1 and "decode.mjs:" in done.stderr and "crc" in done.stderr.lower(), done.stderr
