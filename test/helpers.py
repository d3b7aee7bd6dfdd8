"""Helpers the test modules share (the test directory is on sys.path: ``from helpers import ...``)."""
from __future__ import annotations

import subprocess
import time
from collections import defaultdict
from pathlib import Path
from typing import Optional

import numpy as np

from eps_sim.bag import read_bag, read_messages
from eps_sim.bag.reader import deserialize, typestore_for
from eps_sim.nodes import topics
from eps_sim.runner import PARTICIPANTS, node_command, required_topics, yaml_list
from eps_sim.testing.domains import DomainLease, domain_env, reserve_domain

DATA = Path(__file__).parent / "data"
REPO = Path(__file__).resolve().parents[1]
#: The shipped assist-loss turn: the base of the fault and supervision tests.
ASSIST_LOSS = REPO / "config" / "scenarios" / "faults" / "assist_loss.yaml"


def fault_scenario(tmp_path: Path, faults, name: str = "faulted.yaml", controller: Optional[Path] = None,
                   **changes) -> Path:
    """The shipped assist-loss turn with ``faults`` instead of its own (None: none), its vehicle and
    ``controller`` (default: its own) as absolute paths, and the top-level ``changes``, as a file."""
    import yaml
    data = yaml.safe_load(ASSIST_LOSS.read_text(encoding="utf-8"))
    data["vehicle"] = str(REPO / "config" / "vehicles" / "seed000_luo2020.yaml")
    data["controller"] = str(controller or REPO / "config" / "controllers" / "column_eps_default.yaml")
    if faults is None:
        data.pop("faults")
    else:
        data["faults"] = faults
    data.update(changes)
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path

def doc_golden(name: str, doc: Path = REPO / "docs" / "STABILITY.md"):
    """The numbers a document states for ``name`` (written ``0.0496 / 0.0566<!-- golden NAME -->``), as a
    pytest.approx to the document's own rounding (half a unit of each number's last digit): the document
    is the one source of its numbers, a test reads them instead of restating them."""
    import re

    import pytest
    number = r"[-+]?\d[\d.]*(?:[eE][-+]?\d+)?"
    found = re.findall(rf"((?:{number}\s*/\s*)*{number})<!-- golden {re.escape(name)} -->",
                       doc.read_text(encoding="utf-8"))
    if len(found) != 1:
        raise LookupError(f"{doc}: {len(found)} goldens named {name!r} (need one)")
    texts = [t.strip() for t in found[0].split("/")]
    values = [float(t) for t in texts]
    half_units = [0.5 * 10.0 ** -len(t.split(".")[1]) if "." in t else 0.5 for t in texts]
    approx = [pytest.approx(v, abs=h * (1 + 1e-9)) for v, h in zip(values, half_units)]
    return approx[0] if len(approx) == 1 else approx


_test_leases: list[DomainLease] = []


def isolated_env() -> dict:
    """The environment for a child process on a ROS domain reserved until the current test ends.

    conftest.py releases the reservation after the test's teardown (a module-scoped fixture's
    reservation: after the first test that used it; its runs are over by then).
    """
    lease = reserve_domain()
    _test_leases.append(lease)
    return domain_env(lease.domain_id)


def release_test_domains() -> None:
    """Give back every domain :func:`isolated_env` reserved."""
    while _test_leases:
        _test_leases.pop().release()


def by_topic(bag: Path, canonical: bool = False) -> dict[str, list[tuple[int, bytes]]]:
    """Messages per topic; ``canonical`` re-serializes them with zeroed CDR padding.

    Fast CDR (the RMW's serializer) leaves the alignment padding bytes of a message
    uninitialised, so two runs with identical field values can differ in those bytes only.
    """
    store = typestore_for(bag) if canonical else None
    out: dict[str, list[tuple[int, bytes]]] = defaultdict(list)
    for topic, t, msgtype, data in read_bag(bag):
        data = bytes(data)
        if store is not None:
            data = bytes(store.serialize_cdr(deserialize(store, data, msgtype), msgtype))
        out[topic].append((t, data))
    return out


def signals_from_bag(bag: Path) -> dict[str, np.ndarray]:
    s: dict[str, list[float]] = defaultdict(list)
    for topic, _t, msg in read_messages(bag, [topics.ODOM, topics.STEERING_JOINTS, topics.MOTOR_COMMAND,
                                              topics.STEERING_AXIS_MOMENT, topics.HANDWHEEL_COMMAND]):
        if topic == topics.ODOM:
            s["vehicle.r"].append(msg.twist.twist.angular.z)
            s["vehicle.v"].append(msg.twist.twist.linear.y)
            s["vehicle.y"].append(msg.pose.pose.position.y)
        elif topic == topics.STEERING_JOINTS:
            s["plant.theta_h"].append(msg.position[0])
            s["plant.theta_c"].append(msg.position[1])
            s["plant.road_wheel_angle"].append(msg.position[3])
            s["plant.torsion_bar_torque"].append(msg.effort[1])
        elif topic == topics.MOTOR_COMMAND:
            s["controller.motor_command"].append(msg.effort[0])
        elif topic == topics.STEERING_AXIS_MOMENT:
            s["vehicle.steering_axis_moment"].append(msg.wrench.torque.z)
    return {k: np.asarray(v) for k, v in s.items()}


def start_by_hand(scenario_path: Path, out: Path, env: dict) -> dict[str, subprocess.Popen]:
    """The nodes as a user starts them (`ros2 run eps_sim NODE --ros-args ...`): no runner to stop them."""
    logs = out / "logs"
    logs.mkdir(parents=True)
    nodes = [(name, []) for name in PARTICIPANTS]
    nodes.append(("recorder", [f"out:={out / 'bag'}"]))
    nodes.append(("sim_clock", [f"required_topics:={yaml_list(required_topics(PARTICIPANTS))}"]))
    return {name: subprocess.Popen(node_command(name, scenario_path, params), env=env,
                                   stdout=open(logs / f"{name}.log", "w"), stderr=subprocess.STDOUT)
            for name, params in nodes}


def log_tails(out: Path, lines: int = 15) -> str:
    """The last lines of every node's log under out/logs (start_by_hand), for a failure message."""
    return "\n".join(f"== {log.name}\n" + "\n".join(log.read_text().splitlines()[-lines:])
                     for log in sorted((out / "logs").glob("*.log")))


def wait_all(procs: dict[str, subprocess.Popen], timeout_s: float) -> dict[str, Optional[int]]:
    """Each process's exit status, None for one still running after timeout_s (then killed)."""
    deadline = time.monotonic() + timeout_s
    codes: dict[str, Optional[int]] = {}
    try:
        for name, p in procs.items():
            try:
                codes[name] = p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                codes[name] = None
        return codes
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait()
