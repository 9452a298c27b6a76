"""Time base, the uniform grid, interpolation per signal kind, timing reports, distance.

Time base
---------
Each channel's sample times come from ``time_source``: ``"header"`` (the message's
``header.stamp``; for types without a header, or a channel whose stamps are all zero, the
publish time, or the log time when the publish time is zero), ``"publish_time"`` or
``"log_time"`` (the MCAP Message record's fields). Samples are sorted by that time (stable);
repeated times keep the first sample.

Grid
----
One uniform grid at ``rate_hz`` from the earliest to the latest sample of all mapped
channels: ``t_k = t_0 + round(k · 10⁹ / rate_hz)`` ns.

Interpolation (per signal, ``SignalSpec.interp``)
-------------------------------------------------
``linear`` (the default for every built-in signal: accelerations, rates, strains, forces,
speed, profiles are continuous physical quantities sampled at or near the grid rate, where linear
interpolation moves a value by at most one sampling interval of jitter and adds no overshoot);
``previous`` (sample-and-hold, for states and counters); ``nearest``.
A grid point is *valid* only if it is a sample time or lies between two samples of the channel
that are at most ``max_gap`` apart, with ``max_gap = max(max_gap_s, 2.5 × the channel's median
period)``; otherwise it is NaN and its validity-mask entry is False (nothing is interpolated
across a gap, nor extrapolated before the first or after the last sample).

Timing report (per channel)
---------------------------
``samples``; ``outliers`` = samples dropped because their offset to the recorder's clock (the
log time; the publish time when the log time is the chosen one) is more than
:data:`OUTLIER_MARGIN_S` from the channel's median offset, when at most 1 % of the samples (at
least one) are so (a flipped bit or a glitching clock, which would otherwise stretch the grid
over hours; more such samples are a clock step and are kept);
``dropped`` = Σ max(round(Δt/T) − 1, 0) over intervals (T the median period);
``max_jitter_s`` = max |Δt − T| over intervals within (0.5 T, 1.5 T); ``out_of_order`` = number of
times a sample is older than the one before it in the file; ``duplicates``; ``clock_jumps`` =
number of steps larger than :data:`CLOCK_JUMP_S` in the offset between the chosen time and the
recorder's log time (the publish time when the log time is the chosen one).

Distance
--------
``distance = ∫ speed dt`` by the trapezoid rule on the grid, from 0 at the first grid point;
where the speed is invalid it is interpolated linearly between valid values for this purpose only
(held constant before the first and after the last); NaN when there is no speed signal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from axlebox.errors import InputError
from axlebox.ingest.options import TIME_SOURCES

__all__ = [
    "CLOCK_JUMP_S",
    "ChannelTiming",
    "Grid",
    "choose_times",
    "integrate_distance",
    "interpolate",
    "interpolate_many",
    "make_grid",
    "timing",
]

#: A step of more than this in (chosen time − log time) counts as a clock jump.
CLOCK_JUMP_S = 0.1
#: A sample whose offset to the recorder's clock differs from the channel's median offset by
#: more than this is an outlier (dropped, counted) if at most OUTLIER_FRACTION of the samples
#: (at least one) are.
OUTLIER_MARGIN_S = 1.0
OUTLIER_FRACTION = 0.01
#: Gap limit as a multiple of a channel's median period (so a 10 Hz speed survives one drop).
GAP_PERIODS = 2.5


@dataclass(frozen=True)
class ChannelTiming:
    """Timing figures of one channel (see the module docstring)."""

    time_source: str
    samples: int
    outliers: int
    dropped: int
    duplicates: int
    out_of_order: int
    clock_jumps: int
    max_jitter_s: float
    median_period_s: float
    first_time: int
    last_time: int


@dataclass(frozen=True)
class Grid:
    """The uniform time grid: ``time`` int64 ns UTC, shape (n,)."""

    time: np.ndarray
    rate_hz: float


def choose_times(
    header: np.ndarray | None, publish: np.ndarray, log: np.ndarray, source: str
) -> tuple[np.ndarray, str]:
    """The sample times of a channel for ``source`` and the name of what was used."""
    if source not in TIME_SOURCES:
        raise InputError(f"time_source must be one of {TIME_SOURCES}, got {source!r}")
    if source == "header" and header is not None and header.size and (header > 0).any():
        return header, "header"
    if source in ("header", "publish_time") and publish.size and (publish > 0).all():
        return publish, "publish_time"
    return log, "log_time"


@numba.njit(cache=True, nogil=True)
def _far_and_disorder(t, offset, med, margin):  # type: ignore[no-untyped-def]
    """Samples whose offset is further than ``margin`` from ``med``; times older than the one
    before them."""
    far = 0
    disorder = 0
    for i in range(t.shape[0]):
        if abs(offset[i] - med) > margin:
            far += 1
        if i and t[i] < t[i - 1]:
            disorder += 1
    return far, disorder


@numba.njit(cache=True, nogil=True)
def _interval_stats(dts, period, offset, jump):  # type: ignore[no-untyped-def]
    """Dropped samples and jitter from the intervals; clock jumps from the offsets."""
    dropped = 0
    jitter = 0.0
    if period > 0:
        for i in range(dts.shape[0]):
            dt = dts[i]
            steps = np.rint(dt / period)
            if steps > 1:
                dropped += np.int64(steps) - 1
            if 0.5 * period < dt < 1.5 * period:
                jitter = max(jitter, abs(dt - period))
    jumps = 0
    for i in range(1, offset.shape[0]):
        if abs(offset[i] - offset[i - 1]) > jump:
            jumps += 1
    return dropped, jitter, jumps


def timing(t: np.ndarray, reference: np.ndarray, source: str) -> tuple[np.ndarray, ChannelTiming]:
    """Sort ``t`` (stable), drop outliers and repeated times, and report.

    Returns ``(order, timing)``: ``t[order]`` are the kept sample times, increasing.
    """
    n = int(t.shape[0])
    if n == 0:
        return np.zeros(0, np.int64), ChannelTiming(source, 0, 0, 0, 0, 0, 0, 0.0, 0.0, 0, 0)
    offset = (t - reference).astype(np.float64)
    # isolated wild stamps (a bit flip, a glitching clock) would stretch the grid over hours:
    # a few samples whose offset to the recorder's clock is far from the channel's usual offset
    # are dropped and counted (many such samples are a clock step, kept and reported as jumps)
    med = float(np.median(offset)) if n > 2 else 0.0
    margin = OUTLIER_MARGIN_S * 1e9
    far, out_of_order = _far_and_disorder(t, offset, med, margin if n > 2 else np.inf)
    keep: np.ndarray | None = None
    outliers = 0
    if 0 < far <= max(1, OUTLIER_FRACTION * n):
        outliers = int(far)
        keep = np.flatnonzero(np.abs(offset - med) <= margin)
        offset = offset[keep]
        tk = t[keep]
        out_of_order = int((np.diff(tk) < 0).sum())
    else:
        tk = t
    if out_of_order:
        sort = np.argsort(tk, kind="stable")
        order = sort if keep is None else keep[sort]
        ts = t[order]
    else:
        order = np.arange(n) if keep is None else keep
        ts = tk
    dts = np.diff(ts)
    dup = dts == 0
    n_dup = int(dup.sum())
    if n_dup:
        order = order[np.concatenate(([True], ~dup))]
        ts = t[order]
        dts = np.diff(ts)
    period = float(np.median(dts)) if dts.size else 0.0
    dropped, jitter, jumps = _interval_stats(
        dts.astype(np.float64), period, offset, CLOCK_JUMP_S * 1e9
    )
    return order, ChannelTiming(
        source,
        n,
        outliers,
        int(dropped),
        n_dup,
        int(out_of_order),
        int(jumps),
        float(jitter) * 1e-9,
        period * 1e-9,
        int(ts[0]),
        int(ts[-1]),
    )


def make_grid(start: int, stop: int, rate_hz: float, *, max_samples: int) -> Grid:
    """Uniform grid from ``start`` to ``stop`` (int64 ns, inclusive where it falls on a point)."""
    if not (rate_hz > 0 and np.isfinite(rate_hz)):
        raise InputError(f"rate_hz must be a positive number, got {rate_hz!r}")
    step = 1e9 / rate_hz
    n = int(np.floor((stop - start) / step)) + 1
    if n > max_samples:
        raise ValueError(
            f"{n} grid samples at {rate_hz} Hz (span {(stop - start) * 1e-9:.1f} s) exceeds "
            f"the limit of {max_samples}"
        )
    k = np.arange(n, dtype=np.float64)
    return Grid(start + np.rint(k * step).astype(np.int64), float(rate_hz))


#: Interpolation kind → code of the compiled kernel.
KIND_CODES = {"linear": 0, "previous": 1, "nearest": 2}


@numba.njit(cache=True, nogil=True)
def _interp_rows(ts, values, grid, kinds, max_gap):  # type: ignore[no-untyped-def]
    """All rows of ``values`` (finite, sampled at sorted ``ts``) at sorted ``grid`` in one merge."""
    k, n = values.shape
    m = grid.shape[0]
    out = np.full((k, m), np.nan)
    valid = np.zeros(m, np.bool_)
    j = 0
    for g in range(m):
        t = grid[g]
        if n == 0 or t < ts[0]:
            continue
        while j + 1 < n and ts[j + 1] <= t:
            j += 1
        if t == ts[j]:  # on a sample: valid whatever the gaps around it
            valid[g] = True
            for r in range(k):
                out[r, g] = values[r, j]
            continue
        if j == n - 1:
            continue
        span = ts[j + 1] - ts[j]
        if span > max_gap:
            continue
        frac = (t - ts[j]) / span
        valid[g] = True
        for r in range(k):
            a = values[r, j]
            b = values[r, j + 1]
            c = kinds[r]
            if c == 0:
                out[r, g] = a + (b - a) * frac
            elif c == 1:
                out[r, g] = b if frac >= 1.0 else a
            else:
                out[r, g] = b if frac >= 0.5 else a
    return out, valid


def interpolate_many(
    ts: np.ndarray,
    values: list[np.ndarray],
    kinds: list[str],
    grid: np.ndarray,
    max_gap_ns: float,
) -> list[tuple[np.ndarray, np.ndarray]]:
    """:func:`interpolate` for several signals of one channel (one compiled merge for all
    signals without NaN; the others one by one)."""
    for kind in kinds:
        if kind not in KIND_CODES:
            raise InputError(f"interpolation must be linear, previous or nearest, got {kind!r}")
    results: list[tuple[np.ndarray, np.ndarray] | None] = [None] * len(values)
    finite = [i for i, v in enumerate(values) if np.isfinite(v).all()]
    if finite:
        rows = np.stack([values[i] for i in finite]) if len(finite) > 1 else values[finite[0]][None]
        codes = np.array([KIND_CODES[kinds[i]] for i in finite], np.int64)
        out, valid = _interp_rows(
            ts, np.ascontiguousarray(rows, np.float64), grid, codes, float(max_gap_ns)
        )
        for r, i in enumerate(finite):
            results[i] = (out[r], valid)
    for i, v in enumerate(values):
        if results[i] is None:
            results[i] = interpolate(ts, v, grid, kinds[i], max_gap_ns)
    return [r for r in results if r is not None]


def interpolate(
    ts: np.ndarray, values: np.ndarray, grid: np.ndarray, kind: str, max_gap_ns: float
) -> tuple[np.ndarray, np.ndarray]:
    """Values of samples (``ts`` sorted, unique) at ``grid``, with the validity mask.

    Returns ``(values on grid, valid)``; invalid points are NaN.
    """
    out = np.full(grid.shape[0], np.nan)
    valid = np.zeros(grid.shape[0], bool)
    finite = np.isfinite(values)
    if not finite.all():
        ts, values = ts[finite], values[finite]
    n = ts.shape[0]
    if n == 0:
        return out, valid
    if n == 1:
        hit = grid == ts[0]
        out[hit] = values[0]
        return out, hit
    lo = np.searchsorted(ts, grid, side="right") - 1
    at_end = grid == ts[-1]
    inside = (lo >= 0) & ((lo < n - 1) | at_end)
    lo = np.clip(lo, 0, n - 2)
    hi = lo + 1
    span = (ts[hi] - ts[lo]).astype(np.float64)
    frac = (grid - ts[lo]).astype(np.float64) / span
    ok = inside & ((span <= max_gap_ns) | (frac == 0.0))
    if kind == "linear":
        v = values[lo] + (values[hi] - values[lo]) * frac
    elif kind == "previous":
        v = np.where(frac >= 1.0, values[hi], values[lo])
    elif kind == "nearest":
        v = np.where(frac >= 0.5, values[hi], values[lo])
    else:
        raise InputError(f"interpolation must be linear, previous or nearest, got {kind!r}")
    out[ok] = v[ok]
    return out, ok


def integrate_distance(time: np.ndarray, speed: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Cumulative trapezoid of speed over ``time`` (ns); see the module docstring."""
    if not valid.any():
        return np.full(time.shape[0], np.nan)
    t = (time - time[0]).astype(np.float64) * 1e-9
    v = speed if valid.all() else np.interp(t, t[valid], speed[valid])
    d = np.zeros(time.shape[0])
    if time.shape[0] > 1:
        d[1:] = np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))
    return d
