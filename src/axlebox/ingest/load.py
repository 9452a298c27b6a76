"""One ride from whatever a user points at: a ride table (Parquet) or a ride log."""

from __future__ import annotations

from os import PathLike
from pathlib import Path
from typing import Any

from axlebox.errors import DataError
from axlebox.ingest.ride import read_ride
from axlebox.ingest.source import LOG_SUFFIXES
from axlebox.ingest.table import RideTable
from axlebox.ingest.write import read_ride_table

__all__ = ["load_ride"]


def load_ride(path: str | PathLike[str], **ingest_options: Any) -> RideTable:
    """A ride table from Parquet (``axlebox ingest`` output) or straight from a ride log.

    Parameters
    ----------
    path
        A ride table (``.parquet``), or a log ingested on the fly: an MCAP file, a rosbag2 bag
        directory, a ``.db3`` or a ROS 1 ``.bag`` file.
    **ingest_options
        Keywords of :func:`axlebox.ingest.read_ride` (mapping, rate, time source, gaps,
        strictness) for a log; a ride table is read as it was written.

    Returns
    -------
    RideTable

    Raises
    ------
    DataError
        Neither a ride table nor a ride log; the ingest's own errors for a bad log.
    """
    p = Path(path)
    if p.suffix.lower() in LOG_SUFFIXES or p.is_dir():
        return read_ride(p, **ingest_options)
    if p.suffix.lower() == ".parquet":
        return read_ride_table(p)
    raise DataError(
        f"{p}: expected a ride table (.parquet) or a ride log (.mcap, .db3, .bag, or a rosbag2 "
        "bag directory)"
    )
