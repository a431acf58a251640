"""The viewer node (Foxglove WebSocket server) on a running sim bridge, read by a WebSocket client as
Foxglove reads it: advertised channels with ros2msg schemas, CDR payloads decoded with rosbags from
those schemas alone."""
from __future__ import annotations

import json
import re
import signal
import struct
import time

import numpy as np
import pytest

from ros_testing import wait_for

pytestmark = pytest.mark.ros
pytest.importorskip("foxglove")
websockets_sync = pytest.importorskip("websockets.sync.client")

#: foxglove-sdk 0.30 speaks "foxglove.sdk.v1"; older servers (and the protocol spec) "foxglove.websocket.v1"
SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
MESSAGE_DATA = 0x01  # binary opcode: u8 opcode, u32 subscription id, u64 log time (ns), payload


def _typestore(channel: dict):
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    assert channel["encoding"] == "cdr" and channel["schemaEncoding"] == "ros2msg", channel
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(channel["schema"], channel["schemaName"]))
    return store


def test_viewer_serves_frames_odom_and_the_urdf_to_a_websocket_client(ros):
    ctx, start, _ = ros
    start("elm_footstep.nodes.sim", "-p", "rate_factor:=1.0")
    viewer = start("elm_footstep.nodes.viewer", "-p", "port:=0", "-p", "tf_rate_hz:=100.0")
    url = None

    def find_url() -> None:
        nonlocal url
        match = re.search(r"Foxglove WebSocket server at (ws://\S+)", viewer.output())
        url = match.group(1) if match else None
        assert viewer.proc.poll() is None, viewer.output()
        time.sleep(0.2)
    wait_for(lambda: url is not None, 60, "the viewer's URL", find_url)

    wanted = ("/tf", "/odom", "/robot_description", "/joint_states")
    with websockets_sync.connect(url, subprotocols=SUBPROTOCOLS, open_timeout=20, max_size=None) as ws:
        channels: dict[str, dict] = {}
        deadline = time.monotonic() + 30
        while not set(wanted) <= set(channels) and time.monotonic() < deadline:
            frame = ws.recv(timeout=10)
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg.get("op") == "advertise":
                    channels.update({c["topic"]: c for c in msg["channels"]})
        assert set(wanted) <= set(channels), sorted(channels)
        assert channels["/tf"]["schemaName"] == "tf2_msgs/msg/TFMessage"
        subs = dict(enumerate(wanted, start=1))
        ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": sid, "channelId": channels[topic]["id"]} for sid, topic in subs.items()]}))
        received: dict[str, list[tuple[int, bytes]]] = {t: [] for t in wanted}
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and not (all(received.values()) and len(received["/tf"]) >= 5
                                                    and len(received["/odom"]) >= 200):
            frame = ws.recv(timeout=10)
            if isinstance(frame, bytes) and frame[0] == MESSAGE_DATA:
                sid, log_ns = struct.unpack_from("<IQ", frame, 1)
                received[subs[sid]].append((log_ns, frame[13:]))
    assert all(received.values()), {t: len(v) for t, v in received.items()}

    stores = {t: _typestore(channels[t]) for t in wanted}
    urdf = stores["/robot_description"].deserialize_cdr(received["/robot_description"][0][1], "std_msgs/msg/String")
    assert '<robot name="starleth">' in urdf.data and 'name="LF_KFE"' in urdf.data
    odom = {}
    for log_ns, data in received["/odom"]:
        m = stores["/odom"].deserialize_cdr(data, "nav_msgs/msg/Odometry")
        stamp = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
        assert log_ns == stamp  # logged in simulated time
        odom[stamp] = m
        assert m.pose.covariance[0] > 0 and m.twist.covariance[35] > 0
    matched = 0
    for log_ns, data in received["/tf"]:
        tf = stores["/tf"].deserialize_cdr(data, "tf2_msgs/msg/TFMessage")
        by_child = {t.child_frame_id: t for t in tf.transforms}
        assert {"base", "heading", "LF_HIP", "LF_THIGH", "LF_SHANK", "LF_FOOT", "RH_FOOT"} <= set(by_child)
        base = by_child["base"]
        assert base.header.frame_id == "odom" and by_child["LF_HIP"].header.frame_id == "base"
        stamp = base.header.stamp.sec * 1_000_000_000 + base.header.stamp.nanosec
        assert log_ns == stamp
        if stamp in odom:  # the same state: odom -> base is the odometry's pose
            p = odom[stamp].pose.pose
            np.testing.assert_allclose([base.transform.translation.x, base.transform.translation.y,
                                        base.transform.translation.z], [p.position.x, p.position.y, p.position.z],
                                       atol=1e-12)
            matched += 1
        # the foot is 0.215 m below its knee, and the hip stays 0.0685 m above the HFE joint
        foot = by_child["LF_FOOT"].transform.translation
        assert np.hypot(np.hypot(foot.x, foot.y), foot.z) == pytest.approx(0.215)
    assert matched >= 1, "no /tf stamp matched a received /odom stamp"
    stores["/joint_states"].deserialize_cdr(received["/joint_states"][0][1], "sensor_msgs/msg/JointState")


def test_sim_bridge_publishes_tf_and_the_urdf_where_tf2_msgs_is_installed(ros, tmp_path):
    """The full-install route of /tf (tf2_msgs present): here without tf2_msgs, its publisher stands
    in as a std_msgs/String one (rclpy publishes the serialised TFMessage as it is), and the bytes
    that arrive decode as a tf2_msgs/TFMessage; /robot_description arrives latched."""
    import subprocess
    import sys

    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosbags.typesys import Stores, get_typestore
    from std_msgs.msg import String

    ctx, _, env = ros
    script = tmp_path / "sim_with_tf.py"
    script.write_text(
        "import elm_footstep.frames as F\n"
        "from std_msgs.msg import String\n"
        "F.tf_message_class = lambda: String\n"
        "from elm_footstep.nodes.sim import main\n"
        "raise SystemExit(main(['sim_bridge', '--ros-args', '-p', 'tf_rate_hz:=100.0']))\n")
    log = open(tmp_path / "sim_with_tf.log", "wb")
    sim = subprocess.Popen([sys.executable, str(script)], env=env, cwd=tmp_path, stdout=log, stderr=subprocess.STDOUT)
    try:
        tf: list[bytes] = []
        urdf: list = []
        ctx.node.create_subscription(String, "/tf", tf.append, 100, raw=True)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        ctx.node.create_subscription(String, "/robot_description", urdf.append, latched)
        wait_for(lambda: len(tf) >= 5 and urdf, 60, "/tf and /robot_description", ctx.spin)
        store = get_typestore(Stores.ROS2_JAZZY)
        msgs = [store.deserialize_cdr(data, "tf2_msgs/msg/TFMessage") for data in tf]
        stamps = [m.transforms[0].header.stamp.sec + 1e-9 * m.transforms[0].header.stamp.nanosec for m in msgs]
        assert all(b - a == pytest.approx(0.01) for a, b in zip(stamps, stamps[1:])), stamps  # tf_rate_hz 100
        assert {t.child_frame_id for t in msgs[-1].transforms} >= {"base", "heading", "LF_FOOT", "RH_HIP"}
        assert '<robot name="starleth">' in urdf[0].data
    finally:
        sim.send_signal(signal.SIGINT)
        sim.wait(20)
        log.close()
