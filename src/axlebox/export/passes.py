"""Several passes over one route: align them by distance, then segment statistics across passes.

Alignment
---------
A pass's prior route position is ``track_start_m + distance``; odometry puts it off by an
offset and a slow drift. Both profiles (the reference pass and the pass to align) are put on the
shared :data:`~axlebox.export.segments.DX_M` grid and band-passed to EN 13848 D1 (short waves
give a sharp correlation peak). The normalised cross-correlation over the overlap,

    ρ(ℓ) = Σ a(x)·b(x+ℓ) / sqrt(Σ a(x)²·Σ b(x+ℓ)²)     (sums over the overlap at lag ℓ),

is maximised over ``|ℓ| ≤ max_shift_m`` on the pass's first ``head_m`` (1 km) of overlap, where
drift has not built up yet (sub-sample by a parabola through the peak): the pass is ``ℓ`` metres
ahead of where it thinks it is. Then windows of ``window_m`` (100 m) along the pass are
correlated again, each within ``track_m`` (5 m) of the lag its neighbour found, so the search
follows a drift of any size along a long pass; a straight line through the window lags (weighted
by ρ) gives offset and drift. The corrected position is ``prior + offset_m + drift·distance``
(``distance`` from the ride start). The reference is the longest pass (the earliest of equals);
a pass that does not overlap it enough is aligned to an already aligned pass it overlaps
(chained); a pass whose best ρ stays below ``min_correlation`` keeps its prior
(``aligned = false``).

Statistics across passes
------------------------
Each pass is segmented on its corrected positions exactly as the ``segments`` dataset does
(:func:`axlebox.export.segments.profile_segments`); per (signal, band, segment) the passes' σ
and mean-to-peak give mean, spread (sample standard deviation), extremes and the least-squares
trend over pass start time (m per day). Passes where the band is not observable add nothing.
"""

from __future__ import annotations

import hashlib
import json
import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pyarrow as pa
import pyarrow.dataset as ds
import pyarrow.parquet as pq
from numpy.typing import NDArray

from axlebox import __version__
from axlebox.errors import AxleboxWarning, DataError, InputError
from axlebox.export.dataset import write_atomic
from axlebox.export.pass_cache import (
    Entry,
    cache_file,
    numerics,
    read_kept,
    write_kept,
)
from axlebox.export.schema import ALIGNMENTS_COLUMNS, METADATA_KEY, PASSES_COLUMNS, arrow_schema
from axlebox.export.segments import (
    DX_M,
    IRREGULARITY,
    band_profile,
    position_grid,
    profile_segments,
)
from axlebox.export.thresholds import DEFAULT_THRESHOLDS, check_segment_m
from axlebox.parquet import read_parquet_file
from axlebox.paths import output_path, safe_name
from axlebox.process.invert import EN13848_BANDS
from axlebox.signals import SPEED

__all__ = ["Alignment", "align_profiles", "update_passes"]

FloatArray = NDArray[np.float64]
NS_PER_DAY = 86_400e9
HIVE = ds.partitioning(pa.schema([("vehicle", pa.string()), ("date", pa.string())]), flavor="hive")


@dataclass(frozen=True)
class Alignment:
    """How one pass maps onto the reference: ``position = prior + offset_m + drift·distance``.

    Attributes
    ----------
    offset_m : float
        Correction at the pass start, m.
    drift : float
        Correction per metre run (odometry scale error), dimensionless.
    correlation : float
        Normalised cross-correlation at the chosen lag.
    overlap_m : float
        Overlap with the reference at that lag, m.
    aligned : bool
        False when no lag reached ``min_correlation`` (then offset and drift are 0).
    """

    offset_m: float
    drift: float
    correlation: float
    overlap_m: float
    aligned: bool


class _Sums(NamedTuple):
    """The products :func:`_ncc` sums, on the common grid: a·ma, a²·ma, ma of the reference,
    b·mb, b²·mb, mb of the pass."""

    am: FloatArray
    aam: FloatArray
    ma: FloatArray
    bm: FloatArray
    bbm: FloatArray
    mb: FloatArray


def _sums(a: FloatArray, ma: FloatArray, b: FloatArray, mb: FloatArray) -> _Sums:
    return _Sums(a * ma, a * a * ma, ma, b * mb, b * b * mb, mb)


