"""Turn a damaged or unfinished bag (a recorder or trainer killed mid-write) into a finished one.

The rosbag2 counterpart is ``ros2 bag reindex``; here the complete messages before the damage are
copied, byte for byte, into a new finished bag and the damage is reported, not hidden.
"""
from __future__ import annotations

import logging
import os
from pathlib import Path

from .errors import BagDamagedError
from .reader import BagReader
from .writer import BagWriter

_log = logging.getLogger(__name__)


def salvage_bag(
    source: str | os.PathLike[str],
    target: str | os.PathLike[str],
    *,
    overwrite: bool = False,
) -> tuple[Path, int, BagDamagedError | None]:
    """Copy every readable message of ``source`` into the finished bag ``target``.

    Returns (target path, messages copied, the damage found in ``source`` or None).
    """
    reader = BagReader(source, strict=False)
    topics = reader.topics  # from metadata.yaml, or a scan of the (damaged) file
    copied = 0
    with BagWriter(target, overwrite=overwrite,
                   custom_data={"salvaged_from": str(Path(source).resolve())}) as writer:
        for topic, type_name, stamp, data in reader.messages(decode="raw"):
            if topic not in writer.topics:
                info = topics.get(topic)
                writer.add_topic(topic, type_name, qos=info.offered_qos_profiles if info else (),
                                 definition=reader.definition(type_name))
            writer.write_serialized(topic, data, stamp)
            copied += 1
    if reader.damage is not None:
        _log.warning("salvaged %d messages of %s into %s; lost from: %s", copied, source, target, reader.damage)
    return Path(target), copied, reader.damage
