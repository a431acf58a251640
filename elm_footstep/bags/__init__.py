"""The one bag format of elm_footstep: rosbag2-compatible bags (metadata.yaml v9 + ROS 2 MCAP).

What the trainer writes, the recorder records, the replay node plays and the dataset builder reads
are the same bags, readable by ``ros2 bag play``, Foxglove and ``rosbags``. No rclpy needed:
messages are the rclpy message classes (plain Python objects) or CDR bytes.

Writing::

    from elm_footstep.bags import BagWriter
    from sensor_msgs.msg import JointState
    with BagWriter("runs/case_0001") as bag:          # written as runs/case_0001.partial/, renamed on close
        bag.write("/joint_states", JointState(name=["LF_HAA"], position=[0.1]), timestamp_ns=1_000_000_000)

Reading::

    from elm_footstep.bags import BagReader
    for topic, msg_type, stamp_ns, msg in BagReader("runs/case_0001").messages(["/joint_states"]):
        ...

A damaged file yields its complete messages, then raises BagTruncatedError / BagCorruptError with
the file and byte offset (``strict=False``: ends quietly and keeps the error in ``reader.damage``);
``salvage_bag(damaged, new)`` copies what is readable into a finished bag.
On the command line: ``python -m elm_footstep.bags info BAG`` and ``... salvage BAG NEW``.
"""
from .errors import (
    BagCorruptError,
    BagDamagedError,
    BagDecodeError,
    BagError,
    BagExistsError,
    BagFormatError,
    BagTruncatedError,
    BagWriteError,
    UnknownMessageTypeError,
)
from .metadata import METADATA_FILE, BagInfo, QosDict, TopicInfo, qos_profile, read_metadata
from .msgtypes import message_class, message_definition, normalize_type_name, type_description_hash, type_name_of
from .reader import BagMessage, BagReader, read_bag
from .salvage import salvage_bag
from .writer import BagWriter, now_ns, partial_path

__all__ = [
    "BagCorruptError", "BagDamagedError", "BagDecodeError", "BagError", "BagExistsError", "BagFormatError",
    "BagTruncatedError", "BagWriteError", "UnknownMessageTypeError",
    "METADATA_FILE", "BagInfo", "QosDict", "TopicInfo", "qos_profile", "read_metadata",
    "message_class", "message_definition", "normalize_type_name", "type_description_hash", "type_name_of",
    "BagMessage", "BagReader", "read_bag",
    "BagWriter", "now_ns", "partial_path", "salvage_bag",
]
