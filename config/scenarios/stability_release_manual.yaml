# Hands-off release at 30 m/s of the seed-001 car (Ning & Tan 2013), manual steering (zero motor current).
# test/test_stability.py resets the handwheel to a small offset and lets go (T_h = 0), then
# compares the free response of the simulation with the eigenvalues of the linearised car.
format: eps_sim/scenario/1
name: stability_release_manual
description: "Seed-001 car, 30 m/s straight, handwheel released (torque mode, T_h = 0), manual steering (zero motor current), bicycle, linear"
vehicle: vehicles/seed001_ning2013.yaml
controller: none
model: {dof: bicycle, linear: true}
timing:
  dt: {value: 0.001, unit: s, source: "lockstep default (1 kHz)"}
  duration: {value: 4.0, unit: s}
driver:
  mode: torque
  speed: {type: constant, value: {value: 30.0, unit: m/s, note: "the seed's v = 30 m/s"}}
  manoeuvre: {type: none}
lockstep: {timeout: 10.0, on_timeout: error}
