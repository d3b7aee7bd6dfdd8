"""No orphans, ever: SIGTERM/SIGHUP/SIGINT to `eps-sim run`, a SIGKILLed runner, a SIGKILLed pytest
and a SIGKILLed `eps-sim report` leave no node (checked by pid); the runner's bad inputs; the nodes'
statistics merged into run.json and failing the run (exit 4)."""
from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Iterator

import pytest

from eps_sim import cli
from eps_sim.nodestats import read_node_stats, summarise
from eps_sim.procs import spawn_child
from eps_sim.runner import run_scenario
from eps_sim.scenario import load_scenario
from helpers import (DATA, EPS_SIM, alive, assert_bag_closed_and_readable, bag_bytes, cmdline, descendants, isolated_env,
                     long_scenario, proc_table, stopped_on_exit, wait_gone, wait_until)

NODES = ("driver_input", "eps_controller", "steering_plant", "vehicle_body", "recorder", "sim_clock")
SHORT = DATA / "short_step.yaml"


def node_name(pid: int) -> str:
    """The simulator node a process runs (its console script), or ''."""
    names = [a for a in cmdline(pid)[:2] if Path(a).name in (*NODES, "composed")]
    return Path(names[0]).name if names else ""


def assert_killing_leaves_none(parent: subprocess.Popen, procs: dict[int, int], what: str, capsys) -> None:
    """SIGKILL ``parent``: every one of ``procs`` (alive now) must be gone within :data:`helpers.PROMPTLY_S`."""
    assert alive(procs) == procs
    parent.kill()
    parent.wait()
    left, took = wait_gone(procs)
    assert left == {}, f"left running {took:.1f} s after SIGKILL of {what}: {[cmdline(p) for p in left]}"
    with capsys.disabled():
        print(f"\n  {len(procs)} processes gone {took:.2f} s after SIGKILL of {what}")


def running_nodes(parent: subprocess.Popen, bag: Path, names=NODES, timeout_s: float = 90.0) -> dict[int, int]:
    """Every process below ``parent`` once each of ``names`` runs and the bag has chunks on disk."""
    def up() -> bool:
        seen = {node_name(p) for p in descendants(parent.pid)}
        return set(names) <= seen and bag_bytes(bag) > 100_000
    wait_until(up, timeout_s, f"nodes {', '.join(names)} running and the bag growing", parent)
    procs = descendants(parent.pid)
    assert alive(procs) == procs
    return procs


def start_run(scenario: Path, out: Path, env: dict) -> subprocess.Popen:
    """`eps-sim run` with every node its own process (the one process of `single`: test_composition)."""
    return spawn_child([str(EPS_SIM), "run", str(scenario), "--out", str(out), "--composition", "processes"],
                       env=env, stdout=subprocess.PIPE)


# ---------------------------------------------------------------------------------------------
# the tie itself
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("parent, survives", [("os.getppid()", True), ("os.getppid() + 100000", False)])
def test_a_child_whose_parent_is_already_gone_exits_at_once(parent, survives):
    """The race between fork and prctl: a parent gone before the tie is set means exit 143 at once."""
    code = f"import os; from eps_sim.procs import die_with_parent; die_with_parent({parent}); print('running')"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert (proc.returncode, proc.stdout.strip()) == ((0, "running") if survives else (143, "")), proc.stderr


# ---------------------------------------------------------------------------------------------
# signals to `eps-sim run`
# ---------------------------------------------------------------------------------------------
@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT], ids=lambda s: s.name)
def test_a_signal_to_eps_sim_run_stops_every_node_and_closes_the_bag(sig, tmp_path):
    out = tmp_path / "runs" / "out"    # missing directories are created
    with stopped_on_exit(start_run(long_scenario(tmp_path), out, isolated_env())) as runner:
        nodes = running_nodes(runner, out / "bag")
        runner.send_signal(sig)
        output = runner.communicate(timeout=60)[0].decode()
    assert runner.returncode == 128 + sig, output
    assert output.strip().splitlines() == [f"eps-sim run: stopped by {sig.name}: every node stopped; "
                                           f"bag closed: {out / 'bag'}"]
    assert alive(nodes) == {}, f"left running: {[cmdline(p) for p in alive(nodes)]}"
    assert_bag_closed_and_readable(out / "bag")
    run = json.loads((out / "run.json").read_text())
    assert run["returncode"] == 128 + sig and run["message"] == output.strip().removeprefix("eps-sim run: ")


