# The default scenario (README quick start): an ISO 7401 step steer of the seed-000 car at 80 km/h,
# with a steering robot on the handwheel and the default column-EPS assist law.
format: eps_sim/scenario/1
name: step_steer
description: "ISO 7401 step steer, 80 km/h, 0.4 rad handwheel (about 4 m/s^2), seed-000 car, 3-DOF linear"
vehicle: vehicles/seed000_luo2020.yaml
controller: controllers/column_eps_default.yaml
model: {dof: roll3dof, linear: true}
timing:
  dt: {value: 0.001, unit: s, source: "lockstep default (1 kHz)"}
  duration: {value: 6.0, unit: s}
driver:
  mode: angle
  speed: {type: constant, value: {value: 22.222, unit: m/s, note: "80 km/h, ISO 7401 test speed"}}
  manoeuvre:
    type: step
    amplitude: {value: 0.4, unit: rad, note: "handwheel; about 4 m/s^2 steady state (ISO 7401)"}
    start_time: {value: 1.0, unit: s}
    rise_time: {value: 0.15, unit: s, source: "ISO 7401: as fast as possible"}
lockstep: {timeout: 10.0, on_timeout: error}
