"""The ``segments`` dataset: reconstructed vertical irregularity per track segment and band.

Steps, per ``recon.<wheelset>_<rail>.irr.z`` column of a reconstruction table:

1. **Time → distance.** Each grid sample's route position is ``track_start_m + distance``
   (``distance`` integrates the speed; without ``track_start_m`` the ride distance is used and
   ``position_source`` says so). The profile is interpolated onto a uniform position grid of
   :data:`DX_M` (0.25 m: 12 samples per 3 m, the shortest D1 wavelength) aligned to multiples of
   ``DX_M``, so that every ride of a route shares grid points. Samples of standstill (no
   progress) are dropped; invalid samples are bridged for filtering and left out of statistics.
2. **Bands.** Zero-phase Butterworth band-pass (``axlebox.process.invert.bandpass``, order 4
   run forward and backward) to each EN 13848 band, wavelengths ``λ`` → spatial frequencies
   ``1/λ`` in cycles per metre: D1 3–25 m, D2 25–70 m, D3 70–150 m. Samples closer than
   :data:`EDGE_WAVELENGTHS` (2) times the band's longest wavelength to either end of the
   profile are left out: the filter's end transients (on random profiles, the pointwise error
   there is still ~2 % of the band's σ in D1 and ~10 % in D2 and D3).
3. **Segments** of fixed length ``L`` (default 200 m) on the route: segment ``k`` covers
   ``[k·L, (k+1)·L)``. Over its usable samples ``z``: standard deviation
   ``σ = sqrt(mean((z − z̄)²))`` and mean-to-peak ``max |z − z̄|``. Segments with less than
   :data:`MIN_SEGMENT_COVERAGE` of their length usable keep their row with null statistics.
4. **Observability.** A band whose wavelengths the ride's speed makes observable for less than
   :data:`MIN_BAND_COVERAGE` (``meta["reconstruction"]["observable"]["coverage"]``) is marked
   ``observable = false`` and its statistics and flags are null, not numbers that mean nothing.
5. **Exceedance** flags against :class:`Thresholds` per band (strictly greater than the limit).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pyarrow as pa
from numpy.typing import NDArray

from axlebox.errors import InputError
from axlebox.export.rides import observability
from axlebox.export.samples import track_start
from axlebox.export.schema import SEGMENTS_COLUMNS, arrow_schema
from axlebox.export.thresholds import (
    Thresholds,
    check_segment_m,
    check_thresholds,
)
from axlebox.ingest import RideTable
from axlebox.process.invert import EN13848_BANDS, bandpass
from axlebox.signals import SPEED

__all__ = [
    "DX_M",
    "EDGE_WAVELENGTHS",
    "IRREGULARITY",
    "MIN_BAND_COVERAGE",
    "MIN_SEGMENT_COVERAGE",
    "SegmentStats",
    "band_profile",
    "position_grid",
    "profile_segments",
    "ride_segments",
    "segment_stats",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]

DX_M = 0.25
EDGE_WAVELENGTHS = 2.0
MIN_BAND_COVERAGE = 0.95
MIN_SEGMENT_COVERAGE = 0.5
#: Reconstructed vertical irregularity columns: ``recon.<wheelset>_<rail>.irr.z``.
IRREGULARITY = re.compile(r"recon\.(ws\d+)_(left|right)\.irr\.z")


def position_grid(
    position: FloatArray, values: FloatArray, valid: BoolArray, *, dx: float = DX_M
) -> tuple[FloatArray, FloatArray, BoolArray, FloatArray]:
    """Resample a profile from time samples at ``position`` onto a uniform position grid.

    Returns ``(grid, z, ok, index)``: grid points (multiples of ``dx``), the profile on them
    (invalid stretches bridged linearly), whether both neighbouring time samples were valid,
    and the fractional time-sample index of each grid point (to carry time and speed along).
    Only samples where the position grows are used (standstill adds nothing).
    """
    pos = np.asarray(position, np.float64)
    x = np.asarray(values, np.float64)
    good = np.asarray(valid, bool) & np.isfinite(x)
    idx = np.flatnonzero(np.isfinite(pos))
    empty = np.empty(0, np.float64)
    if idx.size < 2 or not good.any():
        return empty, empty, np.empty(0, bool), empty
    p = pos[idx]
    keep = np.r_[True, p[1:] > np.maximum.accumulate(p)[:-1]]
    idx, p = idx[keep], p[keep]
    if idx.size < 2:
        return empty, empty, np.empty(0, bool), empty
    all_i = np.arange(x.size)
    bridged = np.interp(all_i, all_i[good], x[good])
    g0, g1 = math.ceil(p[0] / dx), math.floor(p[-1] / dx)
    if g1 - g0 < 1:
        return empty, empty, np.empty(0, bool), empty
    grid = np.arange(g0, g1 + 1, dtype=np.float64) * dx
    z = np.interp(grid, p, bridged[idx])
    ok = np.interp(grid, p, good[idx].astype(np.float64)) > 1.0 - 1e-9
    index = np.interp(grid, p, idx.astype(np.float64))
    return grid, z, ok, index


def band_profile(z: FloatArray, *, dx: float, band: tuple[float, float]) -> FloatArray:
    """Band-pass a profile sampled every ``dx`` m to the wavelength band ``(λ_min, λ_max)`` m."""
    lo, hi = band
    return bandpass(z, fs=1.0 / dx, band=(1.0 / hi, 1.0 / lo))


@dataclass(frozen=True)
class SegmentStats:
    """Statistics of a profile per fixed-length segment (arrays of one entry per segment).

    Attributes
    ----------
    index : ndarray of int64
        Segment number ``k``; the segment covers ``[k·L, (k+1)·L)``.
    start_m, end_m : ndarray
        ``k·L`` and ``(k+1)·L``.
    first, last : ndarray of int64
        First and last grid point of the profile inside each segment.
    samples : ndarray of int64
        Usable samples in the segment.
    coverage : ndarray
        ``samples·dx / L``.
    std, mean_to_peak : ndarray
        ``sqrt(mean((z − z̄)²))`` and ``max |z − z̄|`` over the usable samples; NaN where
        ``coverage < MIN_SEGMENT_COVERAGE``.
    """

    index: IntArray
    start_m: FloatArray
    end_m: FloatArray
    first: IntArray
    last: IntArray
    samples: IntArray
    coverage: FloatArray
    std: FloatArray
    mean_to_peak: FloatArray


def segment_stats(
    position: FloatArray,
    profile: FloatArray,
    *,
    segment_m: float,
    dx: float = DX_M,
    usable: BoolArray | None = None,
) -> SegmentStats:
    """Standard deviation and mean-to-peak of ``profile`` per segment of ``segment_m`` metres.

    Parameters
    ----------
    position : ndarray, shape (n,)
        Increasing, uniformly spaced (``dx``) positions in m.
    profile : ndarray, shape (n,)
        The (band-passed) profile at those positions, m.
    segment_m : float
        Segment length ``L`` in m.
    dx : float
        Grid spacing, m (for the coverage).
    usable : ndarray of bool, shape (n,), optional
        Samples to use (default all).

    Examples
    --------
    >>> x = np.arange(0, 400, 0.25)
    >>> s = segment_stats(x, 0.002 * np.sin(2 * np.pi * x / 10), segment_m=200.0)
    >>> np.round(s.std * 1e3, 4).tolist(), np.round(s.mean_to_peak * 1e3, 3).tolist()
    ([1.4142, 1.4142], [2.0, 2.0])
    """
    L = check_segment_m(segment_m)
    x = np.asarray(position, np.float64)
    z = np.asarray(profile, np.float64)
    if x.shape != z.shape or x.ndim != 1:
        raise InputError(f"position and profile must have one shape (n,), got {x.shape}, {z.shape}")
    use = np.ones(x.shape, bool) if usable is None else np.asarray(usable, bool)
    if use.shape != x.shape:
        raise InputError(f"usable must have shape {x.shape}, got {use.shape}")
    if x.size == 0:
        e = np.empty(0, np.float64)
        ei = np.empty(0, np.int64)
        return SegmentStats(ei, e, e, ei, ei, ei, e, e, e)
    k = np.floor(x / L + 1e-9).astype(np.int64)
    seg, first, inv = np.unique(k, return_index=True, return_inverse=True)
    last = np.r_[first[1:], x.size] - 1
    w = use.astype(np.float64)
    n = np.bincount(inv, weights=w, minlength=seg.size)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.bincount(inv, weights=w * z, minlength=seg.size) / n
        dev = np.where(use, z - mean[inv], 0.0)
        std = np.sqrt(np.bincount(inv, weights=dev * dev, minlength=seg.size) / n)
    peak = np.maximum.reduceat(np.abs(dev), first)
    coverage = np.asarray(n * dx / L, np.float64)
    start = np.asarray(seg * L, np.float64)
    end = np.asarray((seg + 1) * L, np.float64)
    enough = coverage >= MIN_SEGMENT_COVERAGE
    return SegmentStats(
        seg.astype(np.int64),
        start,
        end,
        first.astype(np.int64),
        last.astype(np.int64),
        n.astype(np.int64),
        coverage,
        np.where(enough, std, np.nan),
        np.where(enough, peak, np.nan),
    )


def _exceeds(values: FloatArray, limit: float | None) -> list[bool | None]:
    if limit is None:
        return [None] * values.size
    return [None if not np.isfinite(v) else bool(v > limit) for v in values]


def _nulls(values: FloatArray) -> pa.Array:
    return pa.array(values, pa.float64(), from_pandas=True)


def profile_segments(
    position: FloatArray,
    values: FloatArray,
    valid: BoolArray,
    *,
    time: NDArray[np.int64],
    speed: FloatArray | None,
    band_coverage: Mapping[str, float] | None,
    segment_m: float,
    thresholds: Mapping[str, Thresholds],
    dx: float = DX_M,
) -> dict[str, pa.Array] | None:
    """Segment columns (band ... exceedance, in :data:`SEGMENTS_COLUMNS` order) of one profile.

    ``position``, ``values``, ``valid``, ``time`` and ``speed`` are per time sample. Returns
    ``None`` when the profile covers less than two grid points.
    """
    grid, z, ok, index = position_grid(position, values, valid, dx=dx)
    if grid.size < 2:
        return None
    t = np.asarray(time, np.int64)
    t_grid = t[0] + np.round(np.interp(index, np.arange(t.size), (t - t[0]).astype(np.float64)))
    v_grid = None if speed is None else np.interp(index, np.arange(t.size), speed)
    cols: dict[str, list[pa.Array]] = {c.name: [] for c in SEGMENTS_COLUMNS[4:]}
    for band, (lo, hi) in EN13848_BANDS.items():
        cov = None if band_coverage is None else band_coverage.get(band)
        observable = cov is not None and cov >= MIN_BAND_COVERAGE
        edge = EDGE_WAVELENGTHS * hi
        usable = ok & (grid - grid[0] >= edge) & (grid[-1] - grid >= edge)
        if observable and usable.any():
            try:
                zb = band_profile(z, dx=dx, band=(lo, hi))
            except ValueError:  # too short for the filter's padding: nothing usable
                zb, usable = np.zeros_like(z), np.zeros_like(usable)
        else:
            zb = np.zeros_like(z)
        st = segment_stats(grid, zb, segment_m=segment_m, dx=dx, usable=usable)
        m = st.index.size
        std = st.std if observable else np.full(m, np.nan)
        ptp = st.mean_to_peak if observable else np.full(m, np.nan)
        th = thresholds.get(band, Thresholds())
        speed_seg = np.full(m, np.nan)
        if v_grid is not None:
            speed_seg = np.add.reduceat(v_grid, st.first) / (st.last - st.first + 1)
        cols["band"].append(pa.array([band] * m, pa.string()))
        cols["band_min_m"].append(pa.array(np.full(m, lo)))
        cols["band_max_m"].append(pa.array(np.full(m, hi)))
        cols["segment_index"].append(pa.array(st.index))
        cols["start_m"].append(pa.array(st.start_m))
        cols["end_m"].append(pa.array(st.end_m))
        cols["segment_length_m"].append(pa.array(np.full(m, float(segment_m))))
        cols["position_source"].append(pa.nulls(m, pa.string()))  # filled by the caller
        cols["time_start"].append(pa.array(t_grid[st.first].astype(np.int64)))
        cols["time_end"].append(pa.array(t_grid[st.last].astype(np.int64)))
        cols["speed_mps"].append(_nulls(speed_seg))
        cols["samples"].append(pa.array(st.samples))
        cols["coverage"].append(pa.array(st.coverage))
        cols["band_coverage"].append(pa.array([cov] * m, pa.float64()))
        cols["observable"].append(pa.array([observable] * m, pa.bool_()))
        cols["std_m"].append(_nulls(std))
        cols["mean_to_peak_m"].append(_nulls(ptp))
        cols["std_limit_m"].append(pa.array([th.std_m] * m, pa.float64()))
        cols["mean_to_peak_limit_m"].append(pa.array([th.mean_to_peak_m] * m, pa.float64()))
        cols["exceeds_std"].append(pa.array(_exceeds(std, th.std_m), pa.bool_()))
        cols["exceeds_mean_to_peak"].append(pa.array(_exceeds(ptp, th.mean_to_peak_m), pa.bool_()))
    types = {c.name: c.type for c in SEGMENTS_COLUMNS}
    return {k: pa.concat_arrays([a.cast(types[k]) for a in v]) for k, v in cols.items()}


def ride_segments(
    table: RideTable,
    *,
    segment_m: float = 200.0,
    thresholds: Mapping[str, Thresholds] | None = None,
    position_offset_m: float | None = None,
) -> pa.Table:
    """The ``segments`` rows of a reconstruction table (empty without irregularity columns).

    Parameters
    ----------
    table : RideTable
        A reconstruction table (``recon.<ws>_<rail>.irr.z`` columns).
    segment_m : float
        Segment length, m.
    thresholds : mapping of band to Thresholds, optional
        Exceedance limits (default :data:`DEFAULT_THRESHOLDS`).
    position_offset_m : float, optional
        Route position at the ride start; default the ride's ``track_start_m`` (and the ride
        distance when it has none).
    """
    L = check_segment_m(segment_m)
    th = check_thresholds(thresholds)
    start = track_start(table) if position_offset_m is None else float(position_offset_m)
    source = "distance" if start is None else "track_start_m"
    obs = observability(table)
    cov = obs.get("coverage") if obs else None
    ride_id = table.ride_id or ""
    route = table.route_id
    speed = None
    if SPEED in table.signals:
        speed = np.asarray(table.signals[SPEED], np.float64)
        sv = np.asarray(table.valid[SPEED], bool) & np.isfinite(speed)
        if sv.any():
            i = np.arange(speed.size)
            speed = np.interp(i, i[sv], speed[sv])
        else:
            speed = None
    pieces = []
    for name in sorted(table.signals):
        m = IRREGULARITY.fullmatch(name)
        if m is None:
            continue
        cols = profile_segments(
            np.asarray(table.distance, np.float64) + (start or 0.0),
            np.asarray(table.signals[name], np.float64),
            np.asarray(table.valid[name], bool),
            time=np.asarray(table.time, np.int64),
            speed=speed,
            band_coverage=cov,
            segment_m=L,
            thresholds=th,
        )
        if cols is None:
            continue
        n = len(cols["band"])
        cols["position_source"] = pa.array([source] * n, pa.string())
        head = {
            "ride_id": pa.array([ride_id] * n, pa.string()),
            "route_id": pa.array([route] * n, pa.string()),
            "signal": pa.array([name] * n, pa.string()),
            "rail": pa.array([m.group(2)] * n, pa.string()),
        }
        pieces.append({**head, **cols})
    schema = arrow_schema(
        "segments",
        SEGMENTS_COLUMNS,
        about={
            "ride_id": ride_id,
            "vehicle": table.vehicle,
            "route_id": route,
            "segment_m": L,
            "dx_m": DX_M,
            "bands_m": {k: list(v) for k, v in EN13848_BANDS.items()},
            "min_band_coverage": MIN_BAND_COVERAGE,
            "min_segment_coverage": MIN_SEGMENT_COVERAGE,
            "thresholds_m": {
                b: {"std_m": t.std_m, "mean_to_peak_m": t.mean_to_peak_m} for b, t in th.items()
            },
            "position_source": source,
        },
    )
    if not pieces:
        return schema.empty_table()
    names = [c.name for c in SEGMENTS_COLUMNS]
    arrays = [pa.concat_arrays([p[n] for p in pieces]) for n in names]
    return pa.Table.from_arrays(arrays, schema=schema)
