# A steady turn at 80 km/h whose power stage's thermal protection engages at 2 s with the winding at
# 140 degC (a motor hot from parking): the first-order winding model (R_th 0.8 K/W, C_th 250 J/K)
# derates the current linearly from 110 degC to 30 % at 150 degC, so about half the assist is left.
#   eps-sim faults config/scenarios/faults/thermal_derating.yaml --out out/thermal_derating
format: eps_sim/scenario/1
name: thermal_derating
description: "Steady turn, 80 km/h; the power stage derates a 140 degC motor from 2 s"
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
  - type: thermal_derating
    start: {time: 2.0}
    thermal_resistance: {value: 0.8, unit: K/W, chosen: true, source: chosen, note: "as config/controllers/column_eps_supervised.yaml's estimate"}
    thermal_capacitance: {value: 250.0, unit: J/K, chosen: true, source: chosen, note: "as the supervision's estimate (tau = 200 s)"}
    ambient_temperature: {value: 25.0, unit: degC, chosen: true, source: chosen, note: "as the supervision's estimate"}
    initial_temperature: {value: 140.0, unit: degC, chosen: true, source: chosen, note: "hot from parking"}
    derating_start: {value: 110.0, unit: degC, chosen: true, source: chosen, note: "as the supervision's estimate"}
    derating_end: {value: 150.0, unit: degC, chosen: true, source: chosen, note: "as the supervision's estimate: below class-F insulation (155 degC)"}
    minimum_fraction: {value: 0.3, unit: "1", chosen: true, source: chosen, note: "limp assist: 30 % of the law's"}
lockstep: {timeout: 10.0, on_timeout: error}
