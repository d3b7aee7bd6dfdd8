"""What every simulator process sets before its first ROS participant (nodes.common.process_defaults):
discovery on this host only and the simulator's Fast DDS profiles, each unless the user set their own."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from eps_sim.nodes.common import (DEFAULT_DISCOVERY_RANGE, FASTDDS_PROFILES_VARIABLE, fastdds_profiles_file,
                                  process_defaults)
from eps_sim.runner import NodeProcess, held_up_by, missing_topics

from helpers import isolated_env

#: a process that takes the defaults, then creates a participant and a reliable publisher
NODE = """
import rclpy
from rclpy.node import Node
from std_msgs.msg import String
from eps_sim.nodes.common import process_defaults
process_defaults()
rclpy.init()
node = Node("process_defaults_probe")
node.create_publisher(String, "probe", 10)
print("participant up", flush=True)
rclpy.shutdown()
"""


def test_an_unset_environment_gets_localhost_discovery_and_the_simulators_profiles():
    env = process_defaults({})
    assert env == {"ROS_AUTOMATIC_DISCOVERY_RANGE": DEFAULT_DISCOVERY_RANGE,
                   FASTDDS_PROFILES_VARIABLE: str(fastdds_profiles_file())}
    assert fastdds_profiles_file().is_file()


@pytest.mark.parametrize("user", [{"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"},
                                  {FASTDDS_PROFILES_VARIABLE: "/home/me/my_profiles.xml"}],
                         ids=["discovery range", "profiles file"])
def test_a_users_own_setting_wins(user):
    env = process_defaults(dict(user))
    for key, value in user.items():
        assert env[key] == value


def test_an_empty_profiles_variable_counts_as_unset():
    assert process_defaults({FASTDDS_PROFILES_VARIABLE: ""})[FASTDDS_PROFILES_VARIABLE] == str(fastdds_profiles_file())


def test_the_profiles_set_the_reliable_writers_heartbeat_period():
    """The one setting the file exists for (why: in the file and in lockstep/README.md)."""
    import xml.etree.ElementTree as ET
    ns = {"dds": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    writer = ET.parse(fastdds_profiles_file()).getroot().find("dds:profiles/dds:data_writer", ns)
    assert writer.get("is_default_profile") == "true"
    period = writer.find("dds:times/dds:heartbeatPeriod", ns)
    seconds = int(period.find("dds:sec", ns).text) + int(period.find("dds:nanosec", ns).text) * 1e-9
    assert 0 < seconds <= 0.5          # well below Fast DDS's 3 s and the lockstep's 10 s timeout


@pytest.mark.ros
@pytest.mark.parametrize("profiles", ["ours", "broken"])
def test_fast_dds_loads_the_profiles_without_an_error(tmp_path, profiles):
    """Fast DDS reports a profiles file it cannot parse ("XMLPARSER Error"): ours has none, a broken one
    (the control, given as the user's own: it wins over ours) does."""
    env = {k: v for k, v in isolated_env().items() if k != FASTDDS_PROFILES_VARIABLE}
    if profiles == "broken":
        broken = tmp_path / "broken.xml"
        broken.write_text('<?xml version="1.0"?><dds><profiles><data_writer profile_name="w" is_default_profile='
                          '"true"><times><heartbeatPeriod><sec>soon</sec></heartbeatPeriod></times></data_writer>'
                          '</profiles></dds>')
        env[FASTDDS_PROFILES_VARIABLE] = str(broken)
    proc = subprocess.run([sys.executable, "-c", NODE], env=env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and "participant up" in proc.stdout, proc.stdout + proc.stderr
    assert ("XMLPARSER" in proc.stdout + proc.stderr) == (profiles == "broken"), proc.stdout + proc.stderr


def test_sim_clocks_stall_quotes_the_log_of_each_process_publishing_a_missing_topic(tmp_path):
    """The runner appends to sim_clock's timeout the last log lines of the recorder for /recorder/ack
    (its "held at step" report) and of the node publishing any other missing topic -- and nothing for a
    node in sim_clock's own process. The missing topics come from sim_clock's statistics."""
    logs = {name: tmp_path / f"{name}.log" for name in ("sim_clock", "recorder", "vehicle_body", "composed")}
    logs["recorder"].write_text("[WARN] [recorder]: held at step 280 for 2.0 s while /clock is at step 481: ...\n")
    logs["vehicle_body"].write_text("[INFO] [vehicle_body]: started: waiting for sim_clock's /clock (step 0)\n")
    clock = NodeProcess("sim_clock", None, logs["sim_clock"])
    procs = [clock, NodeProcess("recorder", None, logs["recorder"]), NodeProcess("vehicle_body", None, logs["vehicle_body"])]
    stats = tmp_path / "sim_clock_stats.json"
    stats.write_text(json.dumps({"state": "failed", "missing": ["/recorder/ack"]}))
    assert held_up_by(clock, procs, missing_topics(stats)) == \
        f"\nrecorder log {logs['recorder']}:\n{logs['recorder'].read_text().strip()}"
    stats.write_text(json.dumps({"state": "failed", "missing": ["/vehicle/odom", "/recorder/ack"]}))
    quoted = held_up_by(clock, procs, missing_topics(stats))
    assert quoted.index("\nvehicle_body log") < quoted.index("\nrecorder log") and "waiting for sim_clock" in quoted
    stats.write_text(json.dumps({"state": "done"}))
    assert held_up_by(clock, procs, missing_topics(stats)) == "" == held_up_by(clock, procs, missing_topics(tmp_path / "none"))
    composed = NodeProcess("composed", None, logs["sim_clock"], members=("sim_clock", "vehicle_body", "recorder"))
    assert held_up_by(composed, [composed], ["/vehicle/odom"]) == ""       # one process: its log is sim_clock's
