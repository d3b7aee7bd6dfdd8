"""Exceptions for bad parameter files and values."""
from __future__ import annotations

from pathlib import Path


class ParameterError(ValueError):
    """A parameter file or value is unusable; names the file, the key and the reason."""

    def __init__(self, file: Path | str, key: str, reason: str) -> None:
        self.file = str(file)
        self.key = key
        self.reason = reason
        super().__init__(f"{self.file}: {key}: {reason}")
