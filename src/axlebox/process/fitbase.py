"""What every fitting method shares: its log entries, its result, and the references it is
trained and scored against (the way ``axlebox reconstruct`` scores: the truth where a ride has
one, irregularities inside EN 13848 D1)."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from axlebox.ingest import RideTable
from axlebox.process.invert import EN13848_BANDS, butter_sos, zero_phase
from axlebox.process.miso import LaggedFeatures
from axlebox.process.tables import filled, ride_speed
from axlebox.process.targets import Target, target_highpass
from axlebox.signals import SPEED, is_irregularity, truth_name

if TYPE_CHECKING:
    from axlebox.process.options import FitOptions

__all__ = [
    "BandedLagged",
    "Candidate",
    "FitContext",
    "Fitted",
    "banded_lagged",
    "bandpass_rows",
    "d1_band",
    "mean_speed",
    "reference",
    "scored_name",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Candidate:
    """One evaluated candidate: what it was and its validation score."""

    target: str
    method: str
    description: str
    pearson: float


@dataclass(frozen=True)
class FitContext:
    """What one ``fit_targets`` call gives every method: the rides, the folds by ride (the
    fixed split's validation rides as one fold), whether the final model is refitted on every
    ride, the multi-channel methods' channels, the SISO output per target, the speed split's
    identification and validation rides (SISO's structure search) and the options;
    ``tick(what)`` is called once per candidate scored (the progress of the search)."""

    tables: Sequence[RideTable]
    folds: Sequence[Sequence[int]]
    refit: bool
    channels: tuple[str, ...]
    outputs: Mapping[str, str]
    ident: Sequence[RideTable]
    valid: Sequence[RideTable]
    options: FitOptions
    tick: Callable[[str], None] = field(default=lambda what: None, compare=False)


@dataclass(frozen=True)
class Fitted:
    """One method's best candidate for one target: its cross-validated internal score, the
    final target (refitted on every ride, or trained on the fixed split) and one target per
    fold (trained without that fold's rides) for the scores ``reconstruct`` reports."""

    score: float
    target: Target
    folds: tuple[Target | None, ...]  # None: the fold's refit failed (SISO: not invertible)
    info: dict[str, Any] = field(default_factory=dict)


def reference(
    table: RideTable, name: str, highpass_hz: float
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """A target signal as it is trained on: gaps bridged, irregularities high-passed (the long
    waves no accelerometer sees); with its validity mask."""
    u, ok = filled(table, name)
    if is_irregularity(name):
        u = target_highpass(u, fs=table.rate_hz, highpass_hz=highpass_hz)
    return u, ok


def scored_name(table: RideTable, name: str) -> str:
    """What a reconstruction of ``name`` is scored against, as ``reconstruct`` scores it: the
    true signal where the ride has one (a simulation), else the (measured) signal itself."""
    truth = truth_name(name)
    return truth if truth in table.signals else name


def mean_speed(table: RideTable) -> float:
    """The ride's mean |speed| in m/s; NaN without a speed signal."""
    if SPEED not in table.signals or not table.valid[SPEED].any():
        return float("nan")
    return float(np.mean(np.abs(ride_speed(table))))


def d1_band(table: RideTable) -> tuple[float, float] | None:
    """EN 13848 D1 in Hz at the ride's mean speed (None: no speed, or none of it visible)."""
    v = mean_speed(table)
    if not v > 0:
        return None
    lo_m, hi_m = EN13848_BANDS["D1"]
    band = (v / hi_m, min(v / lo_m, 0.45 * table.rate_hz))
    return band if band[0] < band[1] else None


#: Columns per zero-phase filter call of :func:`bandpass_rows`: its padded copies stay a few
#: columns wide, not a feature matrix's (each column is filtered on its own either way)
_BAND_COLUMNS = 64


#: Periods of the band's low corner (or of half its width, if less: a narrow band rings longer) at
#: either end of a ride where a band-passed lagged column is computed exactly
#: (:class:`BandedLagged`); further in, band-passing a lagged column and lagging the
#: band-passed column agree to rounding (the zero-phase filter's start-up has died out: 20
#: periods leave ~1e-14 of the signal, 10 leave 1e-9)
BAND_SETTLE_PERIODS = 25.0


@dataclass(frozen=True)
class BandedLagged:
    """``bandpass_rows(lagged.whole(), fs, band)`` without the matrix: its rows near the ride's
    ends exactly (``head``, ``tail``), the rest as the lags of the band-passed base features
    (``inner``): the same numbers to rounding, held as two end zones and the base features."""

    inner: LaggedFeatures
    head: FloatArray  # rows [0, z)
    tail: FloatArray  # rows [n - z, n)

    @property
    def shape(self) -> tuple[int, int]:
        return self.inner.shape

    def rows(self, rows: slice) -> FloatArray:
        n = self.shape[0]
        a, b = rows.indices(n)[:2]
        z, t0 = self.head.shape[0], n - self.tail.shape[0]
        if b <= z:  # inside an end zone: its rows as they are (a short ride's every window)
            return self.head[a:b]
        if a >= t0:
            return self.tail[a - t0 : b - t0]
        out = self.inner.rows(slice(a, b))
        if a < z:
            out[: min(b, z) - a] = self.head[a : min(b, z)]
        if b > t0:
            lo = max(a, t0)
            out[lo - a :] = self.tail[lo - t0 : b - t0]
        return out


def banded_lagged(lagged: LaggedFeatures, fs: float, band: tuple[float, float]) -> BandedLagged:
    """The band-passed lagged features of a ride (:class:`BandedLagged`): every lagged column is
    band-passed whole, a few at a time, and only its end zones kept."""
    n, p = lagged.shape
    slowest = min(band[0], (band[1] - band[0]) / 2)  # Hz: the corner, or a narrow band's ringing
    z = lagged.lags + int(np.ceil(BAND_SETTLE_PERIODS * fs / slowest))
    if 2 * z >= n:  # a short ride: its end zones are all of it
        z = n
    head, tail = np.empty((z, p)), np.empty((z if z < n else 0, p))
    for j in range(0, p, _BAND_COLUMNS):
        cols = slice(j, min(j + _BAND_COLUMNS, p))
        banded = bandpass_rows(lagged.columns(cols), fs, band)
        head[:, cols] = banded[:z]
        if tail.shape[0]:
            tail[:, cols] = banded[n - z :]
    inner = LaggedFeatures(bandpass_rows(lagged.base, fs, band), lagged.lags)
    return BandedLagged(inner, head, tail)


def bandpass_rows(x: FloatArray, fs: float, band: tuple[float, float]) -> FloatArray:
    """:func:`~axlebox.process.invert.bandpass` along the first axis, a few columns per call
    (the numbers of one call for all)."""
    sos = butter_sos(4, band, "bandpass", fs)
    if x.ndim == 1:
        return zero_phase(sos, x)
    out = np.empty(x.shape)
    for j in range(0, x.shape[1], _BAND_COLUMNS):
        cols = slice(j, j + _BAND_COLUMNS)
        out[:, cols] = zero_phase(sos, x[:, cols], axis=0)
    return out