@pytest.mark.ros
@pytest.mark.slow
def test_a_run_past_its_wall_timeout_exits_124_with_every_node_stopped_and_the_bag_closed(tmp_path):
    """README's exit status 124: `eps-sim run --wall-timeout S` stops a run still stepping after S s."""
    out = tmp_path / "out"
    runner = spawn_child([str(EPS_SIM), "run", str(long_scenario(tmp_path)), "--out", str(out), "--composition",
                          "processes", "--wall-timeout", "8"], env=isolated_env(), stdout=subprocess.PIPE)
    with stopped_on_exit(runner):
        nodes = running_nodes(runner, out / "bag")
        output = runner.communicate(timeout=90)[0].decode()      # (stdout and stderr)
    assert runner.returncode == 124, output
    assert "wall-clock timeout after 8.0 s; still running: " in output
    # the nodes still running are named, and each wrote where it was (every thread's stack) into its log
    assert set(output.split("still running: ", 1)[1].split(" (", 1)[0].split(", ")) == set(NODES), output
    for name in NODES:
        assert "most recent call first" in (out / "logs" / f"{name}.log").read_text(), name
    assert alive(nodes) == {}, f"left running: {[cmdline(p) for p in alive(nodes)]}"
    assert_bag_closed_and_readable(out / "bag")
    assert json.loads((out / "run.json").read_text())["returncode"] == 124


@pytest.mark.ros
@pytest.mark.slow
def test_a_killed_eps_sim_run_takes_every_node_with_it_and_the_next_run_works(tmp_path, capsys):
    """SIGKILL: the runner cannot stop anything; the kernel's parent-death signal (SIGTERM) does,
    through the `exec` of each node's console script. The recorder closes its bag on it, and the
    next run on the same ROS domain meets no leftover node."""
    env = isolated_env()
    out = tmp_path / "out"
    with stopped_on_exit(start_run(long_scenario(tmp_path), out, env)) as runner:
        nodes = running_nodes(runner, out / "bag")
        assert sorted(node_name(p) for p in nodes) == sorted(NODES)
        assert_killing_leaves_none(runner, nodes, "eps-sim run", capsys)
    assert_bag_closed_and_readable(out / "bag")
    result = run_scenario(load_scenario(SHORT), tmp_path / "next", env=env, wall_timeout_s=120)
    assert result.returncode == 0, result.message


INNER_TEST = '''
import time
from pathlib import Path


def test_hold_the_nodes(sim_nodes):
    nodes = sim_nodes({scenario!r}, names=("driver_input", "steering_plant", "vehicle_body"))
    Path({pids!r}).write_text(" ".join(str(p.pid) for p in nodes.procs.values()))
    time.sleep(600)
'''


def threads(pid: int) -> int:
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return 0
    return int(next(line.split()[1] for line in status.splitlines() if line.startswith("Threads:")))


@pytest.mark.ros
@pytest.mark.slow
def test_a_killed_pytest_leaves_no_sim_nodes_process(tmp_path, capsys):
    pids = tmp_path / "pids"
    test_file = tmp_path / "test_inner.py"
    test_file.write_text(INNER_TEST.format(scenario=str(SHORT), pids=str(pids)))
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(test_file)]
    with stopped_on_exit(spawn_child(cmd, env=isolated_env(), cwd=tmp_path, stdout=subprocess.PIPE)) as inner:
        wait_until(pids.exists, 90, "the inner test's nodes started", inner)
        table = proc_table()
        nodes = {int(p): table[int(p)][2] for p in pids.read_text().split()}
        # rclpy up in each (its DDS threads run): the signal meets a running node, not a starting one
        wait_until(lambda: all(threads(p) >= 4 for p in nodes), 60, "the nodes' DDS threads", inner)
        assert len(nodes) == 3
        assert_killing_leaves_none(inner, nodes, "pytest", capsys)


