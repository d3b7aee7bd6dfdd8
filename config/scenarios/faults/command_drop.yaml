# The weave with 30 % of the motor-command frames lost from 1 s (a lossy bus; the power stage holds the
# last command it got). The losses are the same in every run of this seed.
#   eps-sim faults config/scenarios/faults/command_drop.yaml --out out/command_drop
format: eps_sim/scenario/1
name: command_drop
description: "Weave, 80 km/h; 30 % of the motor-command frames lost from 1 s (seed 1)"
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
  - type: command_drop
    start: {time: 1.0}
    probability: 0.3
    seed: 1
lockstep: {timeout: 10.0, on_timeout: error}
