"""The ride table: one ride's signals on one uniform grid, and its Arrow form.

Arrow / Parquet layout (the contract with the process stage)
------------------------------------------------------------
- ``time``: ``timestamp("ns", "UTC")``, sorted, uniform at ``rate_hz``.
- ``distance``: float64, m, from integrated ``vehicle.speed`` (NaN without a speed signal).
- one float64 column per signal, named ``<place>.<quantity>.<axis>``, in SI units, sorted by
  name. Invalid samples (gaps, before the first / after the last sample of the channel) are
  *null* in Arrow (the validity bitmap is the validity mask) and NaN underneath.
- each signal field's metadata holds ``unit``.
- schema metadata key ``axlebox`` holds JSON (:data:`METADATA_KEY`) with the keys
  ``schema`` ("axlebox.ride_table"), ``schema_version``, ``software_version``, ``rate_hz``,
  ``time_source``, ``units`` (every column), ``vehicle``, ``ride_id``, ``route_id``,
  ``ride`` (all keys of the MCAP ``axlebox.ride`` metadata record), ``vehicle_toml`` (that
  record's ``toml`` key of ``axlebox.vehicle``, or null), ``vehicle_config`` (all keys of the
  ``axlebox.vehicle`` record, e.g. ``json`` as the simulator writes it), ``source`` (``name``,
  ``sha256``, ``size``, ``profile``, ``library``), ``signals`` (per signal: ``unit``,
  ``topic``, ``field``, ``scale``, ``offset``, ``interp``, ``valid_fraction``) and
  ``ingest_report``.
- ``ingest_report``: ``file``, ``file_size``, ``profile``, ``library``, ``chunks``,
  ``chunks_skipped``, ``truncated``, ``bytes_lost``, ``time_source``, ``rate_hz``,
  ``max_gap_s``, ``samples``, ``start_time``; ``channels`` (per topic: ``schema``,
  ``encoding``, ``rule``, ``time_source``, ``samples``, ``dropped``, ``duplicates``,
  ``out_of_order``, ``clock_jumps``, ``max_jitter_s``, ``median_period_s``, ``first_time``,
  ``last_time``, ``fast_messages``, ``slow_messages``, ``failed_messages``, ``signals``);
  ``unmapped_topics`` (``topic``, ``schema_name``, ``message_encoding``, ``messages``);
  ``problems`` (``kind``, ``message``: what lenient/default mode worked around, and notes such
  as ``NoSpeed``, ``DuplicateSignal``, ``NoSignals``).

A file of the export's ``samples`` dataset is a ride table too: its schema metadata key
``axlebox.ride`` (:data:`RIDE_METADATA_KEY`) holds ``{"meta": <the JSON above>,
"extra_columns": [...]}``, the dataset's own head columns (``track_position``, ``ride_id``)
that are not signals; :meth:`RideTable.from_arrow` reads either form.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np
import pyarrow as pa

from axlebox.ingest.errors import IngestError

__all__ = [
    "METADATA_KEY",
    "RIDE_METADATA_KEY",
    "SCHEMA_NAME",
    "SCHEMA_VERSION",
    "RideTable",
    "arrow_column",
]

METADATA_KEY = b"axlebox"
#: The ride table's metadata inside a file of another layout (the export's samples)
RIDE_METADATA_KEY = b"axlebox.ride"
SCHEMA_NAME = "axlebox.ride_table"
SCHEMA_VERSION = 1
TIME_UNIT = "ns since the Unix epoch, UTC"


def arrow_column(
    values: np.ndarray, dtype: pa.DataType, valid: np.ndarray | None = None
) -> pa.Array:
    """A numpy column as an Arrow array without a copy: ``valid`` False → null.

    ``pa.array(ndarray)`` would import pandas on its first call when it is installed (a
    pandas check in pyarrow): 0.15 s of every one-file command's start-up.
    """
    data = np.ascontiguousarray(values, dtype=np.float64 if dtype == pa.float64() else np.int64)
    bits = None
    nulls = 0
    if valid is not None:
        ok = np.asarray(valid, dtype=bool)
        nulls = int(ok.size - np.count_nonzero(ok))
        if nulls:
            bits = pa.py_buffer(np.packbits(ok, bitorder="little"))
    return pa.Array.from_buffers(dtype, data.size, [bits, pa.py_buffer(data)], null_count=nulls)


@dataclass(frozen=True)
class RideTable:
    """One ride on a uniform grid.

    Attributes
    ----------
    time : ndarray, shape (n,), int64
        Nanoseconds since the Unix epoch, UTC.
    distance : ndarray, shape (n,), float64
        Distance along the track in m (NaN without a speed signal).
    signals : mapping of str to ndarray, shape (n,), float64
        SI values, NaN where invalid.
    valid : mapping of str to ndarray, shape (n,), bool
        The validity mask of each signal.
    units : mapping of str to str
        Unit of each signal (``"1"`` for dimensionless, ``""`` unknown).
    rate_hz : float
        Grid rate.
    meta : mapping
        The JSON metadata (module docstring), ``meta["ingest_report"]`` included.
    """

    time: np.ndarray
    distance: np.ndarray
    signals: MappingProxyType[str, np.ndarray]
    valid: MappingProxyType[str, np.ndarray]
    units: MappingProxyType[str, str]
    rate_hz: float
    meta: MappingProxyType[str, Any]

    def __len__(self) -> int:
        return int(self.time.shape[0])

    @property
    def names(self) -> tuple[str, ...]:
        """Signal names, sorted."""
        return tuple(self.signals)

    @property
    def report(self) -> Mapping[str, Any]:
        """The ingest report (JSON-ready dict)."""
        rep: Mapping[str, Any] = self.meta.get("ingest_report", {})
        return rep

    @property
    def vehicle(self) -> str | None:
        """Vehicle id from the ride metadata, if any."""
        v = self.meta.get("vehicle")
        return None if v is None else str(v)

    @property
    def ride_id(self) -> str | None:
        """Ride id from the ride metadata, if any."""
        v = self.meta.get("ride_id")
        return None if v is None else str(v)

    @property
    def route_id(self) -> str | None:
        """Route id from the ride metadata, if any."""
        v = self.meta.get("route_id")
        return None if v is None else str(v)

    @property
    def source(self) -> Mapping[str, Any]:
        """Where the ride came from: ``name``, ``sha256``, ``size`` … (empty: unknown)."""
        v = self.meta.get("source")
        return v if isinstance(v, Mapping) else {}

    @property
    def reconstruction(self) -> Mapping[str, Any]:
        """What :func:`~axlebox.process.reconstruct.reconstruct_ride` recorded (empty: the
        table holds no reconstruction)."""
        v = self.meta.get("reconstruction")
        return v if isinstance(v, Mapping) else {}

    def to_arrow(self) -> pa.Table:
        """The Arrow table (layout in the module docstring)."""
        fields = [
            pa.field(
                "time", pa.timestamp("ns", "UTC"), nullable=False, metadata={"unit": TIME_UNIT}
            ),
            pa.field("distance", pa.float64(), metadata={"unit": "m"}),
        ]
        arrays: list[pa.Array] = [
            arrow_column(self.time, pa.timestamp("ns", "UTC")),
            arrow_column(self.distance, pa.float64()),
        ]
        for name, values in self.signals.items():
            fields.append(pa.field(name, pa.float64(), metadata={"unit": self.units[name]}))
            arrays.append(arrow_column(values, pa.float64(), self.valid[name]))
        meta = {METADATA_KEY: json.dumps(dict(self.meta), separators=(",", ":")).encode()}
        return pa.Table.from_arrays(arrays, schema=pa.schema(fields, metadata=meta))

    @classmethod
    def from_arrow(cls, table: pa.Table, *, source: str = "<table>") -> RideTable:
        """Rebuild a ride table from its Arrow form (e.g. a Parquet file read back).

        Raises
        ------
        IngestError
            If the table lacks the ``axlebox`` metadata, ``time`` or ``distance``.
        """
        schema_meta = table.schema.metadata or {}
        raw = schema_meta.get(METADATA_KEY)
        if raw is None:
            raise IngestError(source, f"not a ride table: no {METADATA_KEY.decode()!r} metadata")
        extra: set[str] = set()
        try:
            meta = json.loads(raw)
            if RIDE_METADATA_KEY in schema_meta:  # a samples file: the ride table inside it
                inner = json.loads(schema_meta[RIDE_METADATA_KEY])
                meta = inner["meta"]
                extra = {str(c) for c in inner["extra_columns"]} - {"time", "distance"}
        except (ValueError, RecursionError, TypeError, KeyError) as err:
            raise IngestError(source, f"ride table metadata is not JSON: {err}") from err
        if not isinstance(meta, dict):
            raise IngestError(
                source, f"ride table metadata must be a JSON object, got {meta!r:.40}"
            )
        if meta.get("schema") != SCHEMA_NAME:
            raise IngestError(source, f"not a ride table: schema {meta.get('schema')!r}")
        rate_hz = _check_meta(meta, source)
        for col in ("time", "distance"):
            if col not in table.column_names:
                raise IngestError(source, f"ride table lacks the {col!r} column")
        if len(set(table.column_names)) != table.num_columns:
            raise IngestError(source, "ride table has two columns of the same name")
        time = _check_time(table.column("time"), rate_hz, source)
        distance = _float_column(table, "distance", source)
        signals: dict[str, np.ndarray] = {}
        valid: dict[str, np.ndarray] = {}
        units: dict[str, str] = {}
        for f in table.schema:
            if f.name in ("time", "distance") or f.name in extra:
                continue
            col = table.column(f.name)
            valid[f.name] = ~np.asarray(col.is_null().to_numpy(zero_copy_only=False), bool)
            values = _float_column(table, f.name, source)
            values[~valid[f.name]] = np.nan
            bad = valid[f.name] & ~np.isfinite(values)
            if bad.any():
                raise IngestError(
                    source,
                    f"signal {f.name!r} holds {int(bad.sum())} NaN or infinite values marked "
                    "valid (invalid samples must be nulls)",
                )
            signals[f.name] = values
            units[f.name] = (f.metadata or {}).get(b"unit", b"").decode()
        return cls(
            time=np.asarray(time, np.int64),
            distance=distance,
            signals=MappingProxyType(signals),
            valid=MappingProxyType(valid),
            units=MappingProxyType(units),
            rate_hz=rate_hz,
            meta=MappingProxyType(meta),
        )


#: Metadata keys whose JSON type the stages rely on (absent or null is allowed).
_META_TYPES: dict[str, type | tuple[type, ...]] = {
    "vehicle": str,
    "ride_id": str,
    "route_id": str,
    "units": dict,
    "signals": dict,
    "ride": dict,
    "vehicle_config": dict,
    "source": dict,
    "ingest_report": dict,
}


def _check_meta(meta: dict[str, Any], source: str) -> float:
    """The metadata's types; returns the grid rate (finite, 0 < rate ≤ 10 kHz)."""
    rate = meta.get("rate_hz")
    if (
        isinstance(rate, bool)
        or not isinstance(rate, int | float)
        or not (0.0 < rate <= 10_000.0)  # also refuses NaN
    ):
        raise IngestError(
            source, f"ride table metadata: rate_hz must be 0 < Hz <= 10000, got {rate!r}"
        )
    for key, kind in _META_TYPES.items():
        value = meta.get(key)
        if value is not None and not isinstance(value, kind):
            want = kind.__name__ if isinstance(kind, type) else kind
            raise IngestError(
                source, f"ride table metadata: {key!r} must be {want}, got {type(value).__name__}"
            )
    return float(rate)


