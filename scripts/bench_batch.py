#!/usr/bin/env python3
"""Benchmark the batch engine (eps_sim.batch): microseconds per step and real-time factor.

Three variants of the default scenario (config/scenarios/step_steer.yaml), built in memory:

  default   as in the file: linear 3-DOF body, linear column, default assist law, angle-mode step
  brush     model {dof: roll3dof, linear: false, tyre_model: brush} (RK4 body, brush tyres)
  torque    driver mode torque (a 3 N*m handwheel-torque step instead of the 0.4 rad angle step)
  faults    the default with a delayed, lossy bus and a limited power stage from 0.5 s to the end
            (eps_sim.faults: command_delay 3 steps, command_drop p = 0.1, assist_limit 0.8): a
            fault's cost per step against ``default`` of the same rounds
  sensor    the default with two torque-sensor faults from 0.5 s (seeded noise on both channels, an
            offset on channel 2): the sensor's per-step work
  watched   the default with an assist loss whose conditional start never holds (a_y above 50 m/s^2):
            the per-step check of a pending condition (and the plant reading a_y)
  supervised  the default with the supervised controller (config/controllers/column_eps_supervised.yaml:
            its monitors and thermal estimate every step)

Each variant is run ``--repeat`` times, the variants interleaved round by round (fresh engine
each time); the first, best and median
wall time of ``BatchEngine.run``'s step loop (gather, the four parts' steps and the logging, as
``Trajectory.wall_time_s``) are reported per step, with the real-time factor at the scenario's
dt, and (when ``default`` runs too) the median over the rounds of each variant's time over the
default's of the same round: a fault's cost per step. Wall times on a shared machine vary a lot;
compare best-of-N figures and those ratios. A benchmark, not a test:

    .venv/bin/python scripts/bench_batch.py
    .venv/bin/python scripts/bench_batch.py --repeat 20 --variant default
    .venv/bin/python scripts/bench_batch.py --save DIR     # also write DIR/<variant>.npz
"""
from __future__ import annotations

import argparse
import copy
import dataclasses
import os
import statistics
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "src", "eps_sim"))

from eps_sim import paths  # noqa: E402
from eps_sim.batch.engine import BatchEngine  # noqa: E402
from eps_sim.scenario import ModelChoice, Scenario, load_scenario  # noqa: E402

VARIANTS = ("default", "brush", "torque", "faults", "sensor", "watched", "supervised")


def make_variant(base: Scenario, variant: str) -> Scenario:
    """The default scenario, or one of its benchmark variants."""
    if variant == "default":
        return base
    if variant == "brush":
        return dataclasses.replace(base, name=f"{base.name}_brush",
                                   model=ModelChoice(dof="roll3dof", linear=False, tyre_model="brush"))
    if variant == "torque":
        driver = copy.deepcopy(base.driver)
        driver["mode"] = "torque"
        driver["manoeuvre"]["amplitude"] = {"value": 3.0, "unit": "N*m"}
        return dataclasses.replace(base, name=f"{base.name}_torque", driver=driver)
    if variant == "faults":
        from eps_sim.faults import make_fault
        faults = (make_fault("command_delay", 0.5, steps=3), make_fault("command_drop", 0.5, probability=0.1, seed=1),
                  make_fault("assist_limit", 0.5, fraction=0.8))
        return dataclasses.replace(base, name=f"{base.name}_faults", faults=faults)
    if variant == "sensor":
        from eps_sim.faults import make_fault
        faults = (make_fault("torque_sensor_noise", 0.5, std=0.05, seed=1),
                  make_fault("torque_sensor_offset", 0.5, offset=0.2, channel="2"))
        return dataclasses.replace(base, name=f"{base.name}_sensor", faults=faults)
    if variant == "watched":
        from eps_sim.faults import make_fault
        return dataclasses.replace(base, name=f"{base.name}_watched",
                                   faults=(make_fault("assist_loss", {"when": "vehicle.a_y", "above": 50.0}),))
    if variant == "supervised":
        return dataclasses.replace(base, name=f"{base.name}_supervised",
                                   controller_path=paths.config_dir() / "controllers" / "column_eps_supervised.yaml")
    raise ValueError(f"unknown variant {variant!r}; known: {', '.join(VARIANTS)}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenario", default=str(paths.config_dir() / "scenarios" / "step_steer.yaml"))
    parser.add_argument("--variant", choices=VARIANTS, action="append", help="default: all of them")
    parser.add_argument("--repeat", type=int, default=7, help="runs per variant (default: %(default)s)")
    parser.add_argument("--save", metavar="DIR", help="write each variant's trajectory to DIR/<variant>.npz")
    args = parser.parse_args(argv)
    base = load_scenario(args.scenario)
    chosen = args.variant or VARIANTS
    paired = "default" in chosen
    print(f"{'variant':<10} {'steps':>6} {'first us/step':>14} {'best us/step':>13} {'median us/step':>15} "
          f"{'best RTF':>9} {'median RTF':>11}" + (f" {'/ default':>10}" if paired else ""))
    scenarios = {variant: make_variant(base, variant) for variant in chosen}
    walls: dict[str, list[float]] = {variant: [] for variant in chosen}
    last = {}
    for _ in range(max(1, args.repeat)):          # interleaved: each round runs every variant once
        for variant in chosen:
            last[variant] = BatchEngine(scenarios[variant]).run()
            walls[variant].append(last[variant].wall_time_s)
    for variant in chosen:
        scenario, traj, walls_of = scenarios[variant], last[variant], walls[variant]
        steps = len(traj.time) - 1
        sim_time = steps * scenario.timing.dt
        best, median = min(walls_of), statistics.median(walls_of)
        # the median over the rounds of this variant's time over the default's in the same round: the
        # machine's drift (+-25 %) moves both runs of a round alike, so this ratio scatters far less
        ratio = statistics.median(v / d for v, d in zip(walls_of, walls["default"])) if paired else None
        print(f"{variant:<10} {steps:>6} {walls_of[0] / steps * 1e6:>14.2f} {best / steps * 1e6:>13.2f} "
              f"{median / steps * 1e6:>15.2f} {sim_time / best:>8.0f}x {sim_time / median:>10.0f}x"
              + (f" {ratio:>10.3f}" if paired else ""))
        if args.save:
            os.makedirs(args.save, exist_ok=True)
            traj.save(os.path.join(args.save, f"{variant}.npz"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
