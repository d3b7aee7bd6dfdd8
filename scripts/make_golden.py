#!/usr/bin/env python3
"""Write the golden trajectories (test/data/golden/<case>.npz) from today's batch engine.

    .venv/bin/python scripts/make_golden.py [CASE ...]

Only when the physics changes on purpose (the commit says why): test/test_golden.py checks that
a reformulation reproduces them within 1e-12. The cases: test/data/golden/cases.yaml.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from eps_sim.testing.golden import compute, read_cases

GOLDEN = Path(__file__).resolve().parents[1] / "test" / "data" / "golden"


def main(argv: list[str]) -> int:
    every, cases = read_cases(GOLDEN / "cases.yaml")
    unknown = sorted(set(argv) - set(cases))
    if unknown:
        print(f"make_golden: no such case: {', '.join(unknown)} (cases: {', '.join(cases)})", file=sys.stderr)
        return 2
    for name in argv or cases:
        signals = compute(cases[name], every)
        path = GOLDEN / f"{name}.npz"
        np.savez_compressed(path, **signals)
        print(f"{path}: {len(signals) - 1} signals x {len(signals['time'])} samples")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
