# A 1 s step steer for the multi-process tests (same car, models and controller as the default).
format: eps_sim/scenario/1
name: short_step
vehicle: vehicles/seed000_luo2020.yaml
controller: controllers/column_eps_default.yaml
model: {dof: roll3dof, linear: true}
timing: {dt: 0.001, duration: 1.0}
driver:
  mode: angle
  speed: {type: constant, value: 22.222}
  manoeuvre: {type: step, amplitude: 0.4, start_time: 0.2, rise_time: 0.15}
lockstep: {timeout: 3.0, on_timeout: error}