@pytest.mark.ros
@pytest.mark.slow
def test_a_killed_report_leaves_no_worker_and_no_node(tmp_path, capsys):
    out = tmp_path / "report"
    cmd = [str(EPS_SIM), "report", "--quick", "--jobs", "1", "--no-sensitivity", "--out", str(out)]
    with stopped_on_exit(spawn_child(cmd, env=isolated_env(), stdout=subprocess.PIPE)) as report:
        bags = lambda: sum(bag_bytes(b) for b in out.glob("**/bag"))  # noqa: E731
        wait_until(lambda: "composed" in {node_name(p) for p in descendants(report.pid)} and bags() > 100_000,
                   120, "a report run's nodes running", report)
        procs = descendants(report.pid)
        assert len(procs) >= 2   # a pool worker and its nodes' process
        assert_killing_leaves_none(report, procs, "eps-sim report", capsys)


# ---------------------------------------------------------------------------------------------
# bad inputs: one line, exit 2, nothing created, no traceback
# ---------------------------------------------------------------------------------------------
@contextlib.contextmanager
def unwritable(directory: Path) -> Iterator[Path]:
    """``directory`` made unwritable, also for root (immutable attribute), then restored."""
    directory.mkdir(parents=True, exist_ok=True)
    root = os.geteuid() == 0
    if root:
        subprocess.run(["chattr", "+i", str(directory)], check=True)
    else:
        directory.chmod(0o555)
    try:
        assert not os.access(directory, os.W_OK)
        yield directory
    finally:
        if root:
            subprocess.run(["chattr", "-i", str(directory)], check=True)
        else:
            directory.chmod(0o755)


def tree(path: Path) -> dict[str, float]:
    return {str(p.relative_to(path)): p.stat().st_mtime for p in path.rglob("*")}


def previous_run(out: Path) -> Path:
    (out / "logs").mkdir(parents=True)
    (out / "logs" / "sim_clock.log").write_text("an earlier run\n")
    (out / "run.json").write_text('{"returncode": 0}')
    return out


def a_file(tmp: Path) -> Path:
    (tmp / "f").write_text("x")
    return tmp / "f"


BAD_OUT = [  # (command, id, make the --out path in tmp, what the one line says)
    *[(command, "a_file", a_file, "exists and is not a directory") for command in ("run", "batch")],
    *[(command, "below_a_file", lambda tmp: a_file(tmp) / "out", "f is not a directory")
      for command in ("run", "batch")],
    # batch writes its own trajectory.npz and run.json over the old ones; a run refuses
    ("run", "a_previous_run", lambda tmp: previous_run(tmp / "out"), "holds a previous run (logs, run.json); "
                                                                     "use --overwrite"),
]


def cli_error(argv: list[str], capsys) -> tuple[int, list[str]]:
    """(exit status, stderr lines) of ``eps-sim ARGV`` run in this process."""
    try:
        code = cli.main(argv)
    except SystemExit as exc:   # argparse
        code = exc.code
    captured = capsys.readouterr()
    assert captured.out == "" and "Traceback" not in captured.err
    return code, captured.err.strip().splitlines()


@pytest.mark.parametrize("command, name, make, why", BAD_OUT, ids=[f"{b[0]}-{b[1]}" for b in BAD_OUT])
def test_a_bad_out_is_one_line_exit_2_and_changes_nothing(command, name, make, why, tmp_path, capsys):
    out = make(tmp_path)
    before = tree(tmp_path)
    code, lines = cli_error([command, str(SHORT), "--out", str(out)], capsys)
    assert code == 2 and len(lines) == 1 and f"--out {out}" in lines[0] and why in lines[0], lines
    assert tree(tmp_path) == before


