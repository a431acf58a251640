"""``viewer``: the sim bridge's topics served live over the Foxglove WebSocket protocol (no ROS install
needed on the viewing side: open Foxglove, "Open connection", ``ws://HOST:PORT``).

Every topic in ``topics`` is subscribed raw and its CDR payloads are forwarded as they are, on a
channel with the ``ros2msg`` schema rosbag2 stores (``cdr`` encoding), so Foxglove decodes them as it
decodes a bag. Besides: ``/tf`` (tf2_msgs/TFMessage; forwarded from the graph where tf2_msgs is
installed, else derived from ``/odom`` + ``/joint_states`` with MuJoCo's kinematics, like the
recorder's ``tf_from_state``), ``/robot_description`` (the URDF, sent again to every client that
subscribes), and ``/scene`` (foxglove.SceneUpdate: the robot's primitives in their link frames and
the thrown ball), so the 3D panel shows the robot walking, its footholds and swing paths and the
ball without any set-up. Time is the simulation's: messages are logged at their own stamps (those
without one at the latest ``/odom`` stamp) and the server broadcasts the ``/odom`` time (Foxglove's
``time`` capability). Works the same on a
bag played by the ``replay`` node. Needs the optional extra: ``pip install '.[viewer]'``
(foxglove-sdk).
"""
from __future__ import annotations

from typing import Sequence

from elm_footstep.frames import DEFAULT_TF_RATE_HZ
from elm_footstep.nodes.common import AT_LEAST_0, NodeSpec, Param, run_node

#: What the sim bridge publishes (and the policy node answers), as recorder-style ``NAME:TYPE`` entries.
DEFAULT_TOPICS = (
    "/clock:rosgraph_msgs/msg/Clock", "/odom:nav_msgs/msg/Odometry", "/joint_states:sensor_msgs/msg/JointState",
    "/imu/data:sensor_msgs/msg/Imu", "/gait_state:sensor_msgs/msg/JointState",
    "/footholds:geometry_msgs/msg/PoseArray", "/footholds/markers:visualization_msgs/msg/MarkerArray",
    "/footholds/swing:visualization_msgs/msg/MarkerArray", "/ball/pose:geometry_msgs/msg/PoseStamped",
    "/cmd_vel/applied:geometry_msgs/msg/TwistStamped", "/diagnostics:diagnostic_msgs/msg/DiagnosticArray",
)

PARAMS = (
    Param("host", "127.0.0.1", "address the WebSocket server binds to ('0.0.0.0' = every interface)"),
    Param("port", 8765, "WebSocket port (Foxglove's default 8765; 0 = any free port, printed at start)", range=(0, 65535)),
    Param("topics", list(DEFAULT_TOPICS), "topics forwarded, each 'NAME:pkg/msg/Type'", str),
    Param("tf_source", "auto", "where /tf comes from: 'graph' (the sim bridge's /tf: needs tf2_msgs), 'state' "
                               "(derived from /odom + /joint_states), 'auto' (graph where tf2_msgs is installed, "
                               "else state), 'off'"),
    Param("tf_rate_hz", DEFAULT_TF_RATE_HZ, "rate of /tf derived from the state, Hz of simulated time (0 = every state)", range=AT_LEAST_0),
    Param("robot", "starleth", "the robot whose /tf is derived from the states: a shipped one (starleth, go1) or a "
                               "robot folder's path"),
    Param("time_rate_hz", 50.0, "how often the server broadcasts the simulation time (the /odom stamps) to its "
                                "clients, Hz of sim time", range=AT_LEAST_0),
)

SPEC = NodeSpec(
    name="viewer",
    executable="viewer",
    summary=__doc__ or "",
    params=PARAMS,
    node_class="elm_footstep.nodes.viewer_node:Viewer",  # imported when the node is built: --help needs no rclpy
    notes="Example: viewer --ros-args -p port:=8765   (then Foxglove: Open connection, ws://localhost:8765)",
)


def main(argv: Sequence[str] | None = None, early_signals: list[int] | None = None) -> int:
    return run_node(SPEC, argv, early_signals)


if __name__ == "__main__":
    raise SystemExit(main())
