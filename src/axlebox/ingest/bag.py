"""rosbag2 bag directories as one ride: ``metadata.yaml`` and its split files.

``ros2 bag record`` writes a directory: ``metadata.yaml`` and one or more storage files
(``<bag>_0.mcap``, ``<bag>_1.mcap``, … or ``.db3``), split by size or duration. Such a directory
is read as one ride:

- the files in the order ``metadata.yaml`` lists them (``relative_file_paths``); MCAP files go
  through the MCAP path of this package, sqlite3 files through ``rosbags``
  (:mod:`axlebox.ingest.rosbags_read`); zstd ``file`` and ``message`` compression of sqlite3
  bags is undone first;
- the decoded channels of each topic are joined end to end, file after file, as the recorder
  wrote them; nothing is resorted, so a split bag gives the table of the same messages unsplit.

What is checked (``BagMismatchError``: recorded by default, refused in strict mode, like a
summary that disagrees with the data):

- the messages of each file, of each topic and of the bag against the counts of
  ``metadata.yaml`` (a shortfall, e.g. a truncated split file, and a surplus);
- the first and last time stamp of each file and of the bag against ``starting_time`` and
  ``duration`` of ``metadata.yaml``.

A split file cut off (a power loss while recording) is salvaged like a truncated MCAP file:
what it holds is read, the rest reported (``TruncatedFileError``, and the shortfall against
``metadata.yaml``); one cut off before its first whole message adds nothing. Strict mode refuses
both.

What is refused (``BagError``; recorded and read past only in lenient mode):

- a file ``metadata.yaml`` lists that is not there;
- a topic whose messages go back in time from one file to the next (the first message of a
  mapped topic in a file is older than its last in the file before): files listed in the wrong
  order, or overlapping copies. Each topic's subscription delivers in order, so a correct split
  never does this, even where files of different topics interleave by a few milliseconds at a
  split. In lenient mode such a topic is put in log-time order.

A directory without ``metadata.yaml`` (a recorder killed before writing it; ``ros2 bag
reindex`` rebuilds it) is read when its ``.mcap`` files are the numbered splits of one bag
(``<name>_0.mcap`` … ``<name>_<n-1>.mcap``, no index missing), in index order, or when it holds a
single ``.mcap`` file; that it had no metadata is a ``BagMismatchError`` (recorded; refused in
strict mode), since nothing can be checked. Any other directory is refused: its files may be
separate rides, and joining those would change the data.
"""

from __future__ import annotations

import itertools
import re
import tempfile
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from os import PathLike
from pathlib import Path, PurePath
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np

from axlebox.ingest.digest import combined_sha256, file_sha256
from axlebox.ingest.errors import BagError, BagMismatchError, EmptyFileError, TruncatedFileError
from axlebox.ingest.mapping import Mapping
from axlebox.ingest.policy import Policy

if TYPE_CHECKING:  # decoding imports the numba kernels: only where a bag is read
    from axlebox.ingest.extract import ChannelData, DecodedFile

__all__ = [
    "METADATA_FILE",
    "BagFile",
    "BagInfo",
    "bag_files",
    "bag_sha256",
    "decode_bag",
    "is_bag_dir",
    "read_bag_info",
]

METADATA_FILE = "metadata.yaml"
STORAGES = ("mcap", "sqlite3")
_SPLIT = re.compile(r"^(?P<stem>.*)_(?P<index>\d+)\.mcap$")
#: Topics named in one problem message before "… (N more)".
_LIST = 6


@dataclass(frozen=True)
class BagFile:
    """One storage file of a bag, with what ``metadata.yaml`` says of it (None: not said)."""

    path: Path
    message_count: int | None = None
    start_ns: int | None = None
    duration_ns: int | None = None


