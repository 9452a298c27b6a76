"""Streaming, chunk-level MCAP scanning with bounds-checked lengths, CRC checks and salvage.

The file is read front to back, one top-level record at a time; only one chunk (compressed and
decompressed) is held at once, so memory stays bounded by a few chunks whatever the file size.
Indexes are not needed (files without summary, unchunked files and truncated files read the
same way). Inside a decompressed chunk the record boundaries are found by a compiled walker
(:func:`walk_records`) that returns arrays of message positions, so no Python object is made per
message.

Every length read from the file is checked against what is there before it is used; a chunk's
declared uncompressed size is capped (:data:`MAX_CHUNK_BYTES`) and checked against the
compressed frame, so a corrupt length field can never cause a huge allocation.
"""

from __future__ import annotations

import hashlib
import os
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from os import PathLike
from typing import Any

import numba
import numpy as np

from axlebox.ingest.errors import (
    CorruptRecordError,
    CrcMismatchError,
    EmptyFileError,
    NotMcapError,
    TruncatedFileError,
    UnknownEncodingError,
)
from axlebox.ingest.policy import Policy
from axlebox.ingest.records import (
    MAGIC,
    OP_CHANNEL,
    OP_CHUNK,
    OP_DATA_END,
    OP_FOOTER,
    OP_HEADER,
    OP_MESSAGE,
    OP_METADATA,
    OP_SCHEMA,
    OP_STATISTICS,
    RECORD_HEADER,
    ChannelRecord,
    MetadataRecord,
    SchemaRecord,
    _Malformed,
    parse_channel,
    parse_chunk_header,
    parse_header,
    parse_metadata,
    parse_schema,
)

__all__ = ["MAX_CHUNK_BYTES", "McapScanner", "MessageBatch", "group_channels", "walk_records"]

#: Largest decompressed chunk accepted (writers use ~1 MiB; 1 GiB means a corrupt field).
MAX_CHUNK_BYTES = 1 << 30
#: Top-level Message records (unchunked files) are gathered into batches of about this size.
_BATCH_BYTES = 1 << 20
_REC = struct.Struct("<BQ")

# walker status codes
_WALK_OK = 0
_WALK_SHORT_HEADER = 1
_WALK_LENGTH = 2
_WALK_MESSAGE = 3


@dataclass(frozen=True)
class MessageBatch:
    """Message records of one chunk (or of a run of top-level records), as arrays.

    ``data_start[i]``/``data_length[i]`` locate message ``i``'s payload in ``buf``; times are int64
    nanoseconds as stored in the Message record.
    """

    buf: np.ndarray = field(repr=False)
    channel_id: np.ndarray
    log_time: np.ndarray
    publish_time: np.ndarray
    data_start: np.ndarray
    data_length: np.ndarray
    file_offset: int

    def __len__(self) -> int:
        return int(self.channel_id.shape[0])

    def payload(self, i: int) -> bytes:
        """The payload of message ``i`` as bytes (for the per-message decoders)."""
        s = int(self.data_start[i])
        return self.buf[s : s + int(self.data_length[i])].tobytes()


@numba.njit(cache=True, nogil=True)
def _u64(buf: np.ndarray, p: int) -> np.uint64:
    v = np.uint64(0)
    for k in range(8):
        v |= np.uint64(buf[p + k]) << np.uint64(8 * k)
    return v


