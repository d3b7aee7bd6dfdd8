# A 1 s road-wheel step (driver input road_wheel: rigid steering, the vehicle alone) for the tests,
# through a steering robot's rate limit (the step's own rate, 2 rad/s, is above it).
format: eps_sim/scenario/1
name: short_road_wheel_step
vehicle: vehicles/seed000_luo2020.yaml
controller: controllers/column_eps_default.yaml
model: {dof: bicycle, linear: true}
timing: {dt: 0.001, duration: 1.0}
driver:
  mode: angle
  input: road_wheel
  speed: {type: constant, value: 22.222}
  rate_limit: {value: 0.5, unit: rad/s}
  manoeuvre: {type: step, amplitude: 0.02, start_time: 0.2, rise_time: 0.01}
lockstep: {timeout: 3.0, on_timeout: error}
