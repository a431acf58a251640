"""The ``viewer`` node's rclpy class, :class:`Viewer`: raw subscriptions forwarded to a Foxglove
WebSocket server (foxglove-sdk). Its parameters, ``--help`` and ``main()`` are in
``elm_footstep.nodes.viewer``, which imports this module only when it builds the node.
"""
from __future__ import annotations

import threading
from typing import Any

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future

from elm_footstep import frames as F
from elm_footstep.bags import message_class, message_definition
from elm_footstep.nodes.common import StartupError, declare_parameters
from elm_footstep.nodes.record import parse_topic_list
from elm_footstep.nodes.viewer import PARAMS

TF_SOURCES = ("auto", "graph", "state", "off")
SCENE_TOPIC = "/scene"
BALL_RADIUS_M = 0.08  # sim_bridge/assets/scene_ball.xml
BALL_RGBA = (0.9, 0.5, 0.1, 1.0)


def _stamped(type_name: str) -> bool:
    """Whether a payload of ``type_name`` starts with a time stamp (a Header, or a Clock's time):
    such messages are logged at their own stamp (:func:`elm_footstep.frames.cdr_stamp_ns`)."""
    fields = list(message_class(type_name).get_fields_and_field_types().items())
    return bool(fields) and fields[0][1] in ("std_msgs/Header", "builtin_interfaces/Time")


