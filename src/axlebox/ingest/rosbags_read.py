"""Storage files that the ``rosbags`` package reads: rosbag2 sqlite3 files (``.db3``) and ROS 1
bags (``.bag``).

``rosbags`` opens the storage and yields each message's raw bytes with its connection; the
bytes (ROS 2 CDR, ROS 1 serialization) and the message definitions are then handed to the
decoder of the MCAP path (:func:`axlebox.ingest.extract.decode_records`) as Schema, Channel and
Message batch records, so the same signal rules, the same vectorised decoders and the same
checks make the ride table. A storage file has one time stamp per message (the recorder's
receive time): it is both the log time and the publish time.

rosbag2 sqlite3 files written before ROS 2 Iron carry no message definitions; for those the
definitions of ROS 2 Humble from ``rosbags``' type store are used (recorded in the report), and
a mapped topic whose type is not a standard one is a :class:`SchemaError`.
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import tempfile
from collections.abc import Callable, Iterable, Iterator
from os import PathLike
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from axlebox.ingest.digest import file_sha256
from axlebox.ingest.errors import BagError, EmptyFileError, SchemaError
from axlebox.ingest.extract import DecodedFile, Item, decode_records
from axlebox.ingest.mapping import Mapping, default_mapping
from axlebox.ingest.policy import Policy
from axlebox.ingest.records import ChannelRecord, SchemaRecord
from axlebox.ingest.scan import MessageBatch

__all__ = ["decode_db3", "decode_ros1_bag"]

#: Messages per batch handed to the decoder (the vectorised decoder works a batch at a time).
BATCH = 8192
#: Type store for rosbag2 files without message definitions (Foxy, Galactic, Humble).
FALLBACK_STORE = "ROS2_HUMBLE"


def _library() -> str:
    try:
        return f"rosbags {importlib.metadata.version('rosbags')}"
    except importlib.metadata.PackageNotFoundError:  # pragma: no cover - installed with us
        return "rosbags"


def _reader_errors() -> tuple[type[BaseException], ...]:
    """What rosbags (and the sqlite library under it: the standard library's sqlite3 up to
    rosbags 0.11.5, apsw since) raise for a file it cannot read."""
    import sqlite3

    from rosbags.rosbag1 import ReaderError as Ros1ReaderError
    from rosbags.rosbag2 import ReaderError as Ros2ReaderError

    errors: tuple[type[BaseException], ...] = (Ros1ReaderError, Ros2ReaderError, sqlite3.Error)
    try:
        import apsw
    except ImportError:
        return errors
    return (*errors, apsw.Error)


def _batch(
    payloads: list[bytes], cids: list[int], times: list[int], first: int, name: str
) -> MessageBatch:
    n = len(payloads)
    lengths = np.fromiter((len(x) for x in payloads), np.int64, n)
    starts = np.zeros(n, np.int64)
    np.cumsum(lengths[:-1], out=starts[1:])
    # 8 bytes of padding: the decoder peeks at the first bytes of even an empty payload
    buf = np.frombuffer(b"".join(payloads) + bytes(8), np.uint8)
    t = np.asarray(times, np.int64)
    return MessageBatch(
        buf,
        np.asarray(cids, np.int64),
        t,
        t,
        starts,
        lengths,
        0,
        label=f"messages {first + 1}-{first + n} of {name}",
    )


def _batches(
    messages: Iterable[tuple[Any, int, bytes]],
    ids: dict[int, int],
    name: str,
    unpack: Callable[[bytes], bytes] | None,
) -> Iterator[MessageBatch]:
    payloads: list[bytes] = []
    cids: list[int] = []
    times: list[int] = []
    done = 0
    for conn, timestamp, data in messages:
        payloads.append(bytes(data) if unpack is None else unpack(data))
        cids.append(ids[conn.id])
        times.append(int(timestamp))
        if len(payloads) == BATCH:
            yield _batch(payloads, cids, times, done, name)
            done += len(payloads)
            payloads, cids, times = [], [], []
    if payloads:
        yield _batch(payloads, cids, times, done, name)


class _Definitions:
    """Message definitions for connections: the file's own, else the fallback type store's."""

    def __init__(self) -> None:
        self._store: Any = None
        self.assumed: list[str] = []

    def ros2(self, conn: Any) -> tuple[str, str] | None:
        """``(schema encoding, text)`` of a rosbag2 connection's type, or None if unknown."""
        from rosbags.interfaces import MessageDefinitionFormat

        fmt = conn.msgdef.format
        if fmt == MessageDefinitionFormat.MSG and conn.msgdef.data:
            return "ros2msg", conn.msgdef.data
        if fmt == MessageDefinitionFormat.IDL and conn.msgdef.data:
            return "ros2idl", conn.msgdef.data
        if self._store is None:
            from rosbags.typesys import Stores, get_typestore

            self._store = get_typestore(Stores[FALLBACK_STORE])
        if conn.msgtype not in self._store.fielddefs:
            return None
        text, _ = self._store.generate_msgdef(conn.msgtype, ros_version=2)
        if conn.msgtype not in self.assumed:
            self.assumed.append(conn.msgtype)
        return "ros2msg", text


