# A steady turn at 80 km/h whose torque-sensor signal is lost for 0.5 s at 2 s (it reads 0):
# the assist drops out and comes back.
#   eps-sim faults config/scenarios/faults/torque_sensor_dropout.yaml --out out/torque_sensor_dropout
format: eps_sim/scenario/1
name: torque_sensor_dropout
description: "Steady turn, 80 km/h; torque-sensor signal lost (0 N*m) for 0.5 s at 2 s"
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
  - type: torque_sensor_dropout
    start: {time: 2.0}
    duration: 0.5
lockstep: {timeout: 10.0, on_timeout: error}
