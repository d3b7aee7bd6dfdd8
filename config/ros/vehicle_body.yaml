# ROS 2 parameter file of the vehicle_body node: `ros2 run eps_sim vehicle_body --ros-args --params-file config/ros/vehicle_body.yaml`.
# The physics values are NOT repeated here: the node reads them from the vehicle/controller files that
# the scenario names, and declares each as a ROS parameter (override one with -p name:=value).
vehicle_body:
  ros__parameters:
    scenario_file: scenarios/step_steer.yaml