def _items(
    path: Path,
    connections: list[Any],
    messages: Callable[[list[Any]], Iterable[tuple[Any, int, bytes]]],
    *,
    ros1: bool,
    mapping: Mapping,
    policy: Policy,
    unpack: Callable[[bytes], bytes] | None,
    skipped: dict[str, int],
    definitions: _Definitions,
) -> Iterator[Item]:
    """Schema and Channel records for the connections, then their messages in batches."""
    schema_ids: dict[tuple[str, str, str], int] = {}
    ids: dict[int, int] = {}
    readable = []
    for conn in connections:
        if ros1:
            found: tuple[str, str] | None = ("ros1msg", conn.msgdef.data)
        else:
            found = definitions.ros2(conn)
        if found is None:
            if mapping.resolve(conn.topic, conn.msgtype) is not None:
                policy.handle(
                    SchemaError(
                        path,
                        f"topic {conn.topic!r} ({conn.msgtype}): the file has no message "
                        "definition for it (rosbag2 stores them from ROS 2 Iron on) and it is not "
                        f"a standard type of {FALLBACK_STORE.replace('_', ' ').title()}",
                    )
                )
                skipped[conn.topic] = skipped.get(conn.topic, 0) + int(conn.msgcount)
                continue
            found = ("", "")  # unmapped: never decoded, only counted and listed
        key = (conn.msgtype, *found)
        if key not in schema_ids:
            schema_ids[key] = len(schema_ids) + 1
            yield SchemaRecord(schema_ids[key], conn.msgtype, found[0], found[1].encode())
        ids[conn.id] = len(ids) + 1
        yield ChannelRecord(
            ids[conn.id],
            schema_ids[key],
            conn.topic,
            "ros1" if ros1 else "cdr",
            MappingProxyType({}),
        )
        readable.append(conn)
    if readable:
        yield from _batches(messages(readable), ids, path.name, unpack)


