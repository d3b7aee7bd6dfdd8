# A steady turn at 80 km/h whose front tyres lose 30 % of their cornering stiffness at 2 s (a
# tyre losing pressure): more front slip, the car runs wide, the rack load changes.
#   eps-sim faults config/scenarios/faults/cornering_stiffness_drop.yaml --out out/cornering_stiffness_drop
format: eps_sim/scenario/1
name: cornering_stiffness_drop
description: "Steady turn, 80 km/h; front cornering stiffness to 70 % at 2 s"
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
  - type: cornering_stiffness_drop
    start: {time: 2.0}
    axle: front
    fraction: 0.7
lockstep: {timeout: 10.0, on_timeout: error}
