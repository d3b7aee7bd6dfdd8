# A steady turn at 80 km/h whose torque sensor gains 0.3 N*m (1 sigma) of white noise from 2 s,
# seeded: the same noise every run.
#   eps-sim faults config/scenarios/faults/torque_sensor_noise.yaml --out out/torque_sensor_noise
format: eps_sim/scenario/1
name: torque_sensor_noise
description: "Steady turn, 80 km/h; torque-sensor white noise 0.3 N*m rms from 2 s"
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
  - type: torque_sensor_noise
    start: {time: 2.0}
    std: 0.3
    seed: 7
lockstep: {timeout: 10.0, on_timeout: error}
