# ISO 13674-1 on-centre weave: 0.2 Hz sine of the steering-wheel angle at 100 km/h, amplitude for
# about 2 m/s^2 peak lateral acceleration, three periods after a 1 s straight run.
format: eps_sim/scenario/1
name: analysis_weave
description: "ISO 13674-1 weave, 100 km/h, 0.2 Hz, about 2 m/s^2, seed-000 car, 3-DOF linear"
vehicle: vehicles/seed000_luo2020.yaml
controller: controllers/column_eps_default.yaml
model: {dof: roll3dof, linear: true}
timing: {dt: 0.001, duration: 16.0}
driver:
  mode: angle
  speed: {type: constant, value: {value: 27.778, unit: m/s, note: "100 km/h (ISO 13674-1)"}}
  manoeuvre:
    type: weave
    amplitude: {value: 0.2, unit: rad}
    frequency: {value: 0.2, unit: Hz}
    start_time: {value: 1.0, unit: s}
    cycles: 3
lockstep: {timeout: 10.0, on_timeout: error}
