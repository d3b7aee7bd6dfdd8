# One service per node of eps_sim, on the host network (DDS discovery between containers).
# Every service runs the same scenario; the recorder writes its bag to a new folder per run,
# ./bags/step_steer_<UTC time> on the host. `docker compose -f docker/compose.yaml up` ends by itself
# when the scenario ends (every node stops on sim_clock's end-of-run signal); ROS_DOMAIN_ID comes
# from the environment (default 0). Replay: BAG=/bags/step_steer_... docker compose --profile replay up bag_player
x-node: &node
  image: eps_sim
  build: {context: .., dockerfile: docker/Dockerfile}
  network_mode: host
  ipc: host
  environment:
    ROS_DOMAIN_ID: "${ROS_DOMAIN_ID:-0}"

services:
  driver_input:
    <<: *node
    command: ["ros2", "run", "eps_sim", "driver_input", "--ros-args", "--params-file", "/ws/config/ros/driver_input.yaml"]
  eps_controller:
    <<: *node
    command: ["ros2", "run", "eps_sim", "eps_controller", "--ros-args", "--params-file", "/ws/config/ros/eps_controller.yaml"]
  steering_plant:
    <<: *node
    command: ["ros2", "run", "eps_sim", "steering_plant", "--ros-args", "--params-file", "/ws/config/ros/steering_plant.yaml"]
  vehicle_body:
    <<: *node
    command: ["ros2", "run", "eps_sim", "vehicle_body", "--ros-args", "--params-file", "/ws/config/ros/vehicle_body.yaml"]
  recorder:
    <<: *node
    volumes: ["../bags:/bags"]
    command: ["bash", "-c", "exec ros2 run eps_sim recorder --ros-args --params-file /ws/config/ros/recorder.yaml -p out:=/bags/step_steer_$$(date -u +%Y%m%dT%H%M%SZ)"]
  bag_player:
    <<: *node
    profiles: ["replay"]
    volumes: ["../bags:/bags"]
    command: ["ros2", "run", "eps_sim", "bag_player", "${BAG:-/bags/step_steer}", "--ros-args", "--params-file", "/ws/config/ros/bag_player.yaml"]
  sim_clock:
    <<: *node
    depends_on: [driver_input, eps_controller, steering_plant, vehicle_body, recorder]
    command: ["ros2", "run", "eps_sim", "sim_clock", "--ros-args", "--params-file", "/ws/config/ros/sim_clock.yaml",
              "-p", "required_topics:=['/driver/speed_command', '/eps/motor_command', '/steering/joint_states', '/vehicle/odom', '/recorder/ack:lag=200']"]
