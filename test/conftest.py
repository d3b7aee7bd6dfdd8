"""Markers, ROS isolation and the shared fixtures of the suite.

Markers (registered in pytest.ini): ``ros`` — the test starts ROS (an rclpy context, nodes, or
simulator processes); ``slow`` — a whole simulator run, a report or a package build. A module whose
every test starts ROS says so with a module-level ``pytestmark``, a single test with
``@pytest.mark.ros``; a test using one of :data:`ROS_FIXTURES` (the eps_sim plugin's and this suite's
fixtures that start ROS) is marked here. ``python -m pytest -m "not ros"`` runs the pure tests alone.

The shipped vehicles, loaded once for the session (their parameters are frozen dataclasses):
``seed000`` and ``seed001`` (:class:`~eps_sim.params.vehicle.VehicleParams`), ``seed001_steering``.
Helpers the modules share live in ``helpers.py``; no test module imports another.

A ``ros`` test runs with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, restored after it; the domains
:func:`helpers.isolated_env` reserved for it are released once it is torn down. A test that is not
marked ``ros`` and starts ROS anyway fails, naming the marker: ``-m "not ros"`` cannot start ROS.

Under pytest-xdist (``scripts/test`` starts one worker per CPU) each worker and everything it starts is
pinned to a CPU of its own (:func:`helpers.pin_to_one_cpu`); a test that needs the suite's CPUs runs
its block in :func:`helpers.on_all_cpus`. Command lines run through :func:`helpers.run_python_m` (a
process forked from ``cli_server.py``, eps_sim already imported) unless the test is about what a
process start does.
"""
from __future__ import annotations

import os

import pytest
import rclpy.context

pytest.register_assert_rewrite("helpers")   # its asserts report like the tests' own (before the import)

import helpers  # noqa: E402
from eps_sim.params.vehicle import SteeringParams, VehicleParams, load_vehicle  # noqa: E402

ROS_FIXTURES = frozenset({
    "ros_context", "ros_node", "ros_executor", "sim_clock", "sim_nodes", "topic_capture", "node_replay",  # plugin
    "ros",         # test_lockstep_transport: a context, a topic prefix, a loop
    "step_runs",   # test_run: the short step steer run twice by `eps-sim run`
    "recorded",    # test_player: the short step steer run and recorded
})
SLOW_FIXTURES = frozenset({"step_runs", "recorded", "colcon_install"})


def pytest_configure(config: pytest.Config) -> None:
    from eps_sim.models.integrators import one_blas_thread
    one_blas_thread()    # as eps-sim's commands do: the batch runs in this process take tiny expm's
    worker = os.environ.get("PYTEST_XDIST_WORKER")
    if worker:
        helpers.pin_to_one_cpu(worker, int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1")))


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        used = set(getattr(item, "fixturenames", ()))
        if used & ROS_FIXTURES:
            item.add_marker(pytest.mark.ros)
        if used & SLOW_FIXTURES:
            item.add_marker(pytest.mark.slow)
    # the slow tests first (stable: a module's tests stay together): with pytest-xdist's work stealing
    # (scripts/test) no worker starts a minute-long test while the other runs out of work
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)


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


@pytest.fixture(scope="session")
def seed000() -> VehicleParams:
    """The seed-000 car (config/vehicles/seed000_luo2020.yaml)."""
    return load_vehicle(helpers.SEED000)


@pytest.fixture(scope="session")
def seed001() -> VehicleParams:
    """The seed-001 car (config/vehicles/seed001_ning2013.yaml)."""
    return load_vehicle(helpers.SEED001)


@pytest.fixture(scope="session")
def seed001_steering(seed001: VehicleParams) -> SteeringParams:
    """Seed-001 steering: J_h 0.0298, B_h 0.0261, K_s 115, J_c 0.0044, B_c 0.3, J_m 5e-5, B_m 0.02,
    G_a 30, G_b 15, R 0.15, K_e = K_a = 0.02, L = 0."""
    return seed001.steering
