"""The `record` node across processes: what is published is in the bag (read with rosbags), the bag
is finished cleanly on SIGINT and SIGTERM, a killed recorder leaves a readable truncated bag, and
bad input fails at start-up with a clear message."""
from __future__ import annotations

import signal
import time

import pytest

from elm_footstep.bags import BagReader, BagTruncatedError, partial_path
from ros_testing import wait_for

pytestmark = pytest.mark.ros
rosbags_highlevel = pytest.importorskip("rosbags.highlevel")




def _publish_states(ctx, n, period_s=0.01):
    """Publish n JointState + n Odometry (distinctive values); returns what was sent."""
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState

    pj = ctx.node.create_publisher(JointState, "/joint_states", 100)
    po = ctx.node.create_publisher(Odometry, "/odom", 100)
    wait_for(lambda: pj.get_subscription_count() > 0 and po.get_subscription_count() > 0, 20,
             "the recorder to subscribe", spin=ctx.spin)
    ctx.spin(1.5)  # we see the recorder's subscription; give it time to see our publishers too
    sent = []
    for i in range(n):
        js = JointState(name=["LF_HAA", "LF_HFE"], position=[0.01 * i, -1.0], velocity=[0.5], effort=[])
        od = Odometry(child_frame_id="base")
        od.pose.pose.position.x = 0.4 * i
        od.pose.covariance[35] = float(i)
        pj.publish(js)
        po.publish(od)
        sent.append((js, od))
        ctx.spin(period_s)
    return sent


@pytest.mark.parametrize("stop_signal, topics", [
    # /joint_states typed up front; /odom's type discovered from the graph
    (signal.SIGINT, "topics:=['/joint_states:sensor_msgs/msg/JointState', '/odom']"),
    # every topic (less the default exclusions /rosout and /parameter_events)
    (signal.SIGTERM, "topics:=[]"),
], ids=["SIGINT-named", "SIGTERM-all"])
def test_record_then_signal_finishes_bag(ros, tmp_path, stop_signal, topics):
    ctx, start, _ = ros
    bag = tmp_path / "rec"
    rec = start("elm_footstep.nodes.record", "-p", f"output:={bag}", "-p", topics,
                "-p", "discovery_period_s:=0.1")
    sent = _publish_states(ctx, 40)
    ctx.spin(0.5)  # let the last messages arrive
    rec.signal(stop_signal)
    assert rec.wait(15) == 0, rec.output()
    assert bag.is_dir() and not partial_path(bag).exists(), rec.output()
    with rosbags_highlevel.AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        got = {"/joint_states": [], "/odom": []}
        for conn, _, raw in reader.messages():
            got[conn.topic].append(reader.deserialize(raw, conn.msgtype))
    assert counts == {"/joint_states": 40, "/odom": 40}
    assert [list(m.position) for m in got["/joint_states"]] == [list(js.position) for js, _ in sent]
    assert [m.name for m in got["/joint_states"]] == [["LF_HAA", "LF_HFE"]] * 40
    assert [m.pose.pose.position.x for m in got["/odom"]] == [od.pose.pose.position.x for _, od in sent]
    assert [m.pose.covariance[35] for m in got["/odom"]] == [float(i) for i in range(40)]
    # the MCAP summary (with its Statistics record) was written
    from mcap.reader import make_reader
    with open(bag / "rec_0.mcap", "rb") as fh:
        assert make_reader(fh).get_summary().statistics.message_count == 80


def test_killed_recorder_leaves_readable_partial_bag(ros, tmp_path):
    ctx, start, _ = ros
    bag = tmp_path / "killed"
    rec = start("elm_footstep.nodes.record", "-p", f"output:={bag}",
                "-p", "topics:=['/joint_states:sensor_msgs/msg/JointState', '/odom:nav_msgs/msg/Odometry']",
                "-p", "flush_period_s:=0.2")
    _publish_states(ctx, 30)
    ctx.spin(0.8)  # > flush period: the chunk is on disk
    rec.proc.kill()
    rec.wait(10)
    assert not bag.exists() and partial_path(bag).is_dir()
    reader = BagReader(bag, strict=False)  # finds the .partial copy
    messages = list(reader.messages())
    assert len(messages) == 60
    assert [m.message.position[0] for m in messages if m.topic == "/joint_states"] == [0.01 * i for i in range(30)]
    assert isinstance(reader.damage, BagTruncatedError)
    with pytest.raises(BagTruncatedError, match="killed_0.mcap"):
        list(BagReader(bag).messages())


