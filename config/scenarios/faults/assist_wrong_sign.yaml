# The steady 80 km/h turn with the motor pushing the wrong way for 0.2 s from 2 s (a runaway that the
# supervision would have to cut): the steering robot holds the angle, the torsion bar takes twice the load.
#   eps-sim faults config/scenarios/faults/assist_wrong_sign.yaml --out out/assist_wrong_sign
format: eps_sim/scenario/1
name: assist_wrong_sign
description: "Steady turn, 80 km/h; assist of the wrong sign for 0.2 s at 2 s"
vehicle: vehicles/seed000_luo2020.yaml       # relative to this file or to config/
controller: controllers/column_eps_default.yaml
model: {dof: roll3dof, linear: true}
timing:
  dt: {value: 0.001, unit: s, source: "lockstep default (1 kHz)"}
  duration: {value: 4.0, unit: s}
driver:
  mode: angle
  speed: {type: constant, value: {value: 22.222, unit: m/s, note: "80 km/h"}}
  manoeuvre:
    type: constant
    value: {value: 0.4, unit: rad, note: "handwheel; about 4 m/s^2 (as the default step steer)"}
initial: {steady_state: true}
faults:
  - type: assist_wrong_sign
    start: {time: 2.0}
    duration: {value: 0.2, unit: s}
lockstep: {timeout: 10.0, on_timeout: error}
