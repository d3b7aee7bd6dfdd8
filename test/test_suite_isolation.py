"""The suite's own rules (conftest.py, pytest.ini), run on an inner suite that uses them: an unmarked
test cannot start ROS, a ``ros`` test gets localhost discovery and the environment is restored after
it, and a hung test fails at its timeout with its fixtures' processes stopped."""
from __future__ import annotations

import os
import re
from pathlib import Path

pytest_plugins = ["pytester"]
HERE = Path(__file__).parent

INNER = '''
import os, subprocess, sys
from pathlib import Path
import pytest
import rclpy
from eps_sim.testing.domains import reserve_domain
from helpers import isolated_env

OUT = Path(os.environ["EPS_SIM_TEST_OUT"])

def test_unmarked_rclpy():
    rclpy.init(context=rclpy.Context())

def test_unmarked_processes():
    isolated_env()

@pytest.mark.ros
def test_ros_sees_localhost():
    env = isolated_env()
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    (OUT / "domain").write_text(env["ROS_DOMAIN_ID"])

def test_pure_after_it_sees_the_callers_value_and_its_domain_is_free():
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"
    with reserve_domain([int((OUT / "domain").read_text())]):
        pass

@pytest.fixture
def child():
    proc = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"])
    (OUT / "pid").write_text(str(proc.pid))
    yield proc
    proc.kill()
    proc.wait()

@pytest.mark.timeout(2)
def test_hangs(child):
    child.wait()
'''


def test_markers_environment_and_timeout_rules_hold_in_an_inner_suite(pytester, tmp_path, monkeypatch):
    monkeypatch.setenv("EPS_SIM_TEST_OUT", str(tmp_path))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET")
    pytester.makeini((HERE.parent / "pytest.ini").read_text().replace("testpaths = test\n", ""))
    pytester.makeconftest((HERE / "conftest.py").read_text())
    pytester.makepyfile(helpers=(HERE / "helpers.py").read_text(), test_inner=INNER)
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider", "-rA")
    out = result.stdout.str()
    outcomes = {name: status for status, name in re.findall(r"^(PASSED|FAILED) test_inner.py::(\w+)", out, re.M)}
    assert outcomes == {"test_unmarked_rclpy": "FAILED", "test_unmarked_processes": "FAILED",
                        "test_ros_sees_localhost": "PASSED", "test_pure_after_it_sees_the_callers_value_and_its_domain_is_free": "PASSED",
                        "test_hangs": "FAILED"}, out
    assert "test_unmarked_rclpy starts rclpy but is not marked 'ros'" in out
    assert "test_unmarked_processes starts ROS processes but is not marked 'ros'" in out
    assert "Timeout (>2.0s)" in out
    pid = int((tmp_path / "pid").read_text())
    assert not Path(f"/proc/{pid}").exists(), "the hung test's child process outlived it"
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"
