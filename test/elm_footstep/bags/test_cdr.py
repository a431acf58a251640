"""The bag module's generated CDR codec against rclpy's C serializer (the reference), on random
messages: our bytes deserialize in rclpy to the same message, and rclpy's bytes decode to it."""
from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from elm_footstep.bags import message_definition
from elm_footstep.bags.cdr import CodecError, codec_for, payload_size

serialization = pytest.importorskip("rclpy.serialization")

floats = st.floats(allow_nan=False, width=64)
names = st.text(alphabet=st.characters(codec="utf-8", exclude_categories=("Cs",), exclude_characters="\0"), max_size=12)


def _codec(cls):
    from elm_footstep.bags import type_name_of
    name = type_name_of(cls)
    return codec_for(name, message_definition(name))


def _check(msg):
    codec = _codec(type(msg))
    ours = codec.encode(msg)
    theirs = serialization.serialize_message(msg)
    assert serialization.deserialize_message(ours, type(msg)) == msg
    assert codec.decode(theirs) == msg
    # rclpy's payload may run past the message (padding); ours ends where the message ends
    assert payload_size(codec.type_name, codec.definition, theirs) == len(ours)
    assert payload_size(codec.type_name, codec.definition, ours) == len(ours)
    return ours


@settings(max_examples=60, deadline=None)
@given(st.lists(names, max_size=12), st.lists(floats, max_size=12), st.lists(floats, max_size=3), floats,
       st.integers(-2**31, 2**31 - 1), st.integers(0, 10**9 - 1))
def test_joint_state(joint_names, position, velocity, effort0, sec, nanosec):
    from sensor_msgs.msg import JointState
    msg = JointState(name=joint_names, position=position, velocity=velocity, effort=[effort0])
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    msg.header.frame_id = "".join(joint_names)[:20]
    _check(msg)


@settings(max_examples=40, deadline=None)
@given(st.lists(floats, min_size=36, max_size=36), st.lists(floats, min_size=9, max_size=9), names)
def test_odometry_and_imu(covariance, cov9, frame):
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu
    odom = Odometry(child_frame_id=frame)
    odom.pose.covariance = covariance
    odom.twist.twist.linear.y = covariance[0]
    _check(odom)
    imu = Imu()
    imu.angular_velocity_covariance = cov9
    imu.linear_acceleration.x = cov9[1]
    _check(imu)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(floats, floats, floats), max_size=5), st.integers(-2**31, 2**31 - 1), st.booleans(),
       st.binary(max_size=20), st.floats(width=32, allow_nan=False))
def test_marker_array_and_bytes(points, marker_id, locked, blob, alpha):
    from geometry_msgs.msg import Point
    from sensor_msgs.msg import CompressedImage
    from std_msgs.msg import ColorRGBA
    from visualization_msgs.msg import Marker, MarkerArray
    marker = Marker(id=marker_id, frame_locked=locked, points=[Point(x=x, y=y, z=z) for x, y, z in points],
                    colors=[ColorRGBA(a=alpha)] * len(points), text="foothold")
    marker.texture = CompressedImage(format="png", data=blob)
    _check(MarkerArray(markers=[marker, Marker(ns="empty")]))


def test_octets_bools_and_empty_messages():
    from std_msgs.msg import Bool, Byte, ByteMultiArray, Empty, UInt8MultiArray
    _check(ByteMultiArray(data=[b"a", b"\x00", b"\xff"]))
    _check(UInt8MultiArray(data=[0, 7, 255]))
    _check(Byte(data=b"\x07"))
    _check(Bool(data=True))
    assert _check(Empty()) == b"\x00\x01\x00\x00\x00"


def test_dicts_default_missing_fields_and_errors():
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    codec = _codec(Twist)
    data = codec.encode({"linear": {"x": 0.4}, "angular": {"z": 0.25}})
    msg = serialization.deserialize_message(data, Twist)
    assert (msg.linear.x, msg.linear.y, msg.angular.z) == (0.4, 0.0, 0.25)
    odom = _codec(Odometry)
    with pytest.raises(CodecError, match="covariance.*36"):
        odom.encode({"pose": {"covariance": [0.0] * 35}})
    with pytest.raises(CodecError, match="str"):
        odom.encode({"child_frame_id": 3})
    with pytest.raises(CodecError):
        odom.encode({"header": {"stamp": {"sec": 2**40}}})
    good = odom.encode(Odometry())
    for cut in (5, len(good) // 2, len(good) - 4):
        with pytest.raises(CodecError):
            odom.decode(good[:cut])
    with pytest.raises(CodecError, match="encapsulation"):
        odom.decode(b"\x00\x00\x00\x00" + good[4:])


def test_decode_to_namespaces_without_the_class():
    codec = codec_for("foo_msgs/msg/Bar", "int32 x\nfloat64[] y\nstring s\nBaz z\n" + "=" * 80 + "\nMSG: foo_msgs/Baz\nbool ok\n")
    data = codec.encode({"x": -3, "y": [1.5, math.pi], "s": "hi", "z": {"ok": True}})
    ns = codec.decode(data, ros=False)
    assert (ns.x, ns.y, ns.s, ns.z.ok) == (-3, [1.5, math.pi], "hi", True)
    with pytest.raises(CodecError, match="not installed"):
        codec.decode(data)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(width=32, allow_nan=False), min_size=6, max_size=6), st.lists(st.integers(0, 255), min_size=3, max_size=3),
       st.booleans(), st.lists(st.floats(width=32, allow_nan=False), max_size=4), names, st.integers(-128, 127), st.integers(0, 65535))
def test_mixed_alignment_scalars(f32, u8, present, cells, location, status, service):
    """Runs of scalars of different sizes (padding depends on where the run starts)."""
    from sensor_msgs.msg import BatteryState, NavSatFix, NavSatStatus
    battery = BatteryState(voltage=f32[0], temperature=f32[1], current=f32[2], charge=f32[3], capacity=f32[4],
                           design_capacity=f32[5], percentage=f32[0], power_supply_status=u8[0],
                           power_supply_health=u8[1], power_supply_technology=u8[2], present=present,
                           cell_voltage=cells, cell_temperature=cells[::-1], location=location, serial_number=location[:3])
    battery.header.frame_id = location
    _check(battery)
    fix = NavSatFix(status=NavSatStatus(status=status, service=service), latitude=float(f32[0]), altitude=1.0,
                    position_covariance_type=u8[0])
    fix.header.frame_id = location[:1]
    _check(fix)


def test_schemas_parse_with_the_public_rosidl_parser():
    """cdr.py parses .msg text with rosidl_adapter's public parser, no private mcap_ros2 names."""
    import ast

    from elm_footstep.bags import cdr, message_definition
    from repo_paths import REPO

    tree = ast.parse((REPO / "elm_footstep" / "bags" / "cdr.py").read_text())
    imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
    imported |= {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    assert "rosidl_adapter.parser" in imported
    assert not any(m.startswith("mcap_ros2") for m in imported), imported
    names = [name for name, _ in cdr.split_definition("nav_msgs/msg/Odometry", message_definition("nav_msgs/msg/Odometry"))]
    assert names[0] == "nav_msgs/msg/Odometry"
    assert {"std_msgs/Header", "geometry_msgs/PoseWithCovariance", "geometry_msgs/Twist"} <= set(names)
