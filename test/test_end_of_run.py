"""sim_clock's end-of-run signal (eps_sim.lockstep.protocol): hand-started nodes stop by themselves
when the scenario ends, and when the run fails."""
from __future__ import annotations

import json
import re
import subprocess
import sys
import textwrap
import time

import pytest
from diagnostic_msgs.msg import DiagnosticStatus

from eps_sim.lockstep import protocol
from eps_sim.nodes import topics
from eps_sim.runner import PARTICIPANTS
from eps_sim.scenario import load_scenario, write_variant
from helpers import DATA, by_topic, isolated_env, log_tails, start_by_hand, wait_all, when_bag_grows


def test_the_end_of_run_message_reads_back():
    msg = protocol.end_of_run_message(DiagnosticStatus.OK, "done", 6000, 6000, 1_000_000)
    assert protocol.read_end_of_run(msg) == {"level": DiagnosticStatus.OK, "message": "done", "step": 6000,
                                             "steps": 6000, "time_ns": 6_000_000_000}
    early = protocol.read_end_of_run(protocol.end_of_run_message(DiagnosticStatus.ERROR, "timeout", -1, None, 10))
    assert early["level"] == DiagnosticStatus.ERROR and early["steps"] is None and early["time_ns"] == 0


@pytest.mark.ros
@pytest.mark.slow
def test_hand_started_nodes_stop_by_themselves_when_the_scenario_ends(tmp_path):
    scenario = load_scenario(DATA / "short_step.yaml")
    procs = start_by_hand(scenario.path, tmp_path, isolated_env())
    codes = wait_all(procs, 120)
    assert codes == {name: 0 for name in procs}, log_tails(tmp_path)
    for name in [*PARTICIPANTS, "recorder"]:
        log = (tmp_path / "logs" / f"{name}.log").read_text()
        assert f"sim_clock ended the run at step {scenario.timing.steps} (done)" in log, (name, log)
    messages = by_topic(tmp_path / "bag")                   # the bag is closed and whole
    assert sorted(messages) == sorted(t for t, _, _ in topics.ALL_TOPICS)
    assert {len(v) for v in messages.values()} == {scenario.timing.steps + 1}


@pytest.mark.ros
@pytest.mark.slow
def test_when_a_participant_dies_the_others_stop_on_the_failed_runs_end(tmp_path):
    """vehicle_body killed mid-run: sim_clock times out (exit 3) and says so on the end-of-run
    signal; every other node stops by itself, the recorder with a readable bag."""
    variant = write_variant(DATA / "short_step.yaml", tmp_path, lockstep=dict(timeout=2.0),
                            timing=dict(duration=60.0))
    procs = start_by_hand(variant, tmp_path / "run", isolated_env())
    clock_log = tmp_path / "run" / "logs" / "sim_clock.log"
    deadline = time.monotonic() + 90
    while not re.search(r"step [1-9]\d*/60000", clock_log.read_text()):    # its progress line: stepping
        assert time.monotonic() < deadline and procs["sim_clock"].poll() is None, clock_log.read_text()
        time.sleep(0.2)
    procs["vehicle_body"].kill()
    codes = wait_all(procs, 60)
    assert codes.pop("sim_clock") == 3 and codes.pop("vehicle_body") != 0
    assert codes == {name: 0 for name in codes}
    for name in codes:
        log = (tmp_path / "run" / "logs" / f"{name}.log").read_text()
        assert "sim_clock ended the run at step" in log and "lockstep timeout" in log, (name, log)
    assert sum(len(v) for v in by_topic(tmp_path / "run" / "bag").values()) > 0


STUCK_NODE = """
    import time
    from eps_sim.nodes import common
    common.SHUTDOWN_GRACE_S = 1.0
    class Stuck:
        def spin(self):
            if {fails!r}:
                raise SystemExit(4)
        def destroy_node(self):
            time.sleep(60)             # a participant deletion that never returns
        def close(self):
            if {where!r} == "its own work":
                time.sleep(60)
            common.release_ros(self)
    raise SystemExit(common.run_node(Stuck, []))
"""


