"""What a command shows while it works: progress bars (tqdm) and how much it says.

The CLI sets the verbosity once (``eps-sim --quiet`` / ``--verbose``, or after the command);
the long commands ask :func:`bar` for a bar and report with :func:`detail`::

    with progress.bar(total=steps, desc="run", unit="step") as shown:
        shown.update(1)

- normal: a bar on stderr when it is a terminal (none in a log or a pipe); the results on stdout;
- ``--quiet``: no bars and nothing on stdout (the files are written, errors still go to stderr);
- ``--verbose``: also :func:`detail` lines on stderr (each progress report as a line, with what
  the run waits for), terminal or not.
"""
from __future__ import annotations

import sys
from typing import Any, Callable

QUIET, NORMAL, VERBOSE = 0, 1, 2
_level = NORMAL


def set_verbosity(level: int) -> None:
    """QUIET, NORMAL or VERBOSE, for the rest of the process."""
    global _level
    if level not in (QUIET, NORMAL, VERBOSE):
        raise ValueError(f"verbosity must be QUIET, NORMAL or VERBOSE (got {level!r})")
    _level = level


def verbosity() -> int:
    return _level


def bar(total: float | None, desc: str, unit: str = "it", initial: float = 0) -> Any:
    """A tqdm bar on stderr (rate and ETA), shown on a terminal unless quiet; a context manager."""
    from tqdm import tqdm
    return tqdm(total=total, initial=initial, desc=desc, unit=unit, file=sys.stderr, dynamic_ncols=True,
                disable=True if _level == QUIET else None)   # None: shown on a terminal only


def detail(line: str) -> None:
    """A line on stderr with --verbose only."""
    if _level >= VERBOSE:
        print(line, file=sys.stderr, flush=True)


def follow_lockstep(shown: Any, name: str, offset: int = 0) -> Callable[[dict], None]:
    """An ``on_progress`` for eps_sim.runner.run_scenario: moves the bar ``shown`` to ``offset`` +
    the lockstep's step, shows the real-time factor and what it waits for; with --verbose also
    each report as a line, prefixed with ``name``."""
    def on_progress(report: dict) -> None:
        shown.update(offset + max(report["step"], 0) - shown.n)
        line = describe_lockstep(report)
        shown.set_postfix_str(line.split(", ", 1)[-1], refresh=True)
        detail(f"{name}: {line}")
    return on_progress


def describe_lockstep(progress: dict) -> str:
    """One line for sim_clock's progress (eps_sim.lockstep.coordinator.Coordinator.progress with its
    ``real_time_factor``): what it waits for, the step, the real-time factor."""
    waiting = ", ".join(progress["waiting_for"])
    state, step, steps = progress["state"], progress["step"], progress["steps"]
    if state == "discovery":
        return f"waiting for a publisher of {waiting}"
    if state == "handshake":
        return f"step 0: waiting for {waiting} (the participants' first answer)"
    where = f"step {step}/{steps}" if steps else f"step {step}"
    if steps:
        where += f" ({100.0 * step / steps:.0f} %)"
    if progress["paused"]:
        return f"{where}, paused (~/resume or ~/step)"
    line = f"{where}, {progress['real_time_factor']:.2f}x real time"
    return line + (f", waiting for {waiting}" if waiting and state == "running" else "")
