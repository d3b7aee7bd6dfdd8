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
timeout 300 ros2 launch eps_sim sim.launch.py "out:=$out" overwrite:=true composition:=processes compression:=zstd
ros2 run eps_sim eps-sim analyze "$out/bag" --out "$out/analysis"
echo "docker/test.sh: passed"