def _ncc(
    p: _Sums, span: tuple[int, int], lags: tuple[int, int]
) -> tuple[NDArray[np.int64], FloatArray, FloatArray]:
    """Lags ℓ (samples, ``lags[0]..lags[1]``), ρ(ℓ) of a(x) against b(x+ℓ) over the samples
    x+ℓ of b in ``span`` (``[start, stop)``; none elsewhere counts), and the overlap counts.
    Direct sums, one dot product per lag (``numpy.correlate``): the lags searched are few, so
    this is cheaper than a full FFT correlation, and exact where no sample overlaps."""
    lo, hi = lags
    s0, s1 = span
    size = p.am.size
    i0, i1 = s0 - hi, s1 - lo  # x = m - ℓ for m in span, ℓ = hi .. lo

    if s1 <= s0:  # no sample of b: no overlap at any lag
        return np.arange(lo, hi + 1), np.full(hi - lo + 1, -np.inf), np.zeros(hi - lo + 1)

    def shifted(x: FloatArray) -> FloatArray:
        if i0 >= 0 and i1 <= size:
            return x[i0:i1]
        out = np.zeros(i1 - i0)
        j0, j1 = max(0, i0), min(size, i1)
        if j1 > j0:
            out[j0 - i0 : j1 - i0] = x[j0:j1]
        return out

    ma = shifted(p.ma)
    bm, mb = p.bm[s0:s1], p.mb[s0:s1]
    num = np.correlate(shifted(p.am), bm, mode="valid")[::-1]
    ea = np.correlate(shifted(p.aam), mb, mode="valid")[::-1]
    eb = np.correlate(ma, p.bbm[s0:s1], mode="valid")[::-1]
    n = np.correlate(ma, mb, mode="valid")[::-1]
    with np.errstate(invalid="ignore", divide="ignore"):
        rho = num / np.sqrt(np.clip(ea, 0, None) * np.clip(eb, 0, None))
    return np.arange(lo, hi + 1), np.where(np.isfinite(rho), rho, -np.inf), np.round(n)


def _peak(
    lags: NDArray[np.int64], rho: FloatArray, allowed: NDArray[np.bool_]
) -> tuple[float, float, int] | None:
    if not allowed.any():
        return None
    r = np.where(allowed, rho, -np.inf)
    i = int(np.argmax(r))
    if not np.isfinite(r[i]):
        return None
    shift = 0.0
    if 0 < i < r.size - 1 and np.isfinite(r[i - 1]) and np.isfinite(r[i + 1]):
        den = r[i - 1] - 2 * r[i] + r[i + 1]
        if den < 0:
            shift = float(np.clip(0.5 * (r[i - 1] - r[i + 1]) / den, -0.5, 0.5))
    return float(lags[i]) + shift, float(r[i]), i


