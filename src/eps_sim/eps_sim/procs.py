"""Child processes that never outlive the process that started them (Linux).

:func:`spawn_child` starts a command in its own session (a Ctrl-C in the terminal reaches only
the parent, which stops its children in order) with ``PR_SET_PDEATHSIG`` = SIGTERM: when the
parent dies, even by SIGKILL, the kernel sends the child SIGTERM, which an rclpy node answers by
shutting down (the recorder then closes its bag). The setting survives ``exec`` (of a console
script's interpreter too); it is cleared only for set-uid programs. A parent that died between
``fork`` and ``prctl`` is caught by comparing ``getppid()`` right after. The signal fires when the
*thread* that started the child ends, so start children from a thread that lives as long as they
should (the main thread). :func:`stop_children` stops them: SIGINT, then SIGTERM, then SIGKILL to
each one's process group, each after a grace period.

:func:`die_with_parent` gives the calling process the same tie to its parent (a worker of a
process pool, which the pool starts itself); :func:`die_of` ends it by a signal it has handled.
:func:`usable_cpus`: how many worker processes "every CPU" is.
"""
from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import IO, Callable, Mapping, Optional, Sequence, Union

PR_SET_PDEATHSIG = 1
#: signal a child receives when its parent dies
PARENT_DEATH_SIGNAL = signal.SIGTERM
#: exit status of a child whose parent was already gone when it started (as if killed by that signal)
ORPHANED_AT_START = 128 + PARENT_DEATH_SIGNAL
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGKILL)
STOP_GRACE_S = 5.0

_prctl: Optional[Callable[..., int]] = None
if sys.platform.startswith("linux"):
    _libc = ctypes.CDLL(None, use_errno=True)
    _prctl = _libc.prctl
    _prctl.argtypes = [ctypes.c_int, ctypes.c_ulong, ctypes.c_ulong, ctypes.c_ulong, ctypes.c_ulong]
    _prctl.restype = ctypes.c_int


def usable_cpus() -> int:
    """How many CPUs this process may run on (its affinity: a ``taskset``, a container's cpuset), the
    default count of worker processes."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return os.cpu_count() or 1


def die_with_parent(parent_pid: int) -> None:
    """Have the kernel send this process SIGTERM when its parent ``parent_pid`` dies; exit at
    once if it is already gone. A no-op where ``prctl`` does not exist."""
    if _prctl is None:
        return
    # a handler inherited from the parent (its Python one) would swallow the signal before exec
    signal.signal(PARENT_DEATH_SIGNAL, signal.SIG_DFL)
    _prctl(PR_SET_PDEATHSIG, PARENT_DEATH_SIGNAL, 0, 0, 0)
    if os.getppid() != parent_pid:   # the parent died before prctl: nobody will send the signal
        os._exit(ORPHANED_AT_START)


def interrupt_on_sigterm() -> None:
    """SIGTERM as Ctrl-C in this process (KeyboardInterrupt): a command's own clean-up and its one
    line ("interrupted", exit 130) run for both."""
    def interrupt(signum: int, frame: object) -> None:
        raise KeyboardInterrupt
    signal.signal(signal.SIGTERM, interrupt)


def die_of(signum: int) -> None:
    """End this process by ``signum``'s default action, after a handler has done its cleanup (so
    the parent sees the signal; a pool worker told to stop does not go on with the next task)."""
    signal.signal(signum, signal.SIG_DFL)
    os.kill(os.getpid(), signum)


def spawn_child(cmd: Sequence[str], *, env: Optional[Mapping[str, str]] = None, cwd: Optional[Path] = None,
                log_path: Optional[Path] = None, stdout: Union[int, IO, None] = None) -> subprocess.Popen:
    """Start ``cmd`` in its own session, tied to this process (see the module doc).

    Output goes to ``log_path`` (stdout and stderr, file truncated) or else to ``stdout``."""
    parent = os.getpid()
    log = open(log_path, "wb") if log_path is not None else None
    try:
        out = log if log is not None else stdout
        return subprocess.Popen(list(cmd), env=None if env is None else dict(env), cwd=cwd, stdout=out,
                                stderr=subprocess.STDOUT if out is not None else None,
                                start_new_session=True, preexec_fn=lambda: die_with_parent(parent))
    finally:
        if log is not None:
            log.close()


def stop_children(children: Sequence[subprocess.Popen], signals: Sequence[int] = STOP_SIGNALS,
                  grace_s: float = STOP_GRACE_S) -> None:
    """Send each live child's process group the first signal, wait up to ``grace_s`` for all of
    them, then the next signal to those still alive; every child is reaped at the end."""
    for sig in signals:
        alive = [c for c in children if c.poll() is None]
        if not alive:
            return
        for c in alive:
            try:
                os.killpg(c.pid, sig)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + grace_s
        for c in alive:
            try:
                c.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