def _decode(
    path: Path,
    open_reader: Callable[[], Any],
    *,
    ros1: bool,
    mapping: Mapping | None,
    fast: bool,
    policy: Policy,
    unpack: Callable[[bytes], bytes] | None = None,
    shown: Path | None = None,
) -> DecodedFile:
    shown = shown or path
    hint = "; a bag cut off while recording: `rosbag reindex` rebuilds its index" if ros1 else ""
    rules = mapping if mapping is not None else default_mapping()
    errors = _reader_errors()
    skipped: dict[str, int] = {}
    definitions = _Definitions()
    try:
        size = path.stat().st_size
        if size == 0:
            raise EmptyFileError(shown, "file is empty (0 bytes)")
        reader = open_reader()
        reader.open()
    except FileNotFoundError as err:
        raise BagError(shown, "file not found") from err
    except errors as err:
        raise BagError(shown, f"cannot read it: {err}{hint}") from err
    except OSError as err:
        raise BagError(shown, f"cannot read the file: {err.strerror or err}") from err
    try:
        connections = list(reader.connections)
        counts = {i + 1: int(c.msgcount) for i, c in enumerate(connections)}
        items = _items(
            shown,
            connections,
            lambda conns: reader.messages(connections=conns),
            ros1=ros1,
            mapping=rules,
            policy=policy,
            unpack=unpack,
            skipped=skipped,
            definitions=definitions,
        )
        decoded = decode_records(
            shown,
            items,
            mapping=rules,
            fast=fast,
            policy=policy,
            counts=counts,
            profile="ros1" if ros1 else "ros2",
            library=f"{_library()} ({'rosbag1' if ros1 else 'sqlite3'})",
            file_size=size,
        )
    except errors as err:
        raise BagError(shown, f"cannot read it: {err}{hint}") from err
    finally:
        reader.close()
    if definitions.assumed:
        policy.note(
            "AssumedDefinitions",
            "the file carries no message definitions; the standard ones of "
            f"{FALLBACK_STORE.replace('_', ' ').title()} were used for "
            + ", ".join(definitions.assumed),
        )
    if not sum(decoded.topic_counts.values()) and not skipped:
        raise EmptyFileError(shown, "no messages in the file")
    counts_all = dict(decoded.topic_counts)
    for topic, n in skipped.items():
        counts_all[topic] = counts_all.get(topic, 0) + n
    return dataclasses.replace(
        decoded,
        sha256=file_sha256(path),
        topic_counts=MappingProxyType(counts_all),
        problems=tuple(policy.problems),
    )


def decode_db3(
    path: str | PathLike[str],
    *,
    mapping: Mapping | None = None,
    fast: bool = True,
    policy: Policy,
    compression: str = "",
) -> DecodedFile:
    """Decode one rosbag2 sqlite3 storage file (``.db3``) through ``rosbags``.

    Parameters
    ----------
    path : path-like
        The ``.db3`` file (``.db3.zstd`` with ``compression="file"``).
    mapping, fast, policy
        As for :func:`axlebox.ingest.extract.decode_file`.
    compression : {"", "message", "file"}
        The bag's ``compression_mode`` (zstd): each message compressed, or the whole file.
    """
    from rosbags.rosbag2 import Reader

    p = Path(path)
    if compression == "file":
        import zstandard

        with tempfile.TemporaryDirectory() as tmp:
            plain = Path(tmp) / p.name.removesuffix(".zstd")
            try:
                with open(p, "rb") as src, open(plain, "wb") as dst:
                    zstandard.ZstdDecompressor().copy_stream(src, dst)
            except FileNotFoundError as err:
                raise BagError(p, "file not found") from err
            except zstandard.ZstdError as err:
                raise BagError(p, f"cannot decompress it (zstd): {err}") from err
            decoded = _decode(
                plain,
                lambda: Reader(plain),
                ros1=False,
                mapping=mapping,
                fast=fast,
                policy=policy,
                shown=p,
            )
            return dataclasses.replace(decoded, sha256=file_sha256(p), file_size=p.stat().st_size)
    unpack = None
    if compression == "message":
        import zstandard

        unpack = zstandard.ZstdDecompressor().decompress
    return _decode(
        p, lambda: Reader(p), ros1=False, mapping=mapping, fast=fast, policy=policy, unpack=unpack
    )


def decode_ros1_bag(
    path: str | PathLike[str],
    *,
    mapping: Mapping | None = None,
    fast: bool = True,
    policy: Policy,
) -> DecodedFile:
    """Decode a ROS 1 bag (``.bag``, format 2.0) through ``rosbags``.

    ``rosbags`` names the types in the ROS 2 way (``sensor_msgs/msg/Imu``), so the built-in
    rules apply unchanged; the messages are decoded by the vectorised ROS 1 decoder (fixed-
    layout types: no sequences). A bag without an index (a recording that was cut off) is
    refused with the hint to run ``rosbag reindex``.
    """
    from rosbags.rosbag1 import Reader

    p = Path(path)
    return _decode(p, lambda: Reader(p), ros1=True, mapping=mapping, fast=fast, policy=policy)
