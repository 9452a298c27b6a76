"""The ``samples`` dataset: a ride's grid samples, measured and reconstructed, with validity."""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa

from axlebox.export.schema import SAMPLES_HEAD, TIMESTAMP, arrow_schema
from axlebox.ingest import RideTable
from axlebox.ingest.table import RIDE_METADATA_KEY

__all__ = ["samples_table", "track_start"]


def track_start(table: RideTable) -> float | None:
    """Route position (m) of the leading wheelset at the ride start, if the ride records it."""
    raw = (table.meta.get("ride") or {}).get("track_start_m")
    try:
        value = float(raw) if raw is not None else None
    except (TypeError, ValueError):
        return None
    return value if value is not None and np.isfinite(value) else None


def samples_table(table: RideTable) -> pa.Table:
    """One row per grid sample: the :data:`~axlebox.export.schema.SAMPLES_HEAD`, then the signals.

    Signals keep their names and SI units (field metadata); an invalid sample is null. The
    ride table's metadata rides along (``axlebox.ride``): a samples file reads back as the
    ride table (:func:`axlebox.load_ride`), so the batch keeps no second copy of it.
    """
    n = len(table)
    start = track_start(table)
    position = table.distance + start if start is not None else np.full(n, np.nan, dtype=np.float64)
    ride_id = table.ride_id or ""
    head: list[pa.Array] = [
        pa.array(np.asarray(table.time, np.int64), TIMESTAMP),
        pa.array(table.distance, pa.float64(), from_pandas=True),
        pa.array(position, pa.float64(), from_pandas=True),
        pa.repeat(pa.scalar(ride_id, pa.string()), n),
    ]
    fields, arrays = [], []
    for name in sorted(table.signals):
        fields.append(pa.field(name, pa.float64(), metadata={"unit": table.units.get(name, "")}))
        values = np.asarray(table.signals[name], np.float64)
        arrays.append(pa.array(values, pa.float64(), mask=~np.asarray(table.valid[name], bool)))
    schema = arrow_schema(
        "samples",
        SAMPLES_HEAD,
        extra_fields=tuple(fields),
        about={
            "ride_id": ride_id,
            "vehicle": table.vehicle,
            "route_id": table.route_id,
            "rate_hz": table.rate_hz,
            "track_start_m": start,
            "source_sha256": table.source.get("sha256"),
        },
    )
    inner = {"meta": dict(table.meta), "extra_columns": [c.name for c in SAMPLES_HEAD]}
    ride = json.dumps(inner, separators=(",", ":")).encode()  # loadable as the ride table
    schema = schema.with_metadata({**(schema.metadata or {}), RIDE_METADATA_KEY: ride})
    order = np.argsort(table.time, kind="stable")
    out = pa.Table.from_arrays(head + arrays, schema=schema)
    if np.any(np.diff(order) != 1):
        out = out.take(pa.array(order))
    return out
