"""Files named inside config files (a scenario's vehicle, a vehicle's Magic Formula file).

A relative name is tried next to the file that names it first, then under eps_sim's config/
directory; a name found in neither is an error of the *naming* file and key, listing the
paths tried.
"""
from __future__ import annotations

from pathlib import Path

from .. import paths
from .errors import ParameterError


def candidates(name: str, referencing_file: Path) -> list[Path]:
    """Where ``name`` (written in ``referencing_file``) may be, in the order tried."""
    path = Path(name)
    if path.is_absolute():
        return [path]
    tried = [Path(referencing_file).parent / path]
    try:
        tried.append(paths.config_dir() / path)
    except paths.ConfigNotFoundError:
        pass
    return tried


def referenced_file(name: str, referencing_file: Path, key: str) -> Path:
    """The file ``name`` that ``referencing_file`` names under ``key``; :class:`ParameterError` if none."""
    beside = Path(name) if Path(name).is_absolute() else Path(referencing_file).parent / name
    if beside.exists():      # the first candidate, found without looking for config/
        return beside
    tried = candidates(name, referencing_file)
    for path in tried:
        if path.exists():
            return path
    raise ParameterError(referencing_file, key, f"no such file {name!r} (tried {', '.join(map(str, tried))})")


__all__ = ["candidates", "referenced_file"]
