r"""Scores of a reconstructed input against the true/measured one (the paper's Tables 2–3).

* Pearson correlation after scaling both signals to zero mean and unit variance,
  :math:`\rho = \frac{1}{N}\sum_t \tilde u(t)\,\tilde{\hat u}(t)`,
  :math:`\tilde x = (x - \bar x)/\sigma_x` (population σ);
* NRMSE fit, :math:`100\,(1 - \lVert u - \hat u\rVert / \lVert u - \bar u\rVert)` in %;
* Welch spectra (linear and dB) and the magnitude-squared coherence;
* optionally after a zero-phase band-pass of both signals, the band given in Hz or as
  wavelengths with a speed (``f = v/λ``), since long waves carry most of a profile's variance
  but almost no acceleration.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.signal import coherence, welch

from axlebox.errors import InputError
from axlebox.process.arrays import FloatArray, as_signal, positive
from axlebox.process.invert.filters import butter_sos, zero_phase
from axlebox.process.sysid.criteria import fit_percent

__all__ = [
    "Score",
    "Spectra",
    "bandpass",
    "fit_percent",
    "pearson",
    "score",
    "spectra",
    "standardize",
    "wavelength_band",
]


def standardize(x: ArrayLike) -> FloatArray:
    r"""``(x − x̄)/σ_x`` (population standard deviation)."""
    arr = as_signal(x, "x", min_len=2)
    sd = float(np.std(arr))
    if sd == 0.0 or not np.isfinite(sd):
        raise InputError("x is constant: it cannot be scaled to unit variance")
    out: FloatArray = (arr - arr.mean()) / sd
    return out


def _pair(u: ArrayLike, u_hat: ArrayLike) -> tuple[FloatArray, FloatArray]:
    a = as_signal(u, "u", min_len=2)
    b = as_signal(u_hat, "u_hat", min_len=2)
    if a.shape != b.shape:
        raise InputError(f"u and u_hat must have the same shape, got {a.shape} and {b.shape}")
    return a, b


def pearson(u: ArrayLike, u_hat: ArrayLike) -> float:
    r"""Pearson correlation of ``u`` and ``û``: the mean product of the standardised signals."""
    a, b = _pair(u, u_hat)
    return float(np.mean(standardize(a) * standardize(b)))


def wavelength_band(speed: float, wavelengths: tuple[float, float]) -> tuple[float, float]:
    """The frequency band ``(v/λ_max, v/λ_min)`` in Hz of a wavelength band in m at ``speed``."""
    v = positive(speed, "speed")
    lo, hi = sorted((positive(wavelengths[0], "λ_min"), positive(wavelengths[1], "λ_max")))
    if lo == hi:
        raise InputError(f"wavelength band must have two different ends, got {wavelengths!r}")
    return v / hi, v / lo


def bandpass(x: ArrayLike, *, fs: float, band: tuple[float, float], order: int = 4) -> FloatArray:
    """Zero-phase Butterworth band-pass of ``x`` to ``band`` in Hz
    (:func:`~axlebox.process.invert.filters.zero_phase`).

    Parameters
    ----------
    x : array_like, shape (n_samples,)
        Signal.
    fs : float
        Sample rate in Hz.
    band : (float, float)
        ``(low, high)`` in Hz. A lower edge of 0 gives a low-pass, an upper edge at or above
        Nyquist a high-pass.
    order : int
        Butterworth order (doubled by the forward-backward pass).
    """
    arr = as_signal(x, "x", min_len=2)
    rate = positive(fs, "fs")
    lo, hi = float(band[0]), float(band[1])
    nyq = rate / 2.0
    if not (np.isfinite(lo) and np.isfinite(hi)) or lo < 0.0 or hi <= lo or lo >= nyq:
        raise InputError(f"band must satisfy 0 ≤ low < high and low < fs/2 = {nyq:g}, got {band!r}")
    if lo == 0.0 and hi >= nyq:
        return arr
    if lo == 0.0:
        sos = butter_sos(order, hi, "lowpass", rate)
    elif hi >= nyq:
        sos = butter_sos(order, lo, "highpass", rate)
    else:
        sos = butter_sos(order, (lo, hi), "bandpass", rate)
    return zero_phase(sos, arr)


@dataclass(frozen=True)
class Spectra:
    """Welch spectra of the standardised true and reconstructed inputs, and their coherence.

    Attributes
    ----------
    f : ndarray
        Frequencies in Hz.
    psd_true, psd_est : ndarray
        One-sided PSDs in 1/Hz (signals scaled to unit variance first, as in the paper).
    psd_true_db, psd_est_db : ndarray
        The same in dB, ``10·log10``.
    coherence : ndarray
        Magnitude-squared coherence, in [0, 1].
    """

    f: FloatArray
    psd_true: FloatArray
    psd_est: FloatArray
    psd_true_db: FloatArray
    psd_est_db: FloatArray
    coherence: FloatArray


def spectra(u: ArrayLike, u_hat: ArrayLike, *, fs: float, nperseg: int = 1024) -> Spectra:
    """Welch PSDs (linear and dB) of the standardised signals and their coherence.

    Parameters
    ----------
    u, u_hat : array_like, shape (n_samples,)
        True and reconstructed input.
    fs : float
        Sample rate in Hz.
    nperseg : int
        Welch segment length (capped at the record length).
    """
    a, b = _pair(u, u_hat)
    rate = positive(fs, "fs")
    seg = min(int(nperseg), a.size)
    if seg < 8:
        raise InputError(f"nperseg must be ≥ 8 samples, got {nperseg!r} (record {a.size})")
    sa, sb = standardize(a), standardize(b)
    f, pa = welch(sa, fs=rate, nperseg=seg)
    _, pb = welch(sb, fs=rate, nperseg=seg)
    _, coh = coherence(sa, sb, fs=rate, nperseg=seg)
    tiny = np.finfo(np.float64).tiny
    return Spectra(
        f, pa, pb, 10.0 * np.log10(np.maximum(pa, tiny)), 10.0 * np.log10(np.maximum(pb, tiny)), coh
    )


@dataclass(frozen=True)
class Score:
    """How well ``û`` matches ``u``.

    Attributes
    ----------
    pearson : float
        Correlation of the standardised signals.
    fit : float
        NRMSE fit in %.
    n : int
        Samples scored (after trimming).
    band_hz : tuple of float or None
        Band-pass applied to both signals before scoring.
    band_m : tuple of float or None
        The same band as wavelengths in m, when given that way.
    """

    pearson: float
    fit: float
    n: int
    band_hz: tuple[float, float] | None
    band_m: tuple[float, float] | None


def score(
    u: ArrayLike,
    u_hat: ArrayLike,
    *,
    fs: float,
    band_hz: tuple[float, float] | None = None,
    band_m: tuple[float, float] | None = None,
    speed: float | None = None,
    trim: int = 0,
) -> Score:
    """Pearson and fit of ``û`` against ``u``, optionally band-passed and edge-trimmed.

    Parameters
    ----------
    u, u_hat : array_like, shape (n_samples,)
        True (or measured) and reconstructed input.
    fs : float
        Sample rate in Hz.
    band_hz : (float, float), optional
        Band-pass both signals to this band in Hz first.
    band_m : (float, float), optional
        Or to this wavelength band in m, converted with ``speed`` (e.g. EN 13848 D1 (3, 25)).
    speed : float, optional
        Speed in m/s, required with ``band_m``.
    trim : int
        Samples dropped at each end after filtering (edge transients).
    """
    a, b = _pair(u, u_hat)
    if band_hz is not None and band_m is not None:
        raise InputError("give band_hz or band_m, not both")
    if band_m is not None:
        if speed is None:
            raise InputError("band_m needs speed (m/s) to convert wavelengths to Hz")
        band_hz = wavelength_band(speed, band_m)
    if band_hz is not None:
        a = bandpass(a, fs=fs, band=band_hz)
        b = bandpass(b, fs=fs, band=band_hz)
    t = int(trim)
    if t < 0 or 2 * t >= a.size - 1:
        raise InputError(f"trim must be ≥ 0 and leave ≥ 2 samples of {a.size}, got {trim!r}")
    if t:
        a, b = a[t:-t], b[t:-t]
    return Score(pearson(a, b), fit_percent(a, b), a.size, band_hz, band_m)
