# A steady turn at 80 km/h (about 4 m/s^2) that loses the assist at 2 s: the power stage delivers no
# current from then on (eps_sim.faults, assist_loss). In angle mode the steering robot holds the
# handwheel, so the torsion bar takes the whole rack load: the handwheel torque rises to the manual
# value (the torque of the same turn with controller: none), the yaw rate hardly changes.
#   eps-sim batch config/scenarios/faults/assist_loss.yaml --out out/assist_loss
format: eps_sim/scenario/1
name: assist_loss
description: "Steady turn, 80 km/h, 0.4 rad handwheel; total loss of assist at 2 s (permanent)"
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
  - type: assist_loss
    start: {time: 2.0}
lockstep: {timeout: 10.0, on_timeout: error}
