"""Write rosbag2-compatible bags: a directory with ``metadata.yaml`` (v9) and one ROS 2 MCAP file.

The bag is written under ``<path>.partial/`` and renamed to ``<path>`` only by :meth:`BagWriter.close`
once the MCAP summary (schemas, channels, Statistics, indexes) and metadata.yaml are on disk, so a
half-written bag is never mistaken for a finished one. Messages can be rclpy message objects
(constructed without starting rclpy), dicts/namespaces with the same fields, or CDR bytes.
"""
from __future__ import annotations

import logging
import os
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import yaml
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import CompressionType, Writer as McapWriter

from . import cdr
from .errors import BagExistsError, BagWriteError, UnknownMessageTypeError
from .metadata import TopicInfo, QosDict, dump_qos, metadata_dict, write_metadata
from .msgtypes import message_definition, normalize_type_name, type_description_hash, type_name_of

_log = logging.getLogger(__name__)

PARTIAL_SUFFIX = ".partial"
_COMPRESSION = {"none": CompressionType.NONE, "": CompressionType.NONE,
                "zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}


def partial_path(path: str | os.PathLike[str]) -> Path:
    """Where the bag at ``path`` lives while it is being written."""
    path = Path(path)
    return path.with_name(path.name + PARTIAL_SUFFIX)


@dataclass
class _Topic:
    info: TopicInfo
    channel_id: int
    definition: str
    codec: cdr.Codec | None = None
    first_ns: int | None = None
    last_ns: int | None = None
    sequence: int = 0


class BagWriter:
    """Writer of one rosbag2 bag (MCAP storage, profile ``ros2``, ``ros2msg`` schemas, ``cdr``).

    Args:
        path: the bag directory to create (must not exist unless ``overwrite``).
        compression: MCAP chunk compression, ``"none"`` (default: a truncated bag keeps every
            complete message), ``"zstd"`` or ``"lz4"``.
        chunk_size: bytes buffered per chunk before it is written out.
        overwrite: replace an existing finished bag at ``path``.
        custom_data: string key/values stored in metadata.yaml's ``custom_data``.

    Not thread-safe: write from one thread (the recorder writes from its executor's callbacks).

    Example (no rclpy needed)::

        from sensor_msgs.msg import JointState
        with BagWriter("runs/case_0001") as bag:
            bag.write("/joint_states", JointState(name=["LF_HAA"], position=[0.1]), 1_000_000_000)
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        compression: str = "none",
        chunk_size: int = 256 * 1024,
        overwrite: bool = False,
        custom_data: Mapping[str, str] | None = None,
    ) -> None:
        if compression not in _COMPRESSION:
            raise ValueError(f"compression must be one of none, zstd, lz4 (got {compression!r})")
        self.path = Path(path)
        if self.path.name in ("", ".", ".."):
            raise ValueError(f"bag path {path!r} must name a directory to create")
        if self.path.exists():
            if not overwrite:
                raise BagExistsError(f"bag {self.path} already exists (pass overwrite=True to replace it)")
        self.partial = partial_path(self.path)
        if self.partial.exists():
            _log.warning("removing the unfinished bag %s left by an earlier writer", self.partial)
            shutil.rmtree(self.partial)
        self.partial.mkdir(parents=True)
        self._overwrite = overwrite
        self.file_name = f"{self.path.name}_0.mcap"
        self._fh = open(self.partial / self.file_name, "wb")
        # CRCs everywhere: chunks, the data section and the summary, so readers detect any damage.
        self._mcap = McapWriter(self._fh, chunk_size=chunk_size, compression=_COMPRESSION[compression],
                                enable_crcs=True, enable_data_crcs=True)
        self._mcap.start(profile="ros2", library="elm_footstep.bags (mcap python)")
        self._schemas: dict[str, int] = {}
        self._topics: dict[str, _Topic] = {}
        self._custom = {str(k): str(v) for k, v in (custom_data or {}).items()}
        self._closed = False
        self.message_count = 0

    # --- topics ---------------------------------------------------------------------------------
    def add_topic(
        self,
        topic: str,
        msg_type: str | type,
        *,
        qos: Sequence[QosDict] = (),
        definition: str | None = None,
    ) -> None:
        """Declare ``topic`` with its type (``'pkg/msg/Type'`` or an rclpy message class).

        ``qos``: the offered QoS profiles to store (rosbag2 v9 dicts; see ``metadata.qos_profile``);
        ``definition``: the ``ros2msg`` text, looked up from the installed ``.msg`` files if omitted.
        Declaring a topic twice with the same type is a no-op; with another type, an error.
        """
        self._check_open()
        type_name = normalize_type_name(msg_type if isinstance(msg_type, str) else type_name_of(msg_type))
        existing = self._topics.get(topic)
        if existing is not None:
            if existing.info.type != type_name:
                raise BagWriteError(f"topic {topic!r} is already declared as {existing.info.type}, not {type_name}")
            return
        if not topic.startswith("/"):
            raise BagWriteError(f"topic {topic!r} must be absolute (start with '/') as rosbag2 stores it")
        text = definition if definition is not None else message_definition(type_name)
        schema_id = self._schemas.get(type_name)
        if schema_id is None:
            schema_id = self._mcap.register_schema(type_name, SchemaEncoding.ROS2, text.encode("utf-8"))
            self._schemas[type_name] = schema_id
        type_hash = type_description_hash(type_name)
        qos_list = [dict(p) for p in qos]
        channel_id = self._mcap.register_channel(
            topic=topic,
            message_encoding=MessageEncoding.CDR,
            schema_id=schema_id,
            metadata={"offered_qos_profiles": dump_qos(qos_list), "topic_type_hash": type_hash},
        )
        info = TopicInfo(name=topic, type=type_name, offered_qos_profiles=qos_list, type_description_hash=type_hash)
        self._topics[topic] = _Topic(info=info, channel_id=channel_id, definition=text)

    @property
    def topics(self) -> dict[str, TopicInfo]:
        """The declared topics (message counts so far)."""
        return {name: t.info for name, t in self._topics.items()}

    def definition(self, topic: str) -> str:
        """The ``ros2msg`` schema text stored for ``topic``."""
        return self._topic(topic).definition

    # --- messages -------------------------------------------------------------------------------
    def write(self, topic: str, message: Any, timestamp_ns: int, *, publish_time_ns: int | None = None) -> None:
        """Encode ``message`` to CDR and append it at receive time ``timestamp_ns`` (ns since epoch).

        An undeclared topic is declared from the message's class (rclpy messages only).
        """
        self._check_open()
        if topic not in self._topics:
            try:
                type_name = type_name_of(message)
            except UnknownMessageTypeError:
                raise BagWriteError(
                    f"topic {topic!r} is not declared and {type(message).__name__} is not an rclpy message; "
                    "call add_topic(topic, 'pkg/msg/Type') first") from None
            self.add_topic(topic, type_name)
        entry = self._topics[topic]
        try:
            if entry.codec is None:
                entry.codec = cdr.codec_for(entry.info.type, entry.definition)
            data = entry.codec.encode(message)
        except cdr.CodecError as exc:
            raise BagWriteError(f"cannot encode a {type(message).__name__} as {entry.info.type} on {topic}: {exc}") from exc
        self._append(entry, data, timestamp_ns, publish_time_ns)

    def write_serialized(self, topic: str, data: bytes, timestamp_ns: int, *, publish_time_ns: int | None = None) -> None:
        """Append an already CDR-encoded message (4-byte encapsulation header included)."""
        self._check_open()
        self._append(self._topic(topic), bytes(data), timestamp_ns, publish_time_ns)

    def _append(self, entry: _Topic, data: bytes, timestamp_ns: int, publish_time_ns: int | None) -> None:
        stamp = int(timestamp_ns)
        if stamp < 0:
            raise BagWriteError(f"timestamp {stamp} ns on {entry.info.name} is negative")
        self._mcap.add_message(
            channel_id=entry.channel_id,
            log_time=stamp,
            publish_time=stamp if publish_time_ns is None else int(publish_time_ns),
            data=data,
            sequence=entry.sequence,
        )
        entry.sequence += 1
        entry.info.message_count += 1
        entry.first_ns = stamp if entry.first_ns is None else min(entry.first_ns, stamp)
        entry.last_ns = stamp if entry.last_ns is None else max(entry.last_ns, stamp)
        self.message_count += 1

    def flush(self) -> None:
        """Write the chunk in progress to the file now (a later crash keeps those messages)."""
        self._check_open()
        self._mcap.flush()

    # --- end ------------------------------------------------------------------------------------
    def close(self) -> Path:
        """Finish the MCAP (summary + Statistics), write metadata.yaml, rename into place."""
        if self._closed:
            return self.path
        self._closed = True
        firsts = [t.first_ns for t in self._topics.values() if t.first_ns is not None]
        lasts = [t.last_ns for t in self._topics.values() if t.last_ns is not None]
        start = min(firsts) if firsts else 0
        duration = (max(lasts) - start) if lasts else 0
        document = metadata_dict(
            files=[(self.file_name, start, duration, self.message_count)],
            topics=[t.info for t in self._topics.values()],
            custom_data=self._custom,
        )
        # As rosbag2_storage_mcap (Jazzy) does: the bag's metadata inside the MCAP too. Without it,
        # rosbag2 reading the .mcap alone assumes version 8 and cannot parse v9 QoS profiles.
        self._mcap.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(
            document["rosbag2_bagfile_information"], sort_keys=False)})
        self._mcap.finish()
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self._fh.close()
        write_metadata(self.partial, document)
        if self.path.exists() and self._overwrite:
            shutil.rmtree(self.path)
        os.replace(self.partial, self.path)
        _log.debug("wrote bag %s: %d messages on %d topics, %.3f s",
                  self.path, self.message_count, len(self._topics), duration * 1e-9)
        return self.path

    def abort(self) -> None:
        """Drop the unfinished bag (its ``.partial`` directory) without finishing it."""
        if self._closed:
            return
        self._closed = True
        try:
            self._fh.close()
        finally:
            shutil.rmtree(self.partial, ignore_errors=True)

    @property
    def closed(self) -> bool:
        return self._closed

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        # A block that raised leaves no bag that looks finished.
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def _topic(self, topic: str) -> _Topic:
        entry = self._topics.get(topic)
        if entry is None:
            raise BagWriteError(f"topic {topic!r} is not declared in bag {self.path}; call add_topic first")
        return entry

    def _check_open(self) -> None:
        if self._closed:
            raise BagWriteError(f"bag {self.path} is already closed")


def now_ns() -> int:
    """Wall-clock time in ns since the epoch (the default receive stamp of trainer-written bags)."""
    return time.time_ns()


__all__ = ["BagWriter", "partial_path", "now_ns"]
