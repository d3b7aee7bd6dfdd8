# A steady turn at 80 km/h whose assist motor loses a phase at 2 s: the mean torque per ampere
# drops to 60 % (the motor's torque and back-EMF constants times 0.6), so the assist falls and the
# steering robot's handwheel torque rises.
#   eps-sim faults config/scenarios/faults/motor_open_phase.yaml --out out/motor_open_phase
format: eps_sim/scenario/1
name: motor_open_phase
description: "Steady turn, 80 km/h; assist motor open phase (60 % torque constant) at 2 s"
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
  - type: motor_open_phase
    start: {time: 2.0}
    torque_fraction: 0.6
lockstep: {timeout: 10.0, on_timeout: error}
