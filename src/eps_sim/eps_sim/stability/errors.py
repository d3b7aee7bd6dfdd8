"""The one exception of the stability analysis.

Every input the analysis cannot use (a non-positive or non-finite speed, a parameter set whose
mass matrix is singular, a non-finite parameter, an unknown option) raises
:class:`StabilityError` with a message naming the quantity and the reason, so the CLI can print
one line instead of a traceback.
"""
from __future__ import annotations


class StabilityError(ValueError):
    """The stability analysis cannot be carried out for these inputs; the message says why."""


__all__ = ["StabilityError"]
