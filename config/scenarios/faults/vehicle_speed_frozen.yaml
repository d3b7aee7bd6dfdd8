# A turn while the car speeds up from 54 to 108 km/h whose vehicle-speed signal freezes at 1 s
# (20 m/s): the EPS keeps the assist of 20 m/s as the car goes faster, the handwheel stays too light.
#   eps-sim faults config/scenarios/faults/vehicle_speed_frozen.yaml --out out/vehicle_speed_frozen
format: eps_sim/scenario/1
name: vehicle_speed_frozen
description: "Accelerating turn 15 -> 30 m/s; vehicle-speed signal frozen from 1 s"
vehicle: vehicles/seed000_luo2020.yaml       # relative to this file or to config/
controller: controllers/column_eps_default.yaml
model: {dof: roll3dof, linear: true}
timing:
  dt: {value: 0.001, unit: s, source: "lockstep default (1 kHz)"}
  duration: {value: 5.0, unit: s}
driver:
  mode: angle
  speed:
    type: table
    time: {value: [0.0, 5.0], unit: s}
    speed: {value: [15.0, 30.0], unit: m/s, note: "54 to 108 km/h"}
  manoeuvre:
    type: constant
    value: {value: 0.4, unit: rad, note: "handwheel; about 4 m/s^2 (as the default step steer)"}
faults:
  - type: vehicle_speed_frozen
    start: {time: 1.0}
lockstep: {timeout: 10.0, on_timeout: error}
