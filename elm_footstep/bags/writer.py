"""Write rosbag2-compatible bags: a directory with ``metadata.yaml`` (v9) and ROS 2 MCAP files.

The bag is written under ``<path>.partial/`` and renamed to ``<path>`` only by :meth:`BagWriter.close`
once the MCAP summary (schemas, channels, Statistics, indexes) and metadata.yaml are on disk, so a
half-written bag is never mistaken for a finished one. With ``max_bag_size`` / ``max_bag_duration_s``
(as rosbag2's) the bag is split: the current ``.mcap`` is finished and writing goes on in the next
(``NAME_0.mcap``, ``NAME_1.mcap``, ...), all listed in metadata.yaml. Messages can be rclpy message
objects (constructed without starting rclpy), dicts/namespaces with the same fields, or CDR bytes.

A write that fails (a full disk: ENOSPC; a file-size limit: EFBIG) stops the writer: it raises
:class:`~elm_footstep.bags.errors.BagWriteError` (the OSError in :attr:`BagWriter.failure`) and
accepts no more messages, and :meth:`BagWriter.close` then finishes the bag from what is on disk:
the file is cut back to the end of its last complete chunk (MCAP records are written whole, one
group per write), ended with a summary of what it holds there (schemas, channels, Statistics, chunk
indexes: the sink keeps the index of each chunk it wrote) and a Footer, and metadata.yaml lists the
messages up to there.
"""
from __future__ import annotations

import logging
import os
import shutil
import struct
import time
import zlib
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import yaml
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import Channel, ChunkIndex, DataEnd, Footer, Schema, Statistics, SummaryOffset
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


_OP_CHUNK, _OP_MESSAGE_INDEX = 0x06, 0x07
_CHUNK_HEAD = struct.Struct("<BQQQQI")  # opcode, length, start time, end time, uncompressed size, CRC
_U32, _U64, _INDEX_HEAD = struct.Struct("<I"), struct.Struct("<Q"), struct.Struct("<BQH")
_POINTS_KEPT = 8  # complete-prefix points remembered per file (a full disk may leave no room for the last)
_MAGIC = b"\x89MCAP0\r\n"
# (topic -> (messages, first ns, last ns)) of the messages on disk at a commit point
# what a file holds at a point where it is complete:
# (offset, chunks written, messages per topic, messages, first ns, last ns)
_Point = tuple[int, int, dict[str, int], int, int | None, int]


class _Sink:
    """The MCAP writer's output stream: unbuffered writes to one file (so what the writer wrote
    survives a killed process), remembering the end of the last write that leaves a valid MCAP
    (the mcap writer writes whole records, a chunk then its message indexes: the file is complete
    again after the message indexes), and the index of every chunk written (from the records'
    headers), so that a file cut back after a failed write can still get its summary."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | getattr(os, "O_CLOEXEC", 0), 0o644)
        self.pos = 0
        self.committed = 0  # end of the last complete record group
        self.commits = 0
        self.chunks: list[ChunkIndex] = []  # of the chunks written with their message indexes
        self._chunk: ChunkIndex | None = None  # written, its message indexes not yet

    def write(self, data: Any) -> int:
        view = memoryview(data).cast("B")
        size = view.nbytes
        if not size:
            return 0
        done = 0
        while done < size:
            done += os.write(self.fd, view[done:])  # OSError (ENOSPC, EFBIG...) goes to the caller
        start, self.pos = self.pos, self.pos + size
        if view[0] == _OP_CHUNK:  # its message indexes follow: the file is complete only after them
            self._chunk = _chunk_index(view, start)
            return size
        if self._chunk is not None and view[0] == _OP_MESSAGE_INDEX:
            self._chunk.message_index_offsets = _message_index_offsets(view, start)
            self._chunk.message_index_length = size
            self.chunks.append(self._chunk)
        self._chunk = None
        self.committed = self.pos
        self.commits += 1
        return size

    def tell(self) -> int:
        return self.pos

    def flush(self) -> None:
        """Nothing buffered here: every write went to the file."""

    def close(self) -> None:
        if self.fd >= 0:
            try:
                os.close(self.fd)
            finally:
                self.fd = -1


def _channel_metadata(info: TopicInfo) -> dict[str, str]:
    """An MCAP channel's metadata as rosbag2 writes it."""
    return {"offered_qos_profiles": dump_qos(info.offered_qos_profiles), "topic_type_hash": info.type_description_hash}


