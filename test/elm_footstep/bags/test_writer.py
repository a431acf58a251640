"""The bag format: what BagWriter writes is a rosbag2 bag that rosbags (an independent, strict reader)
reads back identically, and that BagReader reads back as the same rclpy messages."""
from __future__ import annotations

import math
import subprocess
import sys

import pytest
import yaml

from elm_footstep.bags import (
    BagExistsError,
    BagReader,
    BagWriteError,
    BagWriter,
    UnknownMessageTypeError,
    message_definition,
    partial_path,
    qos_profile,
)
from elm_footstep.bags.cdr import payload_size, trim_payload
from repo_paths import REPO

rosbags_highlevel = pytest.importorskip("rosbags.highlevel")

T0 = 1_700_000_000_000_000_000  # ns


def _messages():
    """Several messages of each type a run records, with distinctive values."""
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import Point, Pose, PoseArray, Twist
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Imu, JointState
    from visualization_msgs.msg import Marker, MarkerArray

    out = []
    for i in range(5):
        stamp = T0 + i * 2_500_000
        sec, nsec = divmod(stamp, 1_000_000_000)
        js = JointState(name=["LF_HAA", "LF_HFE", "LF_KFE"], position=[0.1 * i, -0.5, 1.0 + i],
                        velocity=[], effort=[])  # empty trailing arrays: the padding trap
        js.header.stamp = Time(sec=sec, nanosec=nsec)
        js.header.frame_id = "base"
        odom = Odometry(child_frame_id="base")
        odom.header.frame_id = "odom"
        odom.pose.pose.position.x = 0.4 * i
        odom.pose.pose.orientation.w = 1.0
        odom.pose.covariance[0] = 1e-3 * (i + 1)   # numpy fixed-size array in rclpy
        odom.twist.twist.angular.z = -0.25
        imu = Imu()
        imu.linear_acceleration.z = 9.81 + i
        imu.orientation_covariance[8] = -1.0
        poses = PoseArray(poses=[Pose(position=Point(x=float(k), y=-float(i), z=0.0)) for k in range(4)])
        poses.header.frame_id = "odom"
        markers = MarkerArray(markers=[
            Marker(id=k, type=Marker.SPHERE, ns="footholds", points=[Point(x=1.0, y=2.0, z=float(i))])
            for k in range(2)])
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = sec, nsec
        twist = Twist()
        twist.linear.x, twist.angular.z = 0.4, 0.25 * i
        out += [("/joint_states", js, stamp), ("/odom", odom, stamp), ("/imu/data", imu, stamp),
                ("/footholds", poses, stamp), ("/footholds/markers", markers, stamp),
                ("/clock", clock, stamp), ("/cmd_vel", twist, stamp + 1)]
    return out


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("bags") / "run"
    with BagWriter(path, custom_data={"case": "7"}) as writer:
        writer.add_topic("/cmd_vel", "geometry_msgs/msg/Twist",
                         qos=[qos_profile(reliability="best_effort", depth=5)])
        for topic, msg, stamp in _messages():
            writer.write(topic, msg, stamp)
    return path


def _same(a, b, where=""):
    """Field-wise equality of an rclpy message and a rosbags message (floats exactly)."""
    if hasattr(a, "get_fields_and_field_types"):
        for name in a.get_fields_and_field_types():
            _same(getattr(a, name), getattr(b, name), f"{where}.{name}")
    elif isinstance(a, (list, tuple)) or getattr(a, "ndim", 0) > 0 or type(a).__name__ == "array":
        a_list, b_list = list(a), list(b)
        assert len(a_list) == len(b_list), where
        for k, (x, y) in enumerate(zip(a_list, b_list)):
            _same(x, y, f"{where}[{k}]")
    elif isinstance(a, float) or hasattr(a, "dtype"):
        a, b = float(a), float(b)
        assert a == float(b) or (math.isnan(a) and math.isnan(b)), f"{where}: {a} != {b}"
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


