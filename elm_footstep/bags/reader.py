"""Read rosbag2 MCAP bags record by record, surviving truncation and corruption.

The reader walks the MCAP file front to back (it never needs the summary section), so a bag whose
recorder was killed mid-write still yields every complete message; where the damage starts it stops
and raises :class:`~elm_footstep.bags.errors.BagTruncatedError` or
:class:`~elm_footstep.bags.errors.BagCorruptError` naming the file and byte offset (or, with
``strict=False``, records that error in :attr:`BagReader.damage` and ends quietly). A chunk cut off
mid-way still gives up the complete messages inside it (uncompressed, zstd or lz4).

Damage that chunk CRCs cannot see (a flipped record opcode, a duplicated chunk, a zeroed page) is
looked for before a chunk's messages are handed out: each chunk must match the summary's chunk
index (when the file has an intact summary), its message index records, and its declared time
range; what could not be checked is listed in :attr:`BagReader.unverified`.

Messages come in file order, which for recorded and trainer-written bags is receive-time order.
"""
from __future__ import annotations

import logging
import mmap
import os
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Iterator, NamedTuple

from . import cdr
from .errors import (
    BagCorruptError,
    BagDamagedError,
    BagDecodeError,
    BagError,
    BagFormatError,
    BagTruncatedError,
    UnknownMessageTypeError,
)
from .metadata import METADATA_FILE, BagInfo, TopicInfo, _parse_qos, open_regular, read_metadata
from .msgtypes import message_class
from .writer import PARTIAL_SUFFIX

_log = logging.getLogger(__name__)

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
OP_MESSAGE_INDEX, OP_ATTACHMENT, OP_METADATA, OP_DATA_END = 0x07, 0x09, 0x0C, 0x0F
_KNOWN_OPCODES = frozenset(range(0x01, 0x10))
# Records that belong in the summary section only (chunk index, attachment index, statistics,
# metadata index, summary offset): one in the data section is damage, e.g. a flipped opcode byte.
_SUMMARY_ONLY = frozenset({0x08, 0x0A, 0x0B, 0x0D, 0x0E})
_REC = struct.Struct("<BQ")
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")
_MSG_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
DECODE_MODES = ("ros", "dynamic", "raw")
# Bounds on what a compressed chunk may declare: writers use chunks of 256 kB (ours) to a few MB
# (rosbag2), and ROS data compresses far less than 1024x; zeros compress more, hence the slack.
MAX_CHUNK_BYTES = 256 * 1024 * 1024
MAX_EXPANSION = 1024
CHUNK_SLACK_BYTES = 16 * 1024 * 1024


class BagMessage(NamedTuple):
    """One message: ``(topic, type, timestamp_ns, message)``; ``message`` depends on ``decode``."""

    topic: str
    type: str
    timestamp_ns: int
    message: Any


@dataclass
class _Schema:
    name: str
    encoding: str
    data: str


@dataclass
class _Channel:
    id: int
    schema_id: int
    topic: str
    encoding: str
    metadata: dict[str, str]


class _Short(Exception):
    """A record reaches past the end of the available bytes."""


class _Bad(Exception):
    """A record's bytes are not valid MCAP."""


class _Cursor:
    """Bounds-checked little-endian reads from a buffer."""

    __slots__ = ("buf", "pos", "end")

    def __init__(self, buf: Any, pos: int = 0, end: int | None = None) -> None:
        self.buf, self.pos, self.end = buf, pos, len(buf) if end is None else end

    def take(self, n: int) -> bytes | memoryview:
        if n < 0 or self.pos + n > self.end:
            raise _Short()
        view = self.buf[self.pos:self.pos + n]
        self.pos += n
        return view

    def u16(self) -> int:
        return _U16.unpack(self.take(2))[0]

    def u32(self) -> int:
        return _U32.unpack(self.take(4))[0]

    def u64(self) -> int:
        return _U64.unpack(self.take(8))[0]

    def string(self) -> str:
        try:
            return str(self.take(self.u32()), "utf-8")
        except UnicodeDecodeError as exc:
            raise _Bad(f"string is not UTF-8: {exc}") from None


def _parse_schema(c: _Cursor) -> tuple[int, _Schema]:
    sid = c.u16()
    name, encoding = c.string(), c.string()
    data = bytes(c.take(c.u32()))
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise _Bad(f"schema {name!r} is not UTF-8: {exc}") from None
    return sid, _Schema(name, encoding, text)