@pytest.mark.parametrize("command", ["run", "batch"])
def test_an_unwritable_out_is_refused(command, tmp_path, capsys):
    with unwritable(tmp_path / "ro") as ro:
        for out, why in [(ro, "directory is not writable"), (ro / "new" / "out", f"{ro} is not writable")]:
            code, lines = cli_error([command, str(SHORT), "--out", str(out)], capsys)
            assert code == 2 and len(lines) == 1 and why in lines[0], lines
        assert list(ro.iterdir()) == []


@pytest.mark.parametrize("value", ["-5", "0", "nan", "inf", "-inf", "abc", ""])
def test_wall_timeout_must_be_a_finite_number_above_zero(value, tmp_path, capsys):
    code, lines = cli_error(["run", str(SHORT), "--out", str(tmp_path / "out"), f"--wall-timeout={value}"], capsys)
    assert code == 2 and lines[-1].endswith(f"argument --wall-timeout: must be a finite number of seconds > 0 "
                                            f"(got {value!r})"), lines
    usage = ("usage:", "eps-sim", "scenario", "[")     # the usage, its continuation lines, the error
    assert [line for line in lines if not line.lstrip().startswith(usage)] == []
    assert not (tmp_path / "out").exists()


def test_a_good_wall_timeout_and_out_pass_the_checks(tmp_path):
    """The checks above can pass: a missing OUT below a writable directory, a wall timeout of 0.5 s."""
    from eps_sim.outdir import check_out_dir
    args = cli.build_parser().parse_args(["run", str(SHORT), "--out", str(tmp_path / "a" / "b"), "--wall-timeout",
                                          "0.5"])
    assert args.wall_timeout == 0.5
    check_out_dir(Path(args.out))
    assert not (tmp_path / "a").exists()