@dataclass(frozen=True)
class BagInfo:
    """What a bag directory's ``metadata.yaml`` says (or, without one, what the files imply).

    ``topics`` maps each topic to ``(type, message count)``; counts and times are None where
    the file does not give them (old versions, or no ``metadata.yaml``: ``listed`` False).
    """

    path: Path
    storage: str
    files: tuple[BagFile, ...]
    listed: bool
    version: int | None = None
    message_count: int | None = None
    start_ns: int | None = None
    duration_ns: int | None = None
    topics: MappingProxyType[str, tuple[str, int]] = field(
        default_factory=lambda: MappingProxyType({})
    )
    compression_mode: str = ""
    compression_format: str = ""


def is_bag_dir(path: str | PathLike[str]) -> bool:
    """Whether ``path`` is a directory with a ``metadata.yaml`` (a rosbag2 bag)."""
    p = Path(path)
    return p.is_dir() and (p / METADATA_FILE).is_file()


def _int(value: Any, what: str, where: Path) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise BagError(where, f"{what} must be a non-negative integer, got {value!r}")
    return value


def _ns(node: Any, key: str, what: str, where: Path) -> int | None:
    """``node[what][key]`` (rosbag2 nests times: ``duration: {nanoseconds: …}``), or None."""
    if not isinstance(node, dict) or what not in node:
        return None
    inner = node[what]
    if not isinstance(inner, dict) or key not in inner:
        raise BagError(where, f"{what} must be a mapping with {key!r}, got {inner!r}")
    return _int(inner[key], f"{what}.{key}", where)


def _load_yaml(path: Path) -> Any:
    from ruamel.yaml import YAML
    from ruamel.yaml.error import YAMLError

    try:
        return YAML(typ="safe", pure=True).load(path.read_text(encoding="utf-8"))
    except (YAMLError, UnicodeDecodeError) as err:
        raise BagError(path, f"not readable YAML: {' '.join(str(err).split())}") from err
    except OSError as err:
        raise BagError(path, f"cannot read the file: {err.strerror or err}") from err


def _from_metadata(bag: Path) -> BagInfo:
    where = bag / METADATA_FILE
    doc = _load_yaml(where)
    info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise BagError(where, "no 'rosbag2_bagfile_information' mapping: not rosbag2 metadata")
    storage = info.get("storage_identifier")
    if storage not in STORAGES:
        raise BagError(
            where,
            f"storage_identifier {storage!r} is not supported (one of {', '.join(STORAGES)})",
        )
    names = info.get("relative_file_paths")
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise BagError(where, f"relative_file_paths must list the storage files, got {names!r}")
    per_file: dict[str, dict[str, Any]] = {}
    for entry in info.get("files") or []:
        if isinstance(entry, dict) and isinstance(entry.get("path"), str):
            per_file[PurePath(entry["path"]).name] = entry
    files = []
    for name in names:
        # rosbag2 before version 4 wrote the paths with the bag directory in front
        base = PurePath(name).name
        entry = per_file.get(base, {})
        count = entry.get("message_count")
        files.append(
            BagFile(
                bag / base,
                None if count is None else _int(count, f"files[{base}].message_count", where),
                _ns(entry, "nanoseconds_since_epoch", "starting_time", where),
                _ns(entry, "nanoseconds", "duration", where),
            )
        )
    topics: dict[str, tuple[str, int]] = {}
    for k, item in enumerate(info.get("topics_with_message_count") or []):
        meta = item.get("topic_metadata") if isinstance(item, dict) else None
        if not isinstance(meta, dict) or not isinstance(meta.get("name"), str):
            raise BagError(where, f"topics_with_message_count[{k}] has no topic_metadata.name")
        count = _int(item.get("message_count", 0), f"message_count of {meta['name']}", where)
        topics[meta["name"]] = (str(meta.get("type", "")), count)
    total = info.get("message_count")
    version = info.get("version")
    return BagInfo(
        path=bag,
        storage=storage,
        files=tuple(files),
        listed=True,
        version=version if isinstance(version, int) else None,
        message_count=None if total is None else _int(total, "message_count", where),
        start_ns=_ns(info, "nanoseconds_since_epoch", "starting_time", where),
        duration_ns=_ns(info, "nanoseconds", "duration", where),
        topics=MappingProxyType(topics),
        compression_mode=str(info.get("compression_mode") or "").lower(),
        compression_format=str(info.get("compression_format") or "").lower(),
    )


