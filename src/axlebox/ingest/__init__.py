"""axlebox.ingest: ride logs → aligned ride tables (Parquet).

A ride log is an MCAP file, a rosbag2 bag directory (``metadata.yaml`` + split files, storage
mcap or sqlite3, read as one ride), a rosbag2 ``.db3`` file or a ROS 1 ``.bag`` file.

Public functions
----------------
- :func:`read_ride` — one ride log → :class:`RideTable` on a uniform grid.
- :func:`ingest_file` — the same, written to ``out_dir/<stem>.parquet`` atomically
  (:class:`IngestedFile`).
- :class:`IngestOptions` — the reading options as one validated, picklable object.
- :func:`load_ride` — a ride table from Parquet, or straight from a ride log.
- :func:`decode_source`, :func:`source_sha256`, :func:`source_files`, :func:`ride_stem` — what a
  ride's source is made of, its digest and its outputs' name.
- :func:`write_ride_table` / :func:`read_ride_table` — Parquet I/O of ride tables.
- :func:`decode_file` — the per-channel samples before alignment (for tests and tools).
- :func:`load_mapping` / :func:`default_mapping` — topic → signal rules.

Encodings: ROS 2 CDR (vectorised for fixed-layout types, mcap-ros2-support otherwise), protobuf
(mcap-protobuf-support), JSON, and ROS 1 (fixed-layout types only, vectorised).

Modules: ``records`` and ``scan`` (MCAP records, streaming scan), ``ros2msg`` and ``cdr_fast``
(schema parsing, vectorised CDR), ``decoders`` (per-message fallbacks), ``mapping``, ``align``,
``table`` and ``write``, ``ride``, ``options``, ``errors``, ``policy``; ``source`` (which reader),
``bag`` (rosbag2 directories), ``rosbags_read`` (sqlite3 and ROS 1 through ``rosbags``),
``digest``. The names below are imported from their modules on first use
(:mod:`axlebox.lazy`): importing one module of the package costs only what it imports.
"""

from typing import TYPE_CHECKING

from axlebox.lazy import lazy_exports

__getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "axlebox.ingest.bag": ("is_bag_dir",),
        "axlebox.ingest.digest": ("file_sha256",),
        "axlebox.ingest.errors": (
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
        ),
        "axlebox.ingest.extract": ("ChannelData", "DecodedFile", "decode_file"),
        "axlebox.ingest.load": ("load_ride",),
        "axlebox.ingest.mapping": ("Mapping", "SignalSpec", "default_mapping", "load_mapping"),
        "axlebox.ingest.options": ("DEFAULT_MAX_GAP_S", "IngestOptions"),
        "axlebox.ingest.ride": ("IngestedFile", "ingest_file", "read_ride"),
        "axlebox.ingest.source": (
            "LOG_SUFFIXES",
            "decode_source",
            "ride_stem",
            "source_files",
            "source_sha256",
        ),
        "axlebox.ingest.table": ("METADATA_KEY", "RideTable"),
        "axlebox.ingest.write": ("read_ride_table", "write_ride_table"),
    },
)

if TYPE_CHECKING:
    from axlebox.ingest.bag import is_bag_dir
    from axlebox.ingest.digest import file_sha256
    from axlebox.ingest.errors import (
        BagError,
        BagMismatchError,
        CorruptRecordError,
        CrcMismatchError,
        DecodeError,
        EmptyFileError,
        IndexMismatchError,
        IngestError,
        IngestWarning,
        MissingTopicError,
        NoSignalsError,
        NotMcapError,
        SchemaError,
        TimeBaseError,
        TruncatedFileError,
        UnknownEncodingError,
    )
    from axlebox.ingest.extract import ChannelData, DecodedFile, decode_file
    from axlebox.ingest.load import load_ride
    from axlebox.ingest.mapping import Mapping, SignalSpec, default_mapping, load_mapping
    from axlebox.ingest.options import DEFAULT_MAX_GAP_S, IngestOptions
    from axlebox.ingest.ride import IngestedFile, ingest_file, read_ride
    from axlebox.ingest.source import (
        LOG_SUFFIXES,
        decode_source,
        ride_stem,
        source_files,
        source_sha256,
    )
    from axlebox.ingest.table import METADATA_KEY, RideTable
    from axlebox.ingest.write import read_ride_table, write_ride_table

__all__ = [
    "DEFAULT_MAX_GAP_S",
    "LOG_SUFFIXES",
    "METADATA_KEY",
    "BagError",
    "BagMismatchError",
    "ChannelData",
    "CorruptRecordError",
    "CrcMismatchError",
    "DecodeError",
    "DecodedFile",
    "EmptyFileError",
    "IndexMismatchError",
    "IngestError",
    "IngestOptions",
    "IngestWarning",
    "IngestedFile",
    "Mapping",
    "MissingTopicError",
    "NoSignalsError",
    "NotMcapError",
    "RideTable",
    "SchemaError",
    "SignalSpec",
    "TimeBaseError",
    "TruncatedFileError",
    "UnknownEncodingError",
    "decode_file",
    "decode_source",
    "default_mapping",
    "file_sha256",
    "ingest_file",
    "is_bag_dir",
    "load_mapping",
    "load_ride",
    "read_ride",
    "read_ride_table",
    "ride_stem",
    "source_files",
    "source_sha256",
    "write_ride_table",
]
