# ISO 7975 (Passenger cars - Braking in a turn - Open-loop test method): from a steady turn of about
# 100 m radius at a lateral acceleration of about 5 m/s^2, the steering held, the car is braked; its
# yaw rate, lateral acceleration and path then leave the steady turn's. Here with the longitudinal DOF
# (driver.longitudinal, docs/MODEL.md §3.5): the seed-000 car on brush tyres (nonlinear 3-DOF), the
# road-wheel angle held (driver input road_wheel: rigid steering), started in the steady turn at
# 22.36 m/s (sqrt(5 m/s^2 x 100 m)), speed held, then braked at 4 m/s^2 (one of the standard's series) from 1.0 s.
format: eps_sim/scenario/1
name: iso7975_braking_in_a_turn
description: "ISO 7975 braking in a turn: R ~ 100 m, a_y ~ 5 m/s^2, brake 4 m/s^2 from 1 s, steering held"
vehicle: vehicles/seed000_luo2020.yaml
controller: controllers/column_eps_default.yaml
model: {dof: roll3dof, linear: false, tyre_model: brush}
timing: {dt: 0.001, duration: 3.0}
initial: {steady_state: true}
driver:
  mode: angle
  input: road_wheel
  speed: {type: constant, value: {value: 22.36, unit: m/s, note: "sqrt(a_y R) = sqrt(5 x 100)"}}
  manoeuvre: {type: constant, value: {value: 0.0345, unit: rad,
              note: "the road-wheel angle of this car's steady turn of R = 101.2 m, a_y = 4.94 m/s^2 (found with eps-sim)"}}
  longitudinal:
    input: acceleration
    type: table
    time: {value: [0.0, 1.0, 1.15, 3.0], unit: s}
    acceleration: {value: [0.3202, 0.3202, -4.0, -4.0], unit: m/s^2,
                   note: "first the drive force M x 0.3202 that holds the speed in the turn (against the front tyres' drag F_yf sin(delta) and M v r, found with eps-sim: u moves < 1e-4 m/s in 1 s); then the brake, applied in 0.15 s"}
