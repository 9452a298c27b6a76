"""Errors and warnings of the ingest stage.

Every class is a :class:`axlebox.errors.DataError` (so also a :class:`ValueError`) and builds its
own message from the file and what was wrong with it, so that the CLI can print it as one line.
"""

from __future__ import annotations

from os import PathLike

from axlebox.errors import AxleboxWarning, DataError

__all__ = [
    "BagError",
    "BagMismatchError",
    "CorruptRecordError",
    "CrcMismatchError",
    "DecodeError",
    "EmptyFileError",
    "IndexMismatchError",
    "IngestError",
    "IngestWarning",
    "MissingTopicError",
    "NoSignalsError",
    "NotMcapError",
    "SchemaError",
    "TimeBaseError",
    "TruncatedFileError",
    "UnknownEncodingError",
]


def _name(path: str | PathLike[str] | None) -> str:
    return str(path) if path is not None else "<stream>"


class IngestError(DataError):
    """An MCAP file cannot be turned into a ride table. The message starts with the file name."""

    def __init__(self, path: str | PathLike[str] | None, problem: str) -> None:
        self.path = None if path is None else str(path)
        self.problem = problem
        super().__init__(f"{_name(path)}: {problem}")

    def __reduce__(self) -> tuple[type, tuple[str | None, str]]:  # picklable for process pools
        return (type(self), (self.path, self.problem))


class EmptyFileError(IngestError):
    """The file holds no messages: zero bytes, only the magic, or the magic and a Header."""

    def __init__(self, path: str | PathLike[str] | None, problem: str = "") -> None:
        super().__init__(path, problem or "file is empty (0 bytes), expected an MCAP file")


class NotMcapError(IngestError):
    """The file does not start with the MCAP magic bytes."""


class TruncatedFileError(IngestError):
    """The file ends inside a record (a power cut while recording); refused in strict mode."""


class CorruptRecordError(IngestError):
    """A record is malformed: a length field points outside its container, a bad opcode, ..."""


class CrcMismatchError(CorruptRecordError):
    """A chunk's CRC-32 does not match its contents (bit flip, bad copy)."""


class IndexMismatchError(IngestError):
    """The summary section disagrees with the data section: its CRC, the chunk index, the message
    indexes, the statistics or its copies of Schema and Channel records. The data section (whose
    chunks carry their own CRCs) wins; the disagreement is recorded, and refused in strict mode."""


class SchemaError(IngestError):
    """A channel's schema is missing or cannot be parsed."""


class UnknownEncodingError(IngestError):
    """A message encoding, schema encoding or chunk compression that no decoder understands."""


class DecodeError(IngestError):
    """A message does not match its schema."""


class MissingTopicError(IngestError):
    """A topic or signal that was required (mapping file or ``require=``) is not in the file."""


class NoSignalsError(IngestError):
    """No topic of the file matched a signal rule (or none gave a sample): nothing to ingest."""


class BagError(IngestError):
    """A bag (a rosbag2 directory, a ``.db3`` file, a ROS 1 ``.bag``) cannot be read as one
    ride: no ``metadata.yaml`` and no split files, a listed file missing, split files that go
    back in time on a topic, or an error of the bag reader."""


class BagMismatchError(IndexMismatchError):
    """A rosbag2 directory's ``metadata.yaml`` disagrees with its files (message counts, time
    ranges) or is missing: like a summary that disagrees with the data, recorded by default and
    refused in strict mode; the files' messages are what the table is made of."""


class TimeBaseError(IngestError):
    """The time stamps cannot make a grid (no samples, absurd span, unknown time source)."""


class IngestWarning(AxleboxWarning):
    """A problem that ingest worked around in lenient mode (also recorded in the report)."""
