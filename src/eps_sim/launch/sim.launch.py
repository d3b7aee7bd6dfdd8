"""Run a scenario: ``ros2 launch eps_sim sim.launch.py [scenario:=FILE] [out:=DIR] ...``.

The same nodes, parameters and placement as ``eps-sim run`` (eps_sim.launching, the arguments
with ``ros2 launch eps_sim sim.launch.py --show-args``); the launch ends when sim_clock ends the
scenario (the nodes stop on its end-of-run signal; whatever is left gets the launch's shutdown).
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from eps_sim.launching import LAUNCH_ARGUMENTS, launch_processes


def start_run(context):
    values = {name: LaunchConfiguration(name).perform(context) for name, _, _ in LAUNCH_ARGUMENTS}
    nodes = [Node(package="eps_sim", executable=p.process.executable, arguments=p.process.arguments,
                  additional_env=p.env, output="screen")
             for p in launch_processes(values)]
    ends_run = nodes[-1]      # sim_clock, or the composed process that holds it
    return [*nodes, RegisterEventHandler(OnProcessExit(target_action=ends_run, on_exit=[
        EmitEvent(event=Shutdown(reason="sim_clock ended the run"))]))]


def generate_launch_description():
    return LaunchDescription([
        *(DeclareLaunchArgument(name, default_value=default, description=description)
          for name, default, description in LAUNCH_ARGUMENTS),
        OpaqueFunction(function=start_run),
    ])
