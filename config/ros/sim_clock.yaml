# ROS 2 parameter file of the sim_clock node: `ros2 run eps_sim sim_clock --ros-args --params-file config/ros/sim_clock.yaml`.
# The physics values are NOT repeated here: the node reads them from the vehicle/controller files that
# the scenario names, and declares each as a ROS parameter (override one with -p name:=value).
sim_clock:
  ros__parameters:
    scenario_file: scenarios/step_steer.yaml
    # One topic per participant, the one it publishes last in a step; an external node joins the
    # lockstep by being listed here ("/topic" or "/topic:period" for a participant at period*dt;
    # "/recorder/ack:lag=200" for the recorder, whose cumulative ack may lag 200 steps).
    required_topics: ["/driver/speed_command", "/eps/motor_command", "/steering/joint_states", "/vehicle/odom"]
