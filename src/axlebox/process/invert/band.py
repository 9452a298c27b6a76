"""Which track wavelengths a ride makes observable, and the high-pass that bounds them.

At speed ``v`` a wavelength ``λ`` on the rail excites the axle box at ``f = v/λ``. Two limits
bound what an inverse can give back:

* **short waves** — the sample rate: frequencies above a usable fraction ``margin`` of the
  Nyquist frequency are lost to the anti-alias filter, so ``λ_min = v / (margin·fs/2)``
  (150 Hz, margin 0.8: ``λ_min = v/60 Hz``);
* **long waves** — a displacement ``z`` of wavelength ``λ`` gives an acceleration
  ``(2πv/λ)²·z``: it vanishes as ``λ`` grows, the direct model has a double zero near
  ``z = 1`` and its exact inverse double-integrates (drifts). The inverse therefore includes a
  high-pass at ``f_c = v/λ_max``, and ``λ_max`` is the longest wavelength given back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from axlebox.errors import InputError
from axlebox.process.arrays import positive

__all__ = ["EN13848_BANDS", "ObservableBand", "highpass_cutoff", "observable_band"]

#: EN 13848 wavelength bands of track geometry, in metres (D1, D2, D3).
EN13848_BANDS: dict[str, tuple[float, float]] = {
    "D1": (3.0, 25.0),
    "D2": (25.0, 70.0),
    "D3": (70.0, 150.0),
}


@dataclass(frozen=True)
class ObservableBand:
    """The wavelength band a ride makes observable.

    Attributes
    ----------
    speed : float
        Vehicle speed in m/s.
    fs : float
        Sample rate in Hz.
    f_low, f_high : float
        Frequency band in Hz: the inverse's high-pass cut-off and ``margin·fs/2``.
    lambda_min, lambda_max : float
        Wavelength band in m: ``v/f_high`` and ``v/f_low``.
    coverage : dict[str, float]
        For each EN 13848 band, the fraction of its wavelength range (on a log scale) inside
        ``[lambda_min, lambda_max]``: 1 fully observable, 0 not at all.
    """

    speed: float
    fs: float
    f_low: float
    f_high: float
    lambda_min: float
    lambda_max: float
    coverage: dict[str, float]

    def observable(self, band: str, *, min_coverage: float = 0.95) -> bool:
        """Whether the EN 13848 band ``band`` (``"D1"``, ...) is (almost) fully observable."""
        if band not in self.coverage:
            raise InputError(f"unknown band {band!r}; expected one of {sorted(self.coverage)}")
        return self.coverage[band] >= min_coverage

    def describe(self) -> str:
        """One line for reports: the band and which EN 13848 bands it covers."""
        parts = [f"{k} {100.0 * v:.0f} %" for k, v in self.coverage.items()]
        return (
            f"observable wavelengths {self.lambda_min:.2f}–{self.lambda_max:.1f} m "
            f"({self.f_low:.3g}–{self.f_high:.3g} Hz at {self.speed:.1f} m/s); "
            f"EN 13848 coverage: {', '.join(parts)}"
        )


def highpass_cutoff(speed: float, lambda_max: float) -> float:
    """High-pass cut-off ``f_c = v/λ_max`` in Hz for the longest wavelength wanted.

    Parameters
    ----------
    speed : float
        Vehicle speed in m/s (> 0).
    lambda_max : float
        Longest wavelength to give back, in m (> 0).
    """
    return positive(speed, "speed") / positive(lambda_max, "lambda_max")


def observable_band(
    speed: float,
    fs: float,
    *,
    highpass_hz: float | None = None,
    lambda_max: float | None = None,
    margin: float = 0.8,
) -> ObservableBand:
    """The wavelength band observable at ``speed`` with sample rate ``fs``.

    ``λ_min = v/(margin·fs/2)``; ``λ_max = v/f_c`` with ``f_c`` the inverse's high-pass
    cut-off (``highpass_hz``), or ``lambda_max`` given directly (exactly one of the two).

    Parameters
    ----------
    speed : float
        Vehicle speed in m/s.
    fs : float
        Sample rate in Hz.
    highpass_hz : float, optional
        The high-pass cut-off included in the inverse.
    lambda_max : float, optional
        The longest wavelength wanted (sets ``f_c = v/λ_max``).
    margin : float
        Usable fraction of the Nyquist frequency, in (0, 1]; 0.8 leaves room for the
        anti-alias filter's transition band.

    Examples
    --------
    >>> b = observable_band(50 / 3.6, 150.0, lambda_max=70.0)
    >>> round(b.lambda_min, 3), b.observable("D1")
    (0.231, True)
    """
    v = positive(speed, "speed")
    rate = positive(fs, "fs")
    m = float(margin)
    if not 0.0 < m <= 1.0:
        raise InputError(f"margin must be in (0, 1], got {margin!r}")
    if (highpass_hz is None) == (lambda_max is None):
        raise InputError("give exactly one of highpass_hz and lambda_max")
    if highpass_hz is not None:
        f_low = positive(highpass_hz, "highpass_hz")
    else:
        assert lambda_max is not None
        f_low = v / positive(lambda_max, "lambda_max")
    f_high = m * rate / 2.0
    if f_low >= f_high:
        raise InputError(
            f"high-pass cut-off {f_low:.4g} Hz is at or above the usable band edge "
            f"{f_high:.4g} Hz: nothing is observable"
        )
    lo, hi = v / f_high, v / f_low
    coverage = {k: _log_overlap(band, (lo, hi)) for k, band in EN13848_BANDS.items()}
    return ObservableBand(v, rate, f_low, f_high, lo, hi, coverage)


def _log_overlap(band: tuple[float, float], window: tuple[float, float]) -> float:
    lo, hi = max(band[0], window[0]), min(band[1], window[1])
    if hi <= lo:
        return 0.0
    return (math.log(hi) - math.log(lo)) / (math.log(band[1]) - math.log(band[0]))
