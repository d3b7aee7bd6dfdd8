# The shipped assist-loss turn (faults/assist_loss.yaml: 80 km/h, 0.4 rad, assist lost at 2 s) with
# the supervised default controller: its current-tracking monitor trips 10 ms after the loss and the
# assist is ramped out over 0.2 s (the safe state at 2.21 s).
#   eps-sim faults config/scenarios/supervised_assist_loss.yaml --out out/supervised
format: eps_sim/scenario/1
name: supervised_assist_loss
description: "Steady turn, 80 km/h; assist lost at 2 s; the supervised controller reaches its safe state"
vehicle: vehicles/seed000_luo2020.yaml
controller: controllers/column_eps_supervised.yaml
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
