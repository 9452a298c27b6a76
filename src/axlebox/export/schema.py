"""Columns, types and units of the export datasets, written down once.

Every dataset is a directory of Parquet files (zstd) under hive partitions; partition keys
(``vehicle``, ``date``, ``route``) live in the paths only, never inside the files, so DuckDB,
Polars and pyarrow add them as columns without a clash. Each file's schema metadata key
``axlebox`` holds JSON: ``schema`` (e.g. ``"axlebox.export.segments"``), ``schema_version``,
``software_version``, ``units`` (every column) and what the file is about (ride, route, options).

========== ============================================== =====================================
dataset    partitions                                     one row per
========== ============================================== =====================================
samples    ``vehicle=<v>/date=<YYYY-MM-DD>/<ride>.parquet`` grid sample of a ride (150 Hz)
rides      ``vehicle=<v>/date=<YYYY-MM-DD>/<ride>.parquet`` ride
segments   ``vehicle=<v>/date=<YYYY-MM-DD>/<ride>.parquet`` ride × rail × EN 13848 band × segment
passes     ``route=<r>/passes.parquet``                   route × rail × band × segment
alignments ``route=<r>/alignments.parquet``               ride (pass) of a route
========== ============================================== =====================================

``samples`` has a fixed head (:data:`SAMPLES_HEAD`) followed by one float64 column per signal
of the ride, sorted by name (measured, ``truth.*`` from the simulator, ``recon.*``), each with
its SI unit in the field metadata; a null is an invalid sample (the ride table's validity mask).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import pyarrow as pa

from axlebox import __version__

__all__ = [
    "ALIGNMENTS_COLUMNS",
    "METADATA_KEY",
    "PASSES_COLUMNS",
    "RIDES_COLUMNS",
    "SAMPLES_HEAD",
    "SCHEMA_VERSION",
    "SEGMENTS_COLUMNS",
    "Column",
    "arrow_schema",
    "describe",
]

METADATA_KEY = b"axlebox"
SCHEMA_VERSION = 1
TIMESTAMP = pa.timestamp("ns", "UTC")
TIME_UNIT = "ns since the Unix epoch, UTC"


@dataclass(frozen=True)
class Column:
    """One column of a dataset: name, Arrow type, unit (``""`` for none) and meaning."""

    name: str
    type: pa.DataType
    unit: str
    description: str

    def field(self, *, unit: str | None = None) -> pa.Field:
        """The Arrow field, with the unit in its metadata."""
        u = self.unit if unit is None else unit
        return pa.field(self.name, self.type, metadata={"unit": u} if u else None)


_F, _S, _B, _I = pa.float64(), pa.string(), pa.bool_(), pa.int64()

SAMPLES_HEAD: tuple[Column, ...] = (
    Column("time", TIMESTAMP, TIME_UNIT, "sample time"),
    Column("distance", _F, "m", "distance run since the ride start (integrated speed)"),
    Column(
        "track_position",
        _F,
        "m",
        "leading wheelset's position along the route: track_start_m + distance (null if unknown)",
    ),
    Column("ride_id", _S, "", "ride id as recorded"),
)

SCORE_TYPE = pa.struct(
    [
        pa.field("target", _S),
        pa.field("reference", _S),
        pa.field("pearson", _F),
        pa.field("fit_percent", _F),
        pa.field("band", _S),
        pa.field("samples", _I),
    ]
)
PROBLEM_TYPE = pa.struct([pa.field("kind", _S), pa.field("message", _S)])
METHOD_TYPE = pa.struct([pa.field("target", _S), pa.field("method", _S), pa.field("structure", _S)])

RIDES_COLUMNS: tuple[Column, ...] = (
    Column("ride_id", _S, "", "ride id as recorded"),
    Column("vehicle_id", _S, "", "vehicle id as recorded (the partition holds its safe form)"),
    Column("route_id", _S, "", "route id (null if not recorded)"),
    Column("start_time", TIMESTAMP, TIME_UNIT, "first grid sample"),
    Column("end_time", TIMESTAMP, TIME_UNIT, "last grid sample"),
    Column("duration_s", _F, "s", "end_time - start_time"),
    Column("samples", _I, "", "grid samples"),
    Column("rate_hz", _F, "Hz", "grid rate"),
    Column("distance_m", _F, "m", "distance run (integrated speed; null without speed)"),
    Column("track_start_m", _F, "m", "route position of the leading wheelset at the start"),
    Column("track_end_m", _F, "m", "track_start_m + distance_m"),
    Column("speed_mean_mps", _F, "m/s", "mean speed"),
    Column("speed_min_mps", _F, "m/s", "lowest speed"),
    Column("speed_max_mps", _F, "m/s", "highest speed"),
    Column("signals", _I, "", "signal columns in samples"),
    Column("valid_fraction_min", _F, "1", "lowest valid fraction over the signals"),
    Column("reconstructed", _B, "", "whether the ride has recon.* columns"),
    Column("model_sha256", _S, "", "SHA-256 of the model file that reconstructed it"),
    Column("methods", pa.list_(METHOD_TYPE), "", "method and model structure/orders per target"),
    Column("lambda_min_m", _F, "m", "shortest observable wavelength at the ride's speed"),
    Column("lambda_max_m", _F, "m", "longest observable wavelength at the ride's speed"),
    Column("coverage_d1", _F, "1", "observable fraction of EN 13848 D1 (3-25 m, log scale)"),
    Column("coverage_d2", _F, "1", "observable fraction of D2 (25-70 m)"),
    Column("coverage_d3", _F, "1", "observable fraction of D3 (70-150 m)"),
    Column("observable", _S, "", "the observable band in words"),
    Column(
        "domain_inside",
        _B,
        "",
        "every target's ride inside the model's identification domain (null: no domain)",
    ),
    Column(
        "domain_reasons",
        pa.list_(_S),
        "",
        "why a target is outside: '<target>: <reason>' (speed, load, vehicle, vibration)",
    ),
    Column(
        "scores",
        pa.list_(SCORE_TYPE),
        "",
        "Pearson and fit % of each reconstruction vs truth (simulator) or the measured signal",
    ),
    Column("problems", pa.list_(PROBLEM_TYPE), "", "what ingest worked around or noted"),
    Column("problem_count", _I, "", "len(problems)"),
    Column("truncated", _B, "", "the MCAP file was truncated"),
    Column("chunks_skipped", _I, "", "unreadable MCAP chunks skipped"),
    Column("bytes_lost", _I, "", "bytes of the MCAP file not read"),
    Column("dropped_messages", _I, "", "sensor messages missing (sum over channels)"),
    Column("quality_ok", _B, "", "no problems, not truncated, nothing skipped or lost"),
    Column("source_file", _S, "", "MCAP file name"),
    Column("source_sha256", _S, "", "SHA-256 of the MCAP file"),
)

SEGMENTS_COLUMNS: tuple[Column, ...] = (
    Column("ride_id", _S, "", "ride id as recorded"),
    Column("route_id", _S, "", "route id (null if not recorded)"),
    Column("signal", _S, "", "reconstructed irregularity, e.g. recon.ws1_left.irr.z"),
    Column("rail", _S, "", "left or right (in running direction)"),
    Column("band", _S, "", "EN 13848 wavelength band: D1, D2 or D3"),
    Column("band_min_m", _F, "m", "shortest wavelength of the band"),
    Column("band_max_m", _F, "m", "longest wavelength of the band"),
    Column("segment_index", _I, "", "floor(start_m / segment_length_m)"),
    Column("start_m", _F, "m", "segment start, route position (or ride distance)"),
    Column("end_m", _F, "m", "segment end"),
    Column("segment_length_m", _F, "m", "nominal segment length"),
    Column(
        "position_source",
        _S,
        "",
        "track_start_m (route position) or distance (no track_start_m: ride distance)",
    ),
    Column("time_start", TIMESTAMP, TIME_UNIT, "when the leading wheelset reached start_m"),
    Column("time_end", TIMESTAMP, TIME_UNIT, "when it reached end_m (or left the data)"),
    Column("speed_mps", _F, "m/s", "mean speed over the segment"),
    Column("samples", _I, "", "usable samples (valid, clear of the filter's end transients)"),
    Column("coverage", _F, "1", "usable length / segment length"),
    Column("band_coverage", _F, "1", "observable fraction of the band at the ride's speed"),
    Column("observable", _B, "", "band_coverage >= 0.95; else the statistics are null"),
    Column("std_m", _F, "m", "standard deviation of the band-passed profile"),
    Column("mean_to_peak_m", _F, "m", "max abs(z - mean) of the band-passed profile"),
    Column("std_limit_m", _F, "m", "threshold for std_m (null: none)"),
    Column("mean_to_peak_limit_m", _F, "m", "threshold for mean_to_peak_m (null: none)"),
    Column("exceeds_std", _B, "", "std_m > std_limit_m (null if either is null)"),
    Column(
        "exceeds_mean_to_peak",
        _B,
        "",
        "mean_to_peak_m > mean_to_peak_limit_m (null if either is null)",
    ),
)

PASSES_COLUMNS: tuple[Column, ...] = (
    Column("signal", _S, "", "reconstructed irregularity, e.g. recon.ws1_left.irr.z"),
    Column("rail", _S, "", "left or right"),
    Column("band", _S, "", "D1, D2 or D3"),
    Column("segment_index", _I, "", "floor(start_m / segment_length_m)"),
    Column("start_m", _F, "m", "segment start, aligned route position"),
    Column("end_m", _F, "m", "segment end"),
    Column("segment_length_m", _F, "m", "nominal segment length"),
    Column("passes", _I, "", "passes with statistics in this segment"),
    Column("std_mean_m", _F, "m", "mean over passes of the segment's std_m"),
    Column("std_spread_m", _F, "m", "standard deviation over passes of std_m (ddof=1)"),
    Column("std_min_m", _F, "m", "lowest std_m"),
    Column("std_max_m", _F, "m", "highest std_m"),
    Column("std_trend_m_per_day", _F, "m/d", "least-squares slope of std_m over pass time"),
    Column("mean_to_peak_mean_m", _F, "m", "mean over passes of mean_to_peak_m"),
    Column("mean_to_peak_max_m", _F, "m", "highest mean_to_peak_m"),
    Column("mean_to_peak_trend_m_per_day", _F, "m/d", "slope of mean_to_peak_m over pass time"),
    Column("first_time", TIMESTAMP, TIME_UNIT, "start of the earliest pass"),
    Column("last_time", TIMESTAMP, TIME_UNIT, "start of the latest pass"),
    Column("ride_ids", pa.list_(_S), "", "the passes, by time"),
)

ALIGNMENTS_COLUMNS: tuple[Column, ...] = (
    Column("ride_id", _S, "", "the pass"),
    Column("vehicle_id", _S, "", "vehicle id as recorded"),
    Column("start_time", TIMESTAMP, TIME_UNIT, "ride start"),
    Column("reference_ride_id", _S, "", "the pass it was aligned to"),
    Column("aligned", _B, "", "whether cross-correlation found the pass (else: prior kept)"),
    Column(
        "offset_m", _F, "m", "correction at the ride start: position = prior + offset + drift*d"
    ),
    Column("drift", _F, "1", "odometry scale error corrected (m per m run)"),
    Column("correlation", _F, "1", "normalised cross-correlation at the chosen lag"),
    Column("overlap_m", _F, "m", "length overlapping the reference"),
    Column("prior_start_m", _F, "m", "track_start_m as recorded"),
)


def arrow_schema(
    name: str,
    columns: tuple[Column, ...],
    *,
    extra_fields: tuple[pa.Field, ...] = (),
    about: Mapping[str, Any] | None = None,
) -> pa.Schema:
    """Arrow schema of dataset ``name`` with the ``axlebox`` JSON metadata.

    Parameters
    ----------
    name : str
        Dataset name (``samples``, ``rides``, ...); the metadata says ``axlebox.export.<name>``.
    columns : tuple of Column
        The fixed columns, in order.
    extra_fields : tuple of pyarrow.Field
        Further columns after them (the signals of ``samples``), units in field metadata.
    about : mapping, optional
        JSON-ready keys added to the metadata (ride, route, options).
    """
    fields = [c.field() for c in columns] + list(extra_fields)
    units = {f.name: (f.metadata or {}).get(b"unit", b"").decode() for f in fields}
    meta = {
        "schema": f"axlebox.export.{name}",
        "schema_version": SCHEMA_VERSION,
        "software_version": __version__,
        "units": units,
        **dict(about or {}),
    }
    return pa.schema(fields, metadata={METADATA_KEY: json.dumps(meta, separators=(",", ":"))})


def describe(columns: tuple[Column, ...]) -> str:
    """A Markdown table of the columns (name, type, unit, meaning) for the README."""
    lines = ["| column | type | unit | meaning |", "|---|---|---|---|"]
    for c in columns:
        lines.append(f"| `{c.name}` | {c.type} | {c.unit or '-'} | {c.description} |")
    return "\n".join(lines)
