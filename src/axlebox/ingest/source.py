"""What a ride's source is, and which reader decodes it.

==========================================  ==========================================
source                                      read by
==========================================  ==========================================
``*.mcap`` file (and any other file)        the MCAP path (:mod:`axlebox.ingest.scan`)
directory: a rosbag2 bag (``metadata.yaml``  :mod:`axlebox.ingest.bag`, as one ride
+ split files, storage mcap or sqlite3)
``*.db3`` file (one rosbag2 sqlite3 file)    ``rosbags`` (:mod:`axlebox.ingest.rosbags_read`)
``*.bag`` file (ROS 1 bag, format 2.0)       ``rosbags`` (:mod:`axlebox.ingest.rosbags_read`)
==========================================  ==========================================
"""

from __future__ import annotations

from collections.abc import Callable
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING

from axlebox.ingest.bag import METADATA_FILE, bag_files, bag_sha256, decode_bag, read_bag_info
from axlebox.ingest.digest import file_sha256
from axlebox.ingest.errors import IngestError
from axlebox.ingest.mapping import Mapping
from axlebox.ingest.policy import Policy

if TYPE_CHECKING:  # decoding imports the numba kernels: only where a log is read
    from axlebox.ingest.extract import DecodedFile

__all__ = ["LOG_SUFFIXES", "decode_source", "ride_stem", "source_files", "source_sha256"]

#: File suffixes of ride logs (besides bag directories).
LOG_SUFFIXES = (".mcap", ".db3", ".bag")


def ride_stem(path: str | PathLike[str]) -> str:
    """The name of a ride's outputs: a file's stem, a bag directory's whole name."""
    p = Path(path)
    return p.name if p.is_dir() else p.stem


def source_files(path: str | PathLike[str]) -> list[Path]:
    """The files a ride is read from: the file itself, or a bag's (:func:`bag_files`)."""
    p = Path(path)
    return bag_files(p) if p.is_dir() else [p]


def source_sha256(path: str | PathLike[str]) -> str:
    """SHA-256 of a ride's source, as the ride table's ``source.sha256`` records it: of the
    file, or of a bag directory's files together
    (:func:`axlebox.ingest.digest.combined_sha256`)."""
    p = Path(path)
    return bag_sha256(p) if p.is_dir() else file_sha256(p)


def _part_of_a_bag(p: Path, policy: Policy) -> None:
    """Note when a single storage file is one of several of a bag: only that part is read."""
    if not (p.parent / METADATA_FILE).is_file():
        return
    try:
        info = read_bag_info(p.parent)
    except IngestError:
        return
    names = [f.path.name for f in info.files]
    if p.name in names and len(names) > 1:
        policy.note(
            "PartOfBag",
            f"one of the {len(names)} files of the bag {p.parent}; only this file is read "
            f"(give the directory to read the whole bag)",
        )


def decode_source(
    path: str | PathLike[str],
    *,
    mapping: Mapping | None = None,
    fast: bool = True,
    verify_crc: bool = True,
    policy: Policy,
    progress: Callable[[int, int], None] | None = None,
) -> DecodedFile:
    """Decode a ride's source (the table in the module docstring) into a :class:`DecodedFile`.

    ``progress(bytes_read, file_size)`` is called as an MCAP file is scanned (after each
    chunk); the other readers do not report progress.

    Raises
    ------
    axlebox.ingest.errors.IngestError
        The reader's errors; :class:`~axlebox.ingest.errors.BagError` for bags.
    """
    p = Path(path)
    if p.is_dir():
        return decode_bag(p, mapping=mapping, fast=fast, verify_crc=verify_crc, policy=policy)
    suffix = p.suffix.lower()
    if suffix in (".db3", ".mcap"):
        _part_of_a_bag(p, policy)
    if suffix == ".db3":
        from axlebox.ingest.rosbags_read import decode_db3

        return decode_db3(p, mapping=mapping, fast=fast, policy=policy)
    if suffix == ".bag":
        from axlebox.ingest.rosbags_read import decode_ros1_bag

        return decode_ros1_bag(p, mapping=mapping, fast=fast, policy=policy)
    from axlebox.ingest.extract import decode_file

    return decode_file(
        p, mapping=mapping, fast=fast, verify_crc=verify_crc, policy=policy, progress=progress
    )
