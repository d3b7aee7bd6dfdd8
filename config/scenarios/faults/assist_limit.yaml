# The steady 80 km/h turn with the power stage derated to half its current from 2 s (a limp mode).
#   eps-sim faults config/scenarios/faults/assist_limit.yaml --out out/assist_limit
format: eps_sim/scenario/1
name: assist_limit
description: "Steady turn, 80 km/h; assist limited to 50 % from 2 s"
vehicle: vehicles/seed000_luo2020.yaml       # relative to this file or to config/
controller: controllers/column_eps_default.yaml
model: {dof: roll3dof, linear: true}
timing:
  dt: {value: 0.001, unit: s, source: "lockstep default (1 kHz)"}
  duration: {value: 5.0, unit: s}
driver:
  mode: angle
  speed: {type: constant, value: {value: 22.222, unit: m/s, note: "80 km/h"}}
  manoeuvre:
    type: constant
    value: {value: 0.4, unit: rad, note: "handwheel; about 4 m/s^2 (as the default step steer)"}
initial: {steady_state: true}
faults:
  - type: assist_limit
    start: {time: 2.0}
    fraction: 0.5
lockstep: {timeout: 10.0, on_timeout: error}