def _parse_map(c: _Cursor) -> dict[str, str]:
    """An MCAP map<string, string>: byte length, then key/value strings."""
    meta_len = c.u32()
    meta_end = c.pos + meta_len
    if meta_end > c.end:
        raise _Short()
    meta: dict[str, str] = {}
    while c.pos < meta_end:
        key = c.string()
        meta[key] = c.string()
    if c.pos != meta_end:
        raise _Bad("map overruns its length")
    return meta


def _parse_channel(c: _Cursor) -> _Channel:
    cid, sid = c.u16(), c.u16()
    topic, encoding = c.string(), c.string()
    return _Channel(cid, sid, topic, encoding, _parse_map(c))


def _expansion_limit(compressed_bytes: int) -> int:
    """Most uncompressed bytes a chunk of ``compressed_bytes`` may declare: a chunk header is not
    trusted to size an allocation (a 14 kB file could otherwise expand to gigabytes)."""
    return min(MAX_CHUNK_BYTES, CHUNK_SLACK_BYTES + MAX_EXPANSION * compressed_bytes)


def _inflate(compression: str, data: bytes, limit: int, *, partial: bool) -> bytes:
    """At most ``limit`` decompressed bytes of a chunk's records, decoded piece by piece so that
    no more than ``limit`` is ever allocated, whatever the stream claims.

    ``partial``: the chunk is cut off; what decodes before the cut is returned, errors are not raised.
    """
    out = bytearray()
    try:
        if compression == "zstd":
            import zstandard
            stream = zstandard.ZstdDecompressor().stream_reader(data)
            while len(out) < limit:
                piece = stream.read(min(1 << 20, limit - len(out)))
                if not piece:
                    break
                out += piece
        elif compression == "lz4":
            import lz4.frame
            out += lz4.frame.LZ4FrameDecompressor().decompress(data, max_length=limit)
        else:
            raise _Bad(f"unsupported chunk compression {compression!r}")
    except _Bad:
        raise
    except Exception as exc:  # noqa: BLE001 - zstandard.ZstdError, RuntimeError of lz4...
        if not partial:
            raise _Bad(f"{compression} chunk does not decompress: {exc}") from None
        _log.debug("cut %s chunk decodes up to byte %d: %s", compression, len(out), exc)
    return bytes(out)


def _crc(buf: Any, start: int, stop: int) -> int:
    """CRC32 of buf[start:stop], in slices (buf may be a large mmap)."""
    crc = 0
    step = 1 << 24
    for offset in range(start, stop, step):
        crc = zlib.crc32(buf[offset:min(stop, offset + step)], crc)
    return crc


def _resolve_files(path: Path) -> tuple[list[Path], BagInfo | None, bool]:
    """(storage files, metadata or None, finished?) of a bag directory, .partial directory or .mcap."""
    try:
        return _resolve(path)
    except OSError as exc:  # a name too long, a loop of links, no permission...
        raise BagFormatError(f"cannot open bag {path}: {exc.strerror or exc}") from None


def _resolve(path: Path) -> tuple[list[Path], BagInfo | None, bool]:
    if path.is_file():
        if path.name == METADATA_FILE:
            return _resolve(path.parent)
        return [path], None, True
    if not path.exists():
        partial = path.with_name(path.name + PARTIAL_SUFFIX)
        if partial.is_dir():
            _log.warning("bag %s was never finished; reading its partial copy %s", path, partial)
            return _resolve(partial)
        raise BagFormatError(f"no bag at {path}")
    if not path.is_dir():
        raise BagFormatError(f"{path} is neither a bag directory nor an .mcap file")
    meta_path = path / METADATA_FILE
    if meta_path.exists():  # a metadata.yaml that is not a regular file is refused by read_metadata
        info = read_metadata(meta_path)
        files = [path / Path(p).name for p in info.files]
        missing = [str(f) for f in files if not f.is_file()]
        if missing:
            raise BagFormatError(f"{meta_path} lists storage files that are missing: {missing}")
        if not files:
            raise BagFormatError(f"{meta_path} lists no storage files")
        return files, info, not path.name.endswith(PARTIAL_SUFFIX)
    files = sorted(path.glob("*.mcap"))
    if not files:
        raise BagFormatError(f"{path} has neither {METADATA_FILE} nor an .mcap file: not a bag")
    odd = [str(f) for f in files if not f.is_file()]  # a FIFO would block the reader forever
    if odd:
        raise BagFormatError(f"{path} holds .mcap entries that are not regular files: {odd}")
    return files, None, False