def test_layout_and_metadata(bag):
    files = sorted(p.name for p in bag.iterdir())
    assert files == ["metadata.yaml", "run_0.mcap"]
    assert not partial_path(bag).exists()
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["message_count"] == 35
    assert info["relative_file_paths"] == ["run_0.mcap"]
    assert info["starting_time"]["nanoseconds_since_epoch"] == T0
    assert info["duration"]["nanoseconds"] == 4 * 2_500_000 + 1
    assert info["custom_data"] == {"case": "7"}
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert set(topics) == {"/joint_states", "/odom", "/imu/data", "/footholds", "/footholds/markers", "/clock", "/cmd_vel"}
    for t in topics.values():
        assert t["message_count"] == 5
        assert t["topic_metadata"]["serialization_format"] == "cdr"
        assert t["topic_metadata"]["type_description_hash"].startswith("RIHS01_")
    assert topics["/cmd_vel"]["topic_metadata"]["offered_qos_profiles"][0]["reliability"] == "best_effort"
    assert topics["/odom"]["topic_metadata"]["offered_qos_profiles"] == []


def test_mcap_records_are_ros2(bag):
    from mcap.reader import make_reader

    with open(bag / "run_0.mcap", "rb") as fh:
        reader = make_reader(fh)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count == 35
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
    assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
    # the "rosbag2" metadata record Jazzy writes: what rosbag2 uses when it reads the .mcap alone
    with open(bag / "run_0.mcap", "rb") as fh:
        records = [m for m in make_reader(fh).iter_metadata() if m.name == "rosbag2"]
    assert len(records) == 1
    inner = yaml.safe_load(records[0].metadata["serialized_metadata"])
    assert inner["version"] == 9 and inner["message_count"] == 35
    assert inner == yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    odom = next(s for s in summary.schemas.values() if s.name == "nav_msgs/msg/Odometry")
    text = odom.data.decode()
    # rosbag2's layout: the .msg text, then each dependency after 80 '=' and 'MSG: pkg/Type'
    assert "\n" + "=" * 80 + "\nMSG: geometry_msgs/PoseWithCovariance\n" in text
    assert "\nMSG: builtin_interfaces/Time\n" in text
    assert text.count("MSG: std_msgs/Header\n") == 1


def test_rosbags_reads_back_every_value(bag):
    written = _messages()
    with rosbags_highlevel.AnyReader([bag]) as reader:
        assert {c.topic: c.msgcount for c in reader.connections} == {t: 5 for t, _, _ in written[:7]}
        got = [(c.topic, stamp, reader.deserialize(raw, c.msgtype))
               for c, stamp, raw in reader.messages()]
    assert len(got) == len(written)
    by_topic_written: dict[str, list] = {}
    by_topic_got: dict[str, list] = {}
    for topic, msg, stamp in written:
        by_topic_written.setdefault(topic, []).append((stamp, msg))
    for topic, stamp, msg in got:
        by_topic_got.setdefault(topic, []).append((stamp, msg))
    for topic, items in by_topic_written.items():
        assert [s for s, _ in items] == [s for s, _ in by_topic_got[topic]], topic
        for (_, a), (_, b) in zip(items, by_topic_got[topic]):
            _same(a, b, topic)


def test_own_reader_round_trip(bag):
    written = _messages()
    reader = BagReader(bag)
    got = list(reader.messages())
    assert [(t, s) for t, _, s, _ in got] == [(t, s) for t, _, s in written]
    for (topic, msg, _), item in zip(written, got):
        assert type(item.message) is type(msg), topic
        assert item.message == msg, topic
    assert reader.damage is None
    only = list(reader.messages(["/odom", "/clock"], decode="dynamic"))
    assert [m.topic for m in only] == ["/odom", "/clock"] * 5
    assert only[2].message.pose.pose.position.x == pytest.approx(0.4)
    raw = list(reader.messages(["/cmd_vel"], decode="raw"))
    assert all(isinstance(m.message, bytes) and m.message[:4] == b"\x00\x01\x00\x00" for m in raw)
    window = list(reader.messages(start_ns=T0 + 2_500_000, stop_ns=T0 + 5_000_000))
    assert {m.timestamp_ns for m in window} == {T0 + 2_500_000, T0 + 2_500_001}
    with pytest.raises(Exception, match="no topic"):
        list(reader.messages(["/nope"]))


