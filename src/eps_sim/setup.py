"""ament_python package eps_sim: `colcon build` or `pip install` both work.

Config files live once, in the repository's top-level config/; the package reaches them
through the symlink eps_sim/config, ships them as package data (found via
importlib.resources) and installs them under share/eps_sim/config for the ament index.
"""
import os
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "eps_sim"
HERE = os.path.dirname(os.path.abspath(__file__))


def config_data_files():
    """(share/eps_sim/config/<dir>, [files]) pairs for every file under eps_sim/config."""
    out = {}
    for path in sorted(glob(os.path.join(PACKAGE, "config", "**", "*.*"), recursive=True)):
        rel_dir = os.path.relpath(os.path.dirname(path), os.path.join(PACKAGE, "config"))
        target = os.path.normpath(os.path.join("share", PACKAGE, "config", rel_dir))
        out.setdefault(target, []).append(path)
    return sorted(out.items())


NODES = {
    # executable name: module:function   (installed to lib/eps_sim for `ros2 run eps_sim <name>`)
    "sim_clock": "eps_sim.nodes.sim_clock:main",
    "driver_input": "eps_sim.nodes.driver_input:main",
    "eps_controller": "eps_sim.nodes.eps_controller:main",
    "steering_plant": "eps_sim.nodes.steering_plant:main",
    "vehicle_body": "eps_sim.nodes.vehicle_body:main",
    "recorder": "eps_sim.recorder.node:main",
    "bag_player": "eps_sim.player.node:main",
}
#: several of the nodes above in ONE process (lockstep.composition: single), also `ros2 run eps_sim composed`
COMPOSED = "eps_sim.nodes.composed:main"

os.chdir(HERE)
setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={PACKAGE: ["config/**/*.yaml", "config/**/*.tir", "config/**/*.xml", "config/**/*.json", "py.typed"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml", "rosdep.yaml"]),
        ("share/" + PACKAGE + "/launch", sorted(glob("launch/*.launch.py"))),
        *config_data_files(),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="eps_sim developers",
    maintainer_email="eps-sim@example.com",
    description="ROS 2 Jazzy simulator of a car with column electric power steering",
    license="Apache-2.0",
    entry_points={
        "console_scripts": ["eps-sim = eps_sim.cli:main", f"composed = {COMPOSED}"]
                           + [f"{k} = {v}" for k, v in NODES.items()],
        "pytest11": ["eps_sim = eps_sim.testing.plugin"],
    },
)