@pytest.mark.parametrize("where, fails, status, line", [
    ("its own work", False, 1, "error: its shutdown did not end within 1 s"),
    ("the middleware", False, 0, "warning: its ROS shutdown (the middleware) did not end within 1 s"),
    ("the middleware", True, 4, "warning: its ROS shutdown (the middleware) did not end within 1 s"),
], ids=["in-its-own-work", "in-the-middleware-after-its-work", "in-the-middleware-after-a-failure"])
def test_a_node_stuck_in_its_shutdown_exits_with_its_stack_instead_of_hanging(where, fails, status, line):
    """run_node's shutdown watchdog: a close() blocked (here a sleep) ends after SHUTDOWN_GRACE_S with
    every thread's stack on stderr. Stuck in its own work (the bag, the statistics): status 1. Stuck
    only in destroying its ROS entities (release_ros: Fast DDS's participant deletion, seen to hang):
    the node's own status and a warning, since everything it had to write is written."""
    code = textwrap.dedent(STUCK_NODE.format(where=where, fails=fails))
    t0 = time.monotonic()
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=30)
    assert done.returncode == status and time.monotonic() - t0 < 20, done.stderr
    assert f"[stuck] {line}" in done.stderr, done.stderr
    assert ("in close" if where == "its own work" else "in destroy_node") in done.stderr, done.stderr


def test_a_node_stuck_holding_the_interpreters_lock_at_its_end_still_exits():
    """A destroy_node blocked without releasing the interpreter's lock (as rclpy's is, inside Fast DDS:
    here libc's sleep called through ctypes.PyDLL, which keeps the lock), where the watchdog's timer
    cannot run: faulthandler's backstop ends the process SHUTDOWN_BACKSTOP_S later, status 1, with the
    stacks (a sim_clock stuck so lived until its run's wall-clock timeout)."""
    code = textwrap.dedent("""
        import ctypes
        from eps_sim.nodes import common
        common.SHUTDOWN_GRACE_S = 1.0
        common.SHUTDOWN_BACKSTOP_S = 1.0
        class Stuck:
            def spin(self): pass
            def destroy_node(self):
                ctypes.PyDLL(None).sleep(60)      # blocks holding the interpreter's lock
            def close(self): common.release_ros(self)
        raise SystemExit(common.run_node(Stuck, []))
    """)
    t0 = time.monotonic()
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=30)
    assert done.returncode == 1 and time.monotonic() - t0 < 20, done.stderr
    assert "Timeout (0:00:02)!" in done.stderr and "in destroy_node" in done.stderr, done.stderr


def test_a_second_node_of_a_process_stuck_in_its_own_work_still_exits_1():
    """The watchdog's "only ROS left" is each node's own: a process that ran one node to its end (its ROS
    released) and then a second that is stuck in its own work ends that one with status 1."""
    code = textwrap.dedent("""
        import time
        from eps_sim.nodes import common
        common.SHUTDOWN_GRACE_S = 1.0
        class Done:
            def spin(self): pass
            def destroy_node(self): pass
            def close(self): common.release_ros(self)
        class Stuck:
            def spin(self): pass
            def close(self): time.sleep(60)
        assert common.run_node(Done, []) == 0
        raise SystemExit(common.run_node(Stuck, []))
    """)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=30)
    assert done.returncode == 1 and "[stuck] error: its shutdown did not end within 1 s" in done.stderr, done.stderr


def test_a_composed_process_whose_recorder_is_stuck_closing_its_bag_exits_1_not_as_a_finished_run():
    """In one process (composition single) the recorder closes its bag before any node destroys its ROS
    entities: a bag close that never ends (a stuck disk) is the process's own work, status 1 and the
    error, not the middleware's warning with status 0 (sim_clock, built last, used to be closed first)."""
    code = textwrap.dedent("""
        import time
        from eps_sim.nodes import common, composed
        common.SHUTDOWN_GRACE_S = 1.0
        class Done:
            def destroy_node(self): pass
            def close(self): common.release_ros(self)
        class StuckBag:
            def destroy_node(self): pass
            def close(self):
                time.sleep(60)         # the bag's close never ends
                common.release_ros(self)
        class Process(composed.Composed):
            def __init__(self):
                self.nodes = {"driver_input": Done(), "recorder": StuckBag(), "sim_clock": Done()}
            def spin(self): pass
        raise SystemExit(common.run_node(Process, [], label="composed"))
    """)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=30)
    assert done.returncode == 1, done.stderr
    assert "[composed] error: its shutdown did not end within 1 s" in done.stderr, done.stderr


