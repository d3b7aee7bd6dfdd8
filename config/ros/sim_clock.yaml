# ROS 2 parameter file of the sim_clock node: `ros2 run eps_sim sim_clock --ros-args --params-file config/ros/sim_clock.yaml`.
# sim_clock takes dt, the duration and the lockstep options from the scenario; its parameters below are
# read-only (a change while it runs is refused), except step_n, which each ~/step call reads.
sim_clock:
  ros__parameters:
    scenario_file: scenarios/step_steer.yaml
    # One topic per participant, the one it publishes last in a step; an external node joins the
    # lockstep by being listed here ("/topic" or "/topic:period" for a participant at period*dt;
    # "/recorder/ack:lag=200" for the recorder, whose cumulative ack may lag 200 steps).
    required_topics: ["/driver/speed_command", "/eps/motor_command", "/steering/joint_states", "/vehicle/odom"]