@numba.njit(cache=True, nogil=True)
def walk_records(buf: np.ndarray, start: int, end: int) -> tuple[Any, ...]:
    """Locate the records in ``buf[start:end]`` (compiled).

    Returns
    -------
    msg : tuple of ndarray
        ``(channel_id, log_time, publish_time, data_start, data_length)`` of the Message records.
    other : tuple of ndarray
        ``(opcode, body_start, body_length)`` of the other records.
    stop : int
        Offset where walking stopped (``end`` when every record was whole).
    status : int
        0 whole, 1 bytes left that cannot hold a record header, 2 a length that points past
        ``end``, 3 a Message record shorter than its fixed fields.
    """
    n_msg = 0
    n_other = 0
    pos = start
    status = 0
    while pos < end:
        if end - pos < 9:
            status = 1
            break
        length = _u64(buf, pos + 1)
        if length > np.uint64(end - pos - 9):
            status = 2
            break
        if buf[pos] == 5:
            if length < np.uint64(22):
                status = 3
                break
            n_msg += 1
        else:
            n_other += 1
        pos += 9 + np.int64(length)  # type: ignore[assignment]
    stop = pos
    chan = np.empty(n_msg, np.int64)
    log_t = np.empty(n_msg, np.int64)
    pub_t = np.empty(n_msg, np.int64)
    d_start = np.empty(n_msg, np.int64)
    d_len = np.empty(n_msg, np.int64)
    op = np.empty(n_other, np.int64)
    b_start = np.empty(n_other, np.int64)
    b_len = np.empty(n_other, np.int64)
    pos = start
    i = 0
    j = 0
    while pos < stop:
        length_i = np.int64(_u64(buf, pos + 1))
        body = pos + 9
        if buf[pos] == 5:
            chan[i] = np.int64(buf[body]) | (np.int64(buf[body + 1]) << 8)
            log_t[i] = np.int64(_u64(buf, body + 6))
            pub_t[i] = np.int64(_u64(buf, body + 14))
            d_start[i] = body + 22
            d_len[i] = length_i - 22
            i += 1
        else:
            op[j] = buf[pos]
            b_start[j] = body
            b_len[j] = length_i
            j += 1
        pos = body + length_i  # type: ignore[assignment]
    return (chan, log_t, pub_t, d_start, d_len), (op, b_start, b_len), stop, status