@pytest.mark.ros
@pytest.mark.parametrize("composition, process", [("processes", "sim_clock"), ("single", "composed")])
def test_a_process_stuck_in_the_middleware_after_a_whole_run_is_stopped_and_the_run_ends_well(
        tmp_path, monkeypatch, composition, process):
    """sim_clock done (its statistics written), every other process ended well and the bag closed, and the
    last process (sim_clock, or the one process of `single`) stuck in destroy_node holding the interpreter's
    lock, where its own watchdog's timer cannot run (seen in CI): the runner stops it SHUTDOWN_GRACE_S +
    SHUTDOWN_BACKSTOP_S / 2 later, with its stack in its log, and the run ends well with a warning."""
    from eps_sim.nodes import common
    from eps_sim.runner import run_scenario
    hook = tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(textwrap.dedent(f"""
        import os, sys
        if os.path.basename(sys.argv[0]) == {process!r}:
            import ctypes
            import rclpy.node
            def destroy_node(self):
                ctypes.PyDLL(None).sleep(120)    # Fast DDS's participant deletion, holding the lock
            rclpy.node.Node.destroy_node = destroy_node
    """))
    monkeypatch.setattr(common, "SHUTDOWN_GRACE_S", 1.0)      # the runner's wait: 1 + 5 / 2 s
    env = dict(isolated_env(), PYTHONPATH=str(hook))
    out = tmp_path / "out"
    t0 = time.monotonic()
    result = run_scenario(load_scenario(DATA / "short_step.yaml"), out, env=env, wall_timeout_s=100,
                          composition=composition)
    assert result.returncode == 0 and time.monotonic() - t0 < 60, result.message
    assert len(result.warnings) == 1 and f"{process} had not exited 3.5 s after the run's end" in result.warnings[0] \
        and f"still running: {process}" in result.warnings[0], result.warnings
    assert "in destroy_node" in (out / "logs" / f"{process}.log").read_text()   # its stack, asked for
    assert json.loads((out / "run.json").read_text())["warnings"] == result.warnings
    assert len(by_topic(out / "bag")["/vehicle/odom"]) == 1001                   # the whole run


@pytest.mark.ros
def test_sim_clock_stuck_announcing_the_end_of_its_run_ends_with_its_status_instead_of_hanging():
    """sim_clock's end-of-run signal and the wait for its acknowledgements are bounded too: a wait that
    never returns in the middleware (seen once on a loaded machine, sim_clock's statistics written and
    every node stopped, the run then held until its wall-clock timeout) ends sim_clock after
    SHUTDOWN_GRACE_S with its own status (here the timeout's 3) and the warning, and every stack."""
    code = textwrap.dedent(f"""
        import time
        from rclpy.publisher import Publisher
        from eps_sim.nodes import common, sim_clock
        common.SHUTDOWN_GRACE_S = 1.0
        Publisher.wait_for_all_acked = lambda self, timeout=None: time.sleep(60)   # never returns
        raise SystemExit(sim_clock.main(["--ros-args", "-p", "scenario_file:={DATA / 'short_step.yaml'}",
                                         "-p", "discovery_timeout:=0.5", "-p", "required_topics:=['/nobody']"]))
    """)
    t0 = time.monotonic()
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=30, env=isolated_env())
    assert done.returncode == 3 and time.monotonic() - t0 < 20, done.stderr
    assert "[sim_clock] error: " in done.stderr and "/nobody" in done.stderr, done.stderr
    assert ("[sim_clock] warning: its end-of-run signal (the middleware) did not end within 1 s after the node's "
            "work was done: ended there") in done.stderr, done.stderr
    assert "in announce_end" in done.stderr, done.stderr


