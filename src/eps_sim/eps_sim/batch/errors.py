"""The batch engine's errors: small, importable without the engine (the CLI catches them)."""
from __future__ import annotations

from pathlib import Path
from typing import Any


class Diverged(ArithmeticError):
    """A run whose state is no longer finite (NaN or inf): the first signal that went, and when.
    ``trajectory`` holds the whole run, the steps before it included."""

    def __init__(self, signal: str, step: int, time_s: float, trajectory: Any,
                 scenario_path: Path | str = "<scenario>") -> None:
        super().__init__(f"the run diverged: {signal} is not finite from t = {time_s:.6g} s (step {step}) on; "
                         f"a parameter or input beyond the model's range, or a dt too large for it")
        self.signal, self.step, self.time_s, self.trajectory = signal, step, time_s, trajectory
        self.scenario_path = scenario_path

    def __reduce__(self) -> tuple:
        """Pickled (a worker process's error, eps_sim.sweep and eps-sim faults) without the trajectory."""
        return type(self), (self.signal, self.step, self.time_s, None, self.scenario_path)


__all__ = ["Diverged"]
