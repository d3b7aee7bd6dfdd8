"""pytest plugin of eps_sim (entry point ``pytest11``: installed with the package).

Fixtures, all cleaned up even when the test fails:

* ``ros_context`` — an rclpy Context on a domain id reserved across processes (never shared with
  another test or test run on the machine: :mod:`eps_sim.testing.domains`), localhost-only discovery;
* ``ros_node`` — a node in that context for the test's own publishers/subscribers;
* ``ros_executor`` — a SingleThreadedExecutor the test spins (add your nodes to it);
* ``sim_clock`` — a :class:`~eps_sim.testing.clock.SteppedClock` (advance 1 / N steps / until a
  predicate, wall deadline, clear failure naming the topic and step);
* ``sim_nodes`` — ``sim_nodes(scenario_file, names=..., mode="process"|"inprocess")`` starts the
  simulator's participants (no sim_clock: the test's ``sim_clock`` drives them);
* ``topic_capture`` — ``topic_capture([(Type, "/topic"), ...])`` captures messages; with
  ``--eps-sim-keep-bags`` (or on failure) the capture is kept as a bag under the test's tmp dir;
* ``node_replay`` — ``node_replay(bag, "python3 my_node.py", outputs=["/eps/motor_command"],
  compare=None, rtol=0, atol=0)`` plays a bag's other topics through your node in lockstep on a
  domain of its own (``eps-sim replay --through``, :mod:`eps_sim.player.through`) and returns a
  :class:`~eps_sim.player.through.ThroughResult` (``.bag``: what the node published, ``.difference``:
  the first difference to the reference, None if they match); a node that does not answer fails
  the test with the reason and its log.

Signal assertions: :mod:`eps_sim.testing.signals`; bag as oracle: :mod:`eps_sim.testing.oracle`.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, List

import pytest


def pytest_addoption(parser: Any) -> None:
    group = parser.getgroup("eps_sim")
    group.addoption("--eps-sim-keep-bags", action="store_true", default=False,
                    help="keep every topic_capture as a bag (failing tests keep theirs anyway)")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: Any, call: Any):
    outcome = yield
    report = outcome.get_result()
    setattr(item, f"eps_sim_report_{report.when}", report)


def _failed(request: Any) -> bool:
    rep = getattr(request.node, "eps_sim_report_call", None)
    return rep is None or rep.failed


@pytest.fixture
def ros_context():
    from .harness import isolated_context
    with isolated_context() as ctx:
        yield ctx


@pytest.fixture
def ros_node(ros_context):
    from rclpy.node import Node
    node = Node("eps_sim_test", context=ros_context)
    yield node
    node.destroy_node()


@pytest.fixture
def ros_executor(ros_context):
    from rclpy.executors import SingleThreadedExecutor
    executor = SingleThreadedExecutor(context=ros_context)
    yield executor
    executor.shutdown(timeout_sec=1.0)


@pytest.fixture
def sim_clock(ros_node, ros_executor):
    from .clock import SteppedClock
    ros_executor.add_node(ros_node)
    return SteppedClock(ros_node, ros_executor)


@pytest.fixture
def sim_nodes(ros_context, tmp_path):
    from .sim import InProcessNodes, NodeProcesses, PARTICIPANTS
    started: List[Any] = []

    def start(scenario_file: str | Path = "scenarios/step_steer.yaml", names=PARTICIPANTS,
              mode: str = "process", parameters: dict | None = None):
        if mode == "inprocess":
            nodes = InProcessNodes(ros_context, scenario_file, names, parameters)
        elif mode == "process":
            if parameters:
                raise ValueError("parameters are only supported in-process; use a scenario file for processes")
            logs = tmp_path / "sim_logs"
            logs.mkdir(exist_ok=True)
            nodes = NodeProcesses(scenario_file, ros_context.get_domain_id(), names, logs)
        else:
            raise ValueError(f"mode must be 'process' or 'inprocess', not {mode!r}")
        started.append(nodes)
        return nodes

    yield start
    for nodes in reversed(started):
        nodes.close()


@pytest.fixture
def topic_capture(request, ros_node, ros_executor, tmp_path):
    from .capture import TopicCapture
    captures: List[TopicCapture] = []

    def make(topics) -> TopicCapture:
        if ros_node not in ros_executor.get_nodes():
            ros_executor.add_node(ros_node)
        cap = TopicCapture(ros_node, topics)
        captures.append(cap)
        return cap

    yield make
    keep = request.config.getoption("--eps-sim-keep-bags") or _failed(request)
    if keep:
        for i, cap in enumerate(captures):
            if cap.messages:
                path = cap.save_bag(tmp_path / f"capture_{i}")
                print(f"eps_sim: kept the captured topics as a bag: {path}")


@pytest.fixture
def node_replay(tmp_path):
    import subprocess
    import sys

    from ..bag import read_bag
    from ..player.through import EXIT_DIFFERS, EXIT_MATCH, ThroughResult
    from .domains import domain_env, reserve_domain
    from .oracle import first_difference
    leases = []
    runs = [0]

    def replay(bag: str | Path, command: str, outputs, compare: str | Path | None = None, *, rtol: float = 0.0,
               atol: float = 0.0, timeout_s: float = 5.0) -> ThroughResult:
        lease = reserve_domain()
        leases.append(lease)
        runs[0] += 1
        out = tmp_path / f"replay_{runs[0]}"
        reference = Path(compare) if compare is not None else Path(bag)
        argv = [sys.executable, "-m", "eps_sim.cli", "replay", str(bag), "--through", command,
                "--outputs", *outputs, "--out", str(out), "--compare", str(reference), "--rtol", repr(rtol),
                "--atol", repr(atol), "--timeout", repr(timeout_s)]
        proc = subprocess.run(argv, env=domain_env(lease.domain_id), capture_output=True, text=True)
        if proc.returncode not in (EXIT_MATCH, EXIT_DIFFERS):
            pytest.fail(f"node_replay: {proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else proc.returncode}",
                        pytrace=False)
        bag_out = out / "bag"
        steps = sum(1 for _ in read_bag(bag_out, [outputs[0]])) - 1      # the last step the node answered
        return ThroughResult(bag_out, steps, first_difference(bag_out, reference, outputs, rtol=rtol, atol=atol),
                             reference)

    yield replay
    for lease in leases:
        lease.release()


_ = Callable
