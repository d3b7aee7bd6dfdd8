# ISO 13674-1 on-centre weave: 0.2 Hz sine of the steering-wheel angle at 100 km/h, amplitude for
# about 2 m/s^2 peak lateral acceleration, three periods after a 1 s straight run. Its torque-vs-a_y
# loop is the steering-feel curve (eps-sim analyze: weave.png, eps.png). The assist motor's viscous
# damping is a typical column-EPS motor's here, not seed 001's 0.02 N*m*s/rad: reflected through
# the worm gear (G_a^2 = 900) that one is 18 N*m*s/rad at the column, so the torque of a weave is
# almost all damping, 90 degrees ahead of a_y, and the loop nearly a circle (docs/MODEL.md §9.2).
format: eps_sim/scenario/1
name: analysis_weave
description: "ISO 13674-1 weave, 100 km/h, 0.2 Hz, about 2 m/s^2, seed-000 car with a typical EPS motor damping, 3-DOF linear"
vehicle: vehicles/seed000_luo2020.yaml
controller: controllers/column_eps_default.yaml
parameters:
  vehicle.steering.motor_damping:
    value: 0.002
    unit: "N*m*s/rad"
    source: "chosen"
    note: "typical viscous damping of a column-EPS brushless motor (order 1e-3 N*m*s/rad); 0.1 of seed 001's B_m"
model: {dof: roll3dof, linear: true}
timing: {dt: 0.001, duration: 16.0}
driver:
  mode: angle
  speed: {type: constant, value: {value: 27.778, unit: m/s, note: "100 km/h (ISO 13674-1)"}}
  manoeuvre:
    type: weave
    amplitude: {value: 0.2, unit: rad}
    frequency: {value: 0.2, unit: Hz}
    start_time: {value: 1.0, unit: s}
    cycles: 3
lockstep: {timeout: 10.0, on_timeout: error}
