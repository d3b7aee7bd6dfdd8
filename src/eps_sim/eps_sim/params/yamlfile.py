"""Reading YAML files with errors that name the file."""
from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from .errors import ParameterError


def read_yaml(path: str | Path) -> Any:
    """Load a YAML file; a missing, unreadable or malformed file is a :class:`ParameterError`."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ParameterError(p, "<file>", "no such file") from None
    except OSError as exc:
        raise ParameterError(p, "<file>", f"cannot read: {exc.strerror or exc}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark is not None else "<file>"
        raise ParameterError(p, where, f"invalid YAML: {getattr(exc, 'problem', exc)}") from None
    if data is None:
        raise ParameterError(p, "<file>", "file is empty")
    return data
