# ISO 4138:2021 steady-state circular driving, constant-radius method: eps_sim's path-following driver
# holds a 100 m circle while the speed rises slowly from 8 to 22 m/s (a_y about 0.6 to 4.8 m/s^2); the
# seed-000 car on brush tyres with the column-EPS assist law. `eps-sim analyze` fits the understeer
# gradient and the other ISO 4138 gradients against a_y (eps_sim.analysis.steady_state).
format: eps_sim/scenario/1
name: iso4138_constant_radius
description: "ISO 4138 constant radius 100 m, speed 8 -> 22 m/s over 60 s, path-following driver, seed-000 car on brush tyres"
vehicle: vehicles/seed000_luo2020.yaml
controller: controllers/column_eps_default.yaml
model: {dof: roll3dof, linear: false, tyre_model: brush}
timing:
  dt: {value: 0.001, unit: s, source: "lockstep default (1 kHz)"}
  duration: {value: 65.0, unit: s}
driver:
  mode: angle
  speed:
    type: table
    time: {value: [0.0, 5.0, 65.0], unit: s, note: "5 s at 8 m/s to settle on the circle, then the slow rise"}
    speed: {value: [8.0, 8.0, 22.0], unit: m/s, note: "0.23 m/s^2: quasi-steady (ISO 4138 §8.2)"}
  path:
    type: constant_radius
    radius: {value: 100.0, unit: m, source: "ISO 4138:2021 constant-radius method (R = 100 m preferred)"}
    wheelbase: {value: 2.5, unit: m, source: "the car's a + b (vehicles/seed000_luo2020.yaml)"}
    understeer_gradient: {value: 0.0015, unit: "rad*s^2/m", source: chosen, note: "the driver's model of the car"}
    max_handwheel_rate: {value: 3.5, unit: rad/s, source: chosen, note: "200 deg/s: a gentle turn-in onto the circle"}
lockstep: {timeout: 10.0, on_timeout: error}
