# The steady 80 km/h turn of assist_loss.yaml, but the assist is ramped out over 0.5 s from 2 s, as an EPS
# does when it goes to its safe state: the handwheel torque rises to the manual value over the ramp.
#   eps-sim faults config/scenarios/faults/assist_ramp_down.yaml --out out/assist_ramp_down
format: eps_sim/scenario/1
name: assist_ramp_down
description: "Steady turn, 80 km/h; assist ramped out over 0.5 s from 2 s"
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
  - type: assist_ramp_down
    start: {time: 2.0}
    ramp_time: {value: 0.5, unit: s}
lockstep: {timeout: 10.0, on_timeout: error}
