# A steady turn at 80 km/h whose torque sensor reads 1 N*m too much from 2 s: the controller
# assists against a torque the driver does not apply, and the robot's handwheel torque falls by the
# offset's share.
#   eps-sim faults config/scenarios/faults/torque_sensor_offset.yaml --out out/torque_sensor_offset
format: eps_sim/scenario/1
name: torque_sensor_offset
description: "Steady turn, 80 km/h; torque-sensor offset +1 N*m from 2 s"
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
  - type: torque_sensor_offset
    start: {time: 2.0}
    offset: 1.0
lockstep: {timeout: 10.0, on_timeout: error}
