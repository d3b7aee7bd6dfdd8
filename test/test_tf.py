"""/tf (odom -> base_link) from vehicle_body: the pose /vehicle/odom carries, where tf2_msgs is
installed (a ROS install, the Docker image: docker/test.sh echoes it there); here, without it, the
node says so once and runs as before."""
from __future__ import annotations

import importlib.util
import math

import pytest

from eps_sim.nodes import topics
from eps_sim.nodes.vehicle_body import odom_transform
from eps_sim.parts.frames import quaternion_from_roll_yaw, roll_from_quaternion, yaw_from_quaternion
from eps_sim.scenario import load_scenario
from helpers import DATA, isolated_env, start_by_hand, wait_all

REPO = DATA.parents[1]


def test_the_transform_is_the_odometry_pose():
    q = quaternion_from_roll_yaw(0.03, 1.2)
    t = odom_transform(6, 500_000_000, 12.5, -3.25, q)
    assert (t.header.stamp.sec, t.header.stamp.nanosec) == (6, 500_000_000)
    assert (t.header.frame_id, t.child_frame_id) == (topics.ODOM_FRAME, topics.BASE_FRAME) == ("odom", "base_link")
    assert (t.transform.translation.x, t.transform.translation.y, t.transform.translation.z) == (12.5, -3.25, 0.0)
    r = t.transform.rotation
    assert math.isclose(yaw_from_quaternion(r.x, r.y, r.z, r.w), 1.2, abs_tol=1e-12)
    assert math.isclose(roll_from_quaternion(r.x, r.y, r.z, r.w), 0.03, abs_tol=1e-12)


def test_the_docker_test_checks_tf_where_tf2_msgs_is():
    text = (REPO / "docker" / "test.sh").read_text()
    assert "ros2 topic echo --once /tf tf2_msgs/msg/TFMessage" in text and "child_frame_id: base_link" in text


@pytest.mark.ros
@pytest.mark.slow
def test_without_tf2_msgs_vehicle_body_says_so_once_and_runs(tmp_path):
    scenario = load_scenario(DATA / "short_step.yaml")
    procs = start_by_hand(scenario.path, tmp_path, isolated_env())
    assert wait_all(procs, 120) == {name: 0 for name in procs}
    log = (tmp_path / "logs" / "vehicle_body.log").read_text()
    said = log.count("no /tf: tf2_msgs is not installed")
    assert said == (1 if importlib.util.find_spec("tf2_msgs") is None else 0), log
