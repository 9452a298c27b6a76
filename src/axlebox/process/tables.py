"""How the numerics read and extend ride tables: gaps bridged, windows in reach, new columns."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Hashable
from types import MappingProxyType
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from axlebox.errors import DataError, InputError
from axlebox.ingest import RideTable
from axlebox.signals import SPEED

__all__ = [
    "Memo",
    "RideCache",
    "edge_distance",
    "filled",
    "ride_name",
    "ride_speed",
    "with_signals",
    "within_reach",
]

FloatArray = NDArray[np.float64]
T = TypeVar("T")


def ride_name(table: RideTable) -> str:
    """The ride's id from its metadata, else its source file name (for messages and keys)."""
    return str(table.ride_id or table.source.get("name", "ride"))


def filled(table: RideTable, name: str) -> tuple[FloatArray, NDArray[np.bool_]]:
    """A signal with its gaps bridged linearly (ends held), and the validity mask.

    Filters need contiguous samples; scores use only the valid ones.
    """
    if name not in table.signals:
        raise InputError(f"ride {ride_name(table)} has no signal {name!r}")
    x = np.asarray(table.signals[name], dtype=np.float64)
    ok = np.asarray(table.valid[name], dtype=bool) & np.isfinite(x)
    if not ok.any():
        raise DataError(f"ride {ride_name(table)}: signal {name!r} has no valid sample")
    if ok.all():
        return x, ok
    idx = np.arange(x.size)
    return np.interp(idx, idx[ok], x[ok]), ok


class Memo:
    """``memo(key, make)``: ``make()`` computed the first time ``key`` is asked for, then kept."""

    def __init__(self) -> None:
        self._values: dict[Hashable, Any] = {}

    def __call__(self, key: Hashable, make: Callable[[], T]) -> T:
        if key not in self._values:
            self._values[key] = make()
        return self._values[key]


class RideCache:
    """One ride's bridged signals and derived arrays, each computed once for every target.

    A model's targets read the same channels through the same integrators: reconstructing
    them one by one from the table would bridge every gap and filter every channel once per
    target. Hold one cache per ride table (never across tables: keys name signals, not data);
    ``memo(key, make)`` keeps anything derived from the ride (:class:`Memo`).
    """

    def __init__(self, table: RideTable) -> None:
        self.table = table
        self.memo = Memo()

    def filled(self, name: str) -> tuple[FloatArray, NDArray[np.bool_]]:
        """:func:`filled` of the table, once per signal."""
        return self.memo(("filled", name), lambda: filled(self.table, name))


def within_reach(ok: NDArray[np.bool_], reach: int) -> NDArray[np.bool_]:
    """Samples whose whole window ``[t − reach, t + reach]`` is valid and inside the ride.

    A two-sided filter of ±``reach`` samples is only as good as its inputs there: near a
    gap or a ride's end it weighs bridged or missing samples.
    """
    if reach <= 0:
        return ok.copy()
    bad = np.concatenate([np.ones(reach, bool), ~ok, np.ones(reach, bool)]).astype(np.int64)
    c = np.concatenate([[0], np.cumsum(bad)])
    window = c[2 * reach + 1 :] - c[: -(2 * reach + 1)]
    return np.asarray(window == 0)


def edge_distance(ok: NDArray[np.bool_]) -> NDArray[np.int64]:
    """Per sample, how many samples it lies inside its run of ``ok`` samples: 1 at a run's
    first and last sample (next to a gap or a ride's end), more inward; 0 where not ``ok``.

    A zero-phase filter's start-up transient (the integrators, a high-passed reference) decays
    with this distance, so the reconstruction error does too.
    """
    ok = np.asarray(ok, dtype=bool)
    n = ok.size
    idx = np.arange(n)
    bad = np.concatenate([[-1], np.flatnonzero(~ok), [n]])
    j = np.searchsorted(bad, idx)
    out = np.minimum(idx - bad[j - 1], bad[j] - idx)
    return np.where(ok, out, 0).astype(np.int64)


def ride_speed(table: RideTable) -> FloatArray:
    """Speed per sample, m/s (gaps bridged)."""
    return filled(table, SPEED)[0]


def with_signals(
    table: RideTable,
    extra: dict[str, tuple[FloatArray, NDArray[np.bool_], str]],
    *,
    meta: dict[str, Any] | None = None,
) -> RideTable:
    """A copy of the table with extra ``name → (values, valid, unit)`` signals (and metadata)."""
    signals = dict(table.signals)
    valid = dict(table.valid)
    units = dict(table.units)
    for name, (values, ok, unit) in extra.items():
        signals[name] = np.where(ok, values, np.nan)
        valid[name] = ok
        units[name] = unit
    order = sorted(signals)
    return dataclasses.replace(
        table,
        signals=MappingProxyType({k: signals[k] for k in order}),
        valid=MappingProxyType({k: valid[k] for k in order}),
        units=MappingProxyType({k: units[k] for k in order}),
        meta=MappingProxyType({**table.meta, **(meta or {})}),
    )
