# ROS 2 parameter file of the steering_plant node: `ros2 run eps_sim steering_plant --ros-args --params-file config/ros/steering_plant.yaml`.
# The physics values are NOT repeated here: the node reads them from the vehicle/controller files that
# the scenario names, and declares each as a ROS parameter (override one with -p name:=value).
steering_plant:
  ros__parameters:
    scenario_file: scenarios/step_steer.yaml
