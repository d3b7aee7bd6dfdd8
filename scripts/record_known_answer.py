#!/usr/bin/env python3
"""Record the known-answer bags of config/fit/known_answer.yaml.

Runs each manoeuvre of config/fit/known_answer_recordings.yaml (step, swept sine, weave) with the
car it describes (the nominal files with five values changed), in the batch engine, and writes one
bag per manoeuvre as a data logger would (eps_sim.fit.known_answer): its own topics and units,
seeded noise, a torque-sensor offset, sqlite3 storage, written with rosbags. Then:

    eps-sim fit config/fit/known_answer.yaml --bag-dir OUT --out out/fit

    python3 scripts/record_known_answer.py --out out/known_answer_bags [--answer FILE]
"""
import argparse
import sys
import time
from pathlib import Path

from eps_sim import paths
from eps_sim.fit.known_answer import load_known_answer, record
from eps_sim.params.errors import ParameterError


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="directory for the bags (one per manoeuvre; replaced)")
    parser.add_argument("--answer", default=str(paths.config_dir() / "fit" / "known_answer_recordings.yaml"),
                        help="known-answer file (default: %(default)s)")
    args = parser.parse_args(argv)
    try:
        known = load_known_answer(args.answer)
    except ParameterError as exc:
        print(f"record_known_answer: error: {exc}", file=sys.stderr)
        return 2
    started = time.perf_counter()
    written = record(known, Path(args.out))
    for name, path in written.items():
        print(f"{name}: {path}")
    print(f"{len(written)} bags ({known.storage}) in {time.perf_counter() - started:.1f} s; fit them with: "
          f"eps-sim fit config/fit/known_answer.yaml --bag-dir {args.out} --out out/fit")
    return 0


if __name__ == "__main__":
    sys.exit(main())
