#!/bin/bash
# The image's own test, run inside it:  docker run --rm eps_sim /test.sh
# ros2 launch (not on PyPI, so checked only statically outside the image) runs the default scenario
# and ends by itself; the bag it leaves is read by ros2 bag and by eps-sim.
set -euo pipefail
out="$(mktemp -d)/launch"
timeout 300 ros2 launch eps_sim sim.launch.py "out:=$out"
test -f "$out/bag/metadata.yaml"
ros2 bag info "$out/bag"
ros2 run eps_sim eps-sim bag info "$out/bag"
# /tf (odom -> base_link) while a run goes on: vehicle_body publishes it where tf2_msgs is installed
timeout 300 ros2 launch eps_sim sim.launch.py "out:=$out" overwrite:=true & launched=$!
timeout 60 ros2 topic echo --once /tf tf2_msgs/msg/TFMessage | grep -q "child_frame_id: base_link"
wait "$launched"
timeout 300 ros2 launch eps_sim sim.launch.py "out:=$out" overwrite:=true composition:=processes compression:=zstd
ros2 run eps_sim eps-sim analyze "$out/bag" --out "$out/analysis"
echo "docker/test.sh: passed"