def _check_time(col: pa.ChunkedArray, rate_hz: float, source: str) -> np.ndarray:
    """``time`` as int64 ns: a timestamp column, no nulls, ≥ 2 rows, uniform at ``rate_hz``."""
    if not pa.types.is_timestamp(col.type):
        raise IngestError(source, f"ride table 'time' must be a timestamp column, got {col.type}")
    if col.null_count:
        raise IngestError(source, f"ride table 'time' has {col.null_count} null values")
    if len(col) < 2:
        raise IngestError(source, f"ride table has {len(col)} rows; a ride needs at least 2")
    time = np.asarray(col.cast(pa.timestamp("ns", col.type.tz)).cast(pa.int64()).to_numpy())
    step = np.diff(time)
    want = 1e9 / rate_hz
    off = np.abs(step - want) > max(2.0, 1e-6 * want)  # the grid rounds to whole ns
    if off.any():
        i = int(np.argmax(off))
        raise IngestError(
            source,
            f"ride table 'time' is not uniform at {rate_hz:g} Hz: step {int(step[i])} ns at row "
            f"{i + 1}, expected {want:.0f} ns",
        )
    return time


def _float_column(table: pa.Table, name: str, source: str) -> np.ndarray:
    """A numeric column as a float64 copy (NaN where null); anything else is an error."""
    col = table.column(name)
    if not (pa.types.is_floating(col.type) or pa.types.is_integer(col.type)):
        raise IngestError(source, f"ride table column {name!r} must be numeric, got {col.type}")
    return np.array(col.to_numpy(zero_copy_only=False), dtype=np.float64)
