"""rosbag2 ``metadata.yaml`` (version 9, as Jazzy writes it) and the QoS profiles stored in bags.

QoS profiles are plain dicts in rosbag2's v9 form (``history: keep_last``, durations as
``{sec, nsec}``). The same list is written into ``metadata.yaml`` and, as YAML text, into the MCAP
channel's ``offered_qos_profiles`` metadata: strict readers (rosbags) match a topic's channels by
comparing the two, and silently yield nothing for a topic where they differ.
"""
from __future__ import annotations

import os
import stat
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO, Mapping, Sequence

import yaml

from .errors import BagFormatError

METADATA_FILE = "metadata.yaml"
METADATA_VERSION = 9
# RMW_DURATION_INFINITE as rosbag2 writes it
INFINITE_DURATION = {"sec": 9223372036, "nsec": 854775807}
QosDict = dict[str, Any]
# A metadata.yaml lists topics and files: a few kB (rosbag2 splits of a long run: a few hundred kB).
MAX_METADATA_BYTES = 16 * 1024 * 1024


# rosbag2 metadata nests about 6 levels deep; PyYAML composes nested nodes recursively.
MAX_YAML_DEPTH = 64


#: The ``custom_data`` key naming the robot a bag was recorded on (sim_bridge's SimConfig.robot: a shipped
#: robot's name or a robot folder); a bag without it is StarlETH's
ROBOT_KEY = "elm_footstep.robot"


def bag_robot(reader: Any) -> str:
    """The robot a bag (a ``BagReader``) was recorded on: its metadata's ``custom_data`` (:data:`ROBOT_KEY`,
    written by the trainer and the record node), StarlETH for a bag without (older bags, no metadata.yaml)."""
    custom = getattr(reader.info, "custom_data", None) or {}
    return str(custom.get(ROBOT_KEY, "starleth"))


class _NoAliasLoader(yaml.SafeLoader):
    """SafeLoader without YAML aliases: rosbag2 never writes them, and an alias of an alias of...
    expands without bound (the "billion laughs"); a document holding one is refused, and so is one
    nested deeper than MAX_YAML_DEPTH (the composer would hit Python's recursion limit)."""

    _depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise yaml.composer.ComposerError(None, None, f"YAML alias *{event.anchor} is not allowed here",
                                              event.start_mark)
        if self._depth >= MAX_YAML_DEPTH:
            raise yaml.composer.ComposerError(None, None, f"YAML nested more than {MAX_YAML_DEPTH} levels deep",
                                              self.peek_event().start_mark)
        self._depth += 1
        try:
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


def load_yaml(text: str) -> Any:
    """``yaml.safe_load`` of bag metadata, refusing aliases (raises yaml.YAMLError, also for a scalar
    that PyYAML's safe constructors fail to build: they raise ValueError for ``2001-13-45``,
    ``!!float abc`` or an integer of more than 4,300 digits, AttributeError for ``!!timestamp x``...)."""
    loader = _NoAliasLoader(text)  # what yaml.safe_load does, with this SafeLoader subclass
    try:
        return loader.get_single_data()
    except yaml.YAMLError:
        raise
    except (ValueError, TypeError, AttributeError, OverflowError, IndexError, KeyError) as exc:
        raise yaml.constructor.ConstructorError(
            None, None, f"a value cannot be built: {type(exc).__name__}: {exc}") from None
    finally:
        loader.dispose()


def qos_profile(
    *,
    reliability: str = "reliable",
    durability: str = "volatile",
    history: str = "keep_last",
    depth: int = 10,
) -> QosDict:
    """A QoS profile dict in rosbag2 v9 form (no deadline/lifespan, automatic liveliness)."""
    return {
        "history": history,
        "depth": int(depth),
        "reliability": reliability,
        "durability": durability,
        "deadline": dict(INFINITE_DURATION),
        "lifespan": dict(INFINITE_DURATION),
        "liveliness": "automatic",
        "liveliness_lease_duration": dict(INFINITE_DURATION),
        "avoid_ros_namespace_conventions": False,
    }


def dump_qos(profiles: Sequence[QosDict]) -> str:
    """The channel-metadata text of ``profiles`` ('' for none, as rosbag2 writes it)."""
    if not profiles:
        return ""
    return yaml.safe_dump([dict(p) for p in profiles], sort_keys=False).strip()


@dataclass
class TopicInfo:
    """One topic of a bag: what metadata.yaml says about it."""

    name: str
    type: str
    message_count: int = 0
    serialization_format: str = "cdr"
    offered_qos_profiles: list[QosDict] = field(default_factory=list)
    type_description_hash: str = ""


@dataclass
class BagInfo:
    """The content of a metadata.yaml."""

    files: list[str]
    topics: dict[str, TopicInfo]
    starting_time_ns: int = 0
    duration_ns: int = 0
    message_count: int = 0
    storage_identifier: str = "mcap"
    version: int = METADATA_VERSION
    custom_data: dict[str, str] = field(default_factory=dict)


