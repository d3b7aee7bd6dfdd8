# ROS 2 parameter file of the recorder node: `ros2 run eps_sim recorder --ros-args --params-file config/ros/recorder.yaml`.
# It takes part in the lockstep (publishes /recorder/ack): add /recorder/ack to sim_clock's required_topics.
recorder:
  ros__parameters:
    scenario_file: scenarios/step_steer.yaml
    out: /bags/step_steer
    overwrite: false