def test_lone_mcap_and_rosbags_agree(bag):
    reader = BagReader(bag / "run_0.mcap")
    assert reader.topics["/imu/data"].message_count == 5
    assert reader.topics["/imu/data"].type == "sensor_msgs/msg/Imu"
    assert sum(1 for _ in reader.messages()) == 35


def test_trainer_writes_bags_without_rclpy(tmp_path):
    """The trainer never starts rclpy: writing a bag of constructed messages must not import it."""
    script = (
        "import sys\n"
        "from elm_footstep.bags import BagWriter, BagReader\n"
        "from sensor_msgs.msg import JointState\n"
        f"w = BagWriter({str(tmp_path / 'b')!r})\n"
        "for i in range(3):\n"
        "    w.write('/joint_states', JointState(name=['RH_KFE'], position=[float(i)]), 10 + i)\n"
        "w.close()\n"
        f"msgs = list(BagReader({str(tmp_path / 'b')!r}).messages())\n"
        "assert [m.message.position[0] for m in msgs] == [0.0, 1.0, 2.0], msgs\n"
        "assert 'rclpy' not in sys.modules, 'rclpy was imported'\n"
    )
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60,
                            cwd=REPO)
    assert result.returncode == 0, result.stderr


def test_writer_refuses_and_cleans_up(tmp_path):
    from sensor_msgs.msg import Imu

    path = tmp_path / "b"
    with BagWriter(path) as w:
        w.write("/imu/data", Imu(), 5)
    with pytest.raises(BagExistsError):
        BagWriter(path)
    w = BagWriter(path, overwrite=True)
    with pytest.raises(BagWriteError, match="not declared"):
        w.write("/x", object(), 1)
    with pytest.raises(BagWriteError, match="already declared"):
        w.add_topic("/imu/data", "sensor_msgs/msg/Imu")
        w.add_topic("/imu/data", "sensor_msgs/msg/JointState")
    with pytest.raises(BagWriteError, match="absolute"):
        w.add_topic("imu", "sensor_msgs/msg/Imu")
    with pytest.raises(UnknownMessageTypeError, match="foo_msgs"):
        w.add_topic("/foo", "foo_msgs/msg/Bar")
    with pytest.raises(BagWriteError, match="cannot encode"):
        w.write("/imu/data", {"linear_acceleration": {"x": "fast"}}, 1)
    w.close()
    assert sum(1 for _ in BagReader(path).messages()) == 0
    # a block that raises leaves no finished bag and no partial directory
    with pytest.raises(RuntimeError):
        with BagWriter(tmp_path / "c") as w:
            w.write("/imu/data", Imu(), 1)
            raise RuntimeError("boom")
    assert not (tmp_path / "c").exists() and not partial_path(tmp_path / "c").exists()


def test_unfinished_bag_is_not_finished(tmp_path):
    from sensor_msgs.msg import Imu

    w = BagWriter(tmp_path / "open")
    w.write("/imu/data", Imu(), 1)
    w.flush()
    assert not (tmp_path / "open").exists()
    assert partial_path(tmp_path / "open").is_dir()
    reader = BagReader(tmp_path / "open", strict=False)   # finds the partial copy, says so
    assert not reader.finished
    assert [m.topic for m in reader.messages()] == ["/imu/data"]
    assert reader.damage is not None and "without a summary" in reader.damage.reason
    w.close()
    assert BagReader(tmp_path / "open").finished


def test_trim_removes_rclpy_padding():
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    msg = JointState(name=["a"], position=[1.0], velocity=[], effort=[])
    data = serialize_message(msg)
    definition = message_definition("sensor_msgs/msg/JointState")
    size = payload_size("sensor_msgs/msg/JointState", definition, data)
    assert size < len(data)  # rclpy leaves bytes past the message
    trimmed = trim_payload("sensor_msgs/msg/JointState", definition, data)
    assert len(trimmed) % 4 == 0 and len(trimmed) - size < 4
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    assert list(store.deserialize_cdr(trimmed, "sensor_msgs/msg/JointState").position) == [1.0]
    with pytest.raises(ValueError, match="needs"):
        payload_size("sensor_msgs/msg/JointState", definition, data[:20])


