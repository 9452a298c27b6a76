"""Find the ride logs of a batch and name them safely.

Inputs are files, directories and glob patterns (``logs/**/2026-*.mcap``). Directories are
searched recursively for ride logs (``*.mcap``, ``*.db3``, ``*.bag``); a directory with a
``metadata.yaml`` is a rosbag2 bag and one ride (its split files are not rides of their own),
whether found by the search, named or matched by a glob. Each ride gets a vehicle, a date and a
ride id, from the MCAP ``axlebox.ride`` metadata record when the file (a bag: its first MCAP
file) has one (``vehicle``, ``ride_id``, ``date`` or ``start_time_ns``), else from the path
(``vehicle=…`` / ``date=…`` components, a ``YYYY-MM-DD`` or ``YYYYMMDD`` component, the file
stem or the bag directory's name). A bag's content hash is that of its files together
(:func:`axlebox.ingest.source_sha256`), its size their sum and its modification time their
latest. Every identifier is passed through
:func:`axlebox.paths.safe_name`, the one sanitiser of every stage, so nothing read from a file
can name a path outside the output directory, or a file the dataset readers skip.
"""

from __future__ import annotations

import glob
import os
import re
import time
from collections.abc import Iterable, Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from datetime import UTC, datetime
from os import PathLike
from pathlib import Path, PurePosixPath

from axlebox.batch.errors import BatchError
from axlebox.errors import AxleboxError
from axlebox.ingest import LOG_SUFFIXES, is_bag_dir, ride_stem, source_files, source_sha256
from axlebox.paths import safe_name

__all__ = [
    "UNKNOWN",
    "DiscoveredFile",
    "RideFile",
    "discover",
    "find_logs",
    "ride_identity",
]

UNKNOWN = "unknown"
_DATE = re.compile(r"^(\d{4})-?(\d{2})-?(\d{2})$")
_GLOB_CHARS = set("*?[")


def _given(value: object) -> str | None:
    """``value`` as text, or None when it is missing or blank."""
    return str(value) if value is not None and str(value).strip() else None


def _date(text: object) -> str | None:
    m = _DATE.match(str(text).strip()) if text is not None else None
    if not m:
        return None
    try:
        return datetime(int(m[1]), int(m[2]), int(m[3])).strftime("%Y-%m-%d")
    except ValueError:
        return None


def _mcap_ride_metadata(path: Path) -> Mapping[str, str]:
    """The ``axlebox.ride`` metadata record, or ``{}`` when the file has none or is unreadable."""
    try:
        from mcap.reader import make_reader

        with open(path, "rb") as f:
            for record in make_reader(f).iter_metadata():
                if record.name == "axlebox.ride":
                    return dict(record.metadata)
    except Exception:  # a corrupt file fails later, in ingest, with a proper message
        return {}
    return {}


def _ride_metadata(path: Path) -> Mapping[str, str]:
    """The ``axlebox.ride`` record of a log, or of a bag's first MCAP file (else ``{}``)."""
    if not path.is_dir():
        return _mcap_ride_metadata(path)
    try:
        first = next((f for f in source_files(path) if f.suffix == ".mcap"), None)
    except AxleboxError:
        return {}
    return _mcap_ride_metadata(first) if first is not None else {}


def ride_identity(path: str | PathLike[str]) -> tuple[str, str, str]:
    """``(vehicle, date, ride_id)`` of one log or bag directory, sanitised (module docstring)."""
    p = Path(path)
    md = _ride_metadata(p)
    parts = p.parts[:-1]
    hive = dict(part.split("=", 1) for part in parts if "=" in part)
    vehicle = _given(md.get("vehicle")) or _given(hive.get("vehicle")) or UNKNOWN
    date = _date(md.get("date")) if md.get("date") else None
    if date is None and md.get("start_time_ns"):
        try:
            ns = int(md["start_time_ns"])
            date = datetime.fromtimestamp(ns / 1e9, UTC).strftime("%Y-%m-%d")
        except (ValueError, OverflowError, OSError):
            date = None
    if date is None:
        date = _date(hive.get("date")) or next(
            (d for part in reversed(parts) if (d := _date(part))), None
        )
    ride = _given(md.get("ride_id")) or _given(ride_stem(p)) or "ride"
    return (
        safe_name(vehicle, what="vehicle id"),
        date or UNKNOWN,
        safe_name(ride, what="ride id"),
    )


@dataclass(frozen=True)
class RideFile:
    """One ride log of the batch.

    Attributes
    ----------
    path : Path
        Absolute path of the log (a file, or a rosbag2 bag directory).
    sha256 : str
        Hex SHA-256 of its content (the manifest key's first part).
    size, mtime_ns : int
        What ``os.stat`` said when it was hashed (the hash cache's check).
    hashed_ns : int
        When ``sha256`` was computed (ns since the epoch; kept while the cache is trusted).
    vehicle, date, ride_id : str
        Sanitised identity (:func:`ride_identity`).
    """

    path: Path
    sha256: str
    size: int
    mtime_ns: int
    vehicle: str
    date: str
    ride_id: str
    hashed_ns: int = 0

    @property
    def name(self) -> PurePosixPath:
        """Relative output stem: ``vehicle=<v>/date=<d>/<ride_id>``."""
        return PurePosixPath(f"vehicle={self.vehicle}", f"date={self.date}", self.ride_id)


@dataclass(frozen=True)
class DiscoveredFile:
    """A log that could not even be hashed (unreadable): a failed ride, not a failed batch."""

    path: Path
    error: str