def _inferred(bag: Path) -> BagInfo:
    """The split files of a directory without ``metadata.yaml`` (module docstring)."""
    try:
        mcaps = sorted(p for p in bag.iterdir() if p.suffix == ".mcap" and p.is_file())
        db3 = any(p.suffix == ".db3" for p in bag.iterdir())
    except OSError as err:
        raise BagError(bag, f"cannot list the directory: {err.strerror or err}") from err
    if not mcaps:
        if db3:
            raise BagError(
                bag,
                f"a directory of .db3 files without {METADATA_FILE}: run `ros2 bag reindex "
                f"{bag} sqlite3` to rebuild it",
            )
        raise BagError(
            bag, f"is a directory, but neither a rosbag2 bag ({METADATA_FILE}) nor .mcap files"
        )
    if len(mcaps) > 1:
        split = [_SPLIT.match(p.name) for p in mcaps]
        stems = {m["stem"] for m in split if m}
        indices = sorted(int(m["index"]) for m in split if m)
        if None in split or len(stems) != 1 or indices != list(range(len(mcaps))):
            raise BagError(
                bag,
                f"{len(mcaps)} .mcap files and no {METADATA_FILE}, and they are not the "
                "numbered splits of one bag (<name>_0.mcap, <name>_1.mcap, ...): they may be "
                "separate rides; ingest them one by one, or run `ros2 bag reindex` if they are "
                "one bag",
            )
        mcaps.sort(key=lambda p: int(_SPLIT.match(p.name)["index"]))  # type: ignore[index]
    return BagInfo(path=bag, storage="mcap", files=tuple(BagFile(p) for p in mcaps), listed=False)


def read_bag_info(path: str | PathLike[str]) -> BagInfo:
    """The bag of a directory: from its ``metadata.yaml``, else from its split files.

    Raises
    ------
    BagError
        When ``metadata.yaml`` cannot be read or makes no sense, or the directory is not a bag.
    """
    p = Path(path)
    if (p / METADATA_FILE).is_file():
        return _from_metadata(p)
    return _inferred(p)


def bag_files(path: str | PathLike[str]) -> list[Path]:
    """Every file of a bag directory that makes up the ride: ``metadata.yaml`` (if any), then
    the storage files in bag order (those that exist)."""
    info = read_bag_info(path)
    meta = [info.path / METADATA_FILE] if info.listed else []
    return meta + [f.path for f in info.files if f.path.is_file()]


def bag_sha256(path: str | PathLike[str]) -> str:
    """SHA-256 of a bag directory (:func:`axlebox.ingest.digest.combined_sha256` of
    :func:`bag_files`): what a decoded bag's ``sha256`` is."""
    return combined_sha256((f.name, file_sha256(f)) for f in bag_files(path))


# -- decoding ------------------------------------------------------------------------------------
def _child(path: Path, policy: Policy) -> Policy:
    """A policy of the same mode for one file of the bag (its notes name that file)."""
    return Policy(path, strict=policy.strict, lenient=policy.lenient)


def _decode_part(
    info: BagInfo,
    part: BagFile,
    tmp: Path,
    *,
    mapping: Mapping | None,
    fast: bool,
    verify_crc: bool,
    policy: Policy,
) -> DecodedFile:
    from axlebox.ingest.extract import decode_file

    if info.storage == "sqlite3":
        from axlebox.ingest.rosbags_read import decode_db3

        return decode_db3(
            part.path, mapping=mapping, fast=fast, policy=policy, compression=info.compression_mode
        )
    if info.compression_mode == "message":
        raise BagError(info.path, "per-message compression of MCAP storage is not supported")
    if info.compression_mode == "file":
        import zstandard

        plain = tmp / part.path.name.removesuffix(".zstd")
        try:
            with open(part.path, "rb") as src, open(plain, "wb") as dst:
                zstandard.ZstdDecompressor().copy_stream(src, dst)
        except zstandard.ZstdError as err:
            raise BagError(part.path, f"cannot decompress it (zstd): {err}") from err
        decoded = decode_file(
            plain, mapping=mapping, fast=fast, verify_crc=verify_crc, policy=policy
        )
        return _with_path(decoded, part.path)
    return decode_file(part.path, mapping=mapping, fast=fast, verify_crc=verify_crc, policy=policy)


