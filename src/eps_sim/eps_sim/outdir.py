"""Output directories of a run: checked before anything starts, never a mix of two runs.

:func:`check_out_dir` refuses a path that is a file or cannot be written (a missing directory is
fine: it is created, with its parents). :func:`prepare_run_dir` also refuses a directory that
holds a previous run's outputs, unless ``overwrite``: then those outputs are moved aside in one
rename each and deleted before the new run starts (if a rename fails, the ones already moved go
back and nothing has changed). Other files in the directory are left alone.
"""
from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path
from typing import Sequence


class OutputDirError(ValueError):
    """The output directory cannot be used; the message names it and says why."""


def check_out_dir(out: Path) -> None:
    """Raise :class:`OutputDirError` unless ``out`` is, or can be created as, a writable directory."""
    if out.exists() or out.is_symlink():
        if not out.is_dir():
            raise OutputDirError(f"{out}: exists and is not a directory")
        if not os.access(out, os.W_OK | os.X_OK):
            raise OutputDirError(f"{out}: directory is not writable")
        return
    ancestor = out.absolute().parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise OutputDirError(f"{out}: cannot be created, {ancestor} is not a directory")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise OutputDirError(f"{out}: cannot be created, {ancestor} is not writable")


def previous_outputs(out: Path, names: Sequence[str]) -> list[str]:
    """Which of ``names`` exist in ``out``."""
    return [n for n in names if (out / n).exists() or (out / n).is_symlink()]


def prepare_run_dir(out: Path, outputs: Sequence[str], overwrite: bool) -> None:
    """Check ``out`` (see :func:`check_out_dir`), deal with a previous run's ``outputs`` in it, create it."""
    check_out_dir(out)
    previous = previous_outputs(out, outputs) if out.is_dir() else []
    if previous and not overwrite:
        raise OutputDirError(f"{out}: holds a previous run ({', '.join(previous)}); "
                             f"use --overwrite to replace it")
    if previous:
        _remove(out, previous)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputDirError(f"{out}: cannot be created ({exc.strerror})") from None


def _remove(out: Path, names: Sequence[str]) -> None:
    try:
        trash = Path(tempfile.mkdtemp(prefix=".eps-sim-replaced-", dir=out))
    except OSError as exc:
        raise OutputDirError(f"{out}: cannot replace the previous run ({exc.strerror})") from None
    moved: list[str] = []
    try:
        for name in names:
            os.rename(out / name, trash / name)
            moved.append(name)
    except OSError as exc:
        for name in reversed(moved):
            os.rename(trash / name, out / name)
        trash.rmdir()
        raise OutputDirError(f"{exc.filename or out}: cannot replace the previous run ({exc.strerror})") from None
    try:
        shutil.rmtree(trash)
    except OSError as exc:
        raise OutputDirError(f"{trash}: cannot delete the previous run ({exc.strerror})") from None
