# The longitudinal DOF for the tests: the seed-000 car on brush tyres (nonlinear 3-DOF) brakes at
# -3 m/s^2 from 0.2 s while it holds a 0.02 rad road-wheel step (rigid steering), 1 s.
format: eps_sim/scenario/1
name: short_longitudinal
vehicle: vehicles/seed000_luo2020.yaml
controller: controllers/column_eps_default.yaml
model: {dof: roll3dof, linear: false, tyre_model: brush}
timing: {dt: 0.001, duration: 1.0}
driver:
  mode: angle
  input: road_wheel
  speed: {type: constant, value: 20.0}
  longitudinal:
    input: acceleration
    type: table
    time: [0.0, 0.2, 0.3, 1.0]
    acceleration: {value: [0.0, 0.0, -3.0, -3.0], unit: m/s^2}
  manoeuvre: {type: step, amplitude: 0.02, start_time: 0.05, rise_time: 0.05}
lockstep: {timeout: 3.0, on_timeout: error}
