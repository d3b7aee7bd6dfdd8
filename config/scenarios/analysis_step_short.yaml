# A short ISO 7401 step steer for the analysis end-to-end test (through the ROS nodes, recorded):
# same car, models and controller as step_steer.yaml, 2.5 s so that the test stays quick.
format: eps_sim/scenario/1
name: analysis_step_short
description: "ISO 7401 step steer, 80 km/h, 0.4 rad handwheel, 2.5 s, seed-000 car, 3-DOF linear"
vehicle: vehicles/seed000_luo2020.yaml
controller: controllers/column_eps_default.yaml
model: {dof: roll3dof, linear: true}
timing: {dt: 0.001, duration: 2.5}
driver:
  mode: angle
  speed: {type: constant, value: {value: 22.222, unit: m/s, note: "80 km/h, ISO 7401 test speed"}}
  manoeuvre: {type: step, amplitude: {value: 0.4, unit: rad}, start_time: 0.3, rise_time: 0.15}
lockstep: {timeout: 10.0, on_timeout: error}
