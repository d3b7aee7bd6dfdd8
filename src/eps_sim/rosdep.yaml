# rosdep keys of package.xml that rosdistro does not define (PyPI-only Python packages), for
#   echo "yaml file://$PWD/src/eps_sim/rosdep.yaml" | sudo tee /etc/ros/rosdep/sources.list.d/50-eps-sim.list
#   rosdep update && rosdep install --from-paths src --ignore-src -y
# The versions eps_sim is tested with are the pins of requirements.txt (docker/Dockerfile installs those).
python3-mcap-pip:
  ubuntu:
    pip:
      packages: [mcap]
python3-rosbags-pip:
  ubuntu:
    pip:
      packages: [rosbags]
python3-dask-distributed-pip:
  ubuntu:
    pip:
      packages: [dask, distributed]
python3-lz4:
  ubuntu: [python3-lz4]
python3-zstandard:
  ubuntu: [python3-zstandard]
python3-threadpoolctl:
  ubuntu: [python3-threadpoolctl]
