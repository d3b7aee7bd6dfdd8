# Fit the nominal seed-000 car to the known-answer bags (config/fit/known_answer_recordings.yaml):
#   python scripts/record_known_answer.py --out out/known_answer_bags
#   eps-sim fit config/fit/known_answer.yaml --bag-dir out/known_answer_bags --out out/fit
# The five changed values are fitted with the torque sensor's offset; the handwheel inertia has no
# effect on these outputs with the handwheel angle prescribed, so the fit reports it as not determined.
format: eps_sim/fit/1
name: known_answer
vehicle: ../vehicles/seed000_luo2020.yaml
controller: ../controllers/column_eps_default.yaml
model: {dof: roll3dof, linear: true}
recordings:
  - name: step
    bag: step
    test: [[12.0, 15.0]]
    map: &logger
      handwheel_angle: {topic: /steering/wheel, field: "position[0]", unit: deg}
      torsion_bar_torque: {topic: /steering/wheel, field: "effort[0]", unit: N*m}
      motor_current: {topic: /eps/motor_current, field: data, unit: A, stamp: log}
      yaw_rate: {topic: /imu/data, field: angular_velocity.z, unit: deg/s}
      lateral_acceleration: {topic: /imu/data, field: linear_acceleration.y, unit: m/s^2}
      speed: {topic: /can/vehicle_speed, field: data, unit: km/h, stamp: log}
  - name: chirp
    bag: chirp
    map: *logger
  - name: weave
    bag: weave
    test: [[10.0, 15.0]]
    map: *logger
inputs: [handwheel_angle, speed]
outputs:
  torsion_bar_torque: {offset: fit}
  motor_current: {}
  yaw_rate: {}
  lateral_acceleration: {}
parameters:
  vehicle.steering.torsion_bar_stiffness: {low: 50.0, high: 400.0}
  vehicle.steering.column_damping: {low: 0.01, high: 3.0}
  vehicle.tyres.front_cornering_stiffness: {low: 20000.0, high: 120000.0}
  vehicle.tyres.rear_cornering_stiffness: {low: 20000.0, high: 120000.0}
  vehicle.body.yaw_inertia: {low: 800.0, high: 4000.0}
  vehicle.steering.handwheel_inertia: {low: 0.005, high: 0.2}
initial: steady_state
solver: {loss: linear, max_evaluations: 40}
