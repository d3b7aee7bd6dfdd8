# A steady turn at 80 km/h whose torque sensor reads half the torque from 2 s (a gain error): the
# assist falls, the handwheel torque rises.
#   eps-sim faults config/scenarios/faults/torque_sensor_gain.yaml --out out/torque_sensor_gain
format: eps_sim/scenario/1
name: torque_sensor_gain
description: "Steady turn, 80 km/h; torque-sensor gain 0.5 from 2 s"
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
  - type: torque_sensor_gain
    start: {time: 2.0}
    gain: 0.5
lockstep: {timeout: 10.0, on_timeout: error}