def _chunk_index(record: memoryview, offset: int) -> ChunkIndex:
    """The ChunkIndex of the Chunk record ``record`` written at ``offset`` (its header read back)."""
    _, _, start_ns, end_ns, uncompressed, _ = _CHUNK_HEAD.unpack_from(record)
    pos = _CHUNK_HEAD.size
    (name_len,) = _U32.unpack_from(record, pos)
    compression = bytes(record[pos + 4:pos + 4 + name_len]).decode("utf-8")
    (compressed,) = _U64.unpack_from(record, pos + 4 + name_len)
    return ChunkIndex(message_start_time=start_ns, message_end_time=end_ns, chunk_start_offset=offset,
                      chunk_length=record.nbytes, message_index_offsets={}, message_index_length=0,
                      compression=compression, compressed_size=compressed, uncompressed_size=uncompressed)


def _message_index_offsets(records: memoryview, offset: int) -> dict[int, int]:
    """{channel id: file offset} of the MessageIndex records ``records`` written at ``offset``."""
    out: dict[int, int] = {}
    pos = 0
    while pos < records.nbytes:
        _, length, channel_id = _INDEX_HEAD.unpack_from(records, pos)
        out[channel_id] = offset + pos
        pos += 9 + length
    return out


@dataclass
class _Topic:
    info: TopicInfo
    channel_id: int
    definition: str
    codec: cdr.Codec | None = None
    sequence: int = 0
    first_file: int = 0  # the storage file it was declared in
    # in the current storage file
    file_count: int = 0