class BagReader:
    """Reader of one bag: a rosbag2 directory (finished or ``.partial``) or a lone ``.mcap``.

    Args:
        path: the bag directory, its metadata.yaml, or an ``.mcap`` file.
        strict: raise the damage error after the last good message (default); if False, log it,
            keep it in :attr:`damage` and end the iteration quietly.
    """

    def __init__(self, path: str | os.PathLike[str], *, strict: bool = True) -> None:
        self.path = Path(path)
        self.strict = strict
        self.files, self.info, self.finished = _resolve_files(self.path)
        self.damage: BagDamagedError | None = None
        self.skipped: list[BagDecodeError] = []
        # what could not be verified before messages were handed out (e.g. a file without an
        # intact summary has no chunk index to check its chunks against)
        self.unverified: list[str] = []
        self._scanned_topics: dict[str, TopicInfo] | None = None
        self._definitions: dict[str, str] = {}

    # --- what is inside -------------------------------------------------------------------------
    @property
    def topics(self) -> dict[str, TopicInfo]:
        """Topics of the bag: from metadata.yaml, else from a scan of the storage files."""
        if self.info is not None:
            return dict(self.info.topics)
        if self._scanned_topics is None:
            found: dict[str, TopicInfo] = {}
            for channel, schema, _, _ in self._records():
                info = found.get(channel.topic)
                if info is None:
                    info = found[channel.topic] = TopicInfo(
                        name=channel.topic, type=schema.name if schema else "",
                        offered_qos_profiles=_parse_qos(channel.metadata.get("offered_qos_profiles"), str(self.path)),
                        type_description_hash=channel.metadata.get("topic_type_hash", ""),
                    )
                info.message_count += 1
            self._scanned_topics = found
        return dict(self._scanned_topics)

    def definition(self, type_name: str) -> str | None:
        """The ``ros2msg`` text stored for ``type_name`` (known once messages were read)."""
        return self._definitions.get(type_name)

    def __iter__(self) -> Iterator[BagMessage]:
        return self.messages()

    def messages(
        self,
        topics: Iterable[str] | None = None,
        *,
        decode: str = "ros",
        start_ns: int | None = None,
        stop_ns: int | None = None,
    ) -> Iterator[BagMessage]:
        """Yield ``(topic, type, timestamp_ns, message)`` in file order.

        Args:
            topics: only these topics (all if None); a topic the bag does not have is an error.
            decode: ``"ros"`` (instances of the rclpy message classes), ``"dynamic"`` (attribute
                namespaces built from the stored schema: works for types not installed) or
                ``"raw"`` (CDR bytes, e.g. to publish them serialized).
            start_ns, stop_ns: only messages with ``start_ns <= timestamp < stop_ns``.
        """
        if decode not in DECODE_MODES:
            raise ValueError(f"decode must be one of {DECODE_MODES} (got {decode!r})")
        wanted: set[str] | None = None
        if topics is not None:
            wanted = set(topics)
            known = set(self.topics)
            missing = sorted(wanted - known)
            if missing:
                raise BagError(f"bag {self.path} has no topic(s) {missing}; it has {sorted(known)}")
        decoders: dict[tuple[str, int], Any] = {}  # channel ids are per storage file
        for channel, schema, offset, (log_time, payload) in self._records():
            if wanted is not None and channel.topic not in wanted:
                continue
            if start_ns is not None and log_time < start_ns:
                continue
            if stop_ns is not None and log_time >= stop_ns:
                continue
            type_name = schema.name if schema else ""
            if decode == "raw":
                yield BagMessage(channel.topic, type_name, log_time, bytes(payload))
                continue
            key = (str(self._current_file), channel.id)
            decoder = decoders.get(key)
            if decoder is None:
                try:
                    decoder = self._decoder(channel, schema, decode)
                except cdr.CodecError as exc:  # the schema gives no codec: each message is undecodable
                    decoder = _refuse(exc)
                decoders[key] = decoder
            try:
                message = decoder(bytes(payload))
            except UnknownMessageTypeError:
                raise
            except Exception as exc:  # noqa: BLE001 - CodecError, or a field the installed class lacks
                error = BagDecodeError(self._current_file, offset,
                                       f"{channel.topic} ({type_name}) payload does not decode: {exc}",
                                       self._count)
                if self.strict:
                    raise error from exc
                _log.warning("%s; skipped", error)
                self.skipped.append(error)
                continue
            yield BagMessage(channel.topic, type_name, log_time, message)

    def _decoder(self, channel: _Channel, schema: _Schema | None, decode: str) -> Any:
        """The decode function of a channel (CodecError when its schema gives no codec)."""
        if schema is None or schema.encoding != "ros2msg":
            raise BagFormatError(
                f"{self._current_file}: topic {channel.topic} has no ros2msg schema "
                f"({schema.encoding if schema else 'none'}); read it with decode='raw'")
        if channel.encoding != "cdr":
            raise BagFormatError(f"{self._current_file}: topic {channel.topic} is encoded {channel.encoding!r}, not cdr")
        codec = cdr.codec_for(schema.name, schema.data)
        if decode == "dynamic":
            return lambda data: codec.decode(data, ros=False)
        message_class(schema.name)  # an uninstalled type fails here, with its name
        return codec.decode

    # --- the record walk ------------------------------------------------------------------------
    def _damage(self, error: BagDamagedError) -> None:
        self.damage = error
        if self.strict:
            raise error
        _log.warning("%s", error)

    def _records(self) -> Iterator[tuple[_Channel, _Schema | None, int, tuple[int, memoryview]]]:
        self.damage = None
        self.unverified = []
        self._count = 0
        for path in self.files:
            self._current_file = path
            fh, size = open_regular(path)  # a FIFO in the file's place must not hang the reader
            with fh:
                if size == 0:
                    self._damage(BagTruncatedError(path, 0, "the file is empty", self._count))
                    return
                # Slicing the mmap copies (no exported buffers), so it can always be closed.
                with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
                    error = yield from self._walk(path, mm, size)
                if error is not None:
                    self._damage(error)
                    return

    def _note_unverified(self, path: Path, what: str) -> None:
        """Say (once per file and kind) what could not be checked before messages were handed out."""
        note = f"{path}: {what}"
        if note not in self.unverified:
            self.unverified.append(note)
            _log.info("%s", note)

    def _walk(self, path: Path, buf: Any, size: int):  # generator; returns damage or None
        schemas: dict[int, _Schema] = {}
        channels: dict[int, _Channel] = {}

        def truncated(offset: int, reason: str) -> BagDamagedError:
            return BagTruncatedError(path, offset, reason, self._count)

        def corrupt(offset: int, reason: str) -> BagDamagedError:
            return BagCorruptError(path, offset, reason, self._count)

        head = bytes(buf[:8])
        if head != MAGIC:
            if len(head) < 8 and MAGIC.startswith(head):
                return truncated(0, "the file ends inside the MCAP magic")
            return corrupt(0, "not an MCAP file (bad magic)")

        # What a chunk's CRC cannot vouch for (the record layout around the chunks) is checked
        # against the summary's chunk index when the file has an intact one, and against each
        # chunk's own message index and time range always.
        index, why_not = _chunk_index(buf, size)
        if index is None:
            self._note_unverified(path, f"{why_not}: chunks were not checked against a chunk index")
        visited: set[int] = set()
        signatures: dict[tuple, int] = {}

        def inner(records: memoryview, base: int | None, chunk_offset: int, cut: bool,
                  times: tuple[int, int], found: list):
            """Parse a chunk's records into ``found`` as (channel, schema, offset, (log_time,
            payload), record start); return the damage or None. Nothing is handed out here."""
            c = _Cursor(records)
            first, last = times
            while c.pos < c.end:
                start = c.pos
                where = chunk_offset if base is None else base + start
                try:
                    opcode, length = _REC.unpack(c.take(9))
                    body = _Cursor(c.take(length))
                except _Short:
                    if cut:
                        return truncated(where, "the file ends inside a chunk"
                                         + ("" if base is not None else " (compressed; its complete part was read)"))
                    return corrupt(where, "a record overruns its chunk")
                try:
                    if opcode == OP_SCHEMA:
                        sid, schema = _parse_schema(body)
                        schemas[sid] = schema
                        self._definitions[schema.name] = schema.data
                    elif opcode == OP_CHANNEL:
                        channel = _parse_channel(body)
                        channels[channel.id] = channel
                    elif opcode == OP_MESSAGE:
                        cid, _, log_time, _ = _MSG_HEAD.unpack(body.take(_MSG_HEAD.size))
                        channel = channels.get(cid)
                        if channel is None:
                            return corrupt(where, f"message on unknown channel {cid}")
                        if not first <= log_time <= last:
                            return corrupt(where, f"message log time {log_time} is outside its chunk's "
                                                  f"declared range {first}..{last}")
                        found.append((channel, schemas.get(channel.schema_id), where,
                                      (log_time, body.buf[body.pos:body.end]), start))
                    elif opcode not in _KNOWN_OPCODES:
                        return corrupt(where, f"invalid record opcode 0x{opcode:02x} inside a chunk")
                except (_Short, _Bad, struct.error) as exc:
                    return corrupt(where, f"malformed record (opcode 0x{opcode:02x}) in chunk: {exc or 'too short'}")
            return None

        def hand_out(found: list):
            for channel, schema, where, message, _ in found:
                self._count += 1
                yield channel, schema, where, message

        pos = 8
        in_summary = False
        chunked = False
        while True:
            if pos == size:
                if in_summary:
                    return truncated(pos, "the file ends inside the summary section (all messages were read)")
                return truncated(pos, "the file ends without a summary or footer")
            if pos + 9 > size:
                return truncated(pos, "the file ends inside a record header")
            opcode, length = _REC.unpack_from(buf, pos)
            if opcode not in _KNOWN_OPCODES:
                return corrupt(pos, f"invalid record opcode 0x{opcode:02x}")
            if index is not None and pos in index and opcode != OP_CHUNK:
                return corrupt(pos, f"the chunk index lists a chunk here, the record is opcode 0x{opcode:02x}")
            if not in_summary and (opcode in _SUMMARY_ONLY or (opcode == OP_HEADER and pos != 8)):
                return corrupt(pos, f"record opcode 0x{opcode:02x} does not belong in the data section")
            end = pos + 9 + length
            cut = end > size
            if cut and opcode != OP_CHUNK:
                return truncated(pos, f"the file ends inside a record (opcode 0x{opcode:02x}, {length} bytes)")
            body = _Cursor(buf, pos + 9, min(end, size))
            try:
                if opcode == OP_CHUNK:
                    chunked = True
                    first, last = body.u64(), body.u64()  # message start/end times
                    uncompressed_size = body.u64()
                    crc = body.u32()
                    compression = body.string()
                    records_len = body.u64()
                    records_start = body.pos
                    available = body.end - records_start
                    if not cut and records_start + records_len != end:
                        return corrupt(pos, "chunk length fields disagree")
                    if compression not in ("", "zstd", "lz4"):
                        return corrupt(pos, f"unknown chunk compression {compression!r}")
                    if compression and uncompressed_size > _expansion_limit(records_len):
                        return corrupt(pos, f"chunk declares {uncompressed_size} uncompressed bytes from "
                                            f"{records_len} compressed: more than the "
                                            f"{_expansion_limit(records_len)} bytes a chunk may expand to")
                    entry = None
                    if index is not None:
                        entry = index.get(pos)
                        if entry is None:
                            return corrupt(pos, "chunk is not in the summary's chunk index (duplicated or misplaced)")
                        if entry[:5] != (first, last, 9 + length, uncompressed_size, records_len):
                            return corrupt(pos, "chunk header disagrees with its chunk index entry")
                        visited.add(pos)
                    signature = (first, last, uncompressed_size, crc, records_len)
                    if signature in signatures:
                        return corrupt(pos, f"chunk repeats the chunk at byte {signatures[signature]}")
                    signatures[signature] = pos
                    if not crc:
                        self._note_unverified(path, "chunks without a CRC: their bytes were not checked")
                    raw = buf[records_start:records_start + min(records_len, available)]
                    found: list = []
                    if cut:
                        if compression == "":
                            records, base = raw, records_start
                        else:
                            records = memoryview(_inflate(compression, bytes(raw), uncompressed_size, partial=True))
                            base = None
                        # cut off: its message index is gone, the complete messages are handed out
                        error = inner(records, base, pos, cut, (first, last), found)
                        yield from hand_out(found)
                        if error is not None:  # counted again: the messages before it were handed out
                            return type(error)(error.path, error.offset, error.reason, self._count)
                        return truncated(pos if base is None else records_start + len(records),
                                                  "the file ends inside a chunk"
                                                  + ("" if base is not None else " (compressed; its complete part was read)"))
                    # one byte more than declared: a stream that holds more is found, not trusted
                    data = raw if not compression else _inflate(compression, bytes(raw), uncompressed_size + 1,
                                                                partial=False)
                    if len(data) != uncompressed_size:
                        return corrupt(pos, f"chunk holds {len(data)} bytes, its header says {uncompressed_size}")
                    if crc and zlib.crc32(data) != crc:
                        return corrupt(pos, "chunk CRC mismatch")
                    records, base = memoryview(data), (records_start if compression == "" else None)
                    error = inner(records, base, pos, cut, (first, last), found)
                    if error is not None:
                        return error
                    index_damage = self._check_message_index(path, buf, size, pos, end, entry, found)
                    if index_damage is not None and not crc:
                        return corrupt(*index_damage)  # nothing else vouches for these messages
                    yield from hand_out(found)  # intact by their CRC: the damage lies after them
                    if index_damage is not None:
                        return corrupt(*index_damage)
                elif opcode == OP_SCHEMA and not in_summary:
                    sid, schema = _parse_schema(body)
                    schemas[sid] = schema
                    self._definitions[schema.name] = schema.data
                elif opcode == OP_CHANNEL and not in_summary:
                    channel = _parse_channel(body)
                    channels[channel.id] = channel
                elif opcode == OP_MESSAGE:
                    if in_summary:
                        return corrupt(pos, "message record in the summary section")
                    if chunked or index:  # e.g. a message index whose opcode byte flipped to 0x05
                        return corrupt(pos, "message record outside a chunk in a chunked file")
                    cid, _, log_time, _ = _MSG_HEAD.unpack(body.take(_MSG_HEAD.size))
                    channel = channels.get(cid)
                    if channel is None:
                        return corrupt(pos, f"message on unknown channel {cid}")
                    self._count += 1
                    yield channel, schemas.get(channel.schema_id), pos, (log_time, buf[body.pos:body.end])
                elif opcode == OP_MESSAGE_INDEX:  # checked for structure, so damage is located here
                    body.u16()
                    n = body.u32()
                    if n % 16 or body.pos + n != body.end:
                        return corrupt(pos, "malformed message index record")
                elif opcode == OP_METADATA:
                    body.string()
                    _parse_map(body)
                    if body.pos != body.end:
                        return corrupt(pos, "malformed metadata record")
                elif opcode == OP_ATTACHMENT and not in_summary:
                    body.take(16)  # log and create times
                    body.string()
                    body.string()
                    body.take(body.u64())
                    body.u32()
                    if body.pos != body.end:
                        return corrupt(pos, "malformed attachment record")
                elif opcode == OP_DATA_END:
                    if index is not None and not in_summary and set(index) - visited:
                        missing = min(set(index) - visited)
                        return corrupt(missing, "the chunk index lists a chunk here that the data section lacks")
                    in_summary = True
                    expected = body.u32()
                    if expected and _crc(buf, 0, pos) != expected:
                        # Chunks carry their own CRCs: what was yielded is intact, the damage is in
                        # other data-section records (metadata, attachments, message indexes).
                        return corrupt(pos, "the data section's CRC does not match (the messages read "
                                            "passed their chunk CRCs)")
                elif opcode == OP_FOOTER:
                    summary_start, _, summary_crc = body.u64(), body.u64(), body.u32()
                    if summary_crc and _crc(buf, summary_start or pos, pos + 9 + 16) != summary_crc:
                        return corrupt(summary_start or pos, "the summary section's CRC does not match")
                    if bytes(buf[end:end + 8]) != MAGIC:
                        if end + 8 > size:
                            return truncated(end, "the file ends inside the closing magic")
                        return corrupt(end, "bad closing magic after the footer")
                    return None
            except (_Short, _Bad, struct.error) as exc:
                if cut and isinstance(exc, _Short):
                    return truncated(pos, "the file ends inside a chunk header")
                return corrupt(pos, f"malformed record (opcode 0x{opcode:02x}): {exc or 'too short'}")
            pos = end

    def _check_message_index(self, path: Path, buf: Any, size: int, chunk_pos: int, pos: int,
                             entry: tuple | None, found: list) -> tuple[int, str] | None:
        """Compare a complete chunk's messages with the message index records that follow it (and
        with the chunk index entry's offsets of those records, when there is one): the offset and
        reason of a disagreement, or None."""
        listed: list[tuple[int, int, int]] = []
        offsets: dict[int, int] = {}
        while True:
            if pos + 9 > size:
                return None  # the file ends in or right after the indexes: the walk reports the cut
            if buf[pos] != OP_MESSAGE_INDEX:
                break
            (length,) = _U64.unpack_from(buf, pos + 1)
            end = pos + 9 + length
            if end > size or length < 6:
                return None  # cut or malformed: the main walk reports it where it is
            cid, n = struct.unpack_from("<HI", buf, pos + 9)
            if n % 16 or 6 + n != length:
                return None
            offsets[cid] = pos
            listed += [(cid, t, o) for t, o in struct.iter_unpack("<QQ", buf[pos + 15:end])]
            pos = end
        if entry is not None and offsets != entry[5]:
            where = min(set(entry[5].values()) ^ set(offsets.values()), default=chunk_pos)
            return where, "the message index records after a chunk are not where its chunk index entry says"
        if not offsets:
            if found:
                self._note_unverified(path, "chunks without a message index: their record layout was not checked")
            return None
        have = sorted((channel.id, message[0], start) for channel, _, _, message, start in found)
        if have != sorted(listed):
            return chunk_pos, f"the chunk's {len(have)} messages do not match its message index ({len(listed)} entries)"
        return None


