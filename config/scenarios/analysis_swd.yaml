# FMVSS 126 sine with dwell at 80 km/h, 0.7 Hz, 500 ms dwell; amplitude 1.2 rad of handwheel angle
# (about 3A, A = 0.39 rad being this car's handwheel angle at 0.3 g), brush tyres so that the tyres
# saturate as in the real test. (At 1.6 rad this car spins: YRR(1 s) ~ 74 %.)
format: eps_sim/scenario/1
name: analysis_swd
description: "FMVSS 126 sine with dwell, 80 km/h, 1.2 rad, seed-000 car, 3-DOF nonlinear brush tyres"
vehicle: vehicles/seed000_luo2020.yaml
controller: controllers/column_eps_default.yaml
model: {dof: roll3dof, linear: false, tyre_model: brush}
timing: {dt: 0.001, duration: 5.5}
driver:
  mode: angle
  speed: {type: constant, value: {value: 22.222, unit: m/s, note: "80 km/h (FMVSS 126)"}}
  manoeuvre:
    type: sine_with_dwell
    amplitude: {value: 1.2, unit: rad}
    direction: left
    start_time: {value: 1.0, unit: s}
lockstep: {timeout: 10.0, on_timeout: error}
