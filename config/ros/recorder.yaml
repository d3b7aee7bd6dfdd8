# ROS 2 parameter file of the recorder node: `ros2 run eps_sim recorder --ros-args --params-file config/ros/recorder.yaml`.
# It takes part in the lockstep (publishes /recorder/ack, a cumulative ack): add "/recorder/ack:lag=200" to
# sim_clock's required_topics (sim_clock then runs at most 200 steps ahead of the recording; lossless).
recorder:
  ros__parameters:
    scenario_file: scenarios/step_steer.yaml
    out: /bags/step_steer
    overwrite: false