@numba.njit(cache=True, nogil=True)
def group_channels(chan: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Counting sort of message channel ids: ``(ids, starts, order)`` so that the messages of
    ``ids[k]`` are ``order[starts[k]:starts[k + 1]]``, each group in file order."""
    n = chan.shape[0]
    top = 0
    for i in range(n):
        top = max(top, chan[i])
    counts = np.zeros(top + 1, np.int64)
    for i in range(n):
        counts[chan[i]] += 1
    n_ids = 0
    for c in range(top + 1):
        if counts[c]:
            n_ids += 1
    ids = np.empty(n_ids, np.int64)
    starts = np.empty(n_ids + 1, np.int64)
    at = np.zeros(top + 1, np.int64)
    k = 0
    total = 0
    for c in range(top + 1):
        if counts[c]:
            ids[k] = c
            starts[k] = total
            at[c] = total
            total += counts[c]
            k += 1
    starts[n_ids] = total
    order = np.empty(n, np.int64)
    for i in range(n):
        c = chan[i]
        order[at[c]] = i
        at[c] += 1
    return ids, starts, order


def _decompress(compression: str, data: memoryview, size: int, scanner: Any) -> Any:
    """Decompress a chunk whose header declares ``size`` bytes, never producing more.

    Uncompressed chunks are returned as the view itself (no copy).
    """
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard

        try:
            declared = zstandard.frame_content_size(data)
            if declared not in (-1, size):
                raise _Malformed(f"zstd frame holds {declared} bytes, chunk header says {size}")
            if scanner._zstd is None:
                scanner._zstd = zstandard.ZstdDecompressor()
            return scanner._zstd.decompress(data, max_output_size=max(size, 1))
        except zstandard.ZstdError as err:
            raise _Malformed(f"zstd: {err}") from err
    if compression == "lz4":
        import lz4.frame

        try:
            out: bytes = lz4.frame.LZ4FrameDecompressor().decompress(bytes(data), max_length=size)
        except (RuntimeError, ValueError, OSError) as err:
            raise _Malformed(f"lz4: {err}") from err
        return out
    raise KeyError(compression)


class McapScanner:
    """Iterate over the meaningful content of an MCAP file, front to back.

    Yields :class:`SchemaRecord`, :class:`ChannelRecord`, :class:`MetadataRecord` and
    :class:`MessageBatch` objects, in file order (definitions of a chunk before its messages).
    Problems go to ``policy`` (raise or record); after iteration the attributes say what was
    read: ``profile``, ``library``, ``chunks``, ``chunks_skipped``, ``bytes_lost``,
    ``truncated``, ``complete`` and ``sha256`` (of the whole file, computed from the same reads).

    Parameters
    ----------
    path : path-like
        The MCAP file.
    policy : Policy
        Decides whether a problem raises or is recorded.
    verify_crc : bool
        Check each chunk's CRC-32 when the writer stored one (0 means none was stored).
    """

    def __init__(self, path: str | PathLike[str], policy: Policy, *, verify_crc: bool = True):
        self.path = path
        self.policy = policy
        self.verify_crc = verify_crc
        self.profile = ""
        self.library = ""
        self.chunks = 0
        self.chunks_skipped = 0
        self.bytes_lost = 0
        self.truncated = False
        self.complete = False
        self.file_size = 0
        self._sha = hashlib.sha256()
        self._zstd: Any = None  # one decompression context per scan, reused for every chunk
        self.sha256 = ""
        #: channel id -> message count from the summary's Statistics (a hint; may be empty)
        self.channel_counts: dict[int, int] = {}

    # -- helpers ---------------------------------------------------------------------------
    def _corrupt(self, offset: int, what: str) -> CorruptRecordError:
        return CorruptRecordError(self.path, f"corrupt record at byte {offset}: {what}")

    def _truncated(self, offset: int, what: str) -> None:
        self.truncated = True
        self.bytes_lost = self.file_size - offset
        self.policy.handle(
            TruncatedFileError(
                self.path,
                f"truncated at byte {offset} of {self.file_size}: {what}; "
                f"{self.bytes_lost} bytes after the last whole record were not read",
            )
        )

    def _defs(self, op: int, body: Any, offset: int) -> SchemaRecord | ChannelRecord | None:
        try:
            if op == OP_SCHEMA:
                return parse_schema(body)
            if op == OP_CHANNEL:
                return parse_channel(body)
        except _Malformed as err:
            self.policy.handle(self._corrupt(offset, str(err)))
        return None

    # -- iteration -------------------------------------------------------------------------
    def __iter__(self) -> Iterator[SchemaRecord | ChannelRecord | MetadataRecord | MessageBatch]:
        with open(self.path, "rb") as f:
            self.file_size = size = os.fstat(f.fileno()).st_size
            if size == 0:
                raise EmptyFileError(self.path)
            head = f.read(len(MAGIC))
            self._sha.update(head)
            if head != MAGIC:
                if len(head) < len(MAGIC) and MAGIC.startswith(head):
                    raise TruncatedFileError(self.path, f"only {size} bytes, no MCAP header")
                raise NotMcapError(
                    self.path, f"not an MCAP file: starts with {head[:8]!r}, expected {MAGIC!r}"
                )
            if size >= 2 * len(MAGIC):
                f.seek(size - len(MAGIC))
                self.complete = f.read(len(MAGIC)) == MAGIC
            if self.complete:
                yield from self._summary_definitions(f, size)
            f.seek(len(MAGIC))
            yield from self._records(f, size)
            self._drain(f)
            self.sha256 = self._sha.hexdigest()

    def _read(self, f: Any, n: int) -> bytes:
        """Read ``n`` bytes in file order, feeding the SHA-256 of the whole file."""
        data: bytes = f.read(n)
        self._sha.update(data)
        return data

    def _skip(self, f: Any, n: int) -> None:
        """Skip ``n`` bytes (still hashed), in blocks."""
        while n > 0:
            got = self._read(f, min(n, 1 << 22))
            if not got:
                return
            n -= len(got)

    def _drain(self, f: Any) -> None:
        """Hash the rest of the file (summary, or what follows a truncation)."""
        while self._read(f, 1 << 22):
            pass

    def _summary_definitions(self, f: Any, size: int) -> Iterator[SchemaRecord | ChannelRecord]:
        """Schema and Channel records repeated in the summary section, read first.

        With them a chunk skipped in lenient mode does not take the definitions of the later
        chunks' channels with it. The summary is only a help: anything odd in it is ignored
        (the data section is read in full anyway).
        """
        footer_at = size - len(MAGIC) - RECORD_HEADER - 20
        if footer_at <= len(MAGIC):
            return
        f.seek(footer_at)
        raw = f.read(RECORD_HEADER + 20)
        op, length, start = struct.unpack_from("<BQQ", raw)
        if op != OP_FOOTER or length != 20 or not (len(MAGIC) < start < footer_at):
            return
        if footer_at - start > MAX_CHUNK_BYTES:
            return
        f.seek(start)
        buf = np.frombuffer(f.read(footer_at - start), np.uint8)
        _msg, other, _stop, _status = walk_records(buf, 0, buf.shape[0])
        for op_k, s, n in zip(*other, strict=True):
            body = buf[int(s) : int(s) + int(n)].tobytes()
            if int(op_k) == OP_STATISTICS:
                self._statistics(body, size)
            elif int(op_k) in (OP_SCHEMA, OP_CHANNEL):
                try:
                    yield parse_schema(body) if int(op_k) == OP_SCHEMA else parse_channel(body)
                except _Malformed:
                    continue

    def _statistics(self, body: bytes, size: int) -> None:
        """Message counts per channel from the Statistics record: only a capacity hint, used
        when they are plausible (no more messages than the file could hold)."""
        fixed = struct.Struct("<QHIIIIQQI")
        if len(body) < fixed.size:
            return
        *_, map_len = fixed.unpack_from(body, 0)
        pos = fixed.size
        if map_len % 10 or pos + map_len > len(body):
            return
        counts = {}
        for k in range(pos, pos + map_len, 10):
            cid, count = struct.unpack_from("<HQ", body, k)
            counts[cid] = count
        if sum(counts.values()) <= size // 31:  # 31 bytes: the smallest Message record
            self.channel_counts.update(counts)

    def _records(
        self, f: Any, size: int
    ) -> Iterator[SchemaRecord | ChannelRecord | MetadataRecord | MessageBatch]:
        pos = len(MAGIC)
        pending = bytearray()
        pending_at = pos
        seen_header = False
        while True:
            hdr = self._read(f, RECORD_HEADER)
            if len(hdr) < RECORD_HEADER:
                if pending:
                    yield from self._walk(np.frombuffer(bytes(pending), np.uint8), pending_at)
                    pending = bytearray()
                if hdr or not self.complete:
                    self._truncated(pos, "the file ends before the Footer record")
                return
            op, length = _REC.unpack(hdr)
            remaining = size - pos - RECORD_HEADER
            if op == 0 or 0x10 <= op < 0x80 or (not seen_header and op != OP_HEADER):
                if pending:
                    yield from self._walk(np.frombuffer(bytes(pending), np.uint8), pending_at)
                self.policy.handle(self._corrupt(pos, f"invalid opcode 0x{op:02x}"))
                self.bytes_lost = size - pos
                return
            if length > remaining:
                if pending:
                    yield from self._walk(np.frombuffer(bytes(pending), np.uint8), pending_at)
                what = f"record (opcode 0x{op:02x}) claims {length} bytes, {remaining} remain"
                if self.complete:
                    self.policy.handle(self._corrupt(pos, what))
                    self.bytes_lost = size - pos
                else:
                    self._truncated(pos, what)
                return
            if op == OP_MESSAGE:
                if not pending:
                    pending_at = pos
                pending += hdr
                pending += self._read(f, length)
                if len(pending) >= _BATCH_BYTES:
                    yield from self._walk(np.frombuffer(bytes(pending), np.uint8), pending_at)
                    pending = bytearray()
                pos += RECORD_HEADER + length
                continue
            if pending:
                yield from self._walk(np.frombuffer(bytes(pending), np.uint8), pending_at)
                pending = bytearray()
            if op == OP_CHUNK:
                body = self._read(f, length)
                yield from self._chunk(memoryview(body), pos)
            elif op in (OP_SCHEMA, OP_CHANNEL):
                rec = self._defs(op, self._read(f, length), pos)
                if rec is not None:
                    yield rec
            elif op == OP_METADATA:
                try:
                    yield parse_metadata(self._read(f, length))
                except _Malformed as err:
                    self.policy.handle(self._corrupt(pos, str(err)))
            elif op == OP_HEADER:
                seen_header = True
                try:
                    self.profile, self.library = parse_header(self._read(f, length))
                except _Malformed as err:
                    self.policy.handle(self._corrupt(pos, str(err)))
            elif op in (OP_DATA_END, OP_FOOTER):
                # The data section is over; the summary repeats what was read. A file whose
                # last bytes are not the magic lost (part of) its summary: still a truncation.
                if not self.complete:
                    self._truncated(pos, "the summary section is incomplete (data intact)")
                return
            else:
                self._skip(f, length)
            pos += RECORD_HEADER + length

    def _chunk(self, body: memoryview, offset: int) -> Iterator[Any]:
        try:
            ch = parse_chunk_header(body)
        except _Malformed as err:
            self._skip_chunk(self._corrupt(offset, f"chunk header: {err}"))
            return
        if ch.uncompressed_size > MAX_CHUNK_BYTES:
            self._skip_chunk(
                self._corrupt(
                    offset,
                    f"chunk declares {ch.uncompressed_size} uncompressed bytes "
                    f"(limit {MAX_CHUNK_BYTES})",
                )
            )
            return
        data = body[ch.data_start : ch.data_start + ch.data_length]
        try:
            raw = _decompress(ch.compression, data, ch.uncompressed_size, self)
        except KeyError:
            self.policy.handle(
                UnknownEncodingError(
                    self.path, f"chunk at byte {offset}: unknown compression {ch.compression!r}"
                )
            )
            self.chunks_skipped += 1
            return
        except _Malformed as err:
            self._skip_chunk(self._corrupt(offset, f"chunk data: {err}"))
            return
        if len(raw) != ch.uncompressed_size:
            self._skip_chunk(
                self._corrupt(
                    offset,
                    f"chunk decompresses to {len(raw)} bytes, header says {ch.uncompressed_size}",
                )
            )
            return
        if self.verify_crc and ch.uncompressed_crc != 0:
            crc = zlib.crc32(raw)
            if crc != ch.uncompressed_crc:
                self._skip_chunk(
                    CrcMismatchError(
                        self.path,
                        f"CRC mismatch in chunk at byte {offset}: stored "
                        f"0x{ch.uncompressed_crc:08x}, computed 0x{crc:08x}",
                    )
                )
                return
        self.chunks += 1
        yield from self._walk(np.frombuffer(raw, np.uint8), offset)

    def _skip_chunk(self, err: CorruptRecordError) -> None:
        self.policy.handle(err)
        self.chunks_skipped += 1

    def _walk(self, buf: np.ndarray, offset: int) -> Iterator[Any]:
        msg, other, stop, status = walk_records(buf, 0, buf.shape[0])
        ops, starts, lens = other
        for k in range(ops.shape[0]):
            op = int(ops[k])
            s, n = int(starts[k]), int(lens[k])
            if op in (OP_SCHEMA, OP_CHANNEL):
                rec = self._defs(op, buf[s : s + n].tobytes(), offset)
                if rec is not None:
                    yield rec
            elif op == OP_METADATA:
                try:
                    yield parse_metadata(buf[s : s + n].tobytes())
                except _Malformed as err:
                    self.policy.handle(self._corrupt(offset, str(err)))
        if msg[0].shape[0]:
            cid, log_t, pub_t, d_start, d_len = msg
            yield MessageBatch(buf, cid, log_t, pub_t, d_start, d_len, offset)
        if status != _WALK_OK:
            what = {
                _WALK_SHORT_HEADER: "bytes left over after the last record",
                _WALK_LENGTH: "a record length points past the end of its chunk",
                _WALK_MESSAGE: "a Message record shorter than its fixed fields",
            }[int(status)]
            self.policy.handle(
                self._corrupt(offset, f"inside chunk, at byte {int(stop)} of the chunk: {what}")
            )
