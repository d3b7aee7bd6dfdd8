# ROS 2 parameter file of the vehicle_body node: `ros2 run eps_sim vehicle_body --ros-args --params-file config/ros/vehicle_body.yaml`.
# The physics values are NOT repeated here: the node reads them from the vehicle/controller files that
# the scenario names, and declares each it uses as a read-only ROS parameter (vehicle.*, controller.*,
# driver.*). To override one for a whole run, give every node the same -p name:=value, or pass every node
# one file with the value under "/**: ros__parameters:" (README, "Running the simulator").
vehicle_body:
  ros__parameters:
    scenario_file: scenarios/step_steer.yaml
