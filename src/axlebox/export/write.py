"""Export one ride (or many) into the ``samples``, ``rides`` and ``segments`` datasets."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from os import PathLike
from pathlib import Path
from types import MappingProxyType

from axlebox.export.clash import Claim, claim_ride_id
from axlebox.export.dataset import ride_file, ride_id_of, ride_keys, write_ride_file
from axlebox.export.rides import ride_row
from axlebox.export.samples import samples_table
from axlebox.export.segments import ride_segments
from axlebox.export.thresholds import Thresholds, check_segment_m, check_thresholds
from axlebox.ingest import RideTable

__all__ = [
    "DATASETS",
    "export_ride",
    "export_rides",
    "renamed",
    "ride_keys",
    "ride_paths",
    "with_ride_id",
]

#: The per-ride datasets, in the order :func:`export_ride` writes them.
DATASETS = ("samples", "rides", "segments")


def ride_paths(table: RideTable, dataset_dir: str | PathLike[str]) -> list[Path]:
    """The files :func:`export_ride` writes for ``table``: its samples, rides and segments.

    Raises
    ------
    InputError
        As :func:`ride_keys`.
    """
    vehicle, date, ride = ride_keys(table)
    return [ride_file(dataset_dir, n, vehicle=vehicle, date=date, ride=ride) for n in DATASETS]


def with_ride_id(table: RideTable, ride_id: str) -> RideTable:
    """The table under another ride id (its rows are exported with it)."""
    if table.ride_id == ride_id:
        return table
    return dataclasses.replace(table, meta=MappingProxyType({**table.meta, "ride_id": ride_id}))


def renamed(table: RideTable, name: str) -> RideTable:
    """The table under the safe ride name ``name`` when that is not its own (a clash renamed
    it, :func:`axlebox.export.clash.claim_ride_id`); else the table as it is."""
    return table if name == ride_keys(table)[2] else with_ride_id(table, name)


def export_ride(
    table: RideTable,
    dataset_dir: str | PathLike[str],
    *,
    segment_m: float = 200.0,
    thresholds: Mapping[str, Thresholds] | None = None,
    on_conflict: str = "error",
) -> list[Path]:
    """Write one ride's rows into ``samples/``, ``rides/`` and ``segments/`` under ``dataset_dir``.

    Each dataset gets the file ``<dataset>/vehicle=<v>/date=<YYYY-MM-DD>/<ride>.parquet``,
    written atomically; exporting the same ride again (the same source log, by SHA-256)
    replaces its rows (never duplicates them); a *different* ride under a ride id the dataset
    holds is refused unless ``on_conflict`` says otherwise (:mod:`axlebox.export.clash`).
    Rides are independent files, so parallel processes may export different rides at once;
    run :func:`axlebox.export.update_passes` afterwards for the multi-pass tables.

    Parameters
    ----------
    table : RideTable
        A reconstruction table (``recon.*`` columns) or a plain ride table (then ``segments``
        gets an empty file for the ride, so earlier rows still disappear).
    dataset_dir : path
        Root of the datasets (created if missing).
    segment_m : float
        Segment length in m (default 200; e.g. 25 for peaks).
    thresholds : mapping of ``"D1"``/``"D2"``/``"D3"`` to Thresholds, optional
        Exceedance limits (default :data:`axlebox.export.DEFAULT_THRESHOLDS`).
    on_conflict : {"error", "replace", "rename"}
        When the ride id is taken by another ride: refuse (:class:`~axlebox.errors.ClashError`),
        overwrite it, or export under ``<ride id>-<8 hex digits of the log's SHA-256>``.

    Returns
    -------
    list of Path
        The three files written (samples, rides, segments).

    Raises
    ------
    InputError
        On an empty table, a missing ride id, or invalid ``segment_m`` / ``thresholds``.
    ClashError
        The ride id is taken by another ride and ``on_conflict`` is ``"error"``.
    """
    L = check_segment_m(segment_m)
    th = check_thresholds(thresholds)
    table = renamed(table, claim_ride_id(table, dataset_dir, on_conflict=on_conflict))
    vehicle, date, ride = ride_keys(table)
    if not table.ride_id:
        table = with_ride_id(table, ride_id_of(table))
    tables = {
        "samples": samples_table(table),
        "rides": ride_row(table),
        "segments": ride_segments(table, segment_m=L, thresholds=th),
    }
    return [
        write_ride_file(tables[name], dataset_dir, name, vehicle=vehicle, date=date, ride=ride)
        for name in DATASETS
    ]


def export_rides(
    tables: Iterable[RideTable],
    dataset_dir: str | PathLike[str],
    *,
    segment_m: float = 200.0,
    thresholds: Mapping[str, Thresholds] | None = None,
    passes: bool = True,
    on_conflict: str = "error",
) -> list[Path]:
    """:func:`export_ride` for each table, then (``passes=True``) the routes' pass tables.

    Clashes (:mod:`axlebox.export.clash`) among the tables and with the dataset are settled
    for all tables before the first is written, so a refused export writes nothing.

    Parameters
    ----------
    tables : iterable of RideTable
        Reconstruction (or ride) tables.
    dataset_dir : path
        Root of the datasets.
    segment_m : float
        Segment length, m.
    thresholds : mapping of band to Thresholds, optional
        Exceedance limits (default :data:`axlebox.export.DEFAULT_THRESHOLDS`).
    passes : bool
        Run :func:`axlebox.export.update_passes` for the routes of these tables afterwards.
    on_conflict : {"error", "replace", "rename"}
        As in :func:`export_ride`.

    Returns
    -------
    list of Path
        Every file written, per-ride files first.
    """
    from axlebox.export.passes import update_passes

    check_segment_m(segment_m)
    check_thresholds(thresholds)
    claimed: dict[tuple[str, str], Claim] = {}
    named = [
        renamed(t, claim_ride_id(t, dataset_dir, on_conflict=on_conflict, claimed=claimed))
        for t in tables
    ]
    written: list[Path] = []
    routes: set[str] = set()
    for table in named:
        written += export_ride(
            table, dataset_dir, segment_m=segment_m, thresholds=thresholds, on_conflict="replace"
        )
        if table.route_id:
            routes.add(str(table.route_id))
    if passes and routes:
        written += update_passes(
            dataset_dir, segment_m=segment_m, routes=sorted(routes), incremental=True
        )
    return written
