# Seed 000 Fig. 1: steady-state yaw-rate gain r/delta vs speed, from one run: a constant handwheel
# angle (a small step at 0.1 s) and a stepped speed table: 1 s ramps between plateaus of 8 s,
# whose last 0.5 s give one steady point each (ISO 4138 constant steer angle, stepped speed).
# dt = 10 ms: the linear models are discretised exactly (ZOH), so a steady state does not depend
# on dt, and the run is 10x shorter in steps. 8 s plateaus settle to < 3e-4 even at 100 m/s.
format: eps_sim/scenario/1
name: seed000_yaw_gain_sweep
description: "Seed 000 Fig. 1: yaw-rate gain vs speed, 2-DOF linear bicycle, constant steer, stepped speed 5-100 m/s"
vehicle: vehicles/seed000_luo2020.yaml
controller: controllers/column_eps_default.yaml
model: {dof: bicycle, linear: true}
timing: {dt: 0.01, duration: 89.0}
driver:
  mode: angle
  speed:
    type: table
    time: {value: [0, 8, 9, 17, 18, 26, 27, 35, 36, 44, 45, 53, 54, 62, 63, 71, 72, 80, 81, 89], unit: s}
    speed: {value: [5, 5, 10, 10, 20, 20, 30, 30, 40, 40, 50, 50, 55.9017, 55.9017, 65, 65, 80, 80, 100, 100],
            unit: m/s, note: "55.9017 m/s = sqrt(l/k_us), the peak of eq. 20"}
  manoeuvre:
    type: step
    amplitude: {value: 0.1, unit: rad, note: "handwheel; small, so that a_y stays moderate at every speed"}
    start_time: {value: 0.1, unit: s}
    rise_time: {value: 0.15, unit: s}
lockstep: {timeout: 10.0, on_timeout: error}
