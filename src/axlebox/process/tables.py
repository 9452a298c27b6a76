"""How the numerics read and extend ride tables: gaps bridged, windows in reach, new columns."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Hashable, Iterator, Mapping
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
    "bridged",
    "edge_distance",
    "filled",
    "ride_name",
    "ride_speed",
    "table_rows",
    "usable",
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
    return bridged(*usable(table, name))


def usable(table: RideTable, name: str) -> tuple[FloatArray, NDArray[np.bool_]]:
    """A signal as float64 and where it is valid and finite (at least one sample: else a
    :class:`~axlebox.errors.DataError`); the values at the other samples are the table's."""
    x, ok = _usable(table, name)
    if not ok.any():
        raise DataError(f"ride {ride_name(table)}: signal {name!r} has no valid sample")
    return x, ok


def bridged(x: FloatArray, ok: NDArray[np.bool_]) -> tuple[FloatArray, NDArray[np.bool_]]:
    """``x`` with the samples where ``ok`` is False interpolated linearly between those where
    it is True (ends held), and ``ok``: :func:`filled` of :func:`usable`'s values."""
    if ok.all():
        return x, ok
    idx = np.arange(x.size)
    return np.interp(idx, idx[ok], x[ok]), ok


def _usable(table: RideTable, name: str) -> tuple[FloatArray, NDArray[np.bool_]]:
    """A signal as float64 and where it is valid and finite (possibly nowhere)."""
    if name not in table.signals:
        raise InputError(f"ride {ride_name(table)} has no signal {name!r}")
    x = np.asarray(table.signals[name], dtype=np.float64)
    return x, np.asarray(table.valid[name], dtype=bool) & np.isfinite(x)


