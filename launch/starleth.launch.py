"""Launch the simulated robot (StarlETH by default) with the foothold policy (for full ROS 2 installs with
launch_ros).

    ros2 launch elm_footstep starleth.launch.py [robot:=starleth] [use_sim_time:=true] [cmd_vel_stamped:=false] [model:=NAME]
        [teleop:=false] [record:=false] [bag:=DIR] [viewer:=false] [sim_params:=FILE] [policy_params:=FILE]

``robot`` (a shipped robot, starleth or go1, or a robot folder) is every node's; ``use_sim_time`` (default true: the sim bridge's /clock is the time of every node, so a recording's
log times are the header stamps); ``cmd_vel_stamped`` sets both the sim bridge and the policy node
(and the teleop) to geometry_msgs/TwistStamped on cmd_vel: two nodes that disagree would silently
drop the command; ``model`` is the policy node's foothold policy (a model file or a policy name,
'' = the shipped model). ``teleop`` starts the keyboard teleop in an xterm (it needs a terminal),
``record`` the bag recorder (every topic, into ``bag`` or rosbag2_<date> in the working directory),
``viewer`` the Foxglove WebSocket server (pip install foxglove-sdk). The parameter files default to
the installed config/sim_bridge.yaml and config/policy.yaml; the arguments above override them. Watch
/odom, /tf and /footholds/markers in RViz or Foxglove. On pip-only installs, `elm-footstep demo`
starts the same nodes as processes.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue


def generate_launch_description() -> LaunchDescription:
    config = os.path.join(get_package_share_directory("elm_footstep"), "config")
    arg = LaunchConfiguration
    use_sim_time = {"use_sim_time": ParameterValue(arg("use_sim_time"), value_type=bool)}
    stamped = ParameterValue(arg("cmd_vel_stamped"), value_type=bool)
    robot = {"robot": ParameterValue(arg("robot"), value_type=str)}
    return LaunchDescription([
        DeclareLaunchArgument("robot", default_value="starleth",
                              description="the robot: starleth, go1 or a robot folder (MJCF scene + robot.yaml)"),
        DeclareLaunchArgument("use_sim_time", default_value="true", choices=["true", "false"],
                              description="every node takes its time from the sim bridge's /clock"),
        DeclareLaunchArgument("cmd_vel_stamped", default_value="false", choices=["true", "false"],
                              description="cmd_vel is geometry_msgs/TwistStamped (else Twist), for every node"),
        DeclareLaunchArgument("model", default_value="",
                              description="foothold policy of the policy node: a model file or a policy name "
                                          "('' = the shipped model, 'ip' = the inverted-pendulum rule)"),
        DeclareLaunchArgument("teleop", default_value="false", choices=["true", "false"],
                              description="start the keyboard teleop in an xterm"),
        DeclareLaunchArgument("record", default_value="false", choices=["true", "false"],
                              description="record every topic into a bag"),
        DeclareLaunchArgument("bag", default_value="",
                              description="bag directory of record:=true ('' = rosbag2_<date> here)"),
        DeclareLaunchArgument("viewer", default_value="false", choices=["true", "false"],
                              description="serve the topics to Foxglove over WebSocket (needs foxglove-sdk)"),
        DeclareLaunchArgument("sim_params", default_value=os.path.join(config, "sim_bridge.yaml"),
                              description="parameter file of the sim_bridge node"),
        DeclareLaunchArgument("policy_params", default_value=os.path.join(config, "policy.yaml"),
                              description="parameter file of the policy node"),
        Node(package="elm_footstep", executable="sim_bridge", name="sim_bridge", output="screen",
             parameters=[arg("sim_params"), use_sim_time, robot, {"cmd_vel_stamped": stamped}]),
        Node(package="elm_footstep", executable="policy", name="policy", output="screen",
             parameters=[arg("policy_params"), use_sim_time, robot, {"cmd_vel_stamped": stamped,
                                                              "model": ParameterValue(arg("model"), value_type=str)}]),
        Node(package="elm_footstep", executable="teleop", name="teleop", output="screen", prefix="xterm -e",
             parameters=[use_sim_time, {"stamped": stamped}], condition=IfCondition(arg("teleop"))),
        Node(package="elm_footstep", executable="record", name="record", output="screen",
             parameters=[use_sim_time, robot, {"output": ParameterValue(arg("bag"), value_type=str)}],
             condition=IfCondition(arg("record"))),
        Node(package="elm_footstep", executable="viewer", name="viewer", output="screen",
             parameters=[use_sim_time, robot], condition=IfCondition(arg("viewer"))),
    ])
