# ROS 2 parameter file of the driver_input node: `ros2 run eps_sim driver_input --ros-args --params-file config/ros/driver_input.yaml`.
# The physics values are NOT repeated here: the node reads them from the vehicle/controller files that
# the scenario names, and declares each as a ROS parameter (override one with -p name:=value).
driver_input:
  ros__parameters:
    scenario_file: scenarios/step_steer.yaml
