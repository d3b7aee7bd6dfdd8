# The small known answer of test/test_fit.py: a 4 s step of a car with a stiffer torsion bar and
# softer front tyres, logged with noise and a torque-sensor offset (mcap storage here).
format: eps_sim/known_answer/1
seed: 7
storage: mcap
car:
  vehicle.steering.torsion_bar_stiffness: 135.0
  vehicle.tyres.front_cornering_stiffness: 43000.0
manoeuvres:
  step: fit_step.yaml
topics:
  /steering/wheel: sensor_msgs/msg/JointState
  /imu/data: sensor_msgs/msg/Imu
  /can/vehicle_speed: std_msgs/msg/Float64
logger:
  handwheel_angle: {topic: /steering/wheel, field: "position[0]", unit: deg}
  torsion_bar_torque: {topic: /steering/wheel, field: "effort[0]", unit: N*m, noise: 0.05, offset: 0.3}
  yaw_rate: {topic: /imu/data, field: angular_velocity.z, unit: deg/s, noise: 0.1}
  lateral_acceleration: {topic: /imu/data, field: linear_acceleration.y, unit: m/s^2, noise: 0.05}
  speed: {topic: /can/vehicle_speed, field: data, unit: km/h}