def metadata_dict(
    *,
    files: Sequence[tuple[str, int, int, int]],
    topics: Sequence[TopicInfo],
    custom_data: Mapping[str, str] | None = None,
) -> dict[str, Any]:
    """The metadata.yaml document. ``files``: (relative path, start ns, duration ns, message count)."""
    total = sum(f[3] for f in files)
    starts = [f[1] for f in files if f[3]]
    ends = [f[1] + f[2] for f in files if f[3]]
    start = min(starts) if starts else 0
    duration = (max(ends) - start) if ends else 0
    return {
        "rosbag2_bagfile_information": {
            "version": METADATA_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": int(duration)},
            "starting_time": {"nanoseconds_since_epoch": int(start)},
            "message_count": int(total),
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": t.name,
                        "type": t.type,
                        "serialization_format": t.serialization_format,
                        "offered_qos_profiles": [dict(p) for p in t.offered_qos_profiles],
                        "type_description_hash": t.type_description_hash,
                    },
                    "message_count": int(t.message_count),
                }
                for t in topics
            ],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [f[0] for f in files],
            "files": [
                {
                    "path": f[0],
                    "starting_time": {"nanoseconds_since_epoch": int(f[1])},
                    "duration": {"nanoseconds": int(f[2])},
                    "message_count": int(f[3]),
                }
                for f in files
            ],
            "custom_data": dict(custom_data or {}),
            "ros_distro": "jazzy",
        }
    }


def write_metadata(directory: Path, document: Mapping[str, Any]) -> Path:
    """Write metadata.yaml into ``directory`` (temp file, fsync, rename)."""
    path = directory / METADATA_FILE
    tmp = directory / (METADATA_FILE + ".tmp")
    with open(tmp, "w", encoding="utf-8") as fh:
        yaml.safe_dump(dict(document), fh, sort_keys=False)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    return path


def _parse_qos(value: Any, where: str) -> list[QosDict]:
    if value in (None, "", []):
        return []
    if isinstance(value, str):  # versions <= 8 stored the profiles as a YAML string
        try:
            value = load_yaml(value)
        except yaml.YAMLError as exc:
            raise BagFormatError(f"{where}: offered_qos_profiles is not YAML: {exc}") from None
    if not isinstance(value, list) or not all(isinstance(p, dict) for p in value):
        raise BagFormatError(f"{where}: offered_qos_profiles must be a list of mappings")
    return value


def open_regular(path: Path) -> tuple[BinaryIO, int]:
    """``path`` opened for reading, with its size; BagFormatError unless it is a regular file.

    Opened non-blocking and checked with fstat before any read, so a FIFO or device in a bag's
    place is refused instead of hanging the reader, and a directory gets the same clear error.
    """
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise BagFormatError(f"cannot open {path}: {exc.strerror or exc}") from None
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        os.close(fd)
        kind = "a directory" if stat.S_ISDIR(st.st_mode) else ("a FIFO" if stat.S_ISFIFO(st.st_mode) else "a device or socket")
        raise BagFormatError(f"{path} is {kind}, not a regular file")
    return os.fdopen(fd, "rb"), st.st_size


def read_regular_file(path: Path, limit: int) -> bytes:
    """The bytes of the regular file ``path`` (:func:`open_regular`), refused beyond ``limit`` bytes."""
    fh, size = open_regular(path)
    with fh:
        if size > limit:
            raise BagFormatError(f"{path} is {size} bytes, larger than the {limit}-byte limit")
        data = fh.read(limit + 1)
    if len(data) > limit:
        raise BagFormatError(f"{path} is larger than the {limit}-byte limit")
    return data


def read_metadata(path: Path) -> BagInfo:
    """Parse a metadata.yaml (versions 4..9); raises BagFormatError with the path on any problem."""
    try:
        document = load_yaml(read_regular_file(path, MAX_METADATA_BYTES).decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise BagFormatError(f"{path} is not UTF-8 text: byte {exc.start} is 0x{exc.object[exc.start]:02x}") from None
    except yaml.YAMLError as exc:
        raise BagFormatError(f"{path} is not valid YAML: {exc}") from None
    try:
        info = document["rosbag2_bagfile_information"]
        version = int(info["version"])
        if version > METADATA_VERSION:
            raise BagFormatError(f"{path}: rosbag2 metadata version {version} is newer than 9")
        storage = info.get("storage_identifier", "")
        if storage != "mcap":
            raise BagFormatError(f"{path}: storage {storage!r} is not supported (only 'mcap')")
        if info.get("compression_mode") not in (None, "", "none", "NONE"):
            raise BagFormatError(f"{path}: bag-level compression {info.get('compression_mode')!r} is not supported")
        topics: dict[str, TopicInfo] = {}
        for entry in info.get("topics_with_message_count") or []:
            meta = entry["topic_metadata"]
            topics[meta["name"]] = TopicInfo(
                name=str(meta["name"]),
                type=str(meta["type"]),
                message_count=int(entry.get("message_count", 0)),
                serialization_format=str(meta.get("serialization_format", "cdr")),
                offered_qos_profiles=_parse_qos(meta.get("offered_qos_profiles"), str(path)),
                type_description_hash=str(meta.get("type_description_hash", "") or ""),
            )
        files = [str(p) for p in info.get("relative_file_paths") or []]
        names = [Path(f).name for f in files]  # the reader looks each up in the bag directory
        repeated = sorted({n for n in names if names.count(n) > 1})
        if repeated:
            raise BagFormatError(f"{path}: relative_file_paths lists the same storage file more than once: {repeated}")
        return BagInfo(
            files=files,
            topics=topics,
            starting_time_ns=int(info["starting_time"]["nanoseconds_since_epoch"]),
            duration_ns=int(info["duration"]["nanoseconds"]),
            message_count=int(info["message_count"]),
            storage_identifier=storage,
            version=version,
            custom_data=dict(info.get("custom_data") or {}),
        )
    except BagFormatError:
        raise
    except (KeyError, TypeError, ValueError, AttributeError, IndexError, OverflowError) as exc:
        # a field of another type (a list for a mapping: AttributeError; .inf for an integer: OverflowError)
        raise BagFormatError(f"{path} is not rosbag2 metadata: {type(exc).__name__}: {exc}") from None
