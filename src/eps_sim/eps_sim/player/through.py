"""Replay regression of a node: a bag's inputs played through it in lockstep, its outputs compared.

    eps-sim replay BAG --through "python3 my_controller.py" --outputs /eps/motor_command --out DIR
                       [--compare REF_BAG] [--rtol R] [--atol A]

The node (``--through``, a command started in this ROS domain) is a lockstep participant, as it is
in a simulator run. The player is its clock (own-clock mode, :mod:`eps_sim.player`): it publishes
the bag's step k of every topic but the ``--outputs``, then ``/clock k``, and waits until the node
has published each output stamped k; the samples that completed each step are written to
``DIR/bag`` (log time = sim time, as the recorder writes). They are then compared with the
reference (``--compare``, default the replayed bag itself: the node against what the recorded
controller sent), field by field within ``rtol``/``atol`` (eps_sim.testing.oracle), and the first
difference is printed with topic, time, field and both values. The lockstep makes a replay
deterministic: the same node gives the same bag, byte for byte (rosbag2's player gives no such
guarantee). Exit status: 0 the outputs match, 1 they differ, 2 bad bag or option, 3 the node did
not answer (it exited, or a step's output did not come within ``--timeout``), 4 an output sample the
node did not send (another publisher of the topic on the domain: named, and nothing is compared): a
publisher of an output discovered before the node is started, a second sample at a step, or a
second publisher of an output within :data:`SECOND_PUBLISHER_LOOK_S` after the last step.
"""
from __future__ import annotations

import os
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence

from ..lockstep.protocol import EXIT_INTEGRITY, LockstepIntegrityError
from .plan import PlayerError

EXIT_MATCH, EXIT_DIFFERS, EXIT_USAGE, EXIT_NO_ANSWER = 0, 1, 2, 3


@dataclass
class ThroughResult:
    """What a replay through a node gave: its outputs' bag, the steps, the first difference (None: none)."""

    bag: Path
    steps: int
    difference: Optional[object]
    reference: Path


def replay_through(bag: str | Path, command: str, outputs: Sequence[str], out: str | Path, *,
                   compare: str | Path | None = None, rtol: float = 0.0, atol: float = 0.0,
                   timeout_s: float = 5.0, discovery_timeout_s: float = 30.0,
                   env: Optional[dict] = None) -> ThroughResult:
    """Play ``bag`` through the node ``command`` (see the module docstring); raises PlayerError for a bad
    bag or option, :class:`NodeDidNotAnswer` when the node exits or stops answering and
    :class:`NotTheNodesOutput` for an output sample another publisher sent."""
    import rclpy
    from rclpy.node import Node

    from ..bag import BagWriter
    from ..procs import spawn_child, stop_children
    from ..lockstep.coordinator import DiscoveryTimeout, LockstepTimeout
    from ..lockstep.loop import LeanLoop
    from ..testing.oracle import first_difference
    from .core import BagPlayer
    from .plan import ReplayOptions, build_plan, open_bag

    bag = Path(bag)
    reference = Path(compare) if compare is not None else bag
    outputs = [t if t.startswith("/") else "/" + t for t in outputs]
    if not outputs:
        raise PlayerError("--outputs: name the topics the node publishes (e.g. /eps/motor_command)")
    open_bag(str(bag))
    types = {t.name: t.type for t in open_bag(str(reference)).topics}
    missing = [t for t in outputs if t not in types]
    if missing:
        raise PlayerError(f"--outputs {missing[0]}: not in the reference bag {reference} (its topics: "
                          f"{', '.join(sorted(types))})")
    argv = shlex.split(command)
    if not argv:
        raise PlayerError("--through: an empty command")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    target = out / "bag"
    options = ReplayOptions(bag=str(bag), lockstep=True, own_clock=True, required=tuple(outputs),
                            exclude_topics=tuple(outputs), timeout=timeout_s, discovery_timeout=discovery_timeout_s)
    plan = build_plan(options)
    context = rclpy.context.Context()
    rclpy.init(args=["eps-sim"], context=context)
    captured: list = []
    node_process = None
    try:
        node = Node("replay_through", context=context)
        _no_publisher_before_the_node(node, outputs)
        try:   # its own session, tied to this process: a killed replay leaves no node running
            node_process = spawn_child(argv, env=env, log_path=out / "node.log")
        except OSError as exc:
            raise PlayerError(f"--through {command!r}: cannot start it ({exc.strerror or exc})") from None
        loop = LeanLoop(node)
        player = BagPlayer(node, loop, plan)
        player.captured = captured
        try:
            player.start()
            loop.spin(until=lambda: player.done or node_process.poll() is not None)
        except (LockstepTimeout, DiscoveryTimeout) as exc:
            raise NodeDidNotAnswer(_why(node_process, command, out, str(exc))) from None
        except LockstepIntegrityError as exc:
            raise NotTheNodesOutput(f"{' '.join(str(exc).split())}; nothing was compared") from None
        if not player.done:
            raise NodeDidNotAnswer(_why(node_process, command, out, f"after step {player.coordinator.completed}"))
        _one_publisher_each(node, outputs, player.coordinator.completed)
        loop.close()
        node.destroy_node()
    finally:
        context.try_shutdown()
        if node_process is not None:
            stop_children([node_process])
    with BagWriter(target, overwrite=True, custom_data={"replayed_bag": str(bag), "through": command,
                                                        "dt_ns": str(plan.dt_ns)}) as writer:
        for topic in outputs:
            writer.add_topic(topic, types[topic])
        for topic, log_ns, data in captured:
            writer.write(topic, log_ns, data)
    difference = first_difference(target, reference, outputs, rtol=rtol, atol=atol)
    return ThroughResult(target, plan.last_step, difference, reference)


