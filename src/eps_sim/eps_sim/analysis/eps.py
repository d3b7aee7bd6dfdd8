"""EPS metrics: assist share, torsion-bar torque vs lateral acceleration, motor current.

* assist share = T_assist / (T_assist + T_tb): the part of the column load the motor carries
  (T_assist = the assist torque at the column, 'controller.assist_torque' or else the plant's
  G_a·K_a·i 'plant.assist_torque_column'; T_tb = the torsion-bar torque K_s(θ_h − θ_c)).
  Reported at the peak column load, as the mean over the samples where the load is at least
  20 % of its peak, and (steady runs) over the steady window;
* torsion-bar torque gradient vs a_y: least-squares slope over |a_y| <= 4 m/s² (the ISO 4138
  steering-wheel torque gradient, measured at the torque sensor), N·m/(m/s²) and N·m/g, and for
  steady runs the ratio of the steady values;
* motor current: max |i| (and when), RMS over the run.
"""
from __future__ import annotations

from typing import Any, Optional

import numpy as np

from ._numeric import line_fit, tail_mean
from .errors import AnalysisError
from .signals import RunSignals
from .steady_state import _gravity

LOAD_FRACTION = 0.2
AY_LINEAR_MPS2 = 4.0


def assist_share(assist: np.ndarray, torsion: np.ndarray) -> dict[str, Optional[float]]:
    """Assist share at the peak load and its mean where |load| >= 20 % of the peak."""
    load = assist + torsion
    peak = float(np.max(np.abs(load)))
    if peak <= 0.0:
        return {"assist_share_at_peak_load": None, "assist_share_mean": None}
    k = int(np.argmax(np.abs(load)))
    m = np.abs(load) >= LOAD_FRACTION * peak
    return {"assist_share_at_peak_load": float(assist[k] / load[k]),
            "assist_share_mean": float(np.mean(assist[m] / load[m]))}


def eps_metrics(run: RunSignals, steady_window_s: Optional[float] = None, fit_gradient: bool = True) -> dict[str, Any]:
    """EPS values of the run (keys with units); ``steady_window_s`` adds the steady-state ones.

    ``fit_gradient``: fit the torsion-bar torque against a_y over the whole run -- meaningful for
    quasi-steady runs (ramp, weave), not for a step, whose fast rise is all column dynamics.
    """
    t = run.time
    torsion, current = run.require("plant.torsion_bar_torque", "plant.motor_current", purpose="the EPS metrics")
    assist_name = run.first("controller.assist_torque", "plant.assist_torque_column")
    if assist_name is None:
        run.require("controller.assist_torque", purpose="the EPS assist share")
    assist = run.signals[assist_name]
    out: dict[str, Any] = {"assist_signal": assist_name}
    out.update(assist_share(assist, torsion))
    out["torsion_bar_torque_max_abs_Nm"] = float(np.max(np.abs(torsion)))
    out["assist_torque_max_abs_Nm"] = float(np.max(np.abs(assist)))
    if "plant.handwheel_torque" in run:
        out["handwheel_torque_max_abs_Nm"] = float(np.max(np.abs(run.signals["plant.handwheel_torque"])))
    k = int(np.argmax(np.abs(current)))
    out["motor_current_max_abs_A"] = float(abs(current[k]))
    out["motor_current_max_time_s"] = float(t[k])
    out["motor_current_rms_A"] = float(np.sqrt(np.mean(current ** 2)))
    if "vehicle.a_y" in run:
        a_y = run.signals["vehicle.a_y"]
        g = _gravity(run)
        m = np.abs(a_y) <= AY_LINEAR_MPS2
        if fit_gradient:
            try:
                fit = line_fit(a_y[m], torsion[m], "torsion-bar torque vs a_y")
                out["torsion_bar_torque_gradient_Nm_per_mps2"] = fit.slope
                out["torsion_bar_torque_gradient_Nm_per_g"] = fit.slope * g
                out["torsion_bar_torque_gradient_r2"] = fit.r2
            except AnalysisError:
                out["torsion_bar_torque_gradient_Nm_per_mps2"] = None
        if steady_window_s is not None:
            ay_ss = tail_mean(t, a_y, steady_window_s)
            tb_ss = tail_mean(t, torsion, steady_window_s)
            as_ss = tail_mean(t, assist, steady_window_s)
            out["steady_torsion_bar_torque_Nm"] = tb_ss
            out["steady_assist_torque_Nm"] = as_ss
            out["steady_assist_share"] = as_ss / (as_ss + tb_ss) if (as_ss + tb_ss) != 0.0 else None
            out["steady_torsion_bar_torque_per_ay_Nm_per_mps2"] = tb_ss / ay_ss if ay_ss != 0.0 else None
    return out
