"""``eps-sim analyze RUN --out DIR``: hook into eps_sim/cli.py with :func:`add_analyze_parser`.

    from eps_sim.analysis.cli import add_analyze_parser
    add_analyze_parser(sub)          # sub = parser.add_subparsers(...)

Exit status 0 on success; 2 with a one-line message (no traceback) when the input is not a
bag, is truncated or empty, lacks the topics the metrics need, or cannot be analysed.
Standalone (before it is wired into ``eps-sim``): ``python -m eps_sim.analysis.cli BAG --out DIR``.
"""
from __future__ import annotations

import argparse
import sys

from ..bag.errors import BagError
from ..params.errors import ParameterError
from .errors import AnalysisError
from .manoeuvre import MANOEUVRE_CHOICES


def _summary(doc: dict) -> str:
    lines = [f"{doc['scenario']}: {doc['manoeuvre']} ({doc['standard']}), {doc['steps']} steps of "
             f"{doc['dt_s'] * 1e3:g} ms"]
    for family, values in doc["metrics"].items():
        if family == "faults":
            for f in values["faults"]:
                name = f"{f['fault']} {f['type'] or 'fault'}"
                if not f["started"]:
                    lines.append(f"  faults: {name}: not started")
                    continue
                line = f"  faults: {name} from {f['start_s']:g} s" + ("" if f["end_s"] is None else
                                                                      f" to {f['end_s']:g} s")
                if "handwheel_torque_step_Nm" in f:      # (a recording without the handwheel torque: the span only)
                    line += (f": handwheel torque step {f['handwheel_torque_step_Nm']:.3f} N*m (rate up to "
                             f"{f['handwheel_torque_rate_max_Nm_s']:.1f} N*m/s) against "
                             f"{f['handwheel_torque_step_against']}")
                if "deviations" in f:
                    last = f["deviations"][-1]
                    line += (f"; within {last['window_s']:g} s: yaw rate {last['yaw_rate_deg_s']:.3f} deg/s, "
                             f"lateral position {last['lateral_position_m']:.3f} m off it; "
                             f"{f['controllability']['class']} ({f['controllability']['criterion']})")
                if f.get("time_to_safe_state_s") is not None:
                    line += f"; safe state {f['time_to_safe_state_s'] * 1000:.0f} ms after the start"
                lines.append(line)
            continue
        if family == "steering_limits":
            lines.append(f"  {family}: " + ("PASS" if values["passed"] else "FAIL") + "; " + "; ".join(
                (f"{k} {v['value']:.3g} {v['unit']} (limit {v['limit']:g}, {v['source']}): "
                 + ("pass" if v["passed"] else "FAIL")) if v.get("checked", True) else f"{k}: not checked ({v['why']})"
                for k, v in values.items() if isinstance(v, dict)))
            continue
        flat = [f"{k}={v}" for k, v in values.items() if isinstance(v, bool)]     # verdicts first
        flat += [f"{k}={v['deg_per_g']:.4g} deg/g" for k, v in values.items()
                 if isinstance(v, dict) and isinstance(v.get("deg_per_g"), float)][:3]        # ISO 4138 gradients
        flat += [f"{k}={v:.4g}" for k, v in values.items() if isinstance(v, float)][:6]
        if values.get("first_cone_down"):
            down = values["first_cone_down"]
            flat.append(f"first cone down: section {down['section']}, {down['side']}, t={down['time_s']:.3f} s")
        flat += [f"{k}: {len(v)}" for k, v in values.items() if isinstance(v, list) and k == "points"]
        lines.append(f"  {family}: " + ", ".join(flat))
    return "\n".join(lines)


def cmd_analyze(args: argparse.Namespace) -> int:
    from .metrics import analyze
    if args.controllability is not None and args.fault_free is None:
        print("eps-sim analyze: error: --controllability classes the deviations from the fault-free run: "
              "give --fault-free RUN too", file=sys.stderr)
        return 2
    try:
        doc = analyze(args.run, args.out, manoeuvre=args.manoeuvre, scenario=args.scenario,
                      make_plots=not args.no_plots, steering_limits=args.steering_limits,
                      fault_free=args.fault_free, controllability=args.controllability)
    except (AnalysisError, BagError, ParameterError) as exc:
        message = " ".join(str(exc).split())
        print(f"eps-sim analyze: error: {message}", file=sys.stderr)
        return 2
    gaps = doc.get("interpolated_samples") or {}
    if gaps:        # a recovered bag, a foreign one with lost samples: its metrics rest on filled-in steps
        worst = max(gaps, key=gaps.get)
        print(f"eps-sim analyze: warning: {len(gaps)} signal(s) lack steps of the run ({worst}: {gaps[worst]} of "
              f"{doc['steps'] + 1}), filled in linearly; the metrics use them (metrics.json: interpolated_samples)",
              file=sys.stderr)
    print(_summary(doc))
    print(f"-> {args.out}/metrics.json" + (f" and {len(doc['plots'])} plot(s)" if doc["plots"] else ""))
    return 0


def add_analyze_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``analyze``; returns its parser."""
    p = subparsers.add_parser("analyze", help="metrics (JSON) and plots (PNG) of a recorded run",
                              description="Analyse a bag the recorder wrote (or a batch trajectory.npz): "
                                          "ISO 7401 step / frequency response, ISO 4138, ISO 13674-1, "
                                          "FMVSS 126 and EPS metrics, chosen by the run's manoeuvre.")
    p.add_argument("run", metavar="BAG", help="bag directory (or its .mcap file, or a trajectory.npz)")
    p.add_argument("--out", required=True, help="output directory for metrics.json and the PNGs")
    p.add_argument("--manoeuvre", choices=MANOEUVRE_CHOICES, default=None,
                   help="analyse as this manoeuvre type (default: the run's scenario says)")
    p.add_argument("--scenario", default=None, help="scenario YAML to use instead of the one the run carries")
    p.add_argument("--no-plots", action="store_true", help="write metrics.json only")
    p.add_argument("--steering-limits", action="store_true",
                   help="also the verdicts of the limits on automated steering: lateral acceleration, jerk, "
                        "override effort (ISO 11270, UN R79)")
    p.add_argument("--fault-free", metavar="RUN", default=None,
                   help="the same scenario's run without its faults (bag or trajectory.npz): each fault's "
                        "deviations from it and its controllability class, as eps-sim faults")
    p.add_argument("--controllability", metavar="FILE", default=None,
                   help="with --fault-free: the criterion of the classes (default: "
                        "config/controllability/lane_margin.yaml)")
    p.set_defaults(func=cmd_analyze)
    return p


def main(argv: list[str] | None = None) -> int:
    """``python -m eps_sim.analysis.cli BAG --out DIR``: the analyze command on its own."""
    parser = argparse.ArgumentParser(prog="eps-sim")
    add_analyze_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["analyze", *(sys.argv[1:] if argv is None else argv)])
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