def _filled_rows(
    table: RideTable, name: str, ok: NDArray[np.bool_], rows: slice
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """``filled(table, name)`` on ``rows`` only (``ok``: the whole ride's usable samples): a gap
    is bridged between its valid neighbours, which may lie outside the rows. The same numbers:
    linear interpolation reads only the two samples around each point."""
    if not ok.any():
        raise DataError(f"ride {ride_name(table)}: signal {name!r} has no valid sample")
    lo, hi = rows.start, rows.stop
    x = np.asarray(table.signals[name][lo:hi], dtype=np.float64)
    own = ok[lo:hi]
    if own.all():
        return x, own
    before = _nearest(ok, lo, -1)  # the last valid sample before the rows, if any
    after = _nearest(ok, hi, 1)  # the first at or after their end
    xp = np.concatenate([before, np.flatnonzero(own) + lo, after])
    whole = table.signals[name]
    fp = np.asarray(whole[xp], dtype=np.float64)
    return np.interp(np.arange(lo, hi), xp, fp), own


def _nearest(ok: NDArray[np.bool_], at: int, step: int) -> NDArray[np.intp]:
    """The index of the first True of ``ok`` before ``at`` (``step`` -1) or from ``at`` on (1),
    as an array of one, or none; searched outward in growing blocks (usually the first)."""
    width = 256
    a = b = at
    while (step < 0 and a > 0) or (step > 0 and b < ok.shape[0]):
        a, b = (max(0, a - width), a) if step < 0 else (b, min(ok.shape[0], b + width))
        hits = np.flatnonzero(ok[a:b])
        if hits.size:
            return hits[-1:] + a if step < 0 else hits[:1] + a
        width *= 2
    return np.zeros(0, np.intp)


class Memo:
    """``memo(key, make)``: ``make()`` computed the first time ``key`` is asked for, then kept."""

    def __init__(self) -> None:
        self._values: dict[Hashable, Any] = {}

    def __call__(self, key: Hashable, make: Callable[[], T]) -> T:
        if key not in self._values:
            self._values[key] = make()
        return self._values[key]

    def has(self, key: Hashable) -> bool:
        """Whether ``key`` was computed."""
        return key in self._values

    def put(self, key: Hashable, value: Any) -> None:
        """Keep ``value`` under ``key`` (computed elsewhere, for one :meth:`take`)."""
        self._values[key] = value

    def take(self, key: Hashable) -> Any:
        """The value under ``key``, removed from the memo; None if there is none."""
        return self._values.pop(key, None)


def table_rows(table: RideTable, rows: slice) -> RideTable:
    """Rows ``rows`` (a step-1 slice) of the table: views of its arrays, metadata unchanged."""
    return dataclasses.replace(
        table,
        time=table.time[rows],
        distance=table.distance[rows],
        signals=MappingProxyType({k: v[rows] for k, v in table.signals.items()}),
        valid=MappingProxyType({k: v[rows] for k, v in table.valid.items()}),
    )


class RideCache:
    """One ride's bridged signals and derived arrays, each computed once for every target.

    A model's targets read the same channels through the same integrators: reconstructing
    them one by one from the table would bridge every gap and filter every channel once per
    target. Hold one cache per ride table (never across tables: keys name signals, not data);
    ``memo(key, make)`` keeps anything derived from the ride (:class:`Memo`).

    A long ride is reconstructed in windows (:meth:`windows`): a window's cache holds rows
    ``rows`` of the ride (``table`` is those rows), answers for its ``own`` rows among them (the
    rest is context for filters and lags), and reads the ride's bridged signals and per-ride
    means from the ride's cache (``ride``), so gaps across a window's edge and the ride's means
    come out as on the whole ride. On a whole ride ``ride`` is the cache itself.
    """

    def __init__(self, table: RideTable) -> None:
        self.table = table
        self.memo = Memo()
        self._ride: RideCache | None = None  # a window's ride (not ``self``: no cycle, so a
        # ride's arrays are freed when it is done, not at the next garbage collection)
        self.rows = self.own = slice(0, len(table))
        self._windowing: tuple[int, int] | None = None

    @property
    def ride(self) -> RideCache:
        """The whole ride's cache: a window's ride, else this cache itself."""
        return self if self._ride is None else self._ride

    @property
    def is_window(self) -> bool:
        """Whether this cache holds a window of a ride, not a whole one."""
        return self._ride is not None

    def filled(self, name: str) -> tuple[FloatArray, NDArray[np.bool_]]:
        """:func:`filled` of the table, once per signal (a window's: its rows of the ride's,
        bridged over the whole ride, without bridging the whole ride)."""
        if not self.is_window:
            return self.memo(("filled", name), lambda: filled(self.table, name))
        ride = self.ride
        key = ("filled", name)
        if ride.memo.has(key):
            x, ok = ride.filled(name)
            return x[self.rows], ok[self.rows]
        return self.memo(key, lambda: _filled_rows(ride.table, name, ride.usable(name), self.rows))

    def usable(self, name: str) -> NDArray[np.bool_]:
        """Where a signal is valid and finite (:func:`filled`'s mask), once per signal."""
        if self.is_window:
            return self.ride.usable(name)[self.rows]
        return self.memo(("usable", name), lambda: _usable(self.table, name)[1])

    def ride_channel_mean(self, name: str) -> float:
        """The whole ride's mean of a signal with its gaps bridged (:func:`filled`), once per
        signal, one signal bridged at a time."""
        ride = self.ride
        return ride.memo(("mean", name), lambda: float(np.mean(filled(ride.table, name)[0])))

    def windows(self, size: int, margin: int) -> Iterator[RideCache]:
        """The ride in windows of ``size`` own rows, each with ``margin`` rows of context on
        either side (fewer at the ride's ends), one cache per window."""
        if self.is_window or size < 1 or margin < 0:
            raise InputError(f"windows need a whole ride, size >= 1, margin >= 0: {size} {margin}")
        self._windowing = (size, margin)
        n = len(self.table)
        for a in range(0, n, size):
            b = min(a + size, n)
            lo, hi = max(a - margin, 0), min(b + margin, n)
            w = RideCache(table_rows(self.table, slice(lo, hi)))
            w._ride, w.rows, w.own = self, slice(lo, hi), slice(a - lo, b - lo)
            yield w

    def ride_mean(
        self, key: Hashable, blocks: Callable[[RideCache], Mapping[str, FloatArray]]
    ) -> dict[str, FloatArray]:
        """Column means over the whole ride of this window's ride of the arrays ``blocks(cache)``
        gives for a cache (name → (rows, columns)): summed window by window over their own rows
        (one more pass of ``blocks`` over the ride, once per ``key``)."""
        if not self.is_window:
            raise InputError("ride_mean is for a window of a ride (a whole ride has its own)")
        ride = self.ride

        def make() -> dict[str, FloatArray]:
            assert ride._windowing is not None  # a window exists only through windows()
            sums: dict[str, FloatArray] = {}
            for w in ride.windows(*ride._windowing):
                for k, v in blocks(w).items():
                    part = v[w.own].sum(axis=0)
                    sums[k] = sums[k] + part if k in sums else part
            return {k: v / len(ride.table) for k, v in sums.items()}

        return ride.memo(("ride mean", key), make)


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
    owned: bool = False,
) -> RideTable:
    """A copy of the table with extra ``name → (values, valid, unit)`` signals (and metadata),
    NaN where not valid; ``owned``: the values are float64 arrays the caller hands over, NaN is
    written into them (no copy)."""
    signals = dict(table.signals)
    valid = dict(table.valid)
    units = dict(table.units)
    for name, (values, ok, unit) in extra.items():
        if owned:
            values[~ok] = np.nan
            signals[name] = values
        else:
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