def _search(top: Path) -> set[Path]:
    """Ride logs under a directory: bag directories (not searched further) and log files."""
    found: set[Path] = set()
    for here, dirs, files in os.walk(top):
        d = Path(here)
        if is_bag_dir(d):
            found.add(d)
            dirs[:] = []
            continue
        dirs.sort()
        found.update(d / f for f in files if Path(f).suffix in LOG_SUFFIXES and (d / f).is_file())
    return found


def _inside_a_bag(path: Path) -> bool:
    """Whether ``path`` is a storage file of a bag that is a ride already (its parent)."""
    return path.is_file() and is_bag_dir(path.parent)


def find_logs(inputs: Iterable[str | PathLike[str]]) -> list[Path]:
    """Every ride log named by ``inputs`` (files, directories, globs), absolute, sorted, each
    once: files (``.mcap``, ``.db3``, ``.bag`` where searched or matched; any file named) and
    rosbag2 bag directories (module docstring). A glob that matches a bag's split files finds
    the bag, once.

    Raises
    ------
    BatchError
        If an input that is not a glob does not exist, or nothing is found at all.
    """
    found: set[Path] = set()
    names = [os.fspath(i) for i in inputs]
    for name in names:
        p = Path(name)
        if p.is_dir():
            found.update(_search(p))
        elif p.is_file():
            found.add(p)
        elif _GLOB_CHARS & set(name):
            for hit in glob.glob(name, recursive=True):
                h = Path(hit)
                if h.is_dir():
                    found.update(_search(h))
                elif h.is_file() and h.suffix in LOG_SUFFIXES:
                    found.add(h.parent if _inside_a_bag(h) else h)
        else:
            raise BatchError(f"{name}: no such file or directory")
    if not found:
        kinds = ", ".join(LOG_SUFFIXES)
        raise BatchError(
            f"no ride logs ({kinds} files or rosbag2 bag directories) found in "
            f"{', '.join(names) or 'no inputs'}"
        )
    resolved = {p.resolve() for p in found}
    # a bag found by a search and one of its files matched by a glob: the bag, once
    return sorted(p for p in resolved if not (p.is_file() and p.parent in resolved))


HashCache = Mapping[str, tuple[int, int, str, int]]

#: A cached hash is trusted only for a file whose modification time is at least this much older
#: than the moment the hash was taken: file-system clocks are coarse (FAT: 2 s), so a file
#: rewritten in the same tick as it was hashed keeps its mtime ("racily clean", as git says).
RACY_NS = 2_000_000_000


def _trusted(hit: tuple[int, int, str, int], st: _Stat | os.stat_result) -> bool:
    size, mtime_ns, _, hashed_ns = hit
    return size == st.st_size and mtime_ns == st.st_mtime_ns < hashed_ns - RACY_NS


@dataclass(frozen=True)
class _Stat:
    """Size and modification time of a log: of a bag, its files' sum and latest."""

    st_size: int
    st_mtime_ns: int


def _stat(path: Path) -> _Stat:
    if not path.is_dir():
        st = path.stat()
        return _Stat(st.st_size, st.st_mtime_ns)
    stats = [f.stat() for f in source_files(path)]
    return _Stat(sum(s.st_size for s in stats), max((s.st_mtime_ns for s in stats), default=0))


def _hash(path: Path, cache: HashCache, verify: bool) -> RideFile | DiscoveredFile:
    try:
        now = time.time_ns()
        st = _stat(path)
        hit = None if verify else cache.get(str(path))
        if hit is not None and _trusted(hit, st):
            sha, hashed = hit[2], hit[3]
        else:
            sha, hashed = source_sha256(path), now
    except OSError as err:
        return DiscoveredFile(path, f"cannot read the file: {err.strerror or err}")
    except AxleboxError as err:  # a bag whose metadata.yaml cannot be read
        return DiscoveredFile(path, str(err))
    vehicle, date, ride = ride_identity(path)
    return RideFile(path, sha, st.st_size, st.st_mtime_ns, vehicle, date, ride, hashed)


def discover(
    inputs: Iterable[str | PathLike[str]],
    *,
    hash_cache: HashCache | None = None,
    verify: bool = False,
    threads: int = 4,
) -> tuple[list[RideFile], list[DiscoveredFile]]:
    """Find, hash and name the logs (:func:`find_logs`, :func:`ride_identity`).

    ``hash_cache`` maps an absolute path to ``(size, mtime_ns, sha256, hashed_ns)`` from an
    earlier run. A file is not read again when its size and modification time still match and
    that time is more than :data:`RACY_NS` (2 s) older than ``hashed_ns``, the moment the hash
    was taken; every other file is hashed — one changed in place within a clock tick of its
    hashing, or stamped in the future, so in particular every file younger than the newest
    manifest line. A file changed in place whose mtime was set back is not seen by this cheap
    check: ``verify=True`` hashes every file. Hashing runs on ``threads`` threads (``hashlib``
    releases the GIL).

    Returns
    -------
    rides : list of RideFile
        In path order.
    unreadable : list of DiscoveredFile
        Files that could not be read.
    """
    paths = find_logs(inputs)
    cache = hash_cache or {}
    with ThreadPoolExecutor(max_workers=max(1, threads)) as pool:
        done = list(pool.map(lambda p: _hash(p, cache, verify), paths))
    rides = [d for d in done if isinstance(d, RideFile)]
    bad = [d for d in done if isinstance(d, DiscoveredFile)]
    return rides, bad
