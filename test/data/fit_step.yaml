# A 4 s step steer of the default car: the manoeuvre of the small fit tests (test/test_fit.py).
format: eps_sim/scenario/1
name: fit_step
vehicle: vehicles/seed000_luo2020.yaml
controller: controllers/column_eps_default.yaml
model: {dof: roll3dof, linear: true}
timing: {dt: 0.001, duration: 4.0}
driver:
  mode: angle
  speed: {type: constant, value: 22.222}
  manoeuvre: {type: step, amplitude: 0.3, start_time: 0.5, rise_time: 0.15}
lockstep: {timeout: 3.0, on_timeout: error}
