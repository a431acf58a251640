"""Launch the simulated StarlETH with the foothold policy (for full ROS 2 installs with launch_ros).

    ros2 launch elm_footstep starleth.launch.py [sim_params:=FILE] [policy_params:=FILE]

The defaults are the installed config/sim_bridge.yaml and config/policy.yaml. Drive the robot with
`ros2 run elm_footstep teleop` (or teleop_twist_keyboard) and watch /odom and /footholds/markers in
RViz or Foxglove. On pip-only installs, `elm-footstep demo` starts the same nodes as processes.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    config = os.path.join(get_package_share_directory("elm_footstep"), "config")
    return LaunchDescription([
        DeclareLaunchArgument("sim_params", default_value=os.path.join(config, "sim_bridge.yaml"),
                              description="parameter file of the sim_bridge node"),
        DeclareLaunchArgument("policy_params", default_value=os.path.join(config, "policy.yaml"),
                              description="parameter file of the policy node"),
        Node(package="elm_footstep", executable="sim_bridge", name="sim_bridge", output="screen",
             parameters=[LaunchConfiguration("sim_params")]),
        Node(package="elm_footstep", executable="policy", name="policy", output="screen",
             parameters=[LaunchConfiguration("policy_params")]),
    ])
