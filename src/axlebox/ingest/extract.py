"""Decode the mapped channels of an MCAP file into per-channel arrays (before alignment).

For each channel whose topic the mapping knows, the fields its signals need (and the header
stamp) are decoded: by :mod:`axlebox.ingest.cdr_fast` for fixed-layout ROS 2 (and ROS 1) types,
a whole chunk at a time, otherwise by the per-message decoders of :mod:`axlebox.ingest.decoders`
(ROS 2 CDR, protobuf, JSON; ROS 1 only in its fixed-layout types). Topics the mapping does not
know are counted and listed, not decoded. Every channel of a topic is merged (a recorder that
restarts registers the topic again under a new channel id).

Definitions: a Schema or Channel record of the data section wins over its copy in the summary
section (the summary is only the fallback for a channel whose chunk was lost); a copy that
differs is an :class:`~axlebox.ingest.errors.IndexMismatchError`, two data-section records with
one id and different contents a :class:`~axlebox.ingest.errors.CorruptRecordError`.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from axlebox.ingest.cdr_fast import STATUS_TOO_LONG, CdrProgram, compile_program, decode_into
from axlebox.ingest.decoders import (
    DECODER_FACTORIES,
    DecoderFactory,
    decoder_for,
    field_getter,
    sequence_getter,
)
from axlebox.ingest.errors import (
    CorruptRecordError,
    DecodeError,
    IndexMismatchError,
    SchemaError,
    UnknownEncodingError,
)
from axlebox.ingest.mapping import Mapping, TopicMap, default_mapping
from axlebox.ingest.policy import Policy, Problem
from axlebox.ingest.records import ChannelRecord, MetadataRecord, SchemaRecord
from axlebox.ingest.ros2msg import MsgDefs, parse_ros2msg
from axlebox.ingest.scan import McapScanner, MessageBatch, SummaryDefinitions, group_channels

#: What a scan yields, in file order.
Item = SchemaRecord | ChannelRecord | MetadataRecord | MessageBatch | SummaryDefinitions

__all__ = ["ChannelData", "DecodedFile", "Item", "UnmappedTopic", "decode_file", "decode_records"]

STAMP_FIELDS = ("header.stamp.sec", "header.stamp.nanosec")
#: Elements kept of a mapped sequence field (``data[*]``).
MAX_ARRAY = 1024
#: CDR encapsulation kinds (second byte of the header; the first is 0): CDR, PL_CDR, XCDR2 ones.
_CDR_KINDS = np.zeros(256, bool)
_CDR_KINDS[[0, 1, 2, 3, 6, 7, 8, 9, 10, 11]] = True
#: Encodings whose messages cannot be read without a schema.
_NEEDS_SCHEMA = frozenset({"cdr", "protobuf", "ros1", "flatbuffer"})


@dataclass(frozen=True)
class ChannelData:
    """Decoded samples of one topic, in file order (not yet sorted or aligned).

    ``fields`` maps field paths (e.g. ``linear_acceleration.x``) to raw float64 values;
    ``flags`` tells for each ``omit_if`` field whether it held its "absent" value in every
    message; ``header_time`` is None when the message type has no ``header.stamp``. The arrays
    are read-only by convention: ``fields`` are rows of one array, and ``publish_time`` is the
    ``log_time`` array itself when every message has the two equal (rosbag2's files).
    """

    topic: str
    schema_name: str
    message_encoding: str
    topic_map: TopicMap
    log_time: np.ndarray
    publish_time: np.ndarray
    header_time: np.ndarray | None
    fields: MappingProxyType[str, np.ndarray]
    flags: MappingProxyType[str, bool]
    fast_messages: int
    slow_messages: int
    failed_messages: int

    def __len__(self) -> int:
        return int(self.log_time.shape[0])


@dataclass(frozen=True)
class UnmappedTopic:
    """A topic with messages that no mapping rule turns into signals."""

    topic: str
    schema_name: str
    message_encoding: str
    messages: int


@dataclass(frozen=True)
class DecodedFile:
    """Everything :func:`decode_file` read from one file (or a bag, :mod:`axlebox.ingest.bag`).

    ``topic_counts`` holds the messages read per topic (every topic, mapped or not);
    ``log_time_range`` the first and last log time of any message (None: no message);
    ``bag`` what a bag directory's ``metadata.yaml`` said and what was checked against it.
    """

    path: Path
    profile: str
    library: str
    channels: MappingProxyType[str, ChannelData]
    unmapped: tuple[UnmappedTopic, ...]
    metadata: MappingProxyType[str, MappingProxyType[str, str]]
    file_size: int
    chunks: int
    chunks_skipped: int
    bytes_lost: int
    truncated: bool
    sha256: str
    problems: tuple[Problem, ...]
    topic_counts: MappingProxyType[str, int] = field(default_factory=lambda: MappingProxyType({}))
    log_time_range: tuple[int, int] | None = None
    bag: MappingProxyType[str, Any] | None = None


@functools.lru_cache(maxsize=256)
def _parsed(name: str, text: str) -> MsgDefs:
    """:func:`parse_ros2msg`, once per schema text (every ride of a fleet carries the same
    schemas); the result is shared: read it, never change it."""
    return parse_ros2msg(name, text)


@functools.lru_cache(maxsize=256)
def _program(name: str, text: str, wanted: tuple[str, ...], plain: bool) -> CdrProgram | None:
    """:func:`compile_program` of a schema for ``wanted``, once per schema and field set
    (shared, read-only)."""
    return compile_program(_parsed(name, text), name, wanted, plain=plain)


class _Columns:
    """Decoded values (one row per stored field), the two record times and, for a type with a
    header, its stamp in ns (-1: not read), growing by doubling so that the compiled decoder
    writes each chunk straight into place (no concatenation). The publish times are kept only
    once one differs from its log time (rosbag2 writes them equal)."""

    def __init__(self, rows: int, stamped: bool = False) -> None:
        self.n = 0
        self.vals = np.empty((rows, 0))
        self.log = np.empty(0, np.int64)
        self.pub: np.ndarray | None = None  # None: equal to the log times so far
        self.hdr = np.empty(0, np.int64) if stamped else None

    def reserve(self, m: int) -> int:
        """Room for ``m`` more messages; returns the first free column."""
        need = self.n + m
        cap = self.log.shape[0]
        if need > cap:
            cap = max(need, 2 * cap, 1024)
            vals = np.empty((self.vals.shape[0], cap))
            vals[:, : self.n] = self.vals[:, : self.n]
            self.vals = vals
            self.log = _grown(self.log, self.n, cap)
            if self.pub is not None:
                self.pub = _grown(self.pub, self.n, cap)
            if self.hdr is not None:
                self.hdr = _grown(self.hdr, self.n, cap)
        return self.n

    def put_times(self, at: int, log: np.ndarray, pub: np.ndarray) -> None:
        """The record times of the messages from column ``at`` on."""
        end = at + log.shape[0]
        self.log[at:end] = log
        if self.pub is None and not np.array_equal(pub, log):
            self.pub = self.log.copy()  # from here on its own
        if self.pub is not None:
            self.pub[at:end] = pub

    def trimmed(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
        """Values, log, publish and header times of the messages decoded (the publish times
        may be the log times' array); copied when the capacity exceeds them by more than 1/16
        (views would keep the spare room alive)."""
        n = self.n
        vals, log = self.vals[:, :n], self.log[:n]
        pub = None if self.pub is None else self.pub[:n]
        hdr = None if self.hdr is None else self.hdr[:n]
        if self.log.shape[0] - n > n // 16:
            vals, log = vals.copy(), log.copy()
            pub = None if pub is None else pub.copy()
            hdr = None if hdr is None else hdr.copy()
        return vals, log, log if pub is None else pub, hdr


def _grown(a: np.ndarray, n: int, cap: int) -> np.ndarray:
    """``a``'s first ``n`` values in a new array of ``cap``."""
    b = np.empty(cap, a.dtype)
    b[:n] = a[:n]
    return b


class _Channel:
    """Per-channel decoding state (mutable while the file is read)."""

    def __init__(self, rec: ChannelRecord, schema: SchemaRecord | None, tmap: TopicMap | None):
        self.rec = rec
        self.schema = schema
        self.tmap = tmap
        self.from_summary = False  # defined by the summary only (so far)
        self.messages = 0
        self.checked = False
        self.skip = True
        self.program: CdrProgram | None = None
        self.decoder: Callable[[bytes], Any] | None = None
        self.decoder_pending = False  # compiled: the per-message decoder not made yet
        self.getters: list[Callable[[Any], float]] = []
        # rows of a message, in this order: the signals' fields (stored), the header stamp (sec,
        # nanosec: read into the stamp in ns), fields only an omit_if reads (not stored)
        self.wanted: list[str] = []
        self.stored = 0  # leading wanted fields kept as columns
        self.stamp_at: int | None = None  # the row of header.stamp.sec (nanosec follows)
        self.has_header: bool | None = None
        self.cols = _Columns(0)
        self.failed_at: list[int] = []  # columns of messages that could not be decoded
        self.flag_rows: dict[int, float] = {}  # wanted row -> "absent" value (omit_if)
        self.flag_all: dict[int, bool] = {}  # wanted row -> every message so far held it
        self.array_fields: list[str] = []
        self.seq_getters: list[Callable[[Any], list[float]]] = []
        self.arrays: dict[str, list[list[float]]] = {}
        self.fast = 0
        self.slow = 0
        self.failed = 0


class _Decoder:
    def __init__(self, path: Path, mapping: Mapping, policy: Policy, fast: bool) -> None:
        self.path = path
        self.mapping = mapping
        self.policy = policy
        self.fast = fast
        self.schemas: dict[int, SchemaRecord] = {}
        self.channels: dict[int, _Channel] = {}
        self.summary_schemas: dict[int, SchemaRecord] = {}
        self.summary_channels: dict[int, ChannelRecord] = {}
        self.metadata: dict[str, MappingProxyType[str, str]] = {}
        self._factories: list[DecoderFactory] | None = None
        self.counts: dict[int, int] = {}  # message counts per channel id (Statistics), a hint
        self.first_log: int | None = None  # earliest and latest log time of any message
        self.last_log: int | None = None

    @property
    def factories(self) -> list[DecoderFactory]:
        if self._factories is None:
            self._factories = [make() for make in DECODER_FACTORIES]
        return self._factories

    # -- definitions ------------------------------------------------------------------------
    def add_summary(self, defs: SummaryDefinitions) -> None:
        self.summary_schemas = {r.id: r for r in defs.schemas}
        self.summary_channels = {r.id: r for r in defs.channels}

    def add_schema(self, rec: SchemaRecord) -> None:
        known = self.schemas.get(rec.id)
        if known is not None:
            if known != rec:
                self.policy.handle(
                    CorruptRecordError(
                        self.path,
                        f"schema id {rec.id} is defined twice, differently: "
                        f"{known.name!r}, then {rec.name!r}",
                    )
                )
            return
        copy = self.summary_schemas.get(rec.id)
        if copy is not None and copy != rec:
            self.policy.handle(
                IndexMismatchError(
                    self.path,
                    f"the summary's Schema record {rec.id} ({copy.name!r}, {len(copy.data)} "
                    f"bytes) differs from the data section's ({rec.name!r}, {len(rec.data)} "
                    "bytes); the data section's is used",
                )
            )
        self.schemas[rec.id] = rec

    def add_channel(self, rec: ChannelRecord) -> None:
        known = self.channels.get(rec.id)
        if known is not None and not known.from_summary:
            if known.rec != rec:
                self.policy.handle(
                    CorruptRecordError(
                        self.path,
                        f"channel id {rec.id} is defined twice, differently: topic "
                        f"{known.rec.topic!r}, then {rec.topic!r}",
                    )
                )
            return
        copy = self.summary_channels.get(rec.id)
        if copy is not None and copy != rec:
            self.policy.handle(
                IndexMismatchError(
                    self.path,
                    f"the summary's Channel record {rec.id} (topic {copy.topic!r}, schema "
                    f"{copy.schema_id}) differs from the data section's (topic {rec.topic!r}, "
                    f"schema {rec.schema_id}); the data section's is used",
                )
            )
        if known is not None:  # messages came first, read with the summary's copy
            known.from_summary = False
            if known.rec != rec:
                self.policy.handle(
                    IndexMismatchError(
                        self.path,
                        f"channel {rec.id}: {known.messages} messages before its Channel "
                        f"record were read as topic {known.rec.topic!r} (the summary's copy)",
                    )
                )
            return
        self.channels[rec.id] = _Channel(rec, None, None)

    def summary_only(self) -> list[_Channel]:
        """Channels with messages that only the summary defines."""
        return [c for c in self.channels.values() if c.from_summary and c.messages]

    def _setup(self, ch: _Channel) -> None:
        """Check schema and encoding and prepare decoding (at the channel's first message)."""
        ch.checked = True
        rec = ch.rec
        # resolved at the first message: definitions may come in any order before it
        ch.schema = (
            self.schemas.get(rec.schema_id) or self.summary_schemas.get(rec.schema_id)
            if rec.schema_id
            else None
        )
        ch.tmap = self.mapping.resolve(rec.topic, ch.schema.name if ch.schema else "")
        ch.skip = ch.tmap is None
        where = f"topic {rec.topic!r} (channel {rec.id})"
        if rec.schema_id and ch.schema is None:
            ch.skip = True
            self.policy.handle(
                SchemaError(
                    self.path,
                    f"{where} refers to schema id {rec.schema_id}, which no Schema record "
                    "before its messages defines",
                )
            )
            return
        if ch.schema is None and rec.message_encoding in _NEEDS_SCHEMA:
            ch.skip = True
            self.policy.handle(
                SchemaError(
                    self.path, f"{where} has no schema, but {rec.message_encoding!r} needs one"
                )
            )
            return
        if ch.tmap is None:
            return
        signal_fields: list[str] = []
        flag_fields: list[str] = []
        for spec in ch.tmap.signals:
            signal_fields.append(spec.field)
            if spec.omit_if is not None:
                flag_fields.append(spec.omit_if[0])
        # "name[*]": every element of a sequence (Float64MultiArray.data), per-message path
        ch.array_fields = list(dict.fromkeys(w[:-3] for w in signal_fields if w.endswith("[*]")))
        stored = [w for w in dict.fromkeys(signal_fields) if not w.endswith("[*]")]
        stored = [w for w in stored if w not in STAMP_FIELDS]
        ch.stored = len(stored)
        schema = ch.schema
        ros2 = rec.message_encoding == "cdr" and schema is not None and schema.encoding == "ros2msg"
        # ROS 1 has no per-message decoder here: its fixed-layout types always go compiled
        ros1 = (
            rec.message_encoding == "ros1" and schema is not None and schema.encoding == "ros1msg"
        )
        text: str | None = None  # the schema, when a compiled program may read it
        if schema is not None and ((self.fast and ros2) or ros1):
            try:
                text = schema.data.decode("utf-8")
                defs = _parsed(schema.name, text)
            except (ValueError, UnicodeDecodeError) as err:
                ch.skip = True
                self.policy.handle(
                    SchemaError(self.path, f"{where}: cannot parse schema {schema.name!r}: {err}")
                )
                return
            root = defs[next(iter(defs))]
            ch.has_header = bool(root) and root[0].name == "header"
        stamp = [] if ch.has_header is False else list(STAMP_FIELDS)
        flags_only = [w for w in dict.fromkeys(flag_fields) if w not in stored and w not in stamp]
        ch.wanted = [*stored, *stamp, *flags_only]
        ch.stamp_at = ch.stored if stamp else None
        if schema is not None and text is not None and not ch.array_fields:
            ch.program = _program(schema.name, text, tuple(ch.wanted), ros1)
        if ch.program is not None:
            ch.decoder_pending = True  # its per-message fallback is made if a message needs it
        else:
            try:
                ch.decoder = decoder_for(self.factories, rec.message_encoding, schema)
            except Exception as err:  # the libraries raise their own types on bad schemas
                ch.skip = True
                self.policy.handle(
                    SchemaError(self.path, f"{where}: cannot use schema {_sname(schema)}: {err}")
                )
                return
            if ch.decoder is None:
                ch.skip = True
                enc = schema.encoding if schema is not None else "none"
                self.policy.handle(
                    UnknownEncodingError(
                        self.path,
                        f"{where}: no decoder for message encoding {rec.message_encoding!r} "
                        f"with schema encoding {enc!r}",
                    )
                )
                return
        ch.getters = [field_getter(w) for w in ch.wanted]
        ch.seq_getters = [sequence_getter(a) for a in ch.array_fields]
        ch.arrays = {a: [] for a in ch.array_fields}
        for spec in ch.tmap.signals:
            if spec.omit_if is not None:
                row = ch.wanted.index(spec.omit_if[0])
                ch.flag_rows[row] = spec.omit_if[1]
                ch.flag_all[row] = True
        ch.cols = _Columns(ch.stored, stamped=ch.stamp_at is not None)
        hint = self.counts.get(rec.id, 0)
        if hint:
            ch.cols.reserve(hint)  # exact size from the summary: no regrowth

    # -- messages ---------------------------------------------------------------------------
    def add_batch(self, batch: MessageBatch) -> None:
        if len(batch):
            lo, hi = int(batch.log_time.min()), int(batch.log_time.max())
            self.first_log = lo if self.first_log is None else min(self.first_log, lo)
            self.last_log = hi if self.last_log is None else max(self.last_log, hi)
        ids, starts, order = group_channels(batch.channel_id)
        for k, cid_ in enumerate(ids.tolist()):
            cid = int(cid_)
            idx = None if len(ids) == 1 else order[starts[k] : starts[k + 1]]
            ch = self.channels.get(cid)
            if ch is None and cid in self.summary_channels:
                # its definition was in a chunk that was lost: the summary's copy stands in
                ch = self.channels[cid] = _Channel(self.summary_channels[cid], None, None)
                ch.from_summary = True
            if ch is None:
                n = len(batch) if idx is None else idx.shape[0]
                self.policy.handle(
                    SchemaError(
                        self.path,
                        f"{n} messages on channel id {cid}, which no Channel record defines "
                        f"({batch.origin})",
                    )
                )
                continue
            if not ch.checked:
                self._setup(ch)
            ch.messages += len(batch) if idx is None else idx.shape[0]
            if ch.skip:
                continue
            self._decode(ch, batch, idx)

    def _decode(self, ch: _Channel, batch: MessageBatch, idx: np.ndarray | None) -> None:
        if idx is None:
            ds, dl = batch.data_start, batch.data_length
            log, pub = batch.log_time, batch.publish_time
        else:
            ds, dl = batch.data_start[idx], batch.data_length[idx]
            log, pub = batch.log_time[idx], batch.publish_time[idx]
        m = ds.shape[0]
        cols = ch.cols
        at = cols.reserve(m)
        aux = np.empty((len(ch.wanted) - ch.stored, m))  # stamp and omit_if rows: not stored
        failed_before = len(ch.failed_at)
        if cols.hdr is not None and ch.program is None:
            cols.hdr[at : at + m] = -1
        if ch.program is not None:
            stamp = None if cols.hdr is None or ch.stamp_at is None else (ch.stamp_at, cols.hdr)
            status = decode_into(ch.program, batch.buf, ds, dl, cols.vals, at, aux, stamp)
            redo = np.flatnonzero(status)
            ch.fast += int(m - redo.shape[0])
            if redo.shape[0]:
                alien = redo[status[redo] == STATUS_TOO_LONG]
                if alien.shape[0]:
                    self._alien(ch, batch, at, aux, alien, dl, "bytes left after the last field")
                    redo = redo[status[redo] != STATUS_TOO_LONG]
        else:
            redo = np.arange(m)
        if redo.shape[0] and ch.rec.message_encoding == "cdr":
            # a per-message CDR decoder reads any bytes that are long enough, so a record that
            # is not a message (a re-typed index) would become values: check the header first
            s, n = ds[redo], dl[redo]
            safe = np.where(n >= 4, s, 0)
            cdr = (n >= 4) & (batch.buf[safe] == 0) & _CDR_KINDS[batch.buf[safe + 1]]
            if not cdr.all():
                self._alien(ch, batch, at, aux, redo[~cdr], dl, "no CDR encapsulation header")
                redo = redo[cdr]
        for k in redo.tolist():
            row = self._slow_one(ch, batch, int(ds[k]), int(dl[k]))
            if row is None:
                cols.vals[:, at + k] = np.nan
                aux[:, k] = np.nan
                ch.failed_at.append(at + k)
            else:
                cols.vals[:, at + k] = row[: ch.stored]
                aux[:, k] = row[ch.stored :]
        cols.put_times(at, log, pub)
        if ch.flag_rows:
            failed = ch.failed_at[failed_before:]
            self._fold_flags(ch, cols.vals[:, at : at + m], aux, [k - at for k in failed])
        if cols.hdr is not None and ch.stamp_at is not None and redo.shape[0]:
            # the stamps of the messages the per-message decoder read (the kernel wrote the rest)
            sec, nsec = aux[ch.stamp_at - ch.stored, redo], aux[ch.stamp_at - ch.stored + 1, redo]
            good = np.isfinite(sec) & np.isfinite(nsec)
            t = np.nan_to_num(sec).astype(np.int64) * 1_000_000_000
            t += np.nan_to_num(nsec).astype(np.int64)
            cols.hdr[at + redo] = np.where(good, t, -1)
        cols.n += m

    @staticmethod
    def _fold_flags(ch: _Channel, stored: np.ndarray, aux: np.ndarray, failed: list[int]) -> None:
        """Fold a batch's omit_if rows into ``ch.flag_all`` (the messages decoded only; ``failed``:
        the batch's columns that failed)."""
        for row, absent in ch.flag_rows.items():
            if not ch.flag_all[row]:
                continue
            v = stored[row] if row < ch.stored else aux[row - ch.stored]
            if failed:
                v = np.delete(v, failed)
            ch.flag_all[row] = bool((v == absent).all())

    def _alien(
        self,
        ch: _Channel,
        batch: MessageBatch,
        at: int,
        aux: np.ndarray,
        which: np.ndarray,
        dl: np.ndarray,
        why: str,
    ) -> None:
        """Records that are not messages of the channel's type (a per-message decoder would read
        their first bytes as values): failed, never decoded."""
        ch.failed += int(which.shape[0])
        ch.failed_at.extend((at + which).tolist())
        ch.cols.vals[:, at + which] = np.nan
        aux[:, which] = np.nan
        self.policy.handle(
            DecodeError(
                self.path,
                f"topic {ch.rec.topic!r}: {which.shape[0]} message(s) of the {batch.origin} "
                f"are not of this type, {_sname(ch.schema)} (the first: "
                f"{int(dl[int(which[0])])} bytes, {why})",
            )
        )

    def _slow_one(self, ch: _Channel, batch: MessageBatch, start: int, length: int) -> Any:
        """Decode one message with the per-message decoder; None when it fails."""
        where = f"topic {ch.rec.topic!r}"
        if ch.decoder_pending:  # a compiled channel's first message it cannot read
            ch.decoder_pending = False
            try:
                ch.decoder = decoder_for(self.factories, ch.rec.message_encoding, ch.schema)
            except Exception:  # the compiled decoder reads this type; no per-message fallback
                ch.decoder = None
        if ch.decoder is None:
            ch.failed += 1
            self.policy.handle(
                DecodeError(
                    self.path,
                    f"{where}: a message is not plain CDR ({batch.origin}) and no other "
                    "decoder exists",
                )
            )
            return None
        payload = batch.buf[start : start + length].tobytes()
        try:
            msg = ch.decoder(payload)
        except Exception as err:  # decoders raise assorted types on corrupt payloads
            ch.failed += 1
            self.policy.handle(
                DecodeError(
                    self.path,
                    f"{where}: message of {length} bytes does not decode as "
                    f"{_sname(ch.schema)} ({batch.origin}): {err}",
                )
            )
            return None
        row = np.full(len(ch.getters), np.nan)
        for j, get in enumerate(ch.getters):
            try:
                row[j] = get(msg)
            except (KeyError, ValueError, TypeError):
                if ch.stamp_at is not None and ch.stamp_at <= j < ch.stamp_at + len(STAMP_FIELDS):
                    continue  # no header stamp: the other time stamps stand in
                ch.failed += 1
                self.policy.handle(
                    DecodeError(self.path, f"{where}: message lacks field {ch.wanted[j]!r}")
                )
                return None
        seqs = []
        for base, get_seq in zip(ch.array_fields, ch.seq_getters, strict=True):
            try:
                seqs.append(get_seq(msg)[:MAX_ARRAY])
            except (KeyError, ValueError, TypeError):
                ch.failed += 1
                self.policy.handle(DecodeError(self.path, f"{where}: message lacks {base!r}"))
                return None
        for base, seq in zip(ch.array_fields, seqs, strict=True):
            ch.arrays[base].append(seq)
        ch.slow += 1
        return row

    def feed(self, item: Item) -> None:
        """Take one item of a scan (definitions, metadata or a batch of messages)."""
        if isinstance(item, MessageBatch):
            self.add_batch(item)
        elif isinstance(item, ChannelRecord):
            self.add_channel(item)
        elif isinstance(item, SchemaRecord):
            self.add_schema(item)
        elif isinstance(item, SummaryDefinitions):
            self.add_summary(item)
        elif isinstance(item, MetadataRecord):
            self.metadata[item.name] = item.metadata

    # -- results ----------------------------------------------------------------------------
    def topic_counts(self) -> dict[str, int]:
        """Messages read per topic, every channel (mapped or not) with messages."""
        out: dict[str, int] = {}
        for ch in self.channels.values():
            if ch.messages:
                out[ch.rec.topic] = out.get(ch.rec.topic, 0) + ch.messages
        return out

    def log_time_range(self) -> tuple[int, int] | None:
        if self.first_log is None or self.last_log is None:
            return None
        return (self.first_log, self.last_log)

    def channel_data(self) -> tuple[dict[str, ChannelData], list[UnmappedTopic]]:
        by_topic: dict[str, list[_Channel]] = {}
        for ch in self.channels.values():
            by_topic.setdefault(ch.rec.topic, []).append(ch)
        out: dict[str, ChannelData] = {}
        unmapped: list[UnmappedTopic] = []
        for topic, every in by_topic.items():
            chans = [c for c in every if c.checked]  # the channels with messages
            if not chans:
                continue
            mapped = [c for c in chans if c.tmap is not None]
            if not mapped:
                first = chans[0]
                unmapped.append(
                    UnmappedTopic(
                        topic,
                        _sname(first.schema),
                        first.rec.message_encoding,
                        sum(c.messages for c in chans),
                    )
                )
                continue
            first = mapped[0]
            tmap = first.tmap
            if tmap is None:  # (never: mapped) for the type checker
                continue
            live = [c for c in mapped if not c.skip and (c.wanted or c.array_fields) and c.cols.n]
            if not live:
                continue
            wanted = live[0].wanted
            same = [
                c for c in live if c.wanted == wanted and c.array_fields == live[0].array_fields
            ]
            for c in chans:
                if c not in same and (c.tmap is None or not c.skip):  # skip + map: reported
                    self.policy.note(
                        "UnmergedChannel",
                        f"topic {topic!r}: the {c.messages} messages of channel {c.rec.id} "
                        f"({_sname(c.schema)!r}) are not merged with channel {live[0].rec.id} "
                        f"({_sname(live[0].schema)!r}): another message type",
                    )
            live = same
            parts = []
            for c in live:
                vals, log_c, pub_c, hdr_c = c.cols.trimmed()
                c.cols = _Columns(0)  # the part's arrays are the ones kept, not a copy
                if c.failed_at:
                    keep = np.ones(log_c.shape[0], bool)
                    keep[c.failed_at] = False
                    shared = pub_c is log_c
                    vals, log_c = vals[:, keep], log_c[keep]
                    pub_c = log_c if shared else pub_c[keep]
                    hdr_c = None if hdr_c is None else hdr_c[keep]
                parts.append((vals, log_c, pub_c, hdr_c))
            perm: np.ndarray | None = None
            if len(parts) == 1:
                vals, log, pub, hdr = parts[0]
            else:  # channels of one topic: back into recording (log time) order
                shared = all(p[2] is p[1] for p in parts)
                vals = np.concatenate([p[0] for p in parts], axis=1)
                log = np.concatenate([p[1] for p in parts])
                pub = log if shared else np.concatenate([p[2] for p in parts])
                hdr = None if parts[0][3] is None else np.concatenate([p[3] for p in parts])
                if (np.diff(log) < 0).any():
                    perm = np.argsort(log, kind="stable")
                    vals, log = vals[:, perm], log[perm]
                    pub = log if shared else pub[perm]
                    hdr = None if hdr is None else hdr[perm]
            fields = {wanted[j]: vals[j] for j in range(live[0].stored)}
            for base in live[0].array_fields:
                rows = [r for c in live for r in c.arrays[base]]
                if perm is not None:
                    rows = [rows[i] for i in perm.tolist()]
                width = max((len(r) for r in rows), default=0)
                table = np.full((len(rows), width), np.nan)
                for i, r in enumerate(rows):
                    table[i, : len(r)] = r
                for k in range(width):
                    fields[f"{base}[{k}]"] = np.ascontiguousarray(table[:, k])
            flags = {
                wanted[row]: all(c.flag_all.get(row, True) for c in live)
                for row in live[0].flag_rows
            }
            header = hdr if hdr is not None and (hdr >= 0).any() else None
            out[topic] = ChannelData(
                topic=topic,
                schema_name=_sname(first.schema),
                message_encoding=first.rec.message_encoding,
                topic_map=tmap,
                log_time=log,
                publish_time=pub,
                header_time=header,
                fields=MappingProxyType(fields),
                flags=MappingProxyType(flags),
                fast_messages=sum(c.fast for c in live),
                slow_messages=sum(c.slow for c in live),
                failed_messages=sum(c.failed for c in chans),
            )
        return out, unmapped


def _sname(schema: SchemaRecord | None) -> str:
    return schema.name if schema is not None else ""


def decode_file(
    path: str | PathLike[str],
    *,
    mapping: Mapping | None = None,
    fast: bool = True,
    strict: bool = False,
    lenient: bool = False,
    verify_crc: bool = True,
    policy: Policy | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> DecodedFile:
    """Read one MCAP file and decode the fields of its mapped topics.

    Parameters
    ----------
    path : path-like
        The MCAP file.
    mapping : Mapping, optional
        Topic → signal rules (default: :func:`axlebox.ingest.mapping.default_mapping`).
    fast : bool
        Use the vectorised CDR decoder where the type allows (False: per-message decoders only).
    strict, lenient : bool
        Problem handling, see :mod:`axlebox.ingest.policy`.
    verify_crc : bool
        Check chunk CRCs.
    policy : Policy, optional
        Give one to collect problems across calls (then ``strict``/``lenient`` are ignored).
    progress : callable, optional
        ``progress(bytes_read, file_size)``, called after each chunk (and once at the end).

    Returns
    -------
    DecodedFile
    """
    p = Path(path)
    pol = policy if policy is not None else Policy(p, strict=strict, lenient=lenient)
    dec = _Decoder(p, mapping if mapping is not None else default_mapping(), pol, fast)
    scanner = McapScanner(p, pol, verify_crc=verify_crc)
    dec.counts = scanner.channel_counts  # filled from the summary before the first message
    try:
        for item in scanner:
            dec.feed(item)
            if progress is not None and isinstance(item, MessageBatch):
                progress(scanner.bytes_read, scanner.file_size)
    except FileNotFoundError as err:
        from axlebox.ingest.errors import IngestError

        raise IngestError(p, "file not found") from err
    except IsADirectoryError as err:
        from axlebox.ingest.errors import IngestError

        raise IngestError(p, "is a directory, expected an MCAP file") from err
    except OSError as err:  # permissions, I/O errors
        from axlebox.ingest.errors import IngestError

        raise IngestError(p, f"cannot read the file: {err.strerror or err}") from err
    if progress is not None:
        progress(scanner.file_size, scanner.file_size)
    if not scanner.chunks_skipped:
        for ch in dec.summary_only():
            pol.handle(
                IndexMismatchError(
                    p,
                    f"channel {ch.rec.id} (topic {ch.rec.topic!r}) has {ch.messages} messages, "
                    "but only the summary defines it, no Channel record of the data section",
                )
            )
    channels, unmapped = dec.channel_data()
    return DecodedFile(
        path=p,
        profile=scanner.profile,
        library=scanner.library,
        channels=MappingProxyType(channels),
        unmapped=tuple(unmapped),
        metadata=MappingProxyType(dict(dec.metadata)),
        file_size=scanner.file_size,
        chunks=scanner.chunks,
        chunks_skipped=scanner.chunks_skipped,
        bytes_lost=scanner.bytes_lost,
        truncated=scanner.truncated,
        sha256=scanner.sha256,
        problems=tuple(pol.problems),
        topic_counts=MappingProxyType(dec.topic_counts()),
        log_time_range=dec.log_time_range(),
    )


def decode_records(
    path: str | PathLike[str],
    items: Iterable[Item],
    *,
    mapping: Mapping | None = None,
    fast: bool = True,
    policy: Policy,
    counts: dict[int, int] | None = None,
    profile: str = "",
    library: str = "",
    file_size: int = 0,
    sha256: str = "",
) -> DecodedFile:
    """Decode a stream of MCAP-like items that another reader made (a rosbag2 sqlite3 file,
    a ROS 1 bag: :mod:`axlebox.ingest.rosbags_read`) exactly as :func:`decode_file` decodes
    an MCAP file's: the same decoders, the same merging of channels, the same problems.

    Parameters
    ----------
    path : path-like
        The file the items come from (named in messages).
    items : iterable
        :class:`SchemaRecord`, :class:`ChannelRecord`, :class:`MetadataRecord` and
        :class:`MessageBatch` objects, definitions before the messages that use them.
    mapping, fast, policy
        As for :func:`decode_file`.
    counts : dict, optional
        Messages per channel id, when the reader knows them (preallocation only).
    profile, library, file_size, sha256
        Facts of the file for the report.
    """
    p = Path(path)
    dec = _Decoder(p, mapping if mapping is not None else default_mapping(), policy, fast)
    dec.counts = dict(counts or {})
    for item in items:
        dec.feed(item)
    channels, unmapped = dec.channel_data()
    return DecodedFile(
        path=p,
        profile=profile,
        library=library,
        channels=MappingProxyType(channels),
        unmapped=tuple(unmapped),
        metadata=MappingProxyType(dict(dec.metadata)),
        file_size=file_size,
        chunks=0,
        chunks_skipped=0,
        bytes_lost=0,
        truncated=False,
        sha256=sha256,
        problems=tuple(policy.problems),
        topic_counts=MappingProxyType(dec.topic_counts()),
        log_time_range=dec.log_time_range(),
    )
