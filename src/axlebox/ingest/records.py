"""MCAP record layouts and bounds-checked parsers for the few records ingest needs.

Only the records that carry meaning for a ride are parsed here (Header, Schema, Channel,
Metadata, Chunk header); Message records are located in bulk by :mod:`axlebox.ingest.scan`.
Every length read from the file is checked against the bytes that are really there before
anything is sliced, so a corrupt length raises :class:`_Malformed` instead of allocating.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

__all__ = [
    "MAGIC",
    "OP_ATTACHMENT",
    "OP_CHANNEL",
    "OP_CHUNK",
    "OP_DATA_END",
    "OP_FOOTER",
    "OP_HEADER",
    "OP_MESSAGE",
    "OP_METADATA",
    "OP_SCHEMA",
    "ChannelRecord",
    "ChunkHeader",
    "MetadataRecord",
    "SchemaRecord",
    "parse_channel",
    "parse_chunk_header",
    "parse_header",
    "parse_metadata",
    "parse_schema",
]

MAGIC = b"\x89MCAP0\r\n"

OP_HEADER = 0x01
OP_FOOTER = 0x02
OP_SCHEMA = 0x03
OP_CHANNEL = 0x04
OP_MESSAGE = 0x05
OP_CHUNK = 0x06
OP_MESSAGE_INDEX = 0x07
OP_CHUNK_INDEX = 0x08
OP_ATTACHMENT = 0x09
OP_ATTACHMENT_INDEX = 0x0A
OP_STATISTICS = 0x0B
OP_METADATA = 0x0C
OP_METADATA_INDEX = 0x0D
OP_SUMMARY_OFFSET = 0x0E
OP_DATA_END = 0x0F

#: Record header: opcode (uint8) + body length (uint64), little endian.
RECORD_HEADER = 9
#: Message body before the payload: channel id u16, sequence u32, log time u64, publish time u64.
MESSAGE_PREFIX = 22

_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_CHUNK_FIXED = struct.Struct("<QQQI")


class _Malformed(Exception):
    """Internal: a record body does not parse; the caller wraps it with file and offset."""


@dataclass(frozen=True)
class SchemaRecord:
    """An MCAP Schema record: ``name`` e.g. ``sensor_msgs/msg/Imu``, ``encoding`` e.g. ros2msg."""

    id: int
    name: str
    encoding: str
    data: bytes = field(repr=False)


@dataclass(frozen=True)
class ChannelRecord:
    """An MCAP Channel record (``schema_id`` 0 means schemaless)."""

    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: MappingProxyType[str, str]


@dataclass(frozen=True)
class MetadataRecord:
    """An MCAP Metadata record: a name and string key/value pairs."""

    name: str
    metadata: MappingProxyType[str, str]


@dataclass(frozen=True)
class ChunkHeader:
    """The fixed part of a Chunk record; ``data_start`` is relative to the body start."""

    message_start_time: int
    message_end_time: int
    uncompressed_size: int
    uncompressed_crc: int
    compression: str
    data_start: int
    data_length: int


class _Cursor:
    """Reads little-endian fields from a bytes-like body, checking every length."""

    __slots__ = ("buf", "end", "pos")

    def __init__(self, buf: Any, start: int = 0, end: int | None = None) -> None:
        self.buf = buf
        self.pos = start
        self.end = len(buf) if end is None else end

    def need(self, n: int, what: str) -> None:
        if n < 0 or self.pos + n > self.end:
            raise _Malformed(
                f"{what} needs {n} bytes at offset {self.pos}, only {self.end - self.pos} left"
            )

    def u16(self) -> int:
        self.need(2, "uint16")
        (v,) = _U16.unpack_from(self.buf, self.pos)
        self.pos += 2
        return int(v)

    def u32(self) -> int:
        self.need(4, "uint32")
        (v,) = _U32.unpack_from(self.buf, self.pos)
        self.pos += 4
        return int(v)

    def u64(self) -> int:
        self.need(8, "uint64")
        (v,) = _U64.unpack_from(self.buf, self.pos)
        self.pos += 8
        return int(v)

    def raw(self, n: int, what: str) -> bytes:
        self.need(n, what)
        out = bytes(self.buf[self.pos : self.pos + n])
        self.pos += n
        return out

    def string(self, what: str) -> str:
        n = self.u32()
        try:
            return self.raw(n, what).decode("utf-8")
        except UnicodeDecodeError as err:
            raise _Malformed(f"{what} is not UTF-8") from err

    def string_map(self, what: str) -> dict[str, str]:
        n = self.u32()
        self.need(n, what)
        stop = self.pos + n
        out: dict[str, str] = {}
        inner = _Cursor(self.buf, self.pos, stop)
        while inner.pos < stop:
            key = inner.string(f"{what} key")
            out[key] = inner.string(f"{what} value")
        self.pos = stop
        return out


def parse_header(body: Any) -> tuple[str, str]:
    """Return ``(profile, library)`` of a Header record body."""
    cur = _Cursor(body)
    return cur.string("header profile"), cur.string("header library")


def parse_schema(body: Any) -> SchemaRecord:
    """Parse a Schema record body."""
    cur = _Cursor(body)
    sid = cur.u16()
    name = cur.string("schema name")
    encoding = cur.string("schema encoding")
    n = cur.u32()
    data = cur.raw(n, "schema data")
    return SchemaRecord(sid, name, encoding, data)


def parse_channel(body: Any) -> ChannelRecord:
    """Parse a Channel record body."""
    cur = _Cursor(body)
    cid = cur.u16()
    sid = cur.u16()
    topic = cur.string("channel topic")
    enc = cur.string("channel message encoding")
    meta = cur.string_map("channel metadata")
    return ChannelRecord(cid, sid, topic, enc, MappingProxyType(meta))


def parse_metadata(body: Any) -> MetadataRecord:
    """Parse a Metadata record body."""
    cur = _Cursor(body)
    name = cur.string("metadata name")
    return MetadataRecord(name, MappingProxyType(cur.string_map("metadata map")))


def parse_chunk_header(body: Any) -> ChunkHeader:
    """Parse the fixed part of a Chunk record body; the compressed data is not copied."""
    cur = _Cursor(body)
    cur.need(_CHUNK_FIXED.size, "chunk header")
    start, end, usize, crc = _CHUNK_FIXED.unpack_from(body, 0)
    cur.pos = _CHUNK_FIXED.size
    compression = cur.string("chunk compression")
    n = cur.u64()
    cur.need(n, "chunk data")
    return ChunkHeader(start, end, usize, crc, compression, cur.pos, n)
