# ISO 4138 steer-angle ramp (quasi-steady): the slowly_increasing shape of FMVSS 126 at 80 km/h, but at
# 0.1 rad/s (5.7 deg/s, slower than FMVSS's 13.5 deg/s, so that the roll mode has settled), up to
# 0.7 rad of handwheel angle (about 6 m/s^2 on the 3-DOF linear car).
format: eps_sim/scenario/1
name: analysis_sis
description: "ISO 4138 steer-angle ramp, 80 km/h, 0.1 rad/s, seed-000 car, 3-DOF linear"
vehicle: vehicles/seed000_luo2020.yaml
controller: controllers/column_eps_default.yaml
model: {dof: roll3dof, linear: true}
timing: {dt: 0.001, duration: 7.5}
driver:
  mode: angle
  speed: {type: constant, value: {value: 22.222, unit: m/s, note: "80 km/h (FMVSS 126)"}}
  manoeuvre:
    type: slowly_increasing
    max_amplitude: {value: 0.7, unit: rad}
    rate: {value: 0.1, unit: rad/s}
    direction: left
    start_time: {value: 0.5, unit: s}
lockstep: {timeout: 10.0, on_timeout: error}
