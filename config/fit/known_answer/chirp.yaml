# Known answer, manoeuvre 2 of 3: a swept sine 0.1-3 Hz at 80 km/h (ISO 7401 frequency response).
format: eps_sim/scenario/1
name: known_answer_chirp
description: "Swept sine 0.1-3 Hz, 0.1 rad, 80 km/h, 30 s, seed-000 car, 3-DOF linear"
vehicle: vehicles/seed000_luo2020.yaml
controller: controllers/column_eps_default.yaml
model: {dof: roll3dof, linear: true}
timing: {dt: 0.001, duration: 30.0}
driver:
  mode: angle
  speed: {type: constant, value: {value: 22.222, unit: m/s, note: "80 km/h"}}
  manoeuvre:
    type: chirp
    amplitude: {value: 0.1, unit: rad}
    start_frequency: {value: 0.1, unit: Hz}
    end_frequency: {value: 3.0, unit: Hz}
    sweep_duration: {value: 27.0, unit: s}
    start_time: {value: 1.0, unit: s}
    sweep: logarithmic