class BagWriter:
    """Writer of one rosbag2 bag (MCAP storage, profile ``ros2``, ``ros2msg`` schemas, ``cdr``).

    Args:
        path: the bag directory to create (must not exist unless ``overwrite``).
        compression: MCAP chunk compression, ``"none"`` (default: a truncated bag keeps every
            complete message), ``"zstd"`` or ``"lz4"``.
        chunk_size: bytes buffered per chunk before it is written out.
        overwrite: replace an existing finished bag at ``path``.
        custom_data: string key/values stored in metadata.yaml's ``custom_data``.
        max_bag_size: split the bag when its current file reaches this many bytes (0: never), checked
            as chunks are written, so a file may pass it by up to one chunk (rosbag2's ``max_bag_size``).
        max_bag_duration_s: split when a message is this much later than the first of its file (0: never).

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
        max_bag_size: int = 0,
        max_bag_duration_s: float = 0.0,
    ) -> None:
        if compression not in _COMPRESSION:
            raise ValueError(f"compression must be one of none, zstd, lz4 (got {compression!r})")
        if max_bag_size < 0 or max_bag_duration_s < 0:
            raise ValueError(f"max_bag_size and max_bag_duration_s must be >= 0 (got {max_bag_size}, {max_bag_duration_s})")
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
        self._chunk_size, self._compression = chunk_size, _COMPRESSION[compression]
        self._max_size = int(max_bag_size)
        self._max_duration_ns = int(round(max_bag_duration_s * 1e9))
        self._split = bool(self._max_size or self._max_duration_ns)
        self._schemas: dict[str, int] = {}
        self._topics: dict[str, _Topic] = {}
        self._custom = {str(k): str(v) for k, v in (custom_data or {}).items()}
        self._closed = False
        self.message_count = 0
        #: the OSError that stopped writing (a full disk), None while writes succeed
        self.failure: OSError | None = None
        # finished files: (name, start ns, duration ns, messages), as metadata.yaml lists them
        self._files: list[tuple[str, int, int, int]] = []
        self._current = False  # a storage file is open (False once finished, or when the next could not start)
        self._open_file()

    # --- storage files ----------------------------------------------------------------------------
    def _open_file(self) -> None:
        """Start the next storage file, declaring in it every topic declared so far."""
        name = f"{self.path.name}_{len(self._files)}.mcap"
        sink = _Sink(self.partial / name)
        # CRCs everywhere: chunks, the data section and the summary, so readers detect any damage.
        mcap = McapWriter(sink, chunk_size=self._chunk_size, compression=self._compression,
                          enable_crcs=True, enable_data_crcs=True)
        try:
            mcap.start(profile="ros2", library="elm_footstep.bags (mcap python)")
        except OSError:  # not even its header: no such file in the bag
            sink.close()
            (self.partial / name).unlink(missing_ok=True)
            raise
        self.file_name, self._sink, self._mcap, self._current = name, sink, mcap, True
        self._file_count = 0
        self._file_first: int | None = None
        self._file_last = -1
        self._seen_commits = self._sink.commits
        # the last few points where the file is a complete MCAP prefix: (offset, what it holds, messages);
        # after a failed write the file ends at the newest one where its DataEnd and Footer still fit
        self._points: deque[_Point] = deque([(self._sink.committed, 0, {}, 0, None, -1)], maxlen=_POINTS_KEPT)
        self._schemas = {}
        for entry in self._topics.values():
            entry.channel_id = self._register(entry.info, entry.definition)

    def _register(self, info: TopicInfo, text: str) -> int:
        """Schema (once per type and file) and channel of a topic in the current file; its channel id."""
        schema_id = self._schemas.get(info.type)
        if schema_id is None:
            schema_id = self._mcap.register_schema(info.type, SchemaEncoding.ROS2, text.encode("utf-8"))
            self._schemas[info.type] = schema_id
        return self._mcap.register_channel(topic=info.name, message_encoding=MessageEncoding.CDR,
                                           schema_id=schema_id, metadata=_channel_metadata(info))

    def _file_entry(self) -> tuple[str, int, int, int]:
        first = self._file_first or 0
        return (self.file_name, first, (self._file_last - first) if self._file_first is not None else 0,
                self._file_count)

    def _document(self, files: Sequence[tuple[str, int, int, int]]) -> dict[str, Any]:
        return metadata_dict(files=files, topics=[t.info for t in self._topics.values()], custom_data=self._custom)

    def _finish_file(self) -> None:
        """Finish the current storage file (summary, footer, fsync) and close it."""
        document = self._document([*self._files, self._file_entry()])
        # As rosbag2_storage_mcap (Jazzy) does: the bag's metadata inside the MCAP too. Without it,
        # rosbag2 reading the .mcap alone assumes version 8 and cannot parse v9 QoS profiles.
        self._mcap.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(
            document["rosbag2_bagfile_information"], sort_keys=False)})
        self._mcap.finish()
        os.fsync(self._sink.fd)
        self._sink.close()
        self._files.append(self._file_entry())
        self._current = False

    def _next_file(self) -> None:
        """Split: finish this storage file and go on in the next one."""
        try:
            self._finish_file()  # on failure the file stays current: close() ends it from disk
            self._open_file()
        except OSError as exc:
            self._fail(exc)
        _log.info("bag %s: split into %s", self.path, self.file_name)

    def _fail(self, exc: OSError) -> None:
        """A write failed: stop writing (close() finishes the bag from what is on disk) and raise."""
        if self.failure is None:
            self.failure = exc
            _log.error("bag %s: writing %s failed (%s); no more messages are written, %d are on disk",
                       self.path, self.file_name, exc.strerror or exc, self._on_disk())
        raise BagWriteError(f"bag {self.path}: cannot write {self.file_name}: {exc.strerror or exc}") from exc

    def _commit(self) -> None:
        """The file is complete up to here (the sink's last write): remember what it holds."""
        self._seen_commits = self._sink.commits
        self._points.append((self._sink.committed, len(self._sink.chunks),
                             {name: t.file_count for name, t in self._topics.items()},
                             self._file_count, self._file_first, self._file_last))

    def _on_disk(self) -> int:
        return sum(f[3] for f in self._files) + (self._points[-1][3] if self._current else 0)

    def _end_file(self, sink: _Sink, points: Sequence[_Point]) -> _Point:
        """Cut the file back to the newest of ``points`` where its end fits, and end it; that point."""
        error: OSError | None = None
        for point in points:  # the newest first: a summary if it fits, else a footer only
            for with_summary in (True, False):
                offset, n_chunks, counts, messages, first, last = point
                tail = self._summary(offset, sink.chunks[:n_chunks], counts, messages, first, last, with_summary)
                try:
                    os.ftruncate(sink.fd, offset)
                    written = 0
                    while written < len(tail):
                        written += os.pwrite(sink.fd, tail[written:], offset + written)
                    os.fsync(sink.fd)
                    if not with_summary:
                        _log.warning("bag %s: no room for a summary in %s; ended with a footer only",
                                     self.path, self.file_name)
                    return point
                except OSError as exc:  # no room for it there: try one complete chunk earlier
                    error = exc
        _log.error("bag %s: cannot end %s after the failure (%s): it stays without a footer",
                   self.path, self.file_name, getattr(error, "strerror", None) or error)
        return points[-1]

    def _summary(self, offset: int, chunks: Sequence[ChunkIndex], counts: Mapping[str, int], messages: int,
                 first: int | None, last: int, with_summary: bool = True) -> bytes:
        """What ends the current file cut back to ``offset``: DataEnd, a summary (schemas, channels,
        Statistics, chunk indexes, summary offsets) of what it holds there, Footer, magic; without
        the summary (``with_summary`` False), DataEnd, Footer and magic: 58 bytes."""
        topics = [t for name, t in self._topics.items() if name in counts]
        schemas = {t.info.type: Schema(id=self._schemas[t.info.type], name=t.info.type, encoding=SchemaEncoding.ROS2,
                                       data=t.definition.encode("utf-8")) for t in topics}
        groups: list[tuple[int, list[Any]]] = [
            (Opcode.SCHEMA, list(schemas.values())),
            (Opcode.CHANNEL, [Channel(id=t.channel_id, topic=t.info.name, message_encoding=MessageEncoding.CDR,
                                      schema_id=self._schemas[t.info.type], metadata=_channel_metadata(t.info))
                              for t in topics]),
            (Opcode.STATISTICS, [Statistics(
                message_count=messages, schema_count=len(schemas), channel_count=len(topics), attachment_count=0,
                metadata_count=0, chunk_count=len(chunks), message_start_time=first or 0,
                message_end_time=max(last, 0), channel_message_counts={t.channel_id: counts[t.info.name] for t in topics})]),
            (Opcode.CHUNK_INDEX, list(chunks)),
        ]
        end = RecordBuilder()
        DataEnd(data_section_crc=0).write(end)  # 0: no CRC of the data section (each chunk keeps its own)
        data_end = end.end()
        if not with_summary:
            Footer(summary_start=0, summary_offset_start=0, summary_crc=0).write(end)
            return data_end + end.end() + _MAGIC
        summary_start = offset + len(data_end)
        summary = RecordBuilder()
        offsets = []
        for opcode, records in groups:
            group_start = summary.count
            for record in records:
                record.write(summary)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + group_start,
                                         group_length=summary.count - group_start))
        summary_offset_start = summary_start + summary.count
        for record in offsets:
            record.write(summary)
        data = summary.end()
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, summary_offset_start), zlib.crc32(data))
        Footer(summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc).write(end)
        return data_end + data + end.end() + _MAGIC

    def _end_from_disk(self) -> None:
        """After a failed write: cut the current file back to its last complete record group and
        end it there (DataEnd, summary, Footer: a few kB); where they do not fit, at an earlier
        complete point, and where no summary fits, with a Footer only (readers then scan the file).
        The topics' counts become those of the messages kept."""
        sink = self._sink
        point: _Point = (sink.committed, 0, {}, 0, None, -1)
        try:
            point = self._end_file(sink, list(reversed(self._points)))
        finally:
            sink.close()
        _, _, snapshot, kept, first, last = point
        lost = self._file_count - kept
        here = len(self._files)
        for name in [n for n, t in self._topics.items() if t.first_file == here and n not in snapshot]:
            del self._topics[name]  # declared after the last complete chunk kept: no channel on disk
        for name, entry in self._topics.items():
            count = snapshot.get(name, 0)
            entry.info.message_count -= entry.file_count - count
            entry.file_count = count
        self.message_count -= lost
        self._file_count = kept
        self._file_first, self._file_last = first, last
        self._files.append(self._file_entry())
        self._current = False
        _log.warning("bag %s: %d messages lost with the failed write; %d kept", self.path, lost, self.message_count)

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
        info = TopicInfo(name=topic, type=type_name, offered_qos_profiles=[dict(p) for p in qos],
                         type_description_hash=type_description_hash(type_name))
        try:
            channel_id = self._register(info, text)
        except OSError as exc:  # registering may write out the chunk in progress
            self._fail(exc)
        if self._sink.commits != self._seen_commits:  # it did: every message so far is on disk
            self._commit()
        self._topics[topic] = _Topic(info=info, channel_id=channel_id, definition=text, first_file=len(self._files))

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
        if self._split and self._file_count and (
                (self._max_size and self._sink.pos >= self._max_size)
                or (self._max_duration_ns and stamp - self._file_first >= self._max_duration_ns)):
            self._next_file()
        try:
            self._mcap.add_message(
                channel_id=entry.channel_id,
                log_time=stamp,
                publish_time=stamp if publish_time_ns is None else int(publish_time_ns),
                data=data,
                sequence=entry.sequence,
            )
        except OSError as exc:  # the chunk this message completed could not be written
            self._fail(exc)
        entry.sequence += 1
        entry.info.message_count += 1
        entry.file_count += 1
        self._file_count += 1
        if self._file_first is None or stamp < self._file_first:
            self._file_first = stamp
        if stamp > self._file_last:
            self._file_last = stamp
        self.message_count += 1
        if self._sink.commits != self._seen_commits:  # this message completed a chunk, now on disk
            self._commit()

    def flush(self) -> None:
        """Write the chunk in progress to the file now (a later crash keeps those messages)."""
        self._check_open()
        try:
            self._mcap.flush()
        except OSError as exc:
            self._fail(exc)
        if self._sink.commits != self._seen_commits:
            self._commit()

    # --- end ------------------------------------------------------------------------------------
    def close(self) -> Path:
        """Finish the MCAP (summary + Statistics), write metadata.yaml, rename into place.

        After a failed write (:attr:`failure`), or if finishing fails, the bag is finished from what
        is on disk (see the module docstring) and still renamed into place; a BagWriteError only if
        even metadata.yaml cannot be written (the ``.partial`` bag stays, readable by BagReader).
        """
        if self._closed:
            return self.path
        self._closed = True
        if self.failure is None:
            try:
                self._finish_file()
            except OSError as exc:
                self.failure = exc
                _log.error("bag %s: finishing %s failed (%s)", self.path, self.file_name, exc.strerror or exc)
        if self.failure is not None and self._current:  # else it failed to start the next file
            self._end_from_disk()
        document = self._document(self._files)
        try:
            write_metadata(self.partial, document)
            if self.path.exists() and self._overwrite:
                shutil.rmtree(self.path)
            os.replace(self.partial, self.path)
        except OSError as exc:
            raise BagWriteError(f"bag {self.path}: cannot write {self.partial / 'metadata.yaml'} "
                                f"({exc.strerror or exc}); the unfinished bag stays in {self.partial}") from exc
        info = document["rosbag2_bagfile_information"]
        _log.debug("wrote bag %s: %d messages on %d topics in %d files, %.3f s", self.path, self.message_count,
                   len(self._topics), len(self._files), info["duration"]["nanoseconds"] * 1e-9)
        return self.path

    @property
    def files(self) -> list[str]:
        """The storage files of the bag so far (relative names, as metadata.yaml lists them)."""
        return [f[0] for f in self._files] + ([self.file_name] if self._current else [])

    def abort(self) -> None:
        """Drop the unfinished bag (its ``.partial`` directory) without finishing it."""
        if self._closed:
            return
        self._closed = True
        try:
            self._sink.close()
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
        if self.failure is not None:
            raise BagWriteError(f"bag {self.path}: writing already stopped by a failed write "
                                f"({self.failure.strerror or self.failure}); close() finishes it")


def now_ns() -> int:
    """Wall-clock time in ns since the epoch (the default receive stamp of trainer-written bags)."""
    return time.time_ns()


__all__ = ["BagWriter", "partial_path", "now_ns"]