def _cut_short(path: Path, info: BagInfo) -> bool:
    """Whether an MCAP storage file lacks its closing magic (a recording cut off)."""
    if info.storage != "mcap" or info.compression_mode:
        return False
    from axlebox.ingest.records import MAGIC

    with open(path, "rb") as f:
        size = f.seek(0, 2)
        if size < len(MAGIC):
            return True
        f.seek(size - len(MAGIC))
        return f.read() != MAGIC


def _with_path(decoded: DecodedFile, path: Path) -> DecodedFile:
    return replace(decoded, path=path, sha256=file_sha256(path), file_size=path.stat().st_size)


def _listing(names: Iterable[str]) -> str:
    names = list(names)
    more = f" ... ({len(names) - _LIST} more)" if len(names) > _LIST else ""
    return ", ".join(names[:_LIST]) + more


def _check_counts(info: BagInfo, parts: list[tuple[BagFile, DecodedFile]], policy: Policy) -> None:
    """Messages per file, per topic and in all against ``metadata.yaml``."""
    where = info.path / METADATA_FILE
    read = {bf.path: dec for bf, dec in parts}
    for bf in info.files:  # a file cut off before its first message, or missing: 0
        have = sum(read[bf.path].topic_counts.values()) if bf.path in read else 0
        if bf.message_count is not None and have != bf.message_count:
            policy.handle(
                BagMismatchError(
                    bf.path,
                    f"{have} messages, {METADATA_FILE} says {bf.message_count} "
                    f"({_diff(have, bf.message_count)})",
                )
            )
    totals: dict[str, int] = {}
    for _, dec in parts:
        for topic, n in dec.topic_counts.items():
            totals[topic] = totals.get(topic, 0) + n
    if info.topics:
        off = [
            f"{t} {totals.get(t, 0)} (says {n})"
            for t, (_, n) in info.topics.items()
            if totals.get(t, 0) != n
        ]
        extra = [f"{t} {n} (not listed)" for t, n in totals.items() if t not in info.topics]
        if off or extra:
            policy.handle(
                BagMismatchError(
                    where,
                    f"message counts of {len(off) + len(extra)} topic(s) differ from the files: "
                    + _listing(off + extra),
                )
            )
    total = sum(totals.values())
    if info.message_count is not None and total != info.message_count:
        policy.handle(
            BagMismatchError(
                where,
                f"message_count is {info.message_count}, the files hold {total} "
                f"({_diff(total, info.message_count)})",
            )
        )


def _diff(have: int, said: int) -> str:
    return f"{said - have} missing" if have < said else f"{have - said} more than listed"


def _check_times(info: BagInfo, parts: list[tuple[BagFile, DecodedFile]], policy: Policy) -> None:
    """First and last time stamp of each file and of the bag against ``metadata.yaml``."""

    def check(where: Path, rng: tuple[int, int] | None, start: int | None, dur: int | None) -> None:
        if rng is None or start is None or dur is None:
            return
        if rng != (start, start + dur):
            policy.handle(
                BagMismatchError(
                    where,
                    f"messages from {rng[0]} to {rng[1]} ns, {METADATA_FILE} says "
                    f"{start} to {start + dur} ns (starting_time, duration)",
                )
            )

    for bf, dec in parts:
        check(bf.path, dec.log_time_range, bf.start_ns, bf.duration_ns)
    ranges = [d.log_time_range for _, d in parts if d.log_time_range is not None]
    whole = (min(r[0] for r in ranges), max(r[1] for r in ranges)) if ranges else None
    check(info.path / METADATA_FILE, whole, info.start_ns, info.duration_ns)


