# Torque-mode driver, nonlinear 3-DOF body with brush tyres (multi-process equivalence test).
format: eps_sim/scenario/1
name: short_torque_brush
vehicle: vehicles/seed000_luo2020.yaml
controller: controllers/column_eps_default.yaml
model: {dof: roll3dof, linear: false, tyre_model: brush}
timing: {dt: 0.001, duration: 0.8}
driver:
  mode: torque
  speed: {type: constant, value: 20.0}
  manoeuvre: {type: sine, amplitude: 3.0, frequency: 1.0, start_time: 0.1}
lockstep: {timeout: 3.0, on_timeout: error}
