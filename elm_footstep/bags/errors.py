"""Typed errors of the bag module: every failure names the bag (and, for damage, the byte offset)."""
from __future__ import annotations

from pathlib import Path


class BagError(Exception):
    """Base class of every error raised by :mod:`elm_footstep.bags`."""


class BagFormatError(BagError):
    """The path is not a readable bag: missing or malformed metadata.yaml, unsupported version..."""


class BagExistsError(BagError, FileExistsError):
    """A writer was asked to create a bag where a finished bag already exists."""


class UnknownMessageTypeError(BagError):
    """A message type cannot be resolved: no Python message class or no .msg definition."""


class BagWriteError(BagError):
    """A message could not be written (unknown topic, encoding failure, closed writer)."""


class BagDamagedError(BagError):
    """The bag's storage file is damaged; every complete message before ``offset`` was readable.

    Attributes:
        path: the damaged ``.mcap`` file.
        offset: byte offset in that file where the damage starts.
        reason: what was found there.
        messages_read: complete messages read from the file before the damage.
    """

    kind = "damaged"

    def __init__(self, path: str | Path, offset: int, reason: str, messages_read: int = 0) -> None:
        self.path = Path(path)
        self.offset = int(offset)
        self.reason = reason
        self.messages_read = int(messages_read)
        super().__init__(
            f"{self.path}: {self.kind} at byte {self.offset}: {reason} "
            f"({self.messages_read} complete messages before it)"
        )

    def __reduce__(self):  # picklable (a dataset's bags are read in worker processes)
        return type(self), (self.path, self.offset, self.reason, self.messages_read)


class BagTruncatedError(BagDamagedError):
    """The storage file ends early (e.g. its recorder was killed mid-write)."""

    kind = "truncated"


class BagCorruptError(BagDamagedError):
    """The storage file holds bytes that are not valid MCAP (bad magic, bad record, CRC mismatch)."""

    kind = "corrupt"


class BagDecodeError(BagDamagedError):
    """One message's CDR payload does not decode with its channel's schema."""

    kind = "undecodable message"
