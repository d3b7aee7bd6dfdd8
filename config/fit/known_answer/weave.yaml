# Known answer, manoeuvre 3 of 3: an ISO 13674-1 on-centre weave, 0.2 Hz at 100 km/h.
format: eps_sim/scenario/1
name: known_answer_weave
description: "On-centre weave 0.2 Hz, 0.15 rad, 100 km/h, 15 s, seed-000 car, 3-DOF linear"
vehicle: vehicles/seed000_luo2020.yaml
controller: controllers/column_eps_default.yaml
model: {dof: roll3dof, linear: true}
timing: {dt: 0.001, duration: 15.0}
driver:
  mode: angle
  speed: {type: constant, value: {value: 27.778, unit: m/s, note: "100 km/h (ISO 13674-1)"}}
  manoeuvre:
    type: weave
    amplitude: {value: 0.15, unit: rad}
    frequency: {value: 0.2, unit: Hz}
    start_time: {value: 1.0, unit: s}
    cycles: 2