def _chunk_index(buf: Any, size: int) -> tuple[dict[int, tuple] | None, str]:
    """The summary's chunk index of a file: chunk offset -> (start time, end time, record length,
    uncompressed size, compressed size, {channel: message index offset}), or None and why not.

    Only a summary whose CRC matches is used: without one there is nothing to trust it by.
    """
    footer = size - 8 - 9 - 20
    if footer < 8 or bytes(buf[size - 8:size]) != MAGIC or buf[footer] != OP_FOOTER:
        return None, "no intact footer (a file cut short?)"
    summary_start, _, summary_crc = struct.unpack_from("<QQI", buf, footer + 9)
    if summary_start == 0:
        return None, "no summary section"
    if not 8 <= summary_start <= footer:
        return None, "the footer's summary offset is out of range"
    if not summary_crc:
        return None, "a summary section without a CRC"
    if _crc(buf, summary_start, footer + 9 + 16) != summary_crc:
        return None, "a summary section whose CRC does not match"
    chunks: dict[int, tuple] = {}
    pos = summary_start
    try:
        while pos < footer:
            opcode, length = _REC.unpack_from(buf, pos)
            body = _Cursor(buf, pos + 9, min(pos + 9 + length, footer))
            if opcode == 0x08:  # Chunk Index
                first, last, offset, chunk_length = body.u64(), body.u64(), body.u64(), body.u64()
                map_end = body.u32() + body.pos
                offsets: dict[int, int] = {}
                while body.pos < map_end:
                    cid = body.u16()
                    offsets[cid] = body.u64()
                body.u64()  # message index length
                body.string()  # compression
                compressed, uncompressed = body.u64(), body.u64()
                chunks[offset] = (first, last, chunk_length, uncompressed, compressed, offsets)
            pos += 9 + length
    except (_Short, _Bad, struct.error):
        return None, "a malformed summary section"
    return chunks, ""


def _refuse(error: Exception) -> Any:
    """A decode function that raises ``error`` (a channel whose schema gives no codec)."""
    def decode(_data: bytes) -> Any:
        raise error
    return decode


def read_bag(
    path: str | os.PathLike[str],
    topics: Iterable[str] | None = None,
    *,
    decode: str = "ros",
    strict: bool = True,
) -> Iterator[BagMessage]:
    """Shorthand for ``BagReader(path, strict=strict).messages(topics, decode=decode)``."""
    return BagReader(path, strict=strict).messages(topics, decode=decode)