def test_reads_bags_written_by_rosbags(tmp_path):
    """Interoperability the other way: a bag written by rosbags (v9, MCAP, with QoS) reads back."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    Imu = store.types["sensor_msgs/msg/Imu"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    Quaternion = store.types["geometry_msgs/msg/Quaternion"]
    Vector3 = store.types["geometry_msgs/msg/Vector3"]
    import numpy as np

    path = tmp_path / "foreign"
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection("/imu/data", "sensor_msgs/msg/Imu", typestore=store)
        for i in range(3):
            msg = Imu(header=Header(stamp=Time(sec=i, nanosec=5), frame_id="imu"),
                      orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0), orientation_covariance=np.full(9, 0.5),
                      angular_velocity=Vector3(x=float(i), y=0.0, z=0.0), angular_velocity_covariance=np.zeros(9),
                      linear_acceleration=Vector3(x=0.0, y=0.0, z=9.81), linear_acceleration_covariance=np.zeros(9))
            writer.write(conn, 100 + i, store.serialize_cdr(msg, "sensor_msgs/msg/Imu"))
    reader = BagReader(path)
    assert reader.topics["/imu/data"].message_count == 3
    got = list(reader.messages())
    assert [m.timestamp_ns for m in got] == [100, 101, 102]
    assert [m.message.angular_velocity.x for m in got] == [0.0, 1.0, 2.0]
    assert got[2].message.header.frame_id == "imu" and list(got[0].message.orientation_covariance) == [0.5] * 9
    assert reader.damage is None


def test_indexed_reading_as_foxglove_does(bag):
    """mcap's seeking reader uses the summary, chunk and message indexes (as Foxglove does) and
    mcap-ros2-support's own decoder: the same 35 messages, in log-time order."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(bag / "run_0.mcap", "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        items = list(reader.iter_decoded_messages(log_time_order=True))
        odom = list(reader.iter_decoded_messages(topics=["/odom"], starting_at=T0 + 5_000_000))
    assert len(items) == 35
    stamps = [message.log_time for _, _, message, _ in items]
    assert stamps == sorted(stamps)
    assert [round(m.pose.pose.position.x, 9) for _, _, _, m in odom] == [0.8, 1.2, 1.6]


def test_split_bag_with_two_storage_files(tmp_path):
    """rosbag2 splits long recordings into several files; channel ids restart in each."""
    from std_msgs.msg import Int32, String

    with BagWriter(tmp_path / "a") as w:
        w.write("/a", Int32(data=1), 10)
    with BagWriter(tmp_path / "b") as w:
        w.write("/b", String(data="two"), 20)
    (tmp_path / "b" / "b_0.mcap").rename(tmp_path / "a" / "b_0.mcap")
    meta = yaml.safe_load((tmp_path / "a" / "metadata.yaml").read_text())
    other = yaml.safe_load((tmp_path / "b" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    info = meta["rosbag2_bagfile_information"]
    info["relative_file_paths"].append("b_0.mcap")
    info["files"] += other["files"]
    info["topics_with_message_count"] += other["topics_with_message_count"]
    info["message_count"] = 2
    (tmp_path / "a" / "metadata.yaml").write_text(yaml.safe_dump(meta))
    got = [(m.topic, m.message.data) for m in BagReader(tmp_path / "a").messages()]
    assert got == [("/a", 1), ("/b", "two")]
    with rosbags_highlevel.AnyReader([tmp_path / "a"]) as reader:
        assert sorted(c.topic for c in reader.connections) == ["/a", "/b"]
        assert sum(1 for _ in reader.messages()) == 2


def test_writer_replaces_a_stale_partial_bag(tmp_path, caplog):
    """A writer killed earlier left NAME.partial/: the next writer of NAME starts afresh."""
    from std_msgs.msg import Int32

    w = BagWriter(tmp_path / "case")
    w.write("/a", Int32(data=1), 1)
    w.flush()  # ... and the process dies here
    with BagWriter(tmp_path / "case") as again:
        again.write("/a", Int32(data=2), 2)
    assert "unfinished bag" in caplog.text
    assert [m.message.data for m in BagReader(tmp_path / "case").messages()] == [2]
    assert not partial_path(tmp_path / "case").exists()