def _join(topic: str, pieces: list[tuple[Path, ChannelData]], policy: Policy) -> ChannelData:
    """One topic's channels of consecutive files, end to end (module docstring)."""
    from axlebox.ingest.extract import ChannelData

    first = pieces[0][1]
    same: list[tuple[Path, ChannelData]] = []
    for p, c in pieces:
        if (c.schema_name, c.message_encoding) == (first.schema_name, first.message_encoding):
            same.append((p, c))
        else:
            policy.note(
                "UnmergedChannel",
                f"topic {topic!r}: the {len(c)} messages in {p.name} are of type "
                f"{c.schema_name!r}, not {first.schema_name!r} as in {pieces[0][0].name}: left out",
            )
    chans = [c for _, c in same]
    for (pa, a), (pb, b) in itertools.pairwise(same):
        if len(a) and len(b) and int(b.log_time.min()) < int(a.log_time.max()):
            policy.handle(
                BagError(
                    pb,
                    f"topic {topic!r} goes back in time: its first message here "
                    f"({int(b.log_time.min())} ns) is older than its last in {pa.name} "
                    f"({int(a.log_time.max())} ns); files out of order or overlapping",
                )
            )
    if len(chans) == 1:
        return chans[0]
    log = np.concatenate([c.log_time for c in chans])
    pub = np.concatenate([c.publish_time for c in chans])
    names = list(dict.fromkeys(k for c in chans for k in c.fields))
    fields = {
        k: np.concatenate(
            [c.fields[k] if k in c.fields else np.full(len(c), np.nan) for c in chans]
        )
        for k in names
    }
    header = None
    if any(c.header_time is not None for c in chans):
        header = np.concatenate(
            [c.header_time if c.header_time is not None else np.full(len(c), -1) for c in chans]
        ).astype(np.int64)
    flags = {
        k: all(c.flags.get(k, True) for c in chans)
        for k in dict.fromkeys(k for c in chans for k in c.flags)
    }
    if (np.diff(log) < 0).any() and policy.lenient:
        order = np.argsort(log, kind="stable")
        log, pub = log[order], pub[order]
        fields = {k: v[order] for k, v in fields.items()}
        header = None if header is None else header[order]
    return ChannelData(
        topic=topic,
        schema_name=first.schema_name,
        message_encoding=first.message_encoding,
        topic_map=first.topic_map,
        log_time=log,
        publish_time=pub,
        header_time=header,
        fields=MappingProxyType(fields),
        flags=MappingProxyType(flags),
        fast_messages=sum(c.fast_messages for c in chans),
        slow_messages=sum(c.slow_messages for c in chans),
        failed_messages=sum(c.failed_messages for _, c in pieces),
    )


