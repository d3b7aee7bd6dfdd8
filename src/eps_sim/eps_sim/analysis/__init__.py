"""Analysis of recorded runs: bags (or batch trajectories) -> standard metrics and plots.

* :func:`load_signals` (:mod:`.signals`) -- a bag or trajectory.npz as named float64 arrays with
  the batch Trajectory's names ('vehicle.r', 'plant.theta_h', ...), on the step time base;
* metric modules: :mod:`.step` (ISO 7401 step), :mod:`.frequency` (ISO 7401 frequency
  response), :mod:`.steady_state` (ISO 4138), :mod:`.weave` (ISO 13674-1), :mod:`.swd`
  (FMVSS 126), :mod:`.eps` (assist share, torque gradient, motor current);
* :func:`analyze` (:mod:`.metrics`) -- metrics.json + PNGs; :func:`.cli.add_analyze_parser`
  (:mod:`.cli`) -- ``eps-sim analyze BAG --out DIR``.

ROS-free: bags are read with :mod:`eps_sim.bag` (rosbags), never rclpy.
"""
from importlib import import_module

#: the package's API, imported on first use: the metric modules pull in numpy, matplotlib and
#: scipy, which eps-sim's argument parser (it imports eps_sim.analysis.cli) must not pay
_API = {"analyze": ".metrics", "compute_metrics": ".metrics", "AnalysisError": ".errors",
        "ManoeuvreInfo": ".manoeuvre", "manoeuvre_info": ".manoeuvre",
        "RunSignals": ".signals", "load_signals": ".signals"}
__all__ = list(_API)


def __getattr__(name: str):
    if name in _API:
        return getattr(import_module(_API[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
