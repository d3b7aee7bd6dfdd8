"""The analysis error: one line, says which file and what is missing or wrong."""
from __future__ import annotations


class AnalysisError(Exception):
    """The input cannot be analysed (missing signals, no manoeuvre, too short, not a run).

    ``eps-sim analyze`` prints it on one line and exits with status 2. Bag problems (no bag,
    truncated, empty) are :class:`eps_sim.bag.BagError` and handled the same way.
    """

    def __init__(self, message: str) -> None:
        super().__init__(" ".join(str(message).split()))
