"""A fork server for the suite's command-line runs: ``python -m MODULE ARGS`` without the start-up.

Started once per test process by :func:`helpers.run_python_m`, it imports :data:`PRELOAD` (numpy,
scipy, rclpy and eps_sim: about 0.8 s a process here) and then, for each request on its stdin (one
JSON line: module, args, cwd, env, the files for the three streams), forks a child that does what
``python -m module args`` does after the interpreter's start-up, and answers two lines: the child's
pid, then its wait status. The child is a process of its own: its own streams, working directory,
environment, exit status and signals. It imports nothing of pytest (this server is not a fork of the
test process, so no test's state, thread or lock is inherited).
"""
from __future__ import annotations

import atexit
import contextlib
import json
import os
import runpy
import sys
import threading
import traceback
import warnings

#: The modules whose command lines the tests run, and what their commands import when they start,
#: imported once here (``eps_sim.cli.build_parser()`` imports every subcommand's module besides).
PRELOAD = ("eps_sim.cli", "eps_sim.analysis.cli", "eps_sim.report.cli", "eps_sim.batch.engine", "scipy.linalg",
           "eps_sim.sweep.run", "eps_sim.fit.cli", "eps_sim.fit.solve", "matplotlib.pyplot")


def exit_code(exc: SystemExit) -> int:
    """The interpreter's exit status for ``SystemExit(code)``: None is 0, an int itself, else 1
    after printing it (as Python does)."""
    if exc.code is None:
        return 0
    if isinstance(exc.code, int):
        return exc.code & 0xFF
    print(exc.code, file=sys.stderr)
    return 1


def run_as_main(request: dict) -> None:
    """In the forked child: streams on the request's files, its cwd and environment, the module run
    as ``__main__`` (runpy, as ``-m`` does), and the interpreter's exit (non-daemon threads joined,
    atexit handlers run, streams flushed). Never returns."""
    os.chdir(request["cwd"])
    os.environ.clear()
    os.environ.update(request["env"])
    for fd, path, flags in ((0, request["stdin"] or os.devnull, os.O_RDONLY),
                            (1, request["stdout"], os.O_WRONLY), (2, request["stderr"], os.O_WRONLY)):
        opened = os.open(path, flags)
        os.dup2(opened, fd)
        os.close(opened)
    sys.stdin = open(0, encoding="utf-8", closefd=False)
    sys.stdout = open(1, "w", encoding="utf-8", closefd=False)
    sys.stderr = open(2, "w", encoding="utf-8", closefd=False, buffering=1)
    sys.argv = [request["module"], *request["args"]]
    sys.path[0] = os.getcwd()        # as -m: the working directory first (here: this file's directory)
    code = 0
    try:
        runpy.run_module(request["module"], run_name="__main__", alter_sys=True)
    except SystemExit as exc:
        code = exit_code(exc)
    except BaseException:
        traceback.print_exc()
        code = 1
    try:
        threading._shutdown()
        atexit._run_exitfuncs()
    finally:
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):
                stream.flush()
        os._exit(code)


def serve() -> None:
    # runpy's note that the module was imported before it runs as __main__: true here by design
    warnings.filterwarnings("ignore", message=r".* found in sys\.modules after import of package",
                            category=RuntimeWarning)
    for module in PRELOAD:
        __import__(module)
    sys.modules["eps_sim.cli"].build_parser()
    answers = sys.stdout
    for line in sys.stdin:
        request = json.loads(line)
        pid = os.fork()
        if pid == 0:
            run_as_main(request)
        print(pid, file=answers, flush=True)
        _, status = os.waitpid(pid, 0)
        print(status, file=answers, flush=True)


if __name__ == "__main__":
    serve()
