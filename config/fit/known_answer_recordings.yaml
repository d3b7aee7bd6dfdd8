# The known answer of config/fit/known_answer.yaml: three manoeuvres of a car whose values differ from
# the nominal files (`car:`, the answer), logged by a "data logger" with its own topics, units, noise
# and a torque-sensor offset, in sqlite3 bags written with rosbags (not the simulator's recorder).
#   python scripts/record_known_answer.py --out out/known_answer_bags
format: eps_sim/known_answer/1
description: "Known-answer bags for eps-sim fit: step, swept sine and weave of a changed seed-000 car"
seed: 20261224
storage: sqlite3
epoch: 1766563200            # s: the logger's clock at the first sample (2025-12-24 08:00 UTC)
car:                         # SI; the nominal value in the comment
  vehicle.steering.torsion_bar_stiffness: 135.0      # 115 N*m/rad
  vehicle.steering.column_damping: 0.45              # 0.3 N*m*s/rad
  vehicle.tyres.front_cornering_stiffness: 43000.0   # 50 000 N/rad
  vehicle.tyres.rear_cornering_stiffness: 56000.0    # 50 000 N/rad
  vehicle.body.yaw_inertia: 1800.0                   # 1560 kg*m^2
manoeuvres:
  step: known_answer/step.yaml
  chirp: known_answer/chirp.yaml
  weave: known_answer/weave.yaml
topics:
  /steering/wheel: sensor_msgs/msg/JointState
  /imu/data: sensor_msgs/msg/Imu
  /eps/motor_current: std_msgs/msg/Float64
  /can/vehicle_speed: std_msgs/msg/Float64
logger:                      # noise: 1 sigma white, and offset, both in the logged unit
  handwheel_angle: {topic: /steering/wheel, field: "position[0]", unit: deg}
  torsion_bar_torque: {topic: /steering/wheel, field: "effort[0]", unit: N*m, noise: 0.05, offset: 0.3}
  motor_current: {topic: /eps/motor_current, field: data, unit: A, noise: 0.2}
  yaw_rate: {topic: /imu/data, field: angular_velocity.z, unit: deg/s, noise: 0.1}
  lateral_acceleration: {topic: /imu/data, field: linear_acceleration.y, unit: m/s^2, noise: 0.05}
  speed: {topic: /can/vehicle_speed, field: data, unit: km/h}