def _merge(
    info: BagInfo, parts: list[tuple[BagFile, DecodedFile]], policy: Policy, sha256: str
) -> DecodedFile:
    from axlebox.ingest.extract import DecodedFile, UnmappedTopic

    by_topic: dict[str, list[tuple[Path, ChannelData]]] = {}
    unmapped: dict[str, UnmappedTopic] = {}
    metadata: dict[str, Any] = {}
    counts: dict[str, int] = {}
    for bf, dec in parts:
        for topic, ch in dec.channels.items():
            by_topic.setdefault(topic, []).append((bf.path, ch))
        for u in dec.unmapped:
            known = unmapped.get(u.topic)
            unmapped[u.topic] = (
                u
                if known is None
                else UnmappedTopic(
                    u.topic, known.schema_name, known.message_encoding, known.messages + u.messages
                )
            )
        for name, record in dec.metadata.items():
            if name not in metadata:
                metadata[name] = record
            elif name.startswith("axlebox.") and dict(metadata[name]) != dict(record):
                policy.note(
                    "MetadataDiffers",
                    f"metadata {name!r} of {bf.path.name} differs from the first file's; "
                    "the first is kept",
                )
        for topic, n in dec.topic_counts.items():
            counts[topic] = counts.get(topic, 0) + n
    channels = {t: _join(t, pieces, policy) for t, pieces in by_topic.items()}
    ranges = [d.log_time_range for _, d in parts if d.log_time_range is not None]
    report = {
        "storage": info.storage,
        "metadata": info.listed,
        "version": info.version,
        "compression_mode": info.compression_mode,
        "message_count": info.message_count,
        "files": [
            {
                "name": bf.path.name,
                "messages": sum(d.topic_counts.values()),
                "listed_messages": bf.message_count,
                "first_time": None if d.log_time_range is None else d.log_time_range[0],
                "last_time": None if d.log_time_range is None else d.log_time_range[1],
                "truncated": d.truncated,
            }
            for bf, d in parts
        ],
    }
    decs = [d for _, d in parts]
    return DecodedFile(
        path=info.path,
        profile=decs[0].profile if decs else "",
        library=decs[0].library if decs else "",
        channels=MappingProxyType(channels),
        unmapped=tuple(unmapped.values()),
        metadata=MappingProxyType(metadata),
        file_size=sum(d.file_size for d in decs),
        chunks=sum(d.chunks for d in decs),
        chunks_skipped=sum(d.chunks_skipped for d in decs),
        bytes_lost=sum(d.bytes_lost for d in decs),
        truncated=any(d.truncated for d in decs),
        sha256=sha256,
        problems=tuple(policy.problems),
        topic_counts=MappingProxyType(counts),
        log_time_range=(min(r[0] for r in ranges), max(r[1] for r in ranges)) if ranges else None,
        bag=MappingProxyType(report),
    )


def decode_bag(
    path: str | PathLike[str],
    *,
    mapping: Mapping | None = None,
    fast: bool = True,
    verify_crc: bool = True,
    policy: Policy,
) -> DecodedFile:
    """Decode a rosbag2 bag directory as one :class:`DecodedFile` (module docstring).

    Parameters
    ----------
    path : path-like
        The bag directory.
    mapping, fast, verify_crc, policy
        As for :func:`axlebox.ingest.extract.decode_file`; ``policy`` collects the problems of
        every file and of the checks.

    Raises
    ------
    BagError, BagMismatchError, IngestError
        See the module docstring; the errors of each file as for an MCAP file.
    """
    info = read_bag_info(path)
    if not info.listed:
        names = ", ".join(f.path.name for f in info.files)
        policy.handle(
            BagMismatchError(
                info.path,
                f"no {METADATA_FILE}: read as one bag of {len(info.files)} file(s) in split "
                f"order ({names}); message counts and times cannot be checked (`ros2 bag "
                "reindex` rebuilds it)",
            )
        )
    parts: list[tuple[BagFile, DecodedFile]] = []
    digests = [(METADATA_FILE, file_sha256(info.path / METADATA_FILE))] if info.listed else []
    with tempfile.TemporaryDirectory(prefix="axlebox-bag-") as tmp:
        for bf in info.files:
            if not bf.path.is_file():
                policy.handle(
                    BagError(bf.path, f"listed in {METADATA_FILE}, but the file is not there")
                )
                continue
            child = _child(bf.path, policy)
            try:
                dec = _decode_part(
                    info,
                    bf,
                    Path(tmp),
                    mapping=mapping,
                    fast=fast,
                    verify_crc=verify_crc,
                    policy=child,
                )
            except EmptyFileError as err:
                policy.problems.extend(child.problems)
                if bf.message_count != 0 and not _cut_short(bf.path, info):
                    raise
                if bf.message_count != 0:  # a split cut off before its first whole message
                    policy.handle(
                        TruncatedFileError(
                            bf.path, f"{err.problem}: cut off, no message of it can be read"
                        )
                    )
                digests.append((bf.path.name, file_sha256(bf.path)))
                continue
            policy.problems.extend(child.problems)
            digests.append((bf.path.name, dec.sha256))
            parts.append((bf, dec))
    if not parts:
        raise EmptyFileError(info.path, "no messages in any file of the bag")
    if info.listed:
        _check_counts(info, parts, policy)
        _check_times(info, parts, policy)
    return _merge(info, parts, policy, combined_sha256(digests))
