"""axlebox.ingest: MCAP ride logs → aligned ride tables (Parquet).

Public functions
----------------
- :func:`read_ride` — one MCAP file → :class:`RideTable` on a uniform grid.
- :func:`ingest_file` — the same, written to ``out_dir/<stem>.parquet`` atomically.
- :func:`load_ride` — a ride table from Parquet, or straight from an MCAP log.
- :func:`write_ride_table` / :func:`read_ride_table` — Parquet I/O of ride tables.
- :func:`decode_file` — the per-channel samples before alignment (for tests and tools).
- :func:`load_mapping` / :func:`default_mapping` — topic → signal rules.

Encodings: ROS 2 CDR (vectorised for fixed-layout types, mcap-ros2-support otherwise), protobuf
(mcap-protobuf-support), JSON, and ROS 1 (fixed-layout types only, vectorised).

Modules: ``records`` and ``scan`` (MCAP records, streaming scan), ``ros2msg`` and ``cdr_fast``
(schema parsing, vectorised CDR), ``decoders`` (per-message fallbacks), ``mapping``, ``align``,
``table`` and ``write``, ``ride``, ``errors``, ``policy``.
"""

from axlebox.ingest.errors import (
    CorruptRecordError,
    CrcMismatchError,
    DecodeError,
    EmptyFileError,
    IndexMismatchError,
    IngestError,
    IngestWarning,
    MissingTopicError,
    NotMcapError,
    SchemaError,
    TimeBaseError,
    TruncatedFileError,
    UnknownEncodingError,
)
from axlebox.ingest.extract import ChannelData, DecodedFile, decode_file
from axlebox.ingest.load import load_ride
from axlebox.ingest.mapping import Mapping, SignalSpec, default_mapping, load_mapping
from axlebox.ingest.ride import DEFAULT_MAX_GAP_S, file_sha256, ingest_file, read_ride
from axlebox.ingest.table import METADATA_KEY, RideTable
from axlebox.ingest.write import read_ride_table, write_ride_table

__all__ = [
    "DEFAULT_MAX_GAP_S",
    "METADATA_KEY",
    "ChannelData",
    "CorruptRecordError",
    "CrcMismatchError",
    "DecodeError",
    "DecodedFile",
    "EmptyFileError",
    "IndexMismatchError",
    "IngestError",
    "IngestWarning",
    "Mapping",
    "MissingTopicError",
    "NotMcapError",
    "RideTable",
    "SchemaError",
    "SignalSpec",
    "TimeBaseError",
    "TruncatedFileError",
    "UnknownEncodingError",
    "decode_file",
    "default_mapping",
    "file_sha256",
    "ingest_file",
    "load_mapping",
    "load_ride",
    "read_ride",
    "read_ride_table",
    "write_ride_table",
]
