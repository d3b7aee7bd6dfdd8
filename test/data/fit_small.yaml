# Fit the nominal car to the bag of fit_small_recordings.yaml (test/test_fit.py writes it into bags/).
format: eps_sim/fit/1
name: fit_small
vehicle: vehicles/seed000_luo2020.yaml
controller: controllers/column_eps_default.yaml
model: {dof: roll3dof, linear: true}
bag_dir: bags
recordings:
  - name: step
    bag: step
    test: [[3.0, 4.0]]
    map:
      handwheel_angle: {topic: /steering/wheel, field: "position[0]", unit: deg}
      torsion_bar_torque: {topic: /steering/wheel, field: "effort[0]", unit: N*m}
      yaw_rate: {topic: /imu/data, field: angular_velocity.z, unit: deg/s}
      lateral_acceleration: {topic: /imu/data, field: linear_acceleration.y, unit: m/s^2}
      speed: {topic: /can/vehicle_speed, field: data, unit: km/h, stamp: log}
inputs: [handwheel_angle, speed]
outputs:
  torsion_bar_torque: {offset: fit}
  yaw_rate: {}
  lateral_acceleration: {weight: 2.0}
parameters:
  vehicle.steering.torsion_bar_stiffness: {low: 50.0, high: 400.0}
  vehicle.tyres.front_cornering_stiffness: {low: 20000.0, high: 120000.0}
solver: {max_evaluations: 30}
