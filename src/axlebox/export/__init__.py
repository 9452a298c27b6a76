"""axlebox.export: analysts' datasets — partitioned Parquet that DuckDB, Polars and pandas read.

Public functions
----------------
- :func:`export_ride` — one ride or reconstruction table → its rows in ``samples/``,
  ``rides/`` and ``segments/`` (``vehicle=…/date=…/<ride>.parquet``), atomically, replacing
  the ride's earlier rows; safe to run in parallel processes for different rides.
- :func:`export_rides` — the same for many tables, then :func:`update_passes`.
- :func:`update_passes` — per route: passes aligned by cross-correlation of their
  reconstructed profiles, per-segment mean, spread and trend → ``passes/``, ``alignments/``.
- :func:`export_files` — what ``axlebox export`` does: tables or MCAP files (reconstructed
  with a model file when given) → :func:`export_ride` each, then :func:`update_passes`.
- :func:`segment_stats`, :func:`align_profiles` — the computations, on plain arrays.

One ride per vehicle and ride id: the same ride (source log, by SHA-256) exported again is
replaced; a different one under a taken id is refused, replaces, or is renamed
(``on_conflict``; :mod:`axlebox.export.clash`).

Modules: ``schema`` (columns, types, units), ``dataset`` (partition paths, atomic writes;
names by :func:`axlebox.paths.safe_name`), ``clash`` (ride ids taken by other rides),
``samples``, ``rides``, ``segments``, ``thresholds``, ``passes``, ``write``, ``files``. The
names below are imported from their modules on first use (:mod:`axlebox.lazy`).
"""

from typing import TYPE_CHECKING

from axlebox.lazy import lazy_exports

__getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "axlebox.export.clash": ("ON_CONFLICT", "claim_ride_id"),
        "axlebox.export.files": ("ExportedRide", "export_files"),
        "axlebox.export.passes": ("Alignment", "align_profiles", "update_passes"),
        "axlebox.export.schema": (
            "ALIGNMENTS_COLUMNS",
            "PASSES_COLUMNS",
            "RIDES_COLUMNS",
            "SAMPLES_HEAD",
            "SCHEMA_VERSION",
            "SEGMENTS_COLUMNS",
            "Column",
        ),
        "axlebox.export.segments": (
            "DX_M",
            "MIN_BAND_COVERAGE",
            "SegmentStats",
            "ride_segments",
            "segment_stats",
        ),
        "axlebox.export.thresholds": ("DEFAULT_THRESHOLDS", "Thresholds"),
        "axlebox.export.write": ("DATASETS", "export_ride", "export_rides"),
        "axlebox.paths": ("safe_name",),
    },
)

if TYPE_CHECKING:
    from axlebox.export.clash import ON_CONFLICT, claim_ride_id
    from axlebox.export.files import ExportedRide, export_files
    from axlebox.export.passes import Alignment, align_profiles, update_passes
    from axlebox.export.schema import (
        ALIGNMENTS_COLUMNS,
        PASSES_COLUMNS,
        RIDES_COLUMNS,
        SAMPLES_HEAD,
        SCHEMA_VERSION,
        SEGMENTS_COLUMNS,
        Column,
    )
    from axlebox.export.segments import (
        DX_M,
        MIN_BAND_COVERAGE,
        SegmentStats,
        ride_segments,
        segment_stats,
    )
    from axlebox.export.thresholds import DEFAULT_THRESHOLDS, Thresholds
    from axlebox.export.write import DATASETS, export_ride, export_rides
    from axlebox.paths import safe_name

__all__ = [
    "ALIGNMENTS_COLUMNS",
    "DATASETS",
    "DEFAULT_THRESHOLDS",
    "DX_M",
    "MIN_BAND_COVERAGE",
    "ON_CONFLICT",
    "PASSES_COLUMNS",
    "RIDES_COLUMNS",
    "SAMPLES_HEAD",
    "SCHEMA_VERSION",
    "SEGMENTS_COLUMNS",
    "Alignment",
    "Column",
    "ExportedRide",
    "SegmentStats",
    "Thresholds",
    "align_profiles",
    "claim_ride_id",
    "export_files",
    "export_ride",
    "export_rides",
    "ride_segments",
    "safe_name",
    "segment_stats",
    "update_passes",
]