@pytest.mark.ros
def test_the_bag_player_stuck_in_the_middleware_at_its_end_ends_with_its_status():
    """The bag player (eps-sim replay, bag_player) has run_node's watchdog too: its ROS shutdown stuck
    (here a destroy_node that never returns) ends the process after SHUTDOWN_GRACE_S with the player's
    own status and the warning, instead of hanging."""
    code = textwrap.dedent("""
        import time
        from eps_sim.nodes import common
        from eps_sim.player import node as player
        common.SHUTDOWN_GRACE_S = 1.0
        class Player:
            def __init__(self, explicit): pass
            def spin(self): return 0
            def destroy_node(self): time.sleep(60)
            close = player.BagPlayerNode.close
            loop = type("Loop", (), {"close": lambda self: None})()
        player.BagPlayerNode = Player
        raise SystemExit(player.run_player({}, ros_argv=[]))
    """)
    t0 = time.monotonic()
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, env=isolated_env())
    assert done.returncode == 0 and time.monotonic() - t0 < 30, done.stderr
    assert "[bag_player] warning: its ROS shutdown (the middleware) did not end within 1 s" in done.stderr, done.stderr


@pytest.mark.ros
@pytest.mark.parametrize("ends, status", [("spin", 0), ("a start-up error", 2)])
def test_a_node_process_ends_once_closed_with_its_output_whole_and_no_interpreter_teardown(ends, status):
    """run_node with the process's own command line (args None) ends the process once the node is
    closed and ROS shut down (exit_process): the status is the node's, 200 kB written to a piped,
    block-buffered stdout all arrive, and the interpreter's teardown (here an atexit hook) never runs."""
    code = textwrap.dedent(f"""
        import atexit, sys
        from eps_sim.nodes import common
        from eps_sim.params.errors import ParameterError
        atexit.register(lambda: print("TEARDOWN RAN", file=sys.stderr))
        class Node:
            def __init__(self):
                sys.stdout.write("x" * 200_000)
                if {ends == "a start-up error"!r}:
                    raise ParameterError("probe.yaml", "key", "refused")
            def spin(self): pass
            def close(self): print("closed", file=sys.stderr)
        common.run_node(Node)
        print("NOT REACHED", file=sys.stderr)
    """)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                          env=isolated_env())
    assert done.returncode == status, done.stderr
    assert done.stdout == "x" * 200_000
    assert "TEARDOWN RAN" not in done.stderr and "NOT REACHED" not in done.stderr, done.stderr
    assert ("probe.yaml: key: refused" in done.stderr) == (status == 2), done.stderr


@pytest.mark.ros
def test_a_node_process_under_a_tracer_ends_through_the_interpreters_teardown():
    """A coverage measurement, tracer or profiler writes its results at exit: the process then ends
    normally (its atexit hooks run), with the same status."""
    code = textwrap.dedent("""
        import atexit, sys
        from eps_sim.nodes import common
        atexit.register(lambda: print("TEARDOWN RAN", file=sys.stderr))
        sys.settrace(lambda *a: None)
        class Node:
            def spin(self): pass
            def close(self): pass
        raise SystemExit(common.run_node(Node))
    """)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                          env=isolated_env())
    assert done.returncode == 0 and "TEARDOWN RAN" in done.stderr, done.stderr


@pytest.mark.ros
@pytest.mark.parametrize("composition, process", [("processes", "sim_clock"), ("single", "composed")])
def test_sim_clock_stuck_mid_run_holding_the_interpreters_lock_is_named_with_its_stack(tmp_path, composition, process):
    """sim_clock (or the composed process) stuck in a call mid-run -- here its tick publish, blocked in
    libc holding the interpreter's lock, as Fast DDS's calls can be: nothing of its own can time out, and
    a run without --wall-timeout waited for ever. Its loop writes its progress file every second; unchanged
    for lockstep.timeout + HANG_MARGIN_S (the process not stopped by a signal), the run fails: exit 3, the
    process named, its stack in its log, the bag closed with the steps before."""
    from eps_sim.runner import HANG_MARGIN_S, run_scenario
    hook = tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(textwrap.dedent(f"""
        import os, sys
        if os.path.basename(sys.argv[0]) == {process!r}:
            import ctypes
            from eps_sim.lockstep import coordinator
            publish = coordinator.Coordinator._publish_tick
            def stuck_at_400(self, k):
                if k == 400:
                    ctypes.PyDLL(None).sleep(120)       # a middleware call that never returns
                publish(self, k)
            coordinator.Coordinator._publish_tick = stuck_at_400
    """))
    scenario = load_scenario(write_variant(DATA / "short_step.yaml", tmp_path, lockstep={"timeout": 1.0}))
    out = tmp_path / "out"
    t0 = time.monotonic()
    result = run_scenario(scenario, out, env=dict(isolated_env(), PYTHONPATH=str(hook)), wall_timeout_s=100,
                          composition=composition)
    assert result.returncode == 3 and result.failed == [process], result.message
    assert re.match(rf"{process} hung: its loop has not run for \d+ s \(its progress file unchanged, the process not "
                    rf"stopped by a signal; lockstep.timeout 1 s\): stuck in a call; still running: {process}",
                    result.message), result.message
    assert 1.0 + HANG_MARGIN_S < time.monotonic() - t0 < 60
    assert "in stuck_at_400" in (out / "logs" / f"{process}.log").read_text()      # its stack, asked for
    assert len(by_topic(out / "bag")["/vehicle/odom"]) >= 400                   # the steps before, kept


