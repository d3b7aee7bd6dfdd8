# ISO 7401 frequency response: a swept sine of the steering-wheel angle, 0.1 -> 3 Hz in 24 s,
# small amplitude (linear range, about 1 m/s^2 at low frequency), then 4 s to come to rest.
format: eps_sim/scenario/1
name: analysis_chirp
description: "ISO 7401 swept-sine steer, 80 km/h, 0.1-3 Hz, 0.1 rad handwheel, seed-000 car, 3-DOF linear"
vehicle: vehicles/seed000_luo2020.yaml
controller: controllers/column_eps_default.yaml
model: {dof: roll3dof, linear: true}
timing: {dt: 0.001, duration: 30.0}
driver:
  mode: angle
  speed: {type: constant, value: {value: 22.222, unit: m/s, note: "80 km/h, ISO 7401 test speed"}}
  manoeuvre:
    type: chirp
    amplitude: {value: 0.1, unit: rad}
    start_frequency: {value: 0.1, unit: Hz}
    end_frequency: {value: 3.0, unit: Hz}
    sweep_duration: {value: 24.0, unit: s}
    start_time: {value: 1.0, unit: s}
    sweep: logarithmic
lockstep: {timeout: 10.0, on_timeout: error}
