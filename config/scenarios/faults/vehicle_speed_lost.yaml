# A steady turn at 80 km/h whose vehicle-speed signal is lost at 2 s (it reads 0 m/s): the EPS
# schedules its assist for parking, the handwheel goes light and the robot's torque falls.
#   eps-sim faults config/scenarios/faults/vehicle_speed_lost.yaml --out out/vehicle_speed_lost
format: eps_sim/scenario/1
name: vehicle_speed_lost
description: "Steady turn, 80 km/h; vehicle-speed signal lost (0 m/s) at 2 s"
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
  - type: vehicle_speed_lost
    start: {time: 2.0}
lockstep: {timeout: 10.0, on_timeout: error}
