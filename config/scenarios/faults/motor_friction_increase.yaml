# The weave with 0.1 N*m more Coulomb friction at the assist motor's shaft from 1 s (a bearing
# failing): reflected through the reduction gear it is G_a times that on the column.
#   eps-sim faults config/scenarios/faults/motor_friction_increase.yaml --out out/motor_friction_increase
format: eps_sim/scenario/1
name: motor_friction_increase
description: "Weave, 80 km/h; motor-shaft Coulomb friction +0.1 N*m from 1 s"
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
  - type: motor_friction_increase
    start: {time: 1.0}
    friction: 0.1
lockstep: {timeout: 10.0, on_timeout: error}
