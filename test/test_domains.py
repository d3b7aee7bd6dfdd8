"""Cross-process ROS domain reservation (eps_sim.testing.domains): no ROS started, lock files only."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap

import pytest

from eps_sim.testing.domains import DOMAIN_POOL, DomainReservationError, reserve_domain

# A holder process: reserves N ids from POOL in DIR, prints them on one line, holds them until stdin closes.
_HOLDER = textwrap.dedent("""
    import sys
    from eps_sim.testing.domains import reserve_domain
    n, pool, directory = int(sys.argv[1]), [int(x) for x in sys.argv[2].split(",")], sys.argv[3]
    try:
        leases = [reserve_domain(pool, directory) for _ in range(n)]
    except Exception as e:
        print("ERROR", e, flush=True)
        sys.exit(3)
    print(" ".join(str(lease.domain_id) for lease in leases), flush=True)
    sys.stdin.read()
""")


def _holder(n: int, pool, directory) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", _HOLDER, str(n), ",".join(map(str, pool)), str(directory)],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)


def _held_ids(proc: subprocess.Popen) -> list[int]:
    line = proc.stdout.readline()
    assert line and not line.startswith("ERROR"), f"holder failed: {line!r}"
    return [int(x) for x in line.split()]


def _close(procs) -> None:
    for p in procs:
        if p.poll() is None:
            p.stdin.close()
            p.wait(timeout=10)


def test_pool_is_the_valid_fast_dds_ids_without_the_default_domain():
    assert 0 not in DOMAIN_POOL
    assert all(1 <= d <= 101 or 215 <= d <= 232 for d in DOMAIN_POOL)
    assert len(DOMAIN_POOL) == len(set(DOMAIN_POOL)) == 101 + 18


def test_processes_reserving_at_once_never_share_an_id_and_a_full_pool_is_a_clear_error(tmp_path):
    pool = list(range(1, 31))
    procs = [_holder(10, pool, tmp_path) for _ in range(3)]   # started together: they race for the same ids
    try:
        held = [_held_ids(p) for p in procs]
        flat = [d for ids in held for d in ids]
        assert sorted(flat) == pool, held                      # 30 reservations, 30 distinct ids
        late = _holder(1, pool, tmp_path)                      # a fourth process finds none free
        line = late.stdout.readline()
        assert late.wait(timeout=10) == 3
        assert line.startswith("ERROR no free ROS domain id") and str(tmp_path) in line, line
        with pytest.raises(DomainReservationError, match="no free ROS domain id"):
            reserve_domain(pool, tmp_path)                     # nor does this process
    finally:
        _close(procs)


def test_a_killed_holder_frees_its_id_at_once(tmp_path):
    holder = _holder(1, [7], tmp_path)
    try:
        assert _held_ids(holder) == [7]
        with pytest.raises(DomainReservationError, match="no free ROS domain id"):
            reserve_domain([7], tmp_path)
        holder.send_signal(signal.SIGKILL)
        assert holder.wait(timeout=10) == -signal.SIGKILL
        with reserve_domain([7], tmp_path) as lease:
            assert lease.domain_id == 7 and lease.held
    finally:
        _close([holder])


def test_release_gives_the_id_back_and_is_idempotent(tmp_path):
    lease = reserve_domain([3], tmp_path)
    with pytest.raises(DomainReservationError, match="no free ROS domain id"):
        reserve_domain([3], tmp_path)            # also within one process (a flock per open file)
    lease.release()
    lease.release()
    assert not lease.held
    with reserve_domain([3], tmp_path) as again:
        assert again.domain_id == 3
    assert not again.held


def test_successive_reservations_move_on_to_another_id(tmp_path):
    first = reserve_domain(directory=tmp_path)
    first.release()
    second = reserve_domain(directory=tmp_path)
    second.release()
    assert first.domain_id != second.domain_id


def test_an_id_another_process_just_released_is_passed_over_while_another_is_free(tmp_path):
    """A run's processes may outlive its lease by a moment (their transient-local /clock still offered):
    an id released less than QUIET_S ago goes out only when no other is free."""
    holder = _holder(1, [7], tmp_path)               # another process holds 7, then gives it back
    try:
        assert _held_ids(holder) == [7]
    finally:
        _close([holder])
    for _ in range(4):                               # whatever the cursor (it moves on each time)
        lease = reserve_domain([7, 8], tmp_path)
        assert lease.domain_id == 8                  # 7 was released just now
        with reserve_domain([7, 8], tmp_path) as only:
            assert only.domain_id == 7               # the only free one: handed out all the same
        lease.release()
        os.utime(tmp_path / "8.lock", (0, 0))        # (8 counts as long released again: 7 stays the recent one)
    old = tmp_path / "7.lock"
    os.utime(old, (old.stat().st_atime, old.stat().st_mtime - 3600))   # released an hour ago
    for _ in range(3):                               # whatever the cursor: 7 is as good as 8 now
        with reserve_domain([7, 8], tmp_path) as lease:
            assert lease.domain_id in (7, 8)


def test_the_callers_own_ros_domain_id_is_never_handed_out(tmp_path, monkeypatch):
    monkeypatch.setenv("ROS_DOMAIN_ID", "5")
    with reserve_domain([5, 6], tmp_path) as lease:
        assert lease.domain_id == 6
    with pytest.raises(DomainReservationError, match="no free ROS domain id"):
        reserve_domain([5], tmp_path)
    with pytest.raises(DomainReservationError, match="no free ROS domain id"):
        reserve_domain([6], tmp_path, exclude=[6])


def test_a_child_process_does_not_inherit_the_lease(tmp_path):
    lease = reserve_domain([9], tmp_path)
    child = subprocess.Popen([sys.executable, "-c", "import sys; print('up', flush=True); sys.stdin.read()"],
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, close_fds=False)
    try:
        assert child.stdout.readline() == "up\n"      # past exec (the kernel closes close-on-exec fds there)
        lease.release()
        with reserve_domain([9], tmp_path) as again:   # the still running child does not hold it
            assert again.domain_id == 9
    finally:
        child.stdin.close()
        child.wait(timeout=10)


def test_an_unusable_lock_directory_is_one_clear_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(DomainReservationError, match=r"file/sub: cannot create the domain lock directory"):
        reserve_domain(directory=blocker / "sub")


def test_the_lock_directory_is_shared_by_every_user(tmp_path, monkeypatch):
    directory = tmp_path / "locks"
    monkeypatch.setenv("EPS_SIM_DOMAIN_LOCK_DIR", str(directory))
    with reserve_domain() as lease:
        assert lease.path.parent == directory
    assert os.stat(directory).st_mode & 0o7777 == 0o1777