def test_unknown_type_fails_at_startup(ros, tmp_path):
    _, start, _ = ros
    t0 = time.monotonic()
    rec = start("elm_footstep.nodes.record", "-p", f"output:={tmp_path / 'x'}",
                "-p", "topics:=['/a:foo_msgs/msg/Bar']")
    assert rec.wait(20) == 2
    assert "unknown message type 'foo_msgs/msg/Bar'" in rec.output()
    assert not (tmp_path / "x").exists() and not partial_path(tmp_path / "x").exists()
    assert time.monotonic() - t0 < 20


def test_existing_bag_and_bad_params_fail_at_startup(ros, tmp_path):
    _, start, _ = ros
    (tmp_path / "taken").mkdir()
    rec = start("elm_footstep.nodes.record", "-p", f"output:={tmp_path / 'taken'}")
    assert rec.wait(20) == 2
    assert "already exists" in rec.output()
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**:\n  ros__parameters:\n    max_duration: 3.0\n")
    rec = start("elm_footstep.nodes.record", "--params-file", str(bad))
    assert rec.wait(20) == 2
    assert "has no parameter 'max_duration'" in rec.output() and str(bad) in rec.output()


def test_typed_topic_adapts_to_a_best_effort_publisher(ros, tmp_path):
    """Subscribed (reliable) before any publisher exists, the recorder still records a best-effort one."""
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Imu

    ctx, start, _ = ros
    bag = tmp_path / "be"
    rec = start("elm_footstep.nodes.record", "-p", f"output:={bag}", "-p", "topics:=['/imu/data:sensor_msgs/msg/Imu']",
                "-p", "discovery_period_s:=0.1")
    wait_for(lambda: "recording" in rec.output(), 20, "the recorder to start")
    pub = ctx.node.create_publisher(Imu, "/imu/data", qos_profile_sensor_data)
    wait_for(lambda: pub.get_subscription_count() > 0, 20, "a compatible (best-effort) subscription", spin=ctx.spin)
    ctx.spin(1.0)
    for i in range(20):
        msg = Imu()
        msg.linear_acceleration.z = float(i)
        pub.publish(msg)
        ctx.spin(0.01)
    ctx.spin(0.5)
    rec.signal(signal.SIGINT)
    assert rec.wait(15) == 0, rec.output()
    values = [m.message.linear_acceleration.z for m in BagReader(bag).messages()]
    # best effort may drop under load; what arrives is in order and unaltered
    assert len(values) >= 15 and values == sorted(values) and set(values) <= {float(i) for i in range(20)}
    topic = BagReader(bag).topics["/imu/data"]
    assert topic.offered_qos_profiles[0]["reliability"] == "best_effort"


def test_sim_time_recorder_without_clock_still_stops(ros, tmp_path):
    """Housekeeping timers run on the wall clock: with use_sim_time and no /clock, max_duration_s
    still ends the recording (ROS-time timers would never fire)."""
    _, start, _ = ros
    bag = tmp_path / "noclock"
    rec = start("elm_footstep.nodes.record", "-p", f"output:={bag}", "-p", "use_sim_time:=true",
                "-p", "max_duration_s:=1.0", "-p", "topics:=['/a:std_msgs/msg/Int32']")
    assert rec.wait(20) == 0, rec.output()
    assert BagReader(bag).finished and BagReader(bag).info.message_count == 0


def test_a_repeated_delivery_is_recorded_once():
    """A re-subscription to a transient-local topic (the recorder adapting its QoS to a publisher that
    appeared) gets the publisher's history again: a delivery with the source timestamp and publication
    sequence number of one already recorded is dropped; other messages, and messages without that
    information, are kept."""
    from types import SimpleNamespace

    from elm_footstep.nodes.record_node import SEEN_KEEP, Recorder

    rec = SimpleNamespace(_seen={})
    seen = lambda topic, info: Recorder._seen_before(rec, topic, info)  # noqa: E731
    first = {"source_timestamp": 5, "publication_sequence_number": 1}
    assert not seen("/robot_description", first)
    assert seen("/robot_description", dict(first))
    assert not seen("/odom", first)  # another topic
    assert not seen("/robot_description", {"source_timestamp": 5, "publication_sequence_number": 2})
    assert not seen("/x", None) and not seen("/x", None) and not seen("/x", {})
    for k in range(SEEN_KEEP):  # the oldest is forgotten once SEEN_KEEP newer ones came
        seen("/y", {"source_timestamp": 10 + k, "publication_sequence_number": k})
    assert seen("/y", {"source_timestamp": 10, "publication_sequence_number": 0})  # still remembered
    seen("/y", {"source_timestamp": 10 + SEEN_KEEP, "publication_sequence_number": SEEN_KEEP})
    assert not seen("/y", {"source_timestamp": 10, "publication_sequence_number": 0})  # forgotten now
    assert seen("/y", {"source_timestamp": 10 + SEEN_KEEP - 1, "publication_sequence_number": SEEN_KEEP - 1})
