"""Metrics against hand computations."""

from __future__ import annotations

import numpy as np
import pytest

from axlebox.errors import InputError
from axlebox.process.invert import (
    bandpass,
    fit_percent,
    pearson,
    score,
    spectra,
    standardize,
    wavelength_band,
)

U = np.array([1.0, 2.0, 3.0, 4.0])
V = np.array([1.0, 3.0, 2.0, 5.0])


def test_pearson_by_hand() -> None:
    # means 2.5, 2.75; deviations (−1.5, −.5, .5, 1.5), (−1.75, .25, −.75, 2.25)
    sxy = 1.5 * 1.75 - 0.5 * 0.25 - 0.5 * 0.75 + 1.5 * 2.25
    sxx = 2 * (1.5**2 + 0.5**2)
    syy = 1.75**2 + 0.25**2 + 0.75**2 + 2.25**2
    assert pearson(U, V) == pytest.approx(sxy / np.sqrt(sxx * syy), abs=1e-15)
    assert pearson(U, -3.0 * U + 7.0) == pytest.approx(-1.0)


def test_fit_by_hand() -> None:
    # ‖u − v‖ = √(0 + 1 + 1 + 1) = √3, ‖u − ū‖ = √5
    assert fit_percent(U, V) == pytest.approx(100.0 * (1.0 - np.sqrt(3.0 / 5.0)))
    assert fit_percent(U, U) == pytest.approx(100.0)
    assert fit_percent(U, np.full(4, 2.5)) == pytest.approx(0.0)


def test_standardize() -> None:
    s = standardize(U)
    np.testing.assert_allclose(s, (U - 2.5) / np.sqrt(1.25))


def test_bandpass_and_wavelengths() -> None:
    fs = 150.0
    t = np.arange(30000) / fs
    slow, fast = np.sin(2 * np.pi * 2.0 * t), np.sin(2 * np.pi * 30.0 * t)
    out = bandpass(slow + fast, fs=fs, band=(1.0, 5.0))
    np.testing.assert_allclose(out[2000:-2000], slow[2000:-2000], atol=5e-3)
    assert wavelength_band(20.0, (3.0, 25.0)) == pytest.approx((0.8, 20.0 / 3.0))
    s = score(slow + fast, slow + 0.5 * fast, fs=fs, band_m=(3.0, 25.0), speed=20.0, trim=1000)
    assert s.pearson == pytest.approx(1.0, abs=1e-4) and s.band_hz == pytest.approx((0.8, 20 / 3))
    full = score(slow + fast, slow + 0.5 * fast, fs=fs)
    assert full.pearson < 0.96 and full.n == t.size


def test_spectra_peak_coherence_and_db() -> None:
    fs = 150.0
    t = np.arange(8192) / fs
    rng = np.random.default_rng(0)
    u = np.sin(2 * np.pi * 10.0 * t) + 0.1 * rng.standard_normal(t.size)
    sp = spectra(u, 2.0 * u, fs=fs, nperseg=512)
    assert sp.f[np.argmax(sp.psd_true)] == pytest.approx(10.0, abs=fs / 512)
    np.testing.assert_allclose(sp.psd_true, sp.psd_est)  # standardised first
    np.testing.assert_allclose(sp.coherence, 1.0, atol=1e-9)
    np.testing.assert_allclose(sp.psd_true_db, 10.0 * np.log10(sp.psd_true))


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: pearson(U, U[:3]), r"same shape, got \(4,\) and \(3,\)"),
        (lambda: pearson(U, np.ones(4)), "constant"),
        (lambda: fit_percent(np.ones(4), U), "y is constant"),
        (lambda: pearson(U.reshape(2, 2), U.reshape(2, 2)), r"shape \(n_samples,\)"),
        (lambda: pearson([1.0, np.nan], [1.0, 2.0]), "non-finite"),
        (lambda: bandpass(U, fs=150.0, band=(5.0, 1.0)), "band must satisfy"),
        (lambda: score(U, V, fs=1.0, band_m=(3.0, 25.0)), "needs speed"),
        (lambda: score(U, V, fs=1.0, band_m=(3, 25), band_hz=(1, 2), speed=1), "not both"),
        (lambda: score(U, V, fs=1.0, trim=2), "trim"),
        (lambda: wavelength_band(10.0, (3.0, 3.0)), "two different ends"),
        (lambda: spectra(U, V, fs=1.0), "nperseg"),
    ],
)
def test_bad_metric_inputs(call, match: str) -> None:
    with pytest.raises(InputError, match=match):
        call()
