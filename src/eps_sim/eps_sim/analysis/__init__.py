"""Analysis of recorded runs: bags (or batch trajectories) -> standard metrics and plots.

* :func:`load_signals` (:mod:`.signals`) -- a bag or trajectory.npz as named float64 arrays with
  the batch Trajectory's names ('vehicle.r', 'plant.theta_h', ...), on the step time base;
* metric modules: :mod:`.step` (ISO 7401 step), :mod:`.frequency` (ISO 7401 frequency
  response), :mod:`.steady_state` (ISO 4138), :mod:`.weave` (ISO 13674-1), :mod:`.swd`
  (FMVSS 126), :mod:`.eps` (assist share, torque gradient, motor current);
* :func:`analyze` (:mod:`.analyze`) -- metrics.json + PNGs; :func:`.cli.add_analyze_parser`
  (:mod:`.cli`) -- ``eps-sim analyze BAG --out DIR``.

ROS-free: bags are read with :mod:`eps_sim.bag` (rosbags), never rclpy.
"""
from .analyze import analyze, compute_metrics  # noqa: F401
from .errors import AnalysisError  # noqa: F401
from .manoeuvre import ManoeuvreInfo, manoeuvre_info  # noqa: F401
from .signals import RunSignals, load_signals  # noqa: F401
