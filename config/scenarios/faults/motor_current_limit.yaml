# A 0.7 Hz weave at 80 km/h whose current peaks are clipped at 5 A from 1 s (an over-current protection).
#   eps-sim faults config/scenarios/faults/motor_current_limit.yaml --out out/motor_current_limit
format: eps_sim/scenario/1
name: motor_current_limit
description: "Weave, 80 km/h, 0.4 rad at 0.7 Hz; motor current limited to 5 A from 1 s"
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
    type: sine
    amplitude: {value: 0.4, unit: rad, note: "handwheel; about 4 m/s^2 peaks"}
    frequency: {value: 0.7, unit: Hz, note: "a lane-change-like weave"}
faults:
  - type: motor_current_limit
    start: {time: 1.0}
    limit: {value: 5.0, unit: A}
lockstep: {timeout: 10.0, on_timeout: error}
