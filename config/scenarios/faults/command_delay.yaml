# The weave with the motor command arriving 20 ms late from 1 s (an overloaded bus).
#   eps-sim faults config/scenarios/faults/command_delay.yaml --out out/command_delay
format: eps_sim/scenario/1
name: command_delay
description: "Weave, 80 km/h; motor command delayed 20 steps (20 ms) from 1 s"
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
  - type: command_delay
    start: {time: 1.0}
    steps: 20
lockstep: {timeout: 10.0, on_timeout: error}