#: s: how long the replay, once it has run, waits for a second publisher of an output to be discovered
#: (a node that is on the domain is discovered well within this on one machine)
SECOND_PUBLISHER_LOOK_S = 1.0


def _no_publisher_before_the_node(node, outputs: Sequence[str]) -> None:
    """Before the node is started, nothing may publish its outputs: a publisher discovered there now is
    another node's (a leftover on the domain), whose samples the lockstep could take for the node's
    answers: :class:`NotTheNodesOutput`, naming it."""
    from ..lockstep import protocol
    for topic in outputs:
        if node.count_publishers(protocol.ros_name(topic)) > 0:
            raise NotTheNodesOutput(f"lockstep integrity: replay_through: {topic} has a publisher before the node "
                                    f"was started ({protocol.describe_publishers(node, topic)}): another node "
                                    "on the domain publishes the node's output; nothing was compared")


def _one_publisher_each(node, outputs: Sequence[str], steps: int, look_s: float = SECOND_PUBLISHER_LOOK_S) -> None:
    """After the replay, each output has one publisher, the node: a second one (another node on the
    domain not yet discovered when the replay started, which answered every step before the node under
    replay came up: seen in CI) makes the recorded answers ambiguous: :class:`NotTheNodesOutput`,
    naming both. Looked for during ``look_s`` (discovery is not instantaneous)."""
    import time

    from ..lockstep import protocol
    deadline = time.monotonic() + look_s
    while True:
        for topic in outputs:
            if node.count_publishers(protocol.ros_name(topic)) > 1:
                raise NotTheNodesOutput(f"lockstep integrity: replay_through: {topic} has more than one publisher "
                                        f"after {steps} steps ({protocol.describe_publishers(node, topic)}): "
                                        "which sent the recorded answers is not known; nothing was compared")
        if time.monotonic() >= deadline:
            return
        time.sleep(0.05)


class NodeDidNotAnswer(RuntimeError):
    """The node under replay exited or did not publish a step's output in time."""


class NotTheNodesOutput(RuntimeError):
    """An output sample the node under replay did not send (another publisher of the topic)."""


def _why(process: subprocess.Popen, command: str, out: Path, detail: str) -> str:
    status = process.poll()
    state = f"exited with status {status}" if status is not None else "stopped answering"
    return f"the node ({command}) {state}: {' '.join(detail.split())}; its output: {out / 'node.log'}"


def cmd_through(args) -> int:
    """``eps-sim replay BAG --through CMD ...``."""
    from ..nodes.common import process_defaults
    from ..procs import interrupt_on_sigterm
    interrupt_on_sigterm()       # SIGTERM as Ctrl-C: the node is stopped, one line, exit 130
    process_defaults()    # as every eps_sim node; the node inherits it
    try:
        result = replay_through(args.bag, args.through, args.outputs or (), args.out or "out/replay_through",
                                compare=args.compare,
                                rtol=args.rtol, atol=args.atol,
                                timeout_s=getattr(args, "timeout", 5.0),
                                discovery_timeout_s=getattr(args, "discovery_timeout", 30.0))
    except PlayerError as exc:
        print(f"eps-sim replay: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except NodeDidNotAnswer as exc:
        print(f"eps-sim replay: {exc}", file=sys.stderr)
        return EXIT_NO_ANSWER
    except NotTheNodesOutput as exc:
        print(f"eps-sim replay: error: {exc}", file=sys.stderr)
        return EXIT_INTEGRITY
    d = result.difference
    head = f"{result.steps + 1} steps of {args.bag} through {args.through}: outputs in {result.bag}"
    if d is None:
        print(f"{head}; they match {result.reference} (rtol {args.rtol:g}, atol {args.atol:g})")
        return EXIT_MATCH
    print(f"{head}; first difference to {result.reference}: {d}")
    return EXIT_DIFFERS


__all__ = ["NodeDidNotAnswer", "NotTheNodesOutput", "ThroughResult", "cmd_through", "replay_through"]
