"""Where rows go: safe partition names, atomic writes, one file per ride (replace, never append).

A ride's rows of a dataset are one file, ``<dataset>/vehicle=<v>/date=<YYYY-MM-DD>/<ride>.parquet``.
Exporting the ride again writes that file anew (temporary file in the same directory, fsync,
``os.replace``): readers see the old rows or the new ones, never both, never half. Different rides
write different files, so worker processes can export rides in parallel without locks. Temporary
files are ``.<name>.<hex>.tmp``: no ``*.parquet`` glob matches them (DuckDB's globs do match
dot-files), and pyarrow's and Polars' dataset readers skip names that start with a dot.

Ids come from the files being exported and are not trusted: they become path components only
through :func:`axlebox.paths.safe_name` (never a leading ``.`` or ``_``, so every file is
visible to the readers), and every path is made by :func:`axlebox.paths.output_path`, which
refuses symbolic links inside the dataset.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import re
from os import PathLike
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from axlebox.atomic import atomic_write
from axlebox.errors import InputError
from axlebox.ingest import RideTable
from axlebox.paths import output_path, safe_name

__all__ = [
    "ROW_GROUP_ROWS",
    "UNKNOWN_VEHICLE",
    "date_of",
    "ride_file",
    "ride_id_of",
    "ride_keys",
    "write_atomic",
    "write_ride_file",
]

ROW_GROUP_ROWS = 1_000_000


def date_of(time_ns: int) -> str:
    """UTC calendar date ``YYYY-MM-DD`` of a time in ns since the epoch."""
    return dt.datetime.fromtimestamp(int(time_ns) // 1_000_000_000, dt.UTC).strftime("%Y-%m-%d")


def ride_file(
    dataset_dir: str | PathLike[str], dataset: str, *, vehicle: str, date: str, ride: str
) -> Path:
    """Path of one ride's file: ``<dataset_dir>/<dataset>/vehicle=…/date=…/<ride>.parquet``.

    ``vehicle`` and ``ride`` are passed through :func:`~axlebox.paths.safe_name`; the path is
    made by :func:`~axlebox.paths.output_path` (no symbolic link inside ``dataset_dir``).
    """
    root = Path(dataset_dir)
    v = safe_name(vehicle, what="vehicle id")
    r = safe_name(ride, what="ride id")
    if not re.fullmatch(r"\d{4}-\d{2}-\d{2}", date):
        raise InputError(f"date must be YYYY-MM-DD, got {date!r}")
    return output_path(root, dataset, f"vehicle={v}", f"date={date}", f"{r}.parquet")


def _text_columns(table: pa.Table) -> list[str]:
    return [
        f.name
        for f in table.schema
        if pa.types.is_string(f.type) or pa.types.is_list(f.type) or pa.types.is_boolean(f.type)
    ]


def write_atomic(table: pa.Table, path: str | PathLike[str]) -> Path:
    """Write ``table`` as Parquet (zstd, ~1 M rows per row group) atomically; returns the path.

    The directory is created if missing. A temporary ``.<name>.<uuid>.tmp`` next to the target is
    written, flushed to disk and renamed over the target; on error it is removed.
    """
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(out) as f:
        pq.write_table(
            table,
            f,
            compression="zstd",
            row_group_size=ROW_GROUP_ROWS,
            use_dictionary=_text_columns(table),  # floats: plain encoding is smaller
        )
    return out


def write_ride_file(
    table: pa.Table,
    dataset_dir: str | PathLike[str],
    dataset: str,
    *,
    vehicle: str,
    date: str,
    ride: str,
) -> Path:
    """Write one ride's rows of ``dataset``, replacing that ride's earlier file(s).

    A ride exported before under another date (its start time changed) leaves a file in
    another ``date=`` partition of the same vehicle: it is removed after the new one is in place.
    """
    out = write_atomic(
        table, ride_file(dataset_dir, dataset, vehicle=vehicle, date=date, ride=ride)
    )
    for old in out.parent.parent.glob(f"date=*/{out.name}"):
        if old != out and not old.parent.is_symlink():
            with contextlib.suppress(FileNotFoundError):
                old.unlink()
    return out


UNKNOWN_VEHICLE = "unknown"


def ride_id_of(table: RideTable) -> str:
    """The ride id of a table: its metadata's, else its source file's stem (may be empty)."""
    ride = table.ride_id
    if ride:
        return str(ride)
    return Path(str(table.source.get("name", ""))).stem


def ride_keys(table: RideTable) -> tuple[str, str, str]:
    """``(vehicle, date, ride)`` partition keys of a ride, made safe for paths.

    The ride id falls back to the source file's stem (then written into the rows as the ride
    id), the vehicle to ``"unknown"``.

    Raises
    ------
    InputError
        If the table is empty, has neither a ride id nor a source file name, or has a route id
        that is empty (it would name the ride's ``passes/route=…`` partition: refused here,
        before any file is written, rather than in every later :func:`update_passes`).
    """
    if not isinstance(table, RideTable):
        raise InputError(f"export needs a RideTable, got {type(table).__name__}")
    if len(table) == 0:
        raise InputError(f"ride {table.ride_id or '?'} has no samples to export")
    ride = ride_id_of(table)
    if not ride:
        raise InputError("ride has neither a ride_id in its metadata nor a source file name")
    route = table.route_id
    if route is not None and not str(route).strip():
        raise InputError(f"ride {ride}: its route id is empty; give it a route id or none")
    vehicle = table.vehicle or UNKNOWN_VEHICLE
    date = date_of(int(np.min(table.time)))
    return (
        safe_name(vehicle, what="vehicle id"),
        date,
        safe_name(ride, what="ride id"),
    )
