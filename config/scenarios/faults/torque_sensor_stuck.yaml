# The weave whose torque sensor freezes at 1 s: the controller goes on assisting the torque of
# that instant while the driver weaves.
#   eps-sim faults config/scenarios/faults/torque_sensor_stuck.yaml --out out/torque_sensor_stuck
format: eps_sim/scenario/1
name: torque_sensor_stuck
description: "Weave, 80 km/h; torque sensor stuck at its last reading from 1 s"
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
  - type: torque_sensor_stuck
    start: {time: 1.0}
lockstep: {timeout: 10.0, on_timeout: error}
