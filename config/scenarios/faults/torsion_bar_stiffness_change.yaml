# The weave with the torsion bar at half its stiffness from 1 s (a cracked bar): more twist for
# the same torque, a softer, slower handwheel.
#   eps-sim faults config/scenarios/faults/torsion_bar_stiffness_change.yaml --out out/torsion_bar_stiffness_change
format: eps_sim/scenario/1
name: torsion_bar_stiffness_change
description: "Weave, 80 km/h; torsion-bar stiffness halved from 1 s"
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
  - type: torsion_bar_stiffness_change
    start: {time: 1.0}
    fraction: 0.5
lockstep: {timeout: 10.0, on_timeout: error}
