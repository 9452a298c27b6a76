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

Integrity: chunk CRCs, the data section CRC (DataEnd, when the writer stored one) and the
summary CRC (Footer) are checked. The summary is a copy, never the truth: it is only used when
its CRC holds (or none was stored), and after the scan its chunk index, the message indexes
after each chunk and its statistics are compared with what was actually read; every
disagreement is an :class:`~axlebox.ingest.errors.IndexMismatchError` for the policy.
"""

from __future__ import annotations

import hashlib
import io
import os
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from os import PathLike
from typing import Any

import numba
import numpy as np
from isal.isal_zlib import crc32  # zlib's CRC-32, 5× faster (ISA-L's folding)
from mcap.exceptions import EndOfFile
from mcap.records import ChunkIndex, Statistics

from axlebox.ingest.errors import (
    CorruptRecordError,
    CrcMismatchError,
    EmptyFileError,
    IndexMismatchError,
    NotMcapError,
    TruncatedFileError,
    UnknownEncodingError,
)
from axlebox.ingest.policy import Policy
from axlebox.ingest.records import (
    MAGIC,
    OP_CHANNEL,
    OP_CHUNK,
    OP_CHUNK_INDEX,
    OP_DATA_END,
    OP_FOOTER,
    OP_HEADER,
    OP_MESSAGE,
    OP_MESSAGE_INDEX,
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

__all__ = [
    "MAX_CHUNK_BYTES",
    "McapScanner",
    "MessageBatch",
    "SummaryDefinitions",
    "group_channels",
    "walk_records",
]

#: Largest decompressed chunk accepted (writers use ~1 MiB; 1 GiB means a corrupt field).
MAX_CHUNK_BYTES = 1 << 30
#: Top-level Message records (unchunked files) are gathered into batches of about this size.
_BATCH_BYTES = 1 << 20
_REC = struct.Struct("<BQ")
_FOOTER = struct.Struct("<BQQQI")
_DATA_END = struct.Struct("<BQI")
#: The Footer's bytes that its summary CRC covers: opcode, length, summary start, offset start.
_FOOTER_CRC_PART = RECORD_HEADER + 16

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
    #: where the batch came from, for messages (default: ``chunk at byte <file_offset>``)
    label: str = ""

    def __len__(self) -> int:
        return int(self.channel_id.shape[0])

    @property
    def origin(self) -> str:
        """Where the batch came from, for messages: ``chunk at byte N`` in an MCAP file."""
        return self.label or f"chunk at byte {self.file_offset}"

    def payload(self, i: int) -> bytes:
        """The payload of message ``i`` as bytes (for the per-message decoders)."""
        s = int(self.data_start[i])
        return self.buf[s : s + int(self.data_length[i])].tobytes()


@dataclass(frozen=True)
class SummaryDefinitions:
    """The Schema and Channel records repeated in the summary section (its CRC checked).

    Yielded once, before the data section. They are a fallback only: a definition in the data
    section replaces them, and one that differs is reported.
    """

    schemas: tuple[SchemaRecord, ...]
    channels: tuple[ChannelRecord, ...]


_Item = SchemaRecord | ChannelRecord | MetadataRecord | MessageBatch | SummaryDefinitions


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

        if size > 255 * len(data) + 1024:  # LZ4 expands one byte to 255 at most
            raise _Malformed(f"lz4: {len(data)} compressed bytes cannot hold {size}")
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
        #: Bytes of the file read so far, in file order (for progress reports)
        self.bytes_read = 0
        self._sha = hashlib.sha256()
        self._zstd: Any = None  # one decompression context per scan, reused for every chunk
        self.sha256 = ""
        #: channel id -> message count from the summary's Statistics (a hint; may be empty)
        self.channel_counts: dict[int, int] = {}
        #: Message records found (whole chunks and top-level records)
        self.messages = 0
        self.statistics: Statistics | None = None
        self.chunk_index: dict[int, ChunkIndex] = {}  # by chunk start offset
        self._footer: tuple[int, int] | None = None  # (footer offset, summary start)
        self._crc: int | None = None  # running data-section CRC, when DataEnd stores one
        self._data_end_at: int | None = None  # where the DataEnd record ends
        self._totals = np.zeros(0, np.int64)  # messages read per channel id
        self._last_counts = self._totals
        self._chunks_at: list[int] = []  # offsets of every Chunk record found
        self._open_chunk: tuple[int, np.ndarray] | None = None  # awaiting its message indexes
        self._index_counts: dict[int, int] = {}
        self._topics: dict[int, str] = {}
        self._definitions = 0
        self._unprotected = 0  # messages that no chunk CRC protects
        self._data_crc_checked = False

    # -- helpers ---------------------------------------------------------------------------
    def _corrupt(self, offset: int, what: str) -> CorruptRecordError:
        return CorruptRecordError(self.path, f"corrupt record at byte {offset}: {what}")

    def _truncated(self, offset: int, what: str) -> None:
        self.truncated = True
        self.bytes_lost = self.file_size - offset
        if not self.messages and not self._definitions:
            return  # nothing was read: an empty log (raised once the scan ends), not a salvage
        self.policy.handle(
            TruncatedFileError(
                self.path,
                f"truncated at byte {offset} of {self.file_size}: {what}; "
                f"{self.bytes_lost} bytes after the last whole record were not read",
            )
        )

    def _mismatch(self, what: str) -> None:
        self.policy.handle(IndexMismatchError(self.path, what))

    def _defs(self, op: int, body: Any, offset: int) -> SchemaRecord | ChannelRecord | None:
        self._definitions += 1
        try:
            if op == OP_SCHEMA:
                return parse_schema(body)
            if op == OP_CHANNEL:
                rec = parse_channel(body)
                self._topics[rec.id] = rec.topic
                return rec
        except _Malformed as err:
            self.policy.handle(self._corrupt(offset, str(err)))
        return None

    # -- iteration -------------------------------------------------------------------------
    def __iter__(
        self,
    ) -> Iterator[
        SchemaRecord | ChannelRecord | MetadataRecord | MessageBatch | SummaryDefinitions
    ]:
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
                summary = self._summary(f, size)
                if summary is not None:
                    yield summary
            f.seek(len(MAGIC))
            yield from self._records(f, size)
            if self.truncated:
                self._open_chunk = None  # its message indexes may be what was cut off
            self._close_chunk()
            self._drain(f)
            self.sha256 = self._sha.hexdigest()
        if self.messages == 0:
            self._empty(size)
        if self.complete and not self.truncated:
            self._cross_check()
        if self._unprotected and not self._data_crc_checked:
            self.policy.note(
                "NoCrc",
                f"{self._unprotected} messages are in chunks without CRC (or outside chunks) and "
                "the file stores no data-section CRC: a changed byte in them cannot be detected",
            )

    def _read(self, f: Any, n: int) -> bytes:
        """Read ``n`` bytes in file order, feeding the SHA-256 of the whole file (and the data
        section CRC while one is being checked)."""
        data: bytes = f.read(n)
        self.bytes_read += len(data)
        self._sha.update(data)
        if self._crc is not None:
            self._crc = crc32(data, self._crc)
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

    def _summary(self, f: Any, size: int) -> SummaryDefinitions | None:
        """Read the Footer and the summary section; check the summary CRC.

        Returns the Schema and Channel records repeated in the summary, and keeps its chunk
        index and statistics for :meth:`_cross_check`. A summary that fails its CRC or does not
        parse is reported and not used at all (the data section is read in full anyway). Also
        finds whether the DataEnd record stores a data-section CRC (then it is computed).
        """
        footer_at = size - len(MAGIC) - RECORD_HEADER - 20
        if footer_at < len(MAGIC):
            return None
        f.seek(footer_at)
        op, length, start, _offsets, crc = _FOOTER.unpack(f.read(_FOOTER.size))
        if op != OP_FOOTER or length != 20:
            self._mismatch(
                f"the file ends with the MCAP magic, but no Footer record precedes it "
                f"(byte {footer_at}: opcode 0x{op:02x}, length {length})"
            )
            self._crc = crc32(MAGIC)  # where DataEnd is is unknown: check its CRC anyway
            return None
        self._footer = (footer_at, start)
        data_end = start or footer_at
        if len(MAGIC) + _DATA_END.size <= data_end <= footer_at:
            f.seek(data_end - _DATA_END.size)
            op_e, len_e, crc_e = _DATA_END.unpack(f.read(_DATA_END.size))
            if (op_e, len_e) != (OP_DATA_END, 4) or crc_e:
                self._crc = crc32(MAGIC)
        if start == 0:
            return None
        if not len(MAGIC) < start < footer_at or footer_at - start > MAX_CHUNK_BYTES:
            self._mismatch(f"the Footer puts the summary at byte {start}, outside the file")
            return None
        f.seek(start)
        raw = f.read(footer_at + _FOOTER_CRC_PART - start)
        if crc and crc32(raw) != crc:
            self._mismatch(
                f"summary CRC mismatch: Footer stores 0x{crc:08x}, the summary from byte "
                f"{start} gives 0x{crc32(raw):08x}; the summary is not used"
            )
            return None
        buf = np.frombuffer(raw, np.uint8)
        msg, other, stop, status = walk_records(buf, 0, footer_at - start)
        if status != _WALK_OK or msg[0].shape[0]:
            self._mismatch(
                f"the summary from byte {start} is not a sequence of summary records "
                f"(stops at byte {start + int(stop)}); the summary is not used"
            )
            return None
        schemas: dict[int, SchemaRecord] = {}
        channels: dict[int, ChannelRecord] = {}
        index: dict[int, ChunkIndex] = {}
        stats = None
        for op_k, s, n in zip(*other, strict=True):
            body = buf[int(s) : int(s) + int(n)].tobytes()
            at = start + int(s) - RECORD_HEADER
            try:
                if int(op_k) == OP_STATISTICS:
                    stats = Statistics.read(_stream(body))
                elif int(op_k) == OP_CHUNK_INDEX:
                    ci = ChunkIndex.read(_stream(body))
                    index[ci.chunk_start_offset] = ci
                elif int(op_k) in (OP_SCHEMA, OP_CHANNEL):
                    rec = parse_schema(body) if int(op_k) == OP_SCHEMA else parse_channel(body)
                    known: dict[int, Any] = schemas if int(op_k) == OP_SCHEMA else channels
                    if known.setdefault(rec.id, rec) != rec:
                        self._mismatch(
                            f"the summary defines {type(rec).__name__[:-6].lower()} id "
                            f"{rec.id} twice, differently (byte {at})"
                        )
            except (_Malformed, EndOfFile, struct.error, UnicodeDecodeError) as err:
                self._mismatch(f"summary record at byte {at} does not parse: {err or 'short'}")
                return None
        self.statistics = stats
        self.chunk_index = index
        if stats is not None and sum(stats.channel_message_counts.values()) <= size // 31:
            # a capacity hint when plausible (31 bytes: the smallest Message record)
            self.channel_counts.update(stats.channel_message_counts)
        for rec in channels.values():
            self._topics.setdefault(rec.id, rec.topic)
        return SummaryDefinitions(tuple(schemas.values()), tuple(channels.values()))

    def _message_index(self, body: bytes, offset: int) -> None:
        """Count the entries of a MessageIndex record (for the chunk before it)."""
        if self._open_chunk is None:
            return  # its chunk was skipped (already reported) or it follows none
        if len(body) < 6:
            self._mismatch(f"message index at byte {offset} is shorter than its fixed fields")
            return
        cid, n = struct.unpack_from("<HI", body)
        if n % 16 or 6 + n != len(body):
            self._mismatch(f"message index at byte {offset} has a malformed entry list")
            return
        if n:
            self._index_counts[cid] = self._index_counts.get(cid, 0) + n // 16
        return

    def _close_chunk(self) -> None:
        """Compare the message indexes that followed a chunk with the chunk's messages."""
        if self._open_chunk is None:
            return
        at, counts = self._open_chunk
        listed, self._index_counts, self._open_chunk = self._index_counts, {}, None
        ci = self.chunk_index.get(at)
        if not listed and (ci is None or ci.message_index_length == 0):
            return  # a file without message indexes
        held = {int(c): int(counts[c]) for c in np.flatnonzero(counts)}
        if listed != held:
            diff = [c for c in sorted(set(listed) | set(held)) if listed.get(c) != held.get(c)]
            parts = [
                f"channel {c}: {listed.get(c, 0)} indexed, {held.get(c, 0)} in the chunk"
                for c in diff[:3]
            ]
            more = f" and {len(diff) - 3} more channels" if len(diff) > 3 else ""
            self._mismatch(
                f"the message indexes after the chunk at byte {at} disagree with it: "
                f"{'; '.join(parts)}{more}"
            )

    def _empty(self, size: int) -> None:
        """No Message record at all: nothing to make a table of (unless something was lost)."""
        if self.chunks_skipped or any(
            p.kind not in ("TruncatedFileError", "IndexMismatchError") for p in self.policy.problems
        ):
            return  # records were lost: the problems say so; an empty table with them
        if size == len(MAGIC):
            what = "the file is only the 8-byte MCAP magic"
        elif self._definitions:
            what = f"{self._definitions} Schema/Channel/Metadata records but no Message record"
        elif self.profile or self.library or not self.truncated:
            what = "only the MCAP magic and a Header record"
        else:
            what = f"only {size} bytes, cut before any message"
        raise EmptyFileError(self.path, f"no messages: {what}, expected a ride log")

    def _cross_check(self) -> None:
        """Compare the summary (chunk index, statistics) and Footer with what was read."""
        if self._footer is not None and self._data_end_at is not None:
            footer_at, start = self._footer
            if self._data_end_at != (start or footer_at):
                where = f"the summary at byte {start}" if start else f"the Footer at {footer_at}"
                self._mismatch(
                    f"the data section ends at byte {self._data_end_at}, but {where} follows it "
                    "(records were added or removed)"
                )
        read = {int(c): int(self._totals[c]) for c in np.flatnonzero(self._totals)}
        st = self.statistics
        if st is not None:
            claimed = {c: n for c, n in st.channel_message_counts.items() if n}
            if claimed and claimed != read:
                diff = sorted(set(claimed) | set(read))
                diff = [c for c in diff if claimed.get(c, 0) != read.get(c, 0)]
                parts = [
                    f"channel {c} ({self._topics.get(c, '?')!r}) "
                    f"{claimed.get(c, 0)} in the statistics, {read.get(c, 0)} read"
                    for c in diff[:3]
                ]
                more = f" and {len(diff) - 3} more channels" if len(diff) > 3 else ""
                self._mismatch(f"message counts differ: {'; '.join(parts)}{more}")
            elif st.message_count != self.messages:
                self._mismatch(
                    f"the statistics count {st.message_count} messages, {self.messages} were read"
                )
            if st.chunk_count != len(self._chunks_at):
                self._mismatch(
                    f"the statistics count {st.chunk_count} chunks, the data section holds "
                    f"{len(self._chunks_at)}"
                )
        if self.chunk_index:
            listed, found = set(self.chunk_index), set(self._chunks_at)
            if listed != found:
                lost = sorted(listed - found)
                extra = sorted(found - listed)
                self._mismatch(
                    f"the chunk index lists {len(listed)} chunks, the data section holds "
                    f"{len(found)}: {len(lost)} listed chunks not found"
                    + (f" (first at byte {lost[0]})" if lost else "")
                    + f", {len(extra)} found chunks not listed"
                    + (f" (first at byte {extra[0]})" if extra else "")
                )

    def _records(
        self, f: Any, size: int
    ) -> Iterator[SchemaRecord | ChannelRecord | MetadataRecord | MessageBatch]:
        pos = len(MAGIC)
        pending = bytearray()
        pending_at = pos
        seen_header = False
        while True:
            crc_here = self._crc
            hdr = self._read(f, RECORD_HEADER)
            if len(hdr) < RECORD_HEADER:
                if pending:
                    yield from self._walk(np.frombuffer(bytes(pending), np.uint8), pending_at)
                    pending = bytearray()
                if hdr or not self.complete:
                    self._truncated(pos, "the file ends before the Footer record")
                return
            op, length = _REC.unpack(hdr)
            if op != OP_MESSAGE_INDEX and self._open_chunk is not None:
                self._close_chunk()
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
                self._unprotected += 1  # outside chunks: only a data-section CRC covers it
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
                self._chunks_at.append(pos)
                body = self._read(f, length)
                yield from self._chunk(memoryview(body), pos)
            elif op == OP_MESSAGE_INDEX:
                self._message_index(self._read(f, length), pos)
            elif op in (OP_SCHEMA, OP_CHANNEL):
                rec = self._defs(op, self._read(f, length), pos)
                if rec is not None:
                    yield rec
            elif op == OP_METADATA:
                self._definitions += 1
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
                if op == OP_DATA_END:
                    self._data_end(self._read(f, length), pos, crc_here)
                elif self.complete:  # a DataEnd (and the CRC it may hold) was removed
                    self._mismatch(f"the Footer at byte {pos} follows no DataEnd record")
                if not self.complete:
                    self._truncated(pos, "the summary section is incomplete (data intact)")
                return
            else:
                self._skip(f, length)
            pos += RECORD_HEADER + length

    def _data_end(self, body: bytes, offset: int, crc: int | None) -> None:
        """Check the data section CRC that the DataEnd record stores (0: none stored)."""
        self._crc = None
        self._data_end_at = offset + RECORD_HEADER + len(body)
        if len(body) < 4:
            self.policy.handle(self._corrupt(offset, "DataEnd record shorter than its CRC"))
            return
        (stored,) = struct.unpack_from("<I", body)
        self._data_crc_checked = bool(stored) and crc is not None
        if stored and crc is not None and stored != crc:
            self.policy.handle(
                CrcMismatchError(
                    self.path,
                    f"data section CRC mismatch: DataEnd at byte {offset} stores "
                    f"0x{stored:08x}, the bytes before it give 0x{crc:08x}",
                )
            )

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
            crc = crc32(raw)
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
        before = self.messages
        yield from self._walk(np.frombuffer(raw, np.uint8), offset)
        self._open_chunk = (offset, self._last_counts)
        if not (self.verify_crc and ch.uncompressed_crc):
            self._unprotected += self.messages - before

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
        self._count(msg[0])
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

    def _count(self, cid: np.ndarray) -> None:
        """Messages per channel id of one walk (for the message index and statistics checks)."""
        counts = np.bincount(cid) if cid.shape[0] else np.zeros(0, np.int64)
        if counts.shape[0] > self._totals.shape[0]:
            totals = np.zeros(counts.shape[0], np.int64)
            totals[: self._totals.shape[0]] = self._totals
            self._totals = totals
        self._totals[: counts.shape[0]] += counts
        self.messages += int(cid.shape[0])
        self._last_counts = counts


def _stream(body: bytes) -> Any:
    """A bounded stream over one record body, for mcap's record readers."""
    from mcap.data_stream import ReadDataStream

    return ReadDataStream(io.BytesIO(body))
