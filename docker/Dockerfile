# eps_sim on the official ROS 2 Jazzy image, built with colcon.
#   docker build -f docker/Dockerfile -t eps_sim .
#   docker compose -f docker/compose.yaml up
#   docker run --rm eps_sim /test.sh          (the image's test: ros2 launch, ros2 bag)
FROM ros:jazzy

RUN apt-get update && apt-get install -y --no-install-recommends \
        python3-numpy python3-scipy python3-yaml python3-matplotlib python3-tqdm python3-threadpoolctl python3-pip \
        python3-pytest \
    && rm -rf /var/lib/apt/lists/*
# mcap and rosbags are not packaged by Debian/ROS: take the pinned versions from requirements.txt
COPY requirements.txt /tmp/requirements.txt
RUN pip3 install --break-system-packages --no-cache-dir \
        $(grep -E '^(mcap|rosbags|lz4|zstandard|ruamel\.yaml|dask|distributed)==' /tmp/requirements.txt)

WORKDIR /ws
COPY src/ src/
COPY config/ config/
RUN . /opt/ros/jazzy/setup.sh && colcon build --base-paths src

ENV ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
COPY docker/entrypoint.sh /entrypoint.sh
COPY docker/test.sh /test.sh
ENTRYPOINT ["/entrypoint.sh"]
CMD ["ros2", "run", "eps_sim", "eps-sim", "--help"]
