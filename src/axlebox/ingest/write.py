"""Write and read ride tables as Parquet: zstd, ~1 M rows per row group, atomic writes."""

from __future__ import annotations

from os import PathLike
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from axlebox.atomic import atomic_write
from axlebox.ingest.errors import IngestError
from axlebox.ingest.table import RideTable
from axlebox.parquet import read_parquet_file

__all__ = ["ROW_GROUP_ROWS", "read_ride_table", "write_ride_table"]

ROW_GROUP_ROWS = 1_000_000


def write_ride_table(table: RideTable | pa.Table, path: str | PathLike[str]) -> Path:
    """Write ``table`` to ``path`` as Parquet, atomically (temporary file + rename).

    A reader sees either the old file or the whole new one, never a partial file; on error the
    temporary file is removed and an :class:`~axlebox.ingest.errors.IngestError` names the
    path and the cause (disk full, permissions). Returns the path written.
    """
    out = Path(path)
    arrow = table.to_arrow() if isinstance(table, RideTable) else table
    try:
        with atomic_write(out) as f:
            pq.write_table(
                arrow, f, compression="zstd", row_group_size=ROW_GROUP_ROWS, use_dictionary=False
            )
    except OSError as err:
        raise IngestError(out, f"cannot write the ride table: {err}") from err
    return out


def read_ride_table(path: str | PathLike[str]) -> RideTable:
    """Read a ride table written by :func:`write_ride_table`.

    Raises
    ------
    IngestError
        If the file is missing, not Parquet, or not a ride table.
    """
    p = Path(path)
    try:
        arrow = read_parquet_file(p)
    except FileNotFoundError as err:
        raise IngestError(p, "file not found") from err
    except (pa.ArrowInvalid, OSError) as err:
        raise IngestError(p, f"not a readable Parquet file: {err}") from err
    return RideTable.from_arrow(arrow, source=str(p))
