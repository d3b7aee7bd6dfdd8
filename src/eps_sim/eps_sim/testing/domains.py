"""ROS domain ids reserved across processes: two test suites (or reports) on one host never share one.

``reserve_domain()`` returns a :class:`DomainLease` (a context manager; or call ``release()``) that
holds an exclusive ``flock`` on ``<lock dir>/<id>.lock``. The kernel drops the lock when the holder's
file descriptor closes, so a process that crashes or is SIGKILLed frees its id at once; no stale
lock files to clean up. The descriptor is close-on-exec: a child process does not inherit the lease.

Ids come from :data:`DOMAIN_POOL`: the ids whose Fast DDS ports stay outside Linux's ephemeral port
range (1–101 and 215–232; 0 is left out, it is the default domain a user's stray nodes run on), and
never the caller's own ``ROS_DOMAIN_ID``. The search starts at a random place and moves on in each
process, and passes over an id another process released less than :data:`QUIET_S` ago while another
is free, so an id just released is not handed out again at once while late DDS traffic may remain.

Why not the ``ros-jazzy-domain-coordinator`` wheel (ament_cmake_ros' ``domain_coordinator``): it
reserves an id by binding TCP port 32768+id, in the ephemeral range any outgoing connection may hold,
and only ids 1–100; its retry loop wraps the ``yield``, so an ``OSError`` raised inside the caller's
``with`` body is caught there and surfaces as "generator didn't stop after throw()"; and it would be
one more pinned dependency for what ``fcntl.flock`` does in a few lines.
"""
from __future__ import annotations

import errno
import fcntl
import os
import random
import time
from pathlib import Path
from types import TracebackType
from typing import Iterable, Mapping, Optional, Sequence, Type

DOMAIN_POOL: tuple[int, ...] = tuple(range(1, 102)) + tuple(range(215, 233))
LOCK_DIR_ENV = "EPS_SIM_DOMAIN_LOCK_DIR"
DEFAULT_LOCK_DIR = Path("/tmp/eps_sim_domains")

_cursor = random.SystemRandom().randrange(len(DOMAIN_POOL))
#: An id reserved or released less than this many seconds ago (its lock file's mtime) is handed out
#: only when no other is free: a process of the run that held it may still be shutting down, its transient-local
#: samples (a /clock) still offered to whoever joins the domain next.
QUIET_S = 30.0


class DomainReservationError(RuntimeError):
    """No id could be reserved: every id of the pool is held, or the lock directory is unusable."""


def lock_dir() -> Path:
    """Where the lock files live: ``$EPS_SIM_DOMAIN_LOCK_DIR`` or ``/tmp/eps_sim_domains``."""
    return Path(os.environ.get(LOCK_DIR_ENV) or DEFAULT_LOCK_DIR)


class DomainLease:
    """A reserved ROS domain id; ``release()`` (or leaving the ``with``) gives it back."""

    def __init__(self, domain_id: int, fd: int, path: Path) -> None:
        self.domain_id = domain_id
        self.path = path
        self._fd: Optional[int] = fd

    @property
    def held(self) -> bool:
        return self._fd is not None

    def release(self) -> None:
        """Give the id back (idempotent); the lock file's mtime says when (see :data:`QUIET_S`; a holder
        that dies without release leaves the time of its reservation)."""
        if self._fd is not None:
            try:
                os.utime(self.path)     # released now: other processes pass it over for QUIET_S
            except OSError:
                pass
            os.close(self._fd)  # closing the descriptor drops the flock
            self._fd = None

    def __enter__(self) -> "DomainLease":
        return self

    def __exit__(self, exc_type: Optional[Type[BaseException]], exc: Optional[BaseException],
                 tb: Optional[TracebackType]) -> None:
        self.release()

    def __repr__(self) -> str:
        return f"DomainLease(domain_id={self.domain_id}, held={self.held})"


def _open_lock_file(path: Path) -> Optional[int]:
    """A read-only descriptor of the lock file (created if missing), None if another user's we may not read."""
    flags = os.O_RDONLY | os.O_CLOEXEC
    try:
        return os.open(path, flags)
    except FileNotFoundError:
        pass
    except PermissionError:
        return None
    try:
        return os.open(path, flags | os.O_CREAT, 0o666)
    except OSError as e:
        raise DomainReservationError(f"{path}: cannot create the domain lock file ({e.strerror}); "
                                f"set {LOCK_DIR_ENV} to a writable directory") from None


def _try_lock(domain_id: int, directory: Path) -> Optional[DomainLease]:
    path = directory / f"{domain_id}.lock"
    fd = _open_lock_file(path)
    if fd is None:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as e:
        os.close(fd)
        if e.errno in (errno.EWOULDBLOCK, errno.EAGAIN):
            return None
        raise
    try:
        os.utime(path)     # in use from now: a holder killed before release() leaves this time
    except OSError:        # (another user's lock file)
        pass
    return DomainLease(domain_id, fd, path)


def _ensure_dir(directory: Path) -> None:
    """Create the lock directory writable by every user (sticky, like /tmp)."""
    if directory.is_dir():
        return
    try:
        directory.mkdir(parents=True, exist_ok=True)
        os.chmod(directory, 0o1777)
    except OSError as e:
        if not directory.is_dir():
            raise DomainReservationError(f"{directory}: cannot create the domain lock directory ({e.strerror}); "
                                         f"set {LOCK_DIR_ENV} to a writable directory") from None


def _env_domain() -> Optional[int]:
    value = os.environ.get("ROS_DOMAIN_ID", "").strip()
    return int(value) if value.isdigit() else None


def _released_within(path: Path, now: float, seconds: float) -> bool:
    try:
        return now - path.stat().st_mtime < seconds
    except OSError:
        return False


def reserve_domain(pool: Sequence[int] = DOMAIN_POOL, directory: Optional[Path] = None,
                   exclude: Iterable[int] = ()) -> DomainLease:
    """Reserve a ROS domain id no other process holds; :class:`DomainReservationError` if none is free.

    ``exclude`` adds ids never to hand out; the caller's ``ROS_DOMAIN_ID`` is always excluded.
    """
    global _cursor
    directory = lock_dir() if directory is None else Path(directory)
    _ensure_dir(directory)
    skip = set(exclude)
    env_id = _env_domain()
    if env_id is not None:
        skip.add(env_id)
    n = len(pool)
    now = time.time()
    for quiet_only in (True, False):       # ids released a while ago first, then any free one
        for i in range(n):
            index = (_cursor + i) % n
            if pool[index] in skip:
                continue
            if quiet_only and _released_within(directory / f"{pool[index]}.lock", now, QUIET_S):
                continue
            lease = _try_lock(pool[index], directory)
            if lease is not None:
                _cursor = index + 1
                return lease
    raise DomainReservationError(
        f"no free ROS domain id: all {n - len(skip & set(pool))} ids of the pool are reserved by other "
        f"processes (lock files in {directory}); end the other test runs or set {LOCK_DIR_ENV}")


def domain_env(domain_id: int, base: Optional[Mapping[str, str]] = None) -> dict[str, str]:
    """The environment for a child process on ``domain_id`` with localhost-only discovery.

    ``base`` defaults to this process's environment; hold the id's lease while the child runs.
    """
    return dict(os.environ if base is None else base, ROS_DOMAIN_ID=str(domain_id),
                ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