def align_profiles(
    ref_position: FloatArray,
    ref_profile: FloatArray,
    position: FloatArray,
    profile: FloatArray,
    *,
    max_shift_m: float = 50.0,
    window_m: float = 100.0,
    min_overlap_m: float = 50.0,
    min_correlation: float = 0.5,
    head_m: float = 1000.0,
    track_m: float = 5.0,
    dx: float = DX_M,
) -> Alignment:
    """Align a pass's profile to the reference by cross-correlation (module docstring).

    Parameters
    ----------
    ref_position, ref_profile : ndarray, shape (n,)
        The reference pass on its grid (multiples of ``dx``, increasing, uniform), m.
    position, profile : ndarray, shape (m,)
        The pass to align, on its prior positions (same kind of grid), m.
    max_shift_m : float
        Largest offset searched, m.
    window_m : float
        Window length for the drift estimate, m.
    min_overlap_m : float
        Shortest overlap a lag needs, m.
    min_correlation : float
        Smallest normalised correlation that counts as found.
    head_m : float
        Length of the pass's first overlap used for the coarse lag, m.
    track_m : float
        Search range of each window around its neighbour's lag, m.
    dx : float
        Grid spacing, m.
    """
    for name, v in (("max_shift_m", max_shift_m), ("window_m", window_m)):
        if not (math.isfinite(v) and v > 0):
            raise InputError(f"{name} must be > 0 m, got {v!r}")
    xr, zr = np.asarray(ref_position, np.float64), np.asarray(ref_profile, np.float64)
    xp, zp = np.asarray(position, np.float64), np.asarray(profile, np.float64)
    if xr.shape != zr.shape or xp.shape != zp.shape or xr.ndim != 1 or xp.ndim != 1:
        raise InputError("positions and profiles must be matching 1-D arrays")
    none = Alignment(0.0, 0.0, float("nan"), 0.0, False)
    if xr.size < 8 or xp.size < 8:
        return none
    ir, ip = np.round(xr / dx).astype(np.int64), np.round(xp / dx).astype(np.int64)
    lo = min(ir[0], ip[0])
    size = int(max(ir[-1], ip[-1]) - lo + 1)
    a, ma = np.zeros(size), np.zeros(size)
    b, mb = np.zeros(size), np.zeros(size)
    a[ir - lo], ma[ir - lo] = np.nan_to_num(zr), np.isfinite(zr)
    b[ip - lo], mb[ip - lo] = np.nan_to_num(zp), np.isfinite(zp)
    # coarse lag: the pass's first `head_m` of overlap (drift has not built up there yet)
    shift = round(max_shift_m / dx)
    ov0 = max(ir[0], ip[0]) - lo - shift
    ov1 = min(ir[-1], ip[-1]) - lo + shift
    if ov1 - ov0 < min_overlap_m / dx:
        return none
    h0 = max(ov0, ip[0] - lo)
    h1 = min(size, h0 + round(max(head_m, 2 * min_overlap_m) / dx))
    sums = _sums(a, ma, b, mb)
    lags, rho, n = _ncc(sums, (h0, max(h1, h0)), (-shift, shift))
    allowed = n * dx >= min_overlap_m
    found = _peak(lags, rho, allowed)
    if found is None or found[1] < min_correlation:
        return Alignment(0.0, 0.0, float("nan") if found is None else found[1], 0.0, False)
    lag0 = found[0]
    # fine lags: windows along the pass, each searched near the lag its neighbour found
    win = max(8, round(window_m / dx))
    k = max(4, round(track_m / dx))
    starts = np.arange(ip[0] - lo, ip[-1] - lo + 1 - win // 2, win)
    first = int(np.clip((h0 - (ip[0] - lo)) // win, 0, max(starts.size - 1, 0)))
    found_w: dict[int, tuple[float, float]] = {}

    def window(w: int, guess: float) -> tuple[float, float] | None:
        s0 = int(starts[w])
        s1 = min(s0 + win, size)
        near = (math.ceil(guess - k), math.floor(guess + k))  # |ℓ - guess| ≤ k
        lw, rw, nw = _ncc(sums, (s0, s1), near)
        ok = nw >= 0.5 * win
        pk = _peak(lw, rw, ok)
        if pk is None or pk[1] < min_correlation:
            return None
        return pk[0], pk[1]

    for order in (range(first, starts.size), range(first - 1, -1, -1)):
        guess = lag0
        for w in order:
            got = window(w, guess)
            if got is None:
                continue
            found_w[w] = got
            guess = got[0]
    d_win = (starts - (ip[0] - lo) + win / 2) * dx
    keys = sorted(found_w)
    offset, drift = -lag0 * dx, 0.0
    if len(keys) >= 3:
        lag_w = np.array([found_w[w][0] for w in keys]) * dx
        weight = np.array([found_w[w][1] for w in keys])
        slope, intercept = np.polyfit(d_win[keys], lag_w, 1, w=weight)
        offset, drift = -float(intercept), -float(slope)
    elif keys:
        offset = -float(np.mean([found_w[w][0] for w in keys])) * dx
    # the correlation and overlap of the whole pass once corrected
    corrected = xp + offset + drift * (xp - xp[0])
    rho_all, overlap = _corrected_correlation(xr, zr, corrected, zp, dx=dx)
    return Alignment(offset, drift, rho_all, overlap, True)


def _corrected_correlation(
    xr: FloatArray, zr: FloatArray, xc: FloatArray, zp: FloatArray, *, dx: float
) -> tuple[float, float]:
    inside = (xc >= xr[0]) & (xc <= xr[-1]) & np.isfinite(zp)
    if inside.sum() < 2:
        return float("nan"), 0.0
    ref = np.interp(xc[inside], xr, np.nan_to_num(zr))
    ok = np.isfinite(np.interp(xc[inside], xr, zr))
    u, v = ref[ok], zp[inside][ok]
    den = float(np.sqrt(np.sum(u * u) * np.sum(v * v)))
    return (float(np.sum(u * v)) / den if den > 0 else float("nan")), float(ok.sum() * dx)


# ---------------------------------------------------------------- reading the dataset back


@dataclass(frozen=True)
class _Pass:
    ride_id: str
    vehicle_id: str | None
    start_time: int
    prior_start_m: float | None
    coverage: dict[str, float] | None
    time: NDArray[np.int64]
    distance: FloatArray
    speed: FloatArray | None
    profiles: dict[str, tuple[FloatArray, NDArray[np.bool_]]]


def _read_pass(ride: dict[str, Any], samples: Path) -> _Pass | None:
    try:
        schema = pq.read_schema(samples)
    except FileNotFoundError:
        return None
    except (pa.ArrowInvalid, OSError) as err:
        raise DataError(f"{samples}: not a readable Parquet file: {err}") from err
    names = [n for n in schema.names if IRREGULARITY.fullmatch(n)]
    if not names:
        return None
    cols = ["time", "distance", *names]
    if SPEED in schema.names:
        cols.append(SPEED)
    t = read_parquet_file(samples, cols)
    profiles = {}
    for name in names:
        col = t.column(name)
        ok = ~np.asarray(col.is_null().to_numpy(zero_copy_only=False), bool)
        profiles[name] = (col.to_numpy(zero_copy_only=False).astype(np.float64), ok)
    speed = None
    if SPEED in cols:
        s = t.column(SPEED).to_numpy(zero_copy_only=False).astype(np.float64)
        good = np.isfinite(s)
        if good.any():
            i = np.arange(s.size)
            speed = np.interp(i, i[good], s[good])
    cov = {k: ride[f"coverage_{k.lower()}"] for k in EN13848_BANDS}
    return _Pass(
        ride_id=str(ride["ride_id"]),
        vehicle_id=ride.get("vehicle_id"),
        start_time=int(ride["start_time"]),
        prior_start_m=ride.get("track_start_m"),
        coverage=None if any(v is None for v in cov.values()) else cov,
        time=t.column("time").cast(pa.int64()).to_numpy(),
        distance=t.column("distance").to_numpy(zero_copy_only=False).astype(np.float64),
        speed=speed,
        profiles=profiles,
    )


_RIDE_COLUMNS = [
    "ride_id",
    "vehicle_id",
    "route_id",
    "start_time",
    "track_start_m",
    "reconstructed",
    "coverage_d1",
    "coverage_d2",
    "coverage_d3",
]


def _rides_by_route(
    root: Path, routes: Sequence[str] | None
) -> dict[str, list[tuple[dict[str, Any], Path]]]:
    """The reconstructed rides of each route (one multi-threaded scan of ``rides/``)."""
    rides_dir = root / "rides"
    if not rides_dir.is_dir():
        raise InputError(f"{root}: no rides dataset (rides/); export rides before update_passes")
    try:
        dataset = ds.dataset(rides_dir, format="parquet", partitioning=HIVE)
        keep = ds.field("reconstructed") & ds.field("route_id").is_valid()
        if routes is not None:
            keep &= ds.field("route_id").isin([str(r) for r in routes])
        table = dataset.to_table(columns=[*_RIDE_COLUMNS, "vehicle", "date"], filter=keep)
    except (pa.ArrowInvalid, OSError) as err:
        raise DataError(f"{rides_dir}: cannot read the rides dataset: {err}") from err
    i = table.schema.get_field_index("start_time")
    table = table.set_column(i, "start_time", table.column(i).cast(pa.int64()))
    out: dict[str, list[tuple[dict[str, Any], Path]]] = {}
    rows = table.to_pylist()
    unnamed = sum(1 for r in rows if not str(r["route_id"]).strip())
    if unnamed:  # no route to name a file after (written by an older version): not a pass
        warnings.warn(
            f"{rides_dir}: {unnamed} rides with an empty route id left out of the pass tables",
            AxleboxWarning,
            stacklevel=3,
        )
    for row in sorted(rows, key=lambda r: (r["start_time"], r["ride_id"])):
        if not str(row["route_id"]).strip():
            continue
        name = f"{safe_name(row['ride_id'], what='ride id')}.parquet"
        part = root / "samples" / f"vehicle={row['vehicle']}" / f"date={row['date']}"
        out.setdefault(str(row["route_id"]), []).append((row, part / name))
    return out


def _alignment_profile(p: _Pass, prior: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Mean of the rails' D1 profiles on the pass's grid (NaN where invalid)."""
    grids = []
    for values, ok in p.profiles.values():
        grid, z, gok, _ = position_grid(prior, values, ok)
        if grid.size < 64:
            continue
        try:
            zb = band_profile(z, dx=DX_M, band=EN13848_BANDS["D1"])
        except ValueError:
            continue
        grids.append((grid, np.where(gok, zb, np.nan)))
    if not grids:
        return np.empty(0), np.empty(0)
    grid = grids[0][0]
    same = np.vstack([z for g, z in grids if g.size == grid.size and g[0] == grid[0]])
    count = np.isfinite(same).sum(axis=0)
    total = np.nansum(same, axis=0)
    return grid, np.where(count > 0, total / np.maximum(count, 1), np.nan)


def _slope(t_ns: FloatArray, y: FloatArray) -> float | None:
    if y.size < 2 or np.ptp(t_ns) == 0:
        return None
    days = (t_ns - t_ns.min()) / NS_PER_DAY
    return float(np.polyfit(days, y, 1)[0])


def _extent(x: FloatArray) -> tuple[float, float]:
    finite = x[np.isfinite(x)]
    return (float(finite.min()), float(finite.max())) if finite.size else (0.0, 0.0)


def _prior(p: _Pass) -> FloatArray:
    """The pass's prior route positions: track start (0 if unknown) + distance."""
    return p.distance + (p.prior_start_m or 0.0)


def _corrected(p: _Pass, prior: FloatArray, al: Alignment) -> FloatArray:
    return prior + al.offset_m + al.drift * (p.distance - p.distance[0])


Profile = tuple[FloatArray, FloatArray]


@dataclass
class _Route:
    """The alignment of a route's passes as it goes (:func:`_align_all`), and the segment
    statistics of each pass on its corrected positions."""

    ref: str
    ref_size: int
    placed: dict[str, tuple[float, float]]  # corrected extent, in the order placed
    sweep: dict[str, int]  # the sweep that placed each pass (the reference: 0)
    aligns: dict[str, Alignment]
    against: dict[str, str]
    first_try: dict[str, Alignment] = field(default_factory=dict)
    first_sweep: dict[str, int] = field(default_factory=dict)
    segments: dict[str, list[Entry]] = field(default_factory=dict)


def _align_all(
    todo: list[_Pass],
    priors: dict[str, FloatArray],
    profiles: dict[str, Profile],
    *,
    route: _Route | None,
    fresh: set[str],
    load: Callable[[str], _Pass],
    max_shift_m: float,
    tries: int = 3,
) -> _Route:
    """Align passes: to the reference first, else to an aligned pass they overlap (chained),
    sweep after sweep while one places a pass.

    ``route`` None: ``todo`` is every pass of the route (in its order) and the longest is the
    reference. Else ``route`` is the state after an earlier update's first sweep
    (:func:`_resume`) and ``todo`` the passes that sweep left unplaced followed by the
    ``fresh`` ones, which come after every earlier pass: the first sweep goes on with the
    fresh passes, then the sweeps run as they would over all of them, so the result is the
    one of aligning every pass at once. ``load(ride_id)`` reads a pass already placed whose
    profile a candidate alignment needs."""
    memo: dict[str, Profile] = {}
    if route is None:
        ref = max(todo, key=lambda p: (profiles[p.ride_id][0].size, -p.start_time))
        r = ref.ride_id
        route = _Route(
            r,
            int(profiles[r][0].size),
            {r: _extent(priors[r])},
            {r: 0},
            {r: Alignment(0.0, 0.0, 1.0, float(np.ptp(ref.distance)), True)},
            {r: r},
        )
        memo[r] = profiles[r]
        pending = [p for p in todo if p is not ref]
    else:
        pending = list(todo)

    here = {p.ride_id: p for p in todo}

    def placed_profile(rid: str) -> Profile:
        """A placed pass's profile on its corrected positions, made when a pass is first
        aligned to it (a pass no later one overlaps never needs it)."""
        if rid not in memo:
            p = here[rid] if rid in here else load(rid)
            prior = priors[rid] if rid in here else _prior(p)
            at = prior if rid == route.ref else _corrected(p, prior, route.aligns[rid])
            memo[rid] = _alignment_profile(p, at)
        return memo[rid]

    def sweep(batch: list[_Pass], k: int) -> bool:
        progress = False
        for p in batch:
            lo, hi = _extent(priors[p.ride_id])
            overlap = {
                rid: min(hi, e[1]) - max(lo, e[0]) + 2 * max_shift_m
                for rid, e in route.placed.items()
            }
            candidates = sorted(
                (rid for rid in overlap if overlap[rid] > 0), key=lambda r: overlap[r]
            )
            best: tuple[str, Alignment] | None = None
            for rid in [*candidates[::-1][:tries]]:
                al = align_profiles(
                    *placed_profile(rid), *profiles[p.ride_id], max_shift_m=max_shift_m
                )
                if p.ride_id not in route.first_try:
                    route.first_try[p.ride_id], route.first_sweep[p.ride_id] = al, k
                if al.aligned and (best is None or al.correlation > best[1].correlation):
                    best = (rid, al)
            if best is None:
                continue
            rid, al = best
            route.aligns[p.ride_id], route.against[p.ride_id] = al, rid
            route.placed[p.ride_id] = _extent(_corrected(p, priors[p.ride_id], al))
            route.sweep[p.ride_id] = k
            pending.remove(p)
            progress = True
        return progress

    progress = any(k == 1 for k in route.sweep.values())
    progress = sweep([p for p in pending if p.ride_id in fresh], 1) or progress
    k = 2
    while pending and progress:
        progress = sweep(list(pending), k)
        k += 1
    for p in pending:
        route.aligns[p.ride_id] = route.first_try.get(
            p.ride_id, Alignment(0.0, 0.0, float("nan"), 0.0, False)
        )
        route.against[p.ride_id] = route.ref
    return route


def _segment_entries(p: _Pass, prior: FloatArray, al: Alignment, segment_m: float) -> list[Entry]:
    """Per (signal, band, segment): σ and mean-to-peak of the pass on its corrected positions."""
    corrected = _corrected(p, prior, al)
    out: list[Entry] = []
    for name, (values, ok) in p.profiles.items():
        cols = profile_segments(
            corrected,
            values,
            ok,
            time=p.time,
            speed=p.speed,
            band_coverage=p.coverage,
            segment_m=segment_m,
            thresholds=DEFAULT_THRESHOLDS,
        )
        if cols is None:
            continue
        rows = zip(
            cols["band"].to_pylist(),
            cols["segment_index"].to_pylist(),
            cols["std_m"].to_pylist(),
            cols["mean_to_peak_m"].to_pylist(),
            strict=True,
        )
        out.extend((name, b, k, s, m) for b, k, s, m in rows)
    return out


def _route_tables(
    route_id: str,
    route: _Route,
    facts: dict[str, dict[str, Any]],
    *,
    segment_m: float,
    inputs_sha256: str,
) -> tuple[pa.Table, pa.Table]:
    """The passes and alignments tables of a route from its state (``facts``: each pass's
    ride row, in the route's order)."""
    acc: dict[tuple[str, str, int], list[tuple[int, float, float, str]]] = {}
    for rid, row in facts.items():
        start = int(row["start_time"])
        for name, band, k, std, ptp in route.segments[rid]:
            entry = acc.setdefault((name, band, k), [])
            if std is not None:
                entry.append((start, std, ptp, rid))  # type: ignore[arg-type]
    band_order = list(EN13848_BANDS)
    rows = []
    for (name, band, k), vals in sorted(
        acc.items(), key=lambda kv: (kv[0][0], band_order.index(kv[0][1]), kv[0][2])
    ):
        vals.sort()
        times = [v[0] for v in vals]
        t = np.array(times, np.float64)
        s = np.array([v[1] for v in vals], np.float64)
        m = np.array([v[2] for v in vals], np.float64)
        n = len(vals)
        rail = IRREGULARITY.fullmatch(name)
        rows.append(
            {
                "signal": name,
                "rail": rail.group(2) if rail else None,
                "band": band,
                "segment_index": k,
                "start_m": k * segment_m,
                "end_m": (k + 1) * segment_m,
                "segment_length_m": segment_m,
                "passes": n,
                "std_mean_m": float(s.mean()) if n else None,
                "std_spread_m": float(s.std(ddof=1)) if n > 1 else None,
                "std_min_m": float(s.min()) if n else None,
                "std_max_m": float(s.max()) if n else None,
                "std_trend_m_per_day": _slope(t, s),
                "mean_to_peak_mean_m": float(m.mean()) if n else None,
                "mean_to_peak_max_m": float(m.max()) if n else None,
                "mean_to_peak_trend_m_per_day": _slope(t, m),
                "first_time": min(times) if n else None,
                "last_time": max(times) if n else None,
                "ride_ids": [v[3] for v in vals],
            }
        )
    about = {
        "route_id": route_id,
        "segment_m": segment_m,
        "reference_ride_id": route.ref,
        "inputs_sha256": inputs_sha256,
    }
    passes_table = pa.Table.from_pylist(
        rows, schema=arrow_schema("passes", PASSES_COLUMNS, about=about)
    )
    align_rows = []
    for rid, row in sorted(facts.items(), key=lambda kv: int(kv[1]["start_time"])):
        al = route.aligns[rid]
        align_rows.append(
            {
                "ride_id": rid,
                "vehicle_id": row.get("vehicle_id"),
                "start_time": int(row["start_time"]),
                "reference_ride_id": route.against[rid],
                "aligned": al.aligned,
                "offset_m": al.offset_m,
                "drift": al.drift,
                "correlation": al.correlation if math.isfinite(al.correlation) else None,
                "overlap_m": al.overlap_m,
                "prior_start_m": row.get("track_start_m"),
            }
        )
    align_table = pa.Table.from_pylist(
        align_rows, schema=arrow_schema("alignments", ALIGNMENTS_COLUMNS, about=about)
    )
    return passes_table, align_table


def _kept(route: _Route, options: dict[str, Any], inputs: list[Any]) -> dict[str, Any]:
    """What the next update resumes from, as JSON values (:mod:`axlebox.export.pass_cache`,
    with ``route.segments``)."""

    def plain(al: Alignment) -> list[Any]:
        return [al.offset_m, al.drift, al.correlation, al.overlap_m, al.aligned]

    return {
        "options": options,
        "inputs": inputs,
        "ref": route.ref,
        "ref_size": route.ref_size,
        "placed": [[r, lo, hi] for r, (lo, hi) in route.placed.items()],
        "sweep": route.sweep,
        "aligns": {r: plain(a) for r, a in route.aligns.items()},
        "against": route.against,
        "first_try": {r: plain(a) for r, a in route.first_try.items() if route.first_sweep[r] == 1},
    }


def _resume(state: dict[str, Any], segments: dict[str, list[Entry]]) -> tuple[_Route, list[str]]:
    """The state after the kept update's first sweep, and the passes that sweep left unplaced
    (placed later, or never), in the route's order.

    Raises
    ------
    KeyError, TypeError, ValueError
        A state of another shape.
    """

    def alignment(v: list[Any]) -> Alignment:
        offset, drift, rho, overlap, ok = v
        return Alignment(float(offset), float(drift), float(rho), float(overlap), bool(ok))

    sweep = {str(r): int(k) for r, k in state["sweep"].items()}
    early = {r for r, k in sweep.items() if k <= 1}
    route = _Route(
        str(state["ref"]),
        int(state["ref_size"]),
        placed={str(r): (float(lo), float(hi)) for r, lo, hi in state["placed"] if r in early},
        sweep={r: k for r, k in sweep.items() if r in early},
        aligns={str(r): alignment(a) for r, a in state["aligns"].items() if r in early},
        against={str(r): str(a) for r, a in state["against"].items() if r in early},
        first_try={str(r): alignment(a) for r, a in state["first_try"].items()},
        first_sweep=dict.fromkeys(map(str, state["first_try"]), 1),
        segments={r: e for r, e in segments.items() if r in early},
    )
    return route, [r for r in segments if r not in early]


def _resumable(
    kept: tuple[dict[str, Any], dict[str, list[Entry]]] | None,
    options: dict[str, Any],
    inputs: list[Any],
) -> tuple[_Route, list[str], int] | None:
    """From a kept update (:func:`axlebox.export.pass_cache.read_kept`): the state to resume
    from, the passes to try again and how many of ``inputs`` it covers. None: no cache, one
    made with other options or from other first inputs, or of another shape."""
    if kept is None:
        return None
    state, segments = kept
    try:
        n = len(state["inputs"])
        if json.dumps(state["options"], sort_keys=True) != json.dumps(options, sort_keys=True):
            return None
        if json.dumps(state["inputs"], sort_keys=True) != json.dumps(inputs[:n], sort_keys=True):
            return None
        route, late = _resume(state, segments)
    except (KeyError, TypeError, ValueError):
        return None
    return route, late, n


def _inputs(root: Path, rides: list[tuple[dict[str, Any], Path]]) -> list[Any]:
    """What a route's tables are made from, as plain JSON values: per ride row of the route
    (in its order), the row, its samples file and that file's size and modification time."""
    items = []
    for row, samples in rides:
        try:
            st = samples.stat()
            stamp: list[int] | None = [st.st_size, st.st_mtime_ns]
        except FileNotFoundError:
            stamp = None
        items.append([row, samples.relative_to(root).as_posix(), stamp])
    out: list[Any] = json.loads(json.dumps(items, sort_keys=True, default=str))
    return out


def _update_route(
    rides: list[tuple[dict[str, Any], Path]],
    inputs: list[Any],
    kept: tuple[dict[str, Any], dict[str, list[Entry]]] | None,
    options: dict[str, Any],
) -> tuple[_Route, dict[str, dict[str, Any]]] | None:
    """A route's state and its passes' ride rows (in its order): resumed from ``kept`` when
    it was made from the same options and from the first of ``inputs``, with none of the
    new passes longer than its reference; else made from every pass. None: no pass."""
    rows = {str(row["ride_id"]): (row, f) for row, f in rides}

    def load(rid: str) -> _Pass:
        p = _read_pass(*rows[rid])
        if p is None:  # its file went since the inputs were taken
            raise DataError(f"{rows[rid][1]}: the pass's samples file is gone")
        return p

    resumed = _resumable(kept, options, inputs)
    route: _Route | None = None
    if resumed is not None:
        route, late, n = resumed
        new = [p for row, f in rides[n:] if (p := _read_pass(row, f))]
        todo, fresh = [load(r) for r in late] + new, {p.ride_id for p in new}
    else:
        todo = [p for row, f in rides if (p := _read_pass(row, f))]
        if not todo:
            return None
        fresh = {p.ride_id for p in todo}
    priors = {p.ride_id: _prior(p) for p in todo}
    profiles = {p.ride_id: _alignment_profile(p, priors[p.ride_id]) for p in todo}
    if route is not None and any(profiles[r][0].size > route.ref_size for r in fresh):
        return _update_route(rides, inputs, None, options)  # a new reference: rebuild
    route = _align_all(
        todo,
        priors,
        profiles,
        route=route,
        fresh=fresh,
        load=load,
        max_shift_m=options["max_shift_m"],
    )
    for p in todo:
        route.segments[p.ride_id] = _segment_entries(
            p, priors[p.ride_id], route.aligns[p.ride_id], options["segment_m"]
        )
    return _in_order(route, rides)


def _in_order(
    route: _Route, rides: list[tuple[dict[str, Any], Path]]
) -> tuple[_Route, dict[str, dict[str, Any]]]:
    """The route with its passes' statistics in the route's order (as a rebuild has them, so
    ties of start time come out the same), and the passes' ride rows in that order."""
    facts = {str(row["ride_id"]): row for row, _ in rides if str(row["ride_id"]) in route.segments}
    route.segments = {r: route.segments[r] for r in facts}
    return route, facts


def _built_from(*paths: Path) -> set[str | None]:
    """The ``inputs_sha256`` the files' metadata give (``{None}`` if one is missing or
    unreadable: it is rebuilt)."""
    found: set[str | None] = set()
    for path in paths:
        try:
            meta = json.loads((pq.read_schema(path).metadata or {})[METADATA_KEY])
        except (KeyError, ValueError, OSError, pa.ArrowInvalid):
            return {None}
        found.add(meta.get("inputs_sha256") if isinstance(meta, dict) else None)
    return found


def update_passes(
    dataset_dir: str | PathLike[str],
    *,
    segment_m: float = 200.0,
    routes: Sequence[str] | None = None,
    max_shift_m: float = 50.0,
    incremental: bool = False,
) -> list[Path]:
    """Rebuild the multi-pass tables of every route (or of ``routes``) from the dataset.

    Reads ``rides/`` and the reconstructed irregularities in ``samples/`` of each ride with a
    route id, aligns the passes of each route (module docstring) and writes, atomically,
    ``passes/route=<r>/passes.parquet`` (per segment: mean, spread, trend across passes) and
    ``alignments/route=<r>/alignments.parquet`` (per pass: offset, drift, correlation).
    Run it after the per-ride exports; it replaces the route's earlier files.

    Parameters
    ----------
    dataset_dir : path
        Root written by :func:`axlebox.export.export_ride`.
    segment_m : float
        Segment length, m.
    routes : sequence of str, optional
        Only these route ids (default all).
    max_shift_m : float
        Largest odometry offset searched, m.
    incremental : bool
        Update from what the last update kept (:mod:`axlebox.export.pass_cache`): a route
        whose tables were made from the same inputs (its rides' rows in ``rides/``, their
        ``samples/`` files unchanged in size and modification time, the same options and
        software version: each table's metadata holds their SHA-256, ``inputs_sha256``) is
        left as it is, unread; a route with new rides after its earlier ones has only those
        passes read and aligned, the earlier ones taken from the cache (as needed, a few are
        read again as candidates of an alignment): the same tables as a rebuild, bit for bit.
        A route whose earlier rides changed, or whose new pass is longer than its reference,
        is rebuilt. The nightly batch sets it, so a night does not read the route's history.

    Returns
    -------
    list of Path
        Files written, two per route updated.

    Raises
    ------
    InputError
        If ``dataset_dir`` has no ``rides/`` dataset or an option is invalid.
    DataError
        The rides dataset cannot be read, or two rides of a route share a ride id (the tables
        name passes by ride id): raised after every other route is updated.
    """
    L = check_segment_m(segment_m)
    if not (math.isfinite(max_shift_m) and max_shift_m > 0):
        raise InputError(f"max_shift_m must be > 0 m, got {max_shift_m!r}")
    root = Path(dataset_dir)
    by_route = _rides_by_route(root, routes)
    wanted = sorted(by_route) if routes is None else [str(r) for r in routes]
    options = {
        "version": __version__,
        **numerics(),
        "segment_m": L,
        "max_shift_m": max_shift_m,
    }
    written: list[Path] = []
    refused: list[str] = []
    for route_id in wanted:
        rides = by_route.get(route_id, [])
        if not rides:
            continue
        twice = _shared_ride_id(rides)
        if twice is not None:  # the tables name a pass by its ride id alone
            refused.append(f"route {route_id!r}: {twice}")
            continue
        part = f"route={safe_name(route_id, what='route id')}"
        targets = (
            output_path(root, "passes", part, "passes.parquet"),
            output_path(root, "alignments", part, "alignments.parquet"),
        )
        inputs = _inputs(root, rides)
        digest = hashlib.sha256(json.dumps([options, inputs], sort_keys=True).encode()).hexdigest()
        if incremental and _built_from(*targets) == {digest}:
            continue
        cache = cache_file(root, route_id)
        done = _update_route(rides, inputs, read_kept(cache) if incremental else None, options)
        if done is None:
            continue
        route, facts = done
        tables = _route_tables(route_id, route, facts, segment_m=L, inputs_sha256=digest)
        written.extend(write_atomic(t, path) for t, path in zip(tables, targets, strict=True))
        write_kept(cache, _kept(route, options, inputs), route.segments)
    if refused:
        more = f" (and {len(refused) - 1} more routes)" if len(refused) > 1 else ""
        raise DataError(
            f"{root}: pass tables not updated for {refused[0]}{more}; the pass tables name "
            "a pass by its ride id: give those rides distinct ride ids (the other routes "
            "were updated)"
        )
    return written


def _shared_ride_id(rides: list[tuple[dict[str, Any], Path]]) -> str | None:
    """``ride id 'x' belongs to rides of vehicles a, b`` when two rides of a route share one."""
    seen: dict[str, list[str]] = {}
    for row, _ in rides:
        seen.setdefault(str(row["ride_id"]), []).append(str(row.get("vehicle")))
    for rid, vehicles in seen.items():
        if len(vehicles) > 1:
            return f"ride id {rid!r} belongs to rides of vehicles {', '.join(sorted(vehicles))}"
    return None
