# Known answer, manoeuvre 1 of 3: an ISO 7401 step steer at 80 km/h (the nominal car; the recorded
# one has the values of ../known_answer_recordings.yaml `car:`).
format: eps_sim/scenario/1
name: known_answer_step
description: "Step steer 0.3 rad at 80 km/h, 15 s, seed-000 car, 3-DOF linear"
vehicle: vehicles/seed000_luo2020.yaml
controller: controllers/column_eps_default.yaml
model: {dof: roll3dof, linear: true}
timing: {dt: 0.001, duration: 15.0}
driver:
  mode: angle
  speed: {type: constant, value: {value: 22.222, unit: m/s, note: "80 km/h"}}
  manoeuvre:
    type: step
    amplitude: {value: 0.3, unit: rad}
    start_time: {value: 1.0, unit: s}
    rise_time: {value: 0.15, unit: s}
