"""Markers and ROS isolation of the suite.

Markers (registered in pytest.ini): ``ros`` — the test starts ROS (an rclpy context, nodes, or
simulator processes); ``slow`` — a whole simulator run, a report or a package build. A module whose
every test starts ROS says so with a module-level ``pytestmark``, a single test with
``@pytest.mark.ros``; a test using one of :data:`ROS_FIXTURES` (the eps_sim plugin's and this suite's
fixtures that start ROS) is marked here. ``python -m pytest -m "not ros"`` runs the pure tests alone.

A ``ros`` test runs with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, restored after it; the domains
:func:`helpers.isolated_env` reserved for it are released once it is torn down. A test that is not
marked ``ros`` and starts ROS anyway fails, naming the marker: ``-m "not ros"`` cannot start ROS.
"""
from __future__ import annotations

import pytest
import rclpy.context

import helpers

ROS_FIXTURES = frozenset({
    "ros_context", "ros_node", "ros_executor", "sim_clock", "sim_nodes", "topic_capture", "node_replay",  # plugin
    "ros",         # test_lockstep_transport: a context, a topic prefix, a loop
    "step_runs",   # test_run: the short step steer run twice by `eps-sim run`
    "recorded",    # test_player: the short step steer run and recorded
})
SLOW_FIXTURES = frozenset({"step_runs", "recorded", "colcon_install"})


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        used = set(getattr(item, "fixturenames", ()))
        if used & ROS_FIXTURES:
            item.add_marker(pytest.mark.ros)
        if used & SLOW_FIXTURES:
            item.add_marker(pytest.mark.slow)


def _unmarked(what: str, nodeid: str):
    def refuse(*_args, **_kwargs):
        raise pytest.fail.Exception(f"{nodeid} {what} but is not marked 'ros': add @pytest.mark.ros "
                                    f"(or a module-level pytestmark)", pytrace=False)
    return refuse


@pytest.fixture(autouse=True)
def _ros_isolation(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch):
    if request.node.get_closest_marker("ros") is not None:
        monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    else:
        monkeypatch.setattr(rclpy.context.Context, "init", _unmarked("starts rclpy", request.node.nodeid))
        monkeypatch.setattr(helpers, "reserve_domain", _unmarked("starts ROS processes", request.node.nodeid))
    yield
    helpers.release_test_domains()
