"""The `record` node on a full disk (a file-size limit, RLIMIT_FSIZE, with SIGXFSZ ignored: writes
fail with EFBIG): it stops recording, finishes a bag of what reached the disk (read by rosbags),
says so and exits 1; with max_bag_size it splits the bag into several files."""
from __future__ import annotations

import signal

import pytest

from elm_footstep.bags import BagReader, partial_path, read_metadata
from elm_footstep.bench.fault_scenarios import file_size_limit
from ros_testing import wait_for

pytestmark = pytest.mark.ros
rosbags_highlevel = pytest.importorskip("rosbags.highlevel")

TOPICS = "topics:=['/joint_states:sensor_msgs/msg/JointState']"


def _publish_until(ctx, rec, n_max: int, stop=lambda: False) -> int:
    """Publish JointStates (position[0] = index) at ~400 Hz until n_max, the recorder exits or stop()."""
    from sensor_msgs.msg import JointState

    pub = ctx.node.create_publisher(JointState, "/joint_states", 1000)
    wait_for(lambda: pub.get_subscription_count() > 0, 20, "the recorder to subscribe", spin=ctx.spin)
    ctx.spin(1.0)
    sent = 0
    while sent < n_max and rec.proc.poll() is None and not stop():
        pub.publish(JointState(name=["LF_HAA"] * 12, position=[float(sent)] * 12))
        sent += 1
        ctx.spin(0.0025)
    return sent


def test_recorder_on_a_full_disk_finishes_its_bag_and_exits_1(ros, tmp_path):
    ctx, start, _ = ros
    bag = tmp_path / "full"
    rec = start("elm_footstep.nodes.record", "-p", f"output:={bag}", "-p", TOPICS, "-p", "chunk_size:=4096",
                "-p", "flush_period_s:=0.2", preexec_fn=file_size_limit(60_000))
    sent = _publish_until(ctx, rec, 5000)
    code = rec.wait(20)
    out = rec.output()
    assert code == 1, out
    assert sent < 5000, out  # it stopped by itself
    assert "cannot write the bag" in out and "File too large" in out and "recording stopped" in out, out
    assert "finished bag" in out and "after a failed write" in out, out
    assert bag.is_dir() and not partial_path(bag).exists(), out
    info = read_metadata(bag / "metadata.yaml")
    positions = [m.message.position[0] for m in BagReader(bag).messages()]  # strict: no damage
    assert 0 < len(positions) == info.message_count < sent
    assert positions == sorted(positions) and len(set(positions)) == len(positions)
    with rosbags_highlevel.AnyReader([bag]) as reader:
        assert sum(1 for _ in reader.messages()) == len(positions)


def test_recorder_splits_by_size(ros, tmp_path):
    ctx, start, _ = ros
    bag = tmp_path / "split"
    rec = start("elm_footstep.nodes.record", "-p", f"output:={bag}", "-p", TOPICS, "-p", "chunk_size:=4096",
                "-p", "max_bag_size:=20000")
    sent = _publish_until(ctx, rec, 400)
    ctx.spin(0.5)
    rec.signal(signal.SIGINT)
    assert rec.wait(15) == 0, rec.output()
    info = read_metadata(bag / "metadata.yaml")
    assert len(info.files) >= 3, info.files
    with rosbags_highlevel.AnyReader([bag]) as reader:
        got = [reader.deserialize(raw, c.msgtype).position[0] for c, _, raw in reader.messages()]
    assert got == [m.message.position[0] for m in BagReader(bag).messages()]
    assert len(got) == info.message_count and len(got) >= 0.9 * sent  # reliable: nothing lost


def test_recorder_whose_disk_fills_while_finishing_exits_1(ros, tmp_path):
    """Nothing reaches the disk before SIGINT (one big chunk, no periodic flush): finishing the bag
    fails; the bag is still finished (empty, readable) and the exit code says it failed."""
    ctx, start, _ = ros
    bag = tmp_path / "late"
    rec = start("elm_footstep.nodes.record", "-p", f"output:={bag}", "-p", TOPICS, "-p", "chunk_size:=10000000",
                "-p", "flush_period_s:=0.0", preexec_fn=file_size_limit(20_000))
    sent = _publish_until(ctx, rec, 200)
    ctx.spin(0.5)
    rec.signal(signal.SIGINT)
    code = rec.wait(20)
    out = rec.output()
    assert code == 1 and sent == 200, out
    assert "finishing late_0.mcap failed" in out and "after a failed write" in out, out
    assert bag.is_dir() and not partial_path(bag).exists(), out
    assert read_metadata(bag / "metadata.yaml").message_count == 0
    assert list(BagReader(bag).messages()) == []