def test_the_console_script_says_it_in_one_line(tmp_path):
    (tmp_path / "f").write_text("x")
    proc = subprocess.run([str(EPS_SIM), "run", str(SHORT), "--out", str(tmp_path / "f")], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.splitlines() == [f"eps-sim: error: --out {tmp_path / 'f'}: exists and is not a directory"]


def test_run_help_documents_the_exit_statuses(capsys):
    with pytest.raises(SystemExit, match="^0$"):                    # --help exits with status 0
        cli.main(["run", "--help"])
    text = capsys.readouterr().out
    for status in ("0", "1", "2", "3", "4", "124", "128+N"):
        assert any(line.split()[:1] == [status] for line in text.splitlines()), status
    assert "SIGTERM" in text and "SIGHUP" in text


# ---------------------------------------------------------------------------------------------
# --overwrite replaces a previous run as a whole
# ---------------------------------------------------------------------------------------------
@pytest.mark.ros
@pytest.mark.slow
def test_overwrite_replaces_the_previous_run_and_nothing_else(tmp_path):
    out = previous_run(tmp_path / "out")
    (out / "bag").mkdir()
    (out / "bag" / "old.mcap").write_bytes(b"old")
    (out / "stats").mkdir()
    # left over, this would fail the new run with exit 4: it must go with the rest
    (out / "stats" / "old_node.json").write_text('{"rejected": {"/eps/motor_command": {"duplicate": 9}}}')
    (out / "notes.txt").write_text("mine")
    env = isolated_env()
    proc = subprocess.run([str(EPS_SIM), "run", str(SHORT), "--out", str(out), "--overwrite"], env=env,
                          capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr
    assert not (out / "bag" / "old.mcap").exists() and not (out / "stats" / "old_node.json").exists()
    assert not (out / "logs" / "sim_clock.log").exists() and (out / "logs" / "composed.log").exists()
    assert (out / "notes.txt").read_text() == "mine"
    assert sorted(p.name for p in out.iterdir() if p.name.startswith(".")) == []
    assert json.loads((out / "run.json").read_text())["returncode"] == 0
    assert_bag_closed_and_readable(out / "bag")


# ---------------------------------------------------------------------------------------------
# the nodes' statistics
# ---------------------------------------------------------------------------------------------
def write_stats(directory: Path, **nodes: dict) -> Path:
    directory.mkdir(parents=True, exist_ok=True)
    for name, content in nodes.items():
        (directory / f"{name}.json").write_text(json.dumps(content))
    return directory


def test_node_stats_summary_names_node_topic_kind_and_count(tmp_path):
    stats = read_node_stats(write_stats(
        tmp_path / "stats",
        steering_plant={"rejected": {"/eps/motor_command": {"duplicate": 3, "stale": 0}}, "integrity": []},
        vehicle_body={"rejected": {"/steering/joint_states": {"stale": 0}}, "integrity": []},
        recorder={"rejected": {}, "integrity": ["/clock has a second publisher (node /intruder)"]}))
    assert stats.errors == [] and sorted(stats.nodes) == ["recorder", "steering_plant", "vehicle_body"]
    summary = summarise(stats.nodes)
    assert summary.message == ("steering_plant rejected 3 samples on /eps/motor_command (duplicate 3); "
                               "recorder: /clock has a second publisher (node /intruder)")
    assert summary.rejections == {"total": 3, "nodes": {"steering_plant": {"/eps/motor_command": {"duplicate": 3}}}}
    clean = summarise({"steering_plant": {"rejected": {"/eps/motor_command": {"duplicate": 0}}, "integrity": []}})
    assert clean.clean and clean.rejections["total"] == 0


@pytest.mark.parametrize("content, why", [
    ("{not json", "unreadable node statistics"),
    ("[]", "not a JSON object"),
    ('{"rejected": {"/t": {"stale": -1}}}', "count must be a whole number >= 0"),
    ('{"rejected": {"/t": {"stale": 1.5}}}', "count must be a whole number >= 0"),
    ('{"integrity": "foreign"}', "'integrity' is not a list of strings"),
])
def test_a_broken_stats_file_is_named(content, why, tmp_path):
    (tmp_path / "vehicle_body.json").write_text(content)
    stats = read_node_stats(tmp_path)
    assert stats.nodes == {} and len(stats.errors) == 1
    assert str(tmp_path / "vehicle_body.json") in stats.errors[0] and why in stats.errors[0]


FAKE_NODE = """
import signal, sys, time
from pathlib import Path
path, content, exit_now = sys.argv[1], sys.argv[2], sys.argv[3]
if exit_now:
    print("[ERROR] [12.345] [fake_plant]: " + content, flush=True)
    time.sleep(0.5)
    sys.exit(4)
def stop(*_):
    Path(path).write_text(content)
    sys.exit(0)
signal.signal(signal.SIGINT, stop)
signal.signal(signal.SIGTERM, stop)
while True:
    time.sleep(1)
"""


def fake_node(out: Path, content: str, exit_now: bool = False) -> tuple[str, list[str]]:
    """A process that writes ``content`` as its stats file when stopped, or logs it and exits 4."""
    return "fake_plant", [sys.executable, "-c", FAKE_NODE, str(out / "stats" / "fake_plant.json"), content,
                          "1" if exit_now else ""]


@pytest.mark.ros
@pytest.mark.slow
def test_a_node_that_rejected_samples_fails_the_run_with_exit_4(tmp_path):
    out = tmp_path / "out"
    stats = {"rejected": {"/eps/motor_command": {"duplicate": 3}}, "integrity": []}
    result = run_scenario(load_scenario(SHORT), out, env=isolated_env(), wall_timeout_s=120,
                          extra_nodes=[fake_node(out, json.dumps(stats))])
    assert result.returncode == 4, result.message
    assert result.message == "lockstep integrity: fake_plant rejected 3 samples on /eps/motor_command (duplicate 3)"
    run = json.loads((out / "run.json").read_text())
    assert run["returncode"] == 4 and run["nodes"]["fake_plant"] == stats
    assert run["rejections"] == {"total": 3, "nodes": {"fake_plant": {"/eps/motor_command": {"duplicate": 3}}}}
    assert run["sim_clock"]["step"] == load_scenario(SHORT).timing.steps   # the run itself went to its end


@pytest.mark.ros
def test_a_node_exiting_4_is_reported_with_its_integrity_line(tmp_path):
    line = "lockstep integrity: /eps/motor_command has a foreign publisher (node /intruder) at step 12"
    out = tmp_path / "out"
    result = run_scenario(load_scenario(SHORT), out, participants=(), record=False, env=isolated_env(),
                          wall_timeout_s=60, extra_nodes=[fake_node(out, line, exit_now=True)],
                          extra_required=["/eps/motor_command"])
    assert result.returncode == 4 and result.failed == ["fake_plant"]
    assert result.message == f"{line} (node fake_plant; log {out / 'logs' / 'fake_plant.log'})"
    assert json.loads((out / "run.json").read_text())["message"] == result.message


def test_the_whole_command_is_timed_from_its_process_start():
    """`eps-sim run`'s wall_s and startup_s count from the process's start (interpreter, imports),
    what a user waits for, read from /proc to 10 ms."""
    before = time.time()
    code = "import time; from eps_sim.cli import process_start_unix; time.sleep(0.5); print(process_start_unix())"
    started = float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout)
    assert before - 0.05 <= started <= before + 0.5       # the spawn, not the call after the sleep


@pytest.mark.parametrize("name, make, why", [("a_file", a_file, "exists and is not a directory"),
                                             ("below_a_file", lambda tmp: a_file(tmp) / "out", "f is not a directory")],
                         ids=["a_file", "below_a_file"])
def test_a_bad_quickstart_out_is_one_line_exit_2_and_changes_nothing(name, make, why, tmp_path, capsys):
    """eps-sim quickstart --out a file (or a path below one): one line, exit 2, before any node starts."""
    out = make(tmp_path)
    before = tree(tmp_path)
    code, lines = cli_error(["quickstart", "--out", str(out)], capsys)
    assert code == 2 and len(lines) == 1 and lines[0].startswith(f"eps-sim: error: --out {out}: ") and why in lines[0], lines
    assert tree(tmp_path) == before


@pytest.mark.parametrize("argv", [["report", "--quick"], ["stability", "--scenario", str(SHORT)]],
                         ids=["report", "stability"])
@pytest.mark.parametrize("name, make, why", [("a_file", a_file, "exists and is not a directory"),
                                             ("below_a_file", lambda tmp: a_file(tmp) / "out", "f is not a directory")],
                         ids=["a_file", "below_a_file"])
def test_a_bad_report_or_stability_out_is_one_line_exit_2(argv, name, make, why, tmp_path, capsys):
    """eps-sim report / stability --out a file (or below one): one line naming --out, exit 2, before
    any run or analysis (report's was a traceback, stability's an errno after the whole analysis)."""
    out = make(tmp_path)
    before = tree(tmp_path)
    code, lines = cli_error([*argv, "--out", str(out)], capsys)
    assert code == 2 and len(lines) == 1 and f"error: --out {out}: " in lines[0] and why in lines[0], lines
    assert tree(tmp_path) == before


@pytest.mark.parametrize("jobs", ["0", "-3", "abc"])
def test_a_bad_report_jobs_count_is_one_line(jobs, tmp_path, capsys):
    """eps-sim report --jobs 0 (or below, or not a number) took the default, or one run at a time, in
    silence: refused on one line as every other command's --jobs is."""
    code, lines = cli_error(["report", "--quick", "--out", str(tmp_path / "out"), "--jobs", jobs], capsys)
    assert code == 2 and lines[-1].startswith("eps-sim report: error: argument --jobs: must be an integer >= 1 (got ")
    assert not (tmp_path / "out").exists()