@pytest.mark.ros
def test_sim_clock_stopped_by_a_signal_for_longer_than_its_hang_limit_is_a_pause_not_a_hang(tmp_path):
    """SIGSTOP of sim_clock (a user's pause, a debugger) for longer than lockstep.timeout + HANG_MARGIN_S
    stops its loop too, but the process is in state T: the run waits, and on SIGCONT it ends as if never
    paused, the same bag as a run without the pause. (Before, sim_clock resumed counting the pause as its
    participants' delay and failed the run: "lockstep stalled ... no sample stamped 162 after 8.030 s".)"""
    import os
    import signal
    from eps_sim.runner import HANG_MARGIN_S, run_scenario
    scenario = load_scenario(write_variant(DATA / "short_step.yaml", tmp_path, lockstep={"timeout": 1.0}))
    reference = run_scenario(scenario, tmp_path / "reference", env=isolated_env(), wall_timeout_s=100,
                             composition="processes")
    assert reference.returncode == 0, reference.message
    procs = {}

    def pause():
        pid = procs["sim_clock"].pid
        os.kill(pid, signal.SIGSTOP)
        time.sleep(1.0 + HANG_MARGIN_S + 2.0)
        os.kill(pid, signal.SIGCONT)
    wait_then_pause = when_bag_grows(tmp_path / "out", pause)

    def hook(started):
        procs.update(started)
        wait_then_pause(started)
    result = run_scenario(scenario, tmp_path / "out", env=isolated_env(), wall_timeout_s=100, on_started=hook,
                          composition="processes")
    assert result.returncode == 0, result.message
    assert by_topic(tmp_path / "out" / "bag") == by_topic(tmp_path / "reference" / "bag")


def test_the_runners_watch_of_sim_clock_counts_only_time_both_ran(tmp_path, monkeypatch):
    """LoopWatch on the runner's monotonic clock: idle from the last change of the progress file; reset
    when the file changes, and when the runner itself did not run (a gap of over AWAY_S between its polls:
    a suspended machine, a stopped eps-sim run), which a wall-clock comparison would count as sim_clock's."""
    import os
    from types import SimpleNamespace
    from eps_sim.lockstep.protocol import AWAY_S
    from eps_sim.runner import LoopWatch
    now = [1000.0]
    monkeypatch.setattr(time, "monotonic", lambda: now[0])
    progress = tmp_path / "sim_clock_progress.json"
    watch = LoopWatch(SimpleNamespace(popen=SimpleNamespace(pid=os.getpid())), progress)
    assert watch.idle_s() is None                       # not written yet: start-up
    progress.write_text("{}")

    def poll_for(seconds):
        for _ in range(int(seconds / 0.05)):
            now[0] += 0.05
            idle = watch.idle_s()
        return idle
    assert poll_for(0.5) == pytest.approx(0.45)         # first seen at the first poll
    assert poll_for(8.0) == pytest.approx(8.45)         # unchanged: idle grows
    os.utime(progress, ns=(0, progress.stat().st_mtime_ns + 1))
    assert poll_for(0.2) == pytest.approx(0.15)         # changed: from its change
    now[0] += 3600.0                                    # the runner away for an hour (the machine suspended)
    assert watch.idle_s() == 0.0 and AWAY_S < 3600.0
    assert poll_for(1.0) == pytest.approx(1.0)
