# ROS 2 parameter file of the eps_controller node: `ros2 run eps_sim eps_controller --ros-args --params-file config/ros/eps_controller.yaml`.
# The physics values are NOT repeated here: the node reads them from the vehicle/controller files that
# the scenario names, and declares each as a ROS parameter (override one with -p name:=value).
eps_controller:
  ros__parameters:
    scenario_file: scenarios/step_steer.yaml
