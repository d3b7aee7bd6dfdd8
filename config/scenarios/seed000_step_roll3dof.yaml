# Seed 000 Figs. 2-8: a constant-speed step steer of the seed-000 car with the 3-DOF linear lateral/yaw/roll (000 eq. 39),
# for the 2-DOF vs 3-DOF comparison of `eps-sim report`. The seed does not give its speed or steering
# input; 80 km/h and a 0.4 rad handwheel step (about 4 m/s^2 on the bicycle) are chosen, as in
# step_steer.yaml. Both models get the same handwheel input through the same column EPS.
format: eps_sim/scenario/1
name: seed000_step_roll3dof
description: "Seed 000 Figs. 2-8: step steer, 80 km/h, 0.4 rad handwheel, 3-DOF linear lateral/yaw/roll (000 eq. 39)"
vehicle: vehicles/seed000_luo2020.yaml
controller: controllers/column_eps_default.yaml
model: {dof: roll3dof, linear: true}
timing: {dt: 0.001, duration: 4.0}
driver:
  mode: angle
  speed: {type: constant, value: {value: 22.222, unit: m/s, note: "80 km/h (chosen; not given by seed 000)"}}
  manoeuvre:
    type: step
    amplitude: {value: 0.4, unit: rad, note: "handwheel (chosen; not given by seed 000)"}
    start_time: {value: 0.5, unit: s}
    rise_time: {value: 0.15, unit: s}
lockstep: {timeout: 10.0, on_timeout: error}