class Viewer(Node):
    """Forwards the sim bridge's topics (and /tf, the URDF, scene primitives) to Foxglove clients."""

    def __init__(self) -> None:
        super().__init__("viewer")
        p = self.p = declare_parameters(self, PARAMS)
        try:
            import foxglove
        except ImportError:
            raise StartupError("the viewer needs foxglove-sdk: pip install '.[viewer]'") from None
        self._fox = foxglove
        if p.tf_source not in TF_SOURCES:
            raise StartupError(f"parameter 'tf_source' must be one of {', '.join(TF_SOURCES)}, got {p.tf_source!r}")
        topics = parse_topic_list(p.topics)
        untyped = [t for t, ty in topics.items() if ty is None]
        if untyped:
            raise StartupError(f"parameter 'topics': give each topic's type as NAME:pkg/msg/Type ({untyped[0]} has none)")
        tf_class = F.tf_message_class()
        tf_source = p.tf_source if p.tf_source != "auto" else ("graph" if tf_class is not None else "state")
        if tf_source == "graph" and tf_class is None:
            raise StartupError("tf_source 'graph' needs tf2_msgs (a full ROS install); use 'state'")
        self.finished = Future()
        self.lock = threading.Lock()
        self.sim_ns = 0
        self._next_time_ns = 0
        self._time_period_ns = int(1e9 / p.time_rate_hz) if p.time_rate_hz > 0 else 0
        self._latched: dict[str, bytes] = {}
        self._decode_pose = None
        self._scene_sent = False
        if tf_source == "state":
            for needed in ("/odom", "/joint_states"):
                if needed not in topics:
                    raise StartupError(f"tf_source 'state' needs {needed} among the topics")
        try:
            self.server = foxglove.start_server(
                name="elm_footstep", host=p.host, port=p.port, capabilities=[foxglove.Capability.Time],
                server_listener=_listener(self, foxglove))
        except Exception as exc:  # noqa: BLE001 - the SDK raises its own error types (address in use, ...)
            raise StartupError(f"cannot serve on {p.host}:{p.port}: {exc}") from None
        self.channels: dict[str, Any] = {}
        self._time_topic = "/odom" if "/odom" in topics else "/clock"
        best_effort = QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT)  # never slows a publisher
        for topic, type_name in topics.items():
            self._forward(topic, type_name, best_effort)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self._forward(F.ROBOT_DESCRIPTION_TOPIC, F.ROBOT_DESCRIPTION_TYPE, latched, latch=True)
        self._state_frames = None
        if tf_source == "graph":
            self._forward(F.TF_TOPIC, F.TF_TYPE, QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
        elif tf_source == "state":
            self._state_frames = F.StateFrames(p.tf_rate_hz, robot=p.robot)
            self.channels[F.TF_TOPIC] = self._channel(F.TF_TOPIC, F.TF_TYPE)
        from foxglove.channels import SceneUpdateChannel

        self.scene = SceneUpdateChannel(SCENE_TOPIC)
        self._robot_scene = _robot_scene(foxglove.messages, p.robot)
        self.url = f"ws://{p.host}:{self.server.port}"
        self.get_logger().info(f"Foxglove WebSocket server at {self.url} (tf from {tf_source}); "
                               f"Foxglove: Open connection -> Foxglove WebSocket -> {self.url}")

    # ------------------------------------------------------------------ set-up
    def _channel(self, topic: str, type_name: str) -> Any:
        fox = self._fox
        schema = fox.Schema(name=type_name, encoding="ros2msg", data=message_definition(type_name).encode("utf-8"))
        return fox.Channel(topic, schema=schema, message_encoding="cdr")

    def _forward(self, topic: str, type_name: str, qos: QoSProfile, latch: bool = False) -> None:
        channel = self.channels[topic] = self._channel(topic, type_name)
        stamped = type_name != F.TF_TYPE and _stamped(type_name)
        cls = F.tf_message_class() if type_name == F.TF_TYPE else message_class(type_name)

        def on_message(data: bytes, topic: str = topic) -> None:
            stamp = F.cdr_stamp_ns(data) if stamped and len(data) >= 12 else None
            self._on_message(topic, channel, data, stamp, latch)
        self.create_subscription(cls, topic, on_message, qos, raw=True)

    # ------------------------------------------------------------------ data
    def _on_message(self, topic: str, channel: Any, data: bytes, stamp_ns: int | None, latch: bool) -> None:
        if topic == self._time_topic and stamp_ns is not None:
            # the viewer's clock: the state's stamps (a replayed bag's /clock may run on another time base;
            # a replay that loops goes back in time, and so does the clock)
            if stamp_ns < self.sim_ns:
                self._next_time_ns = 0
            self.sim_ns = stamp_ns
            if self._time_period_ns and stamp_ns >= self._next_time_ns:
                self._next_time_ns = stamp_ns + self._time_period_ns
                self.server.broadcast_time(stamp_ns)
        log_ns = stamp_ns if stamp_ns is not None else self.sim_ns
        if latch:
            with self.lock:
                self._latched[topic] = data
        channel.log(data, log_time=log_ns)
        frames = self._state_frames
        if frames is not None:
            if topic == "/joint_states":
                frames.joint_states(data)
            elif topic == "/odom":
                out = frames.odom(data)
                if out is not None:
                    self.channels[F.TF_TOPIC].log(out[1], log_time=out[0])
                    self._log_robot_scene(out[0], only_if_new=True)
        if topic == "/ball/pose":
            self._log_ball(data, log_ns)

    def _log_robot_scene(self, stamp_ns: int, only_if_new: bool = False) -> None:
        if only_if_new and self._scene_sent:
            return
        self._scene_sent = True
        self.scene.log(self._robot_scene, log_time=stamp_ns)

    def _log_ball(self, data: bytes, stamp_ns: int) -> None:
        m = self._fox.messages
        if self._decode_pose is None:
            from geometry_msgs.msg import PoseStamped

            from elm_footstep.messages import raw_decoder
            self._decode_pose = raw_decoder(PoseStamped)
        position = self._decode_pose(data).pose.position
        x, y, z = position.x, position.y, position.z
        stamp = m.Timestamp(stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000)
        ball = m.SceneEntity(
            timestamp=stamp, frame_id="odom", id="ball", lifetime=m.Duration(0, 200_000_000),
            spheres=[m.SpherePrimitive(
                pose=m.Pose(position=m.Vector3(x=x, y=y, z=z), orientation=m.Quaternion(w=1.0)),
                size=m.Vector3(x=2 * BALL_RADIUS_M, y=2 * BALL_RADIUS_M, z=2 * BALL_RADIUS_M),
                color=m.Color(r=BALL_RGBA[0], g=BALL_RGBA[1], b=BALL_RGBA[2], a=BALL_RGBA[3]))])
        self.scene.log(m.SceneUpdate(entities=[ball]), log_time=stamp_ns)

    def on_client_subscribe(self, topic: str) -> None:
        """A client subscribed ``topic``: send it what is latched (the URDF) or sent once (the scene)."""
        if topic == SCENE_TOPIC:
            self._log_robot_scene(self.sim_ns)
            return
        with self.lock:
            data = self._latched.get(topic)
        if data is not None:
            self.channels[topic].log(data, log_time=self.sim_ns)

    def close(self) -> None:
        self.server.stop()


def _listener(viewer: Viewer, foxglove: Any) -> Any:
    """A foxglove-sdk ServerListener that re-sends latched data to each new subscriber."""
    class Listener(foxglove.ServerListener):
        def on_subscribe(self, client: Any, channel: Any) -> None:
            viewer.on_client_subscribe(channel.topic)
    return Listener()


def _robot_scene(m: Any, robot: str | None = None) -> Any:
    """foxglove.SceneUpdate of the robot's primitives (``sim_bridge.description.link_primitives``),
    one frame-locked entity per link: the 3D panel draws the robot from ``/tf`` alone."""
    from sim_bridge.description import link_primitives

    by_link: dict[str, dict[str, list]] = {}
    for prim in link_primitives(robot=robot):
        w, x, y, z = prim.quaternion_wxyz
        pose = m.Pose(position=m.Vector3(x=prim.position[0], y=prim.position[1], z=prim.position[2]),
                      orientation=m.Quaternion(x=x, y=y, z=z, w=w))
        size = m.Vector3(x=prim.size[0], y=prim.size[1], z=prim.size[2])
        color = m.Color(r=prim.rgba[0], g=prim.rgba[1], b=prim.rgba[2], a=prim.rgba[3])
        shapes = by_link.setdefault(prim.link, {"cubes": [], "spheres": [], "cylinders": []})
        if prim.shape == "box":
            shapes["cubes"].append(m.CubePrimitive(pose=pose, size=size, color=color))
        elif prim.shape == "sphere":
            shapes["spheres"].append(m.SpherePrimitive(pose=pose, size=size, color=color))
        else:
            shapes["cylinders"].append(m.CylinderPrimitive(pose=pose, size=size, bottom_scale=1.0, top_scale=1.0,
                                                           color=color))
    return m.SceneUpdate(entities=[m.SceneEntity(frame_id=link, id=f"robot/{link}", frame_locked=True, **shapes)
                                   for link, shapes in by_link.items()])
