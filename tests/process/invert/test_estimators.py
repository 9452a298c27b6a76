"""Tikhonov/GCV, Gillijns–De Moor, augmented Kalman filter, FIR MISO inverse."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import lfilter

from axlebox.errors import AxleboxWarning, InputError
from axlebox.process.invert import (
    akf_estimate,
    gdm_estimate,
    invert,
    realise,
    reconstruct,
    tikhonov_deconvolve,
)

from ._systems import B_MIN, B_NMP, A, smooth, white

# a low-pass plant: its exact inverse amplifies high-frequency noise ~10⁴ times
B_LP = np.array([0.0, 1.0, 0.9])
A_LP = np.convolve([1.0, -0.95], [1.0, -0.95])
#: three response channels of one input (different delays, one non-minimum phase)
CHANNELS = [
    (B_MIN, A),
    (np.array([0.0, 0.0, 1.0, -1.8, 0.6]), np.array([1.0, -0.8])),
    (np.array([1.0, -0.3]), np.array([1.0, -1.2, 0.5])),
]


def _rho(u: np.ndarray, v: np.ndarray, edge: int = 50) -> float:
    return float(np.corrcoef(u[edge:-edge], v[edge:-edge])[0, 1])


def _responses(u: np.ndarray, seed: int, noise: float) -> np.ndarray:
    y = np.column_stack([lfilter(b, a, u) for b, a in CHANNELS])
    rng = np.random.default_rng(seed)
    return y + noise * y.std(axis=0) * rng.standard_normal(y.shape)


def test_tikhonov_is_exact_without_noise_and_small_lambda() -> None:
    u = smooth(12000, 20)
    y = lfilter(B_LP, A_LP, u)
    res = tikhonov_deconvolve(B_LP, A_LP, y, lam=1e-16, block=2048)
    assert res.lam == 1e-16 and res.lam_abs == pytest.approx(1e-16 * (1.9 / 0.05**2) ** 2)
    assert np.max(np.abs(res.u - u)[300:-300]) < 1e-8 * np.std(u)


@pytest.mark.parametrize("order", [0, 1, 2])
def test_tikhonov_gcv_beats_the_naive_inverse_under_noise(order: int) -> None:
    u = smooth(20000, 21)
    y0 = lfilter(B_LP, A_LP, u)
    y = y0 + 0.02 * np.std(y0) * np.random.default_rng(22).standard_normal(y0.size)
    naive = reconstruct(invert(B_LP, A_LP, method="direct"), y)
    res = tikhonov_deconvolve(B_LP, A_LP, y, order=order)
    assert res.grid.size and res.lam == res.grid[np.argmin(res.gcv)]
    assert _rho(u, naive) < 0.2
    assert _rho(u, res.u) > 0.98
    # GCV lands near the λ that is best in hindsight (within a factor 30)
    errs = {
        lam: np.linalg.norm(tikhonov_deconvolve(B_LP, A_LP, y, lam=lam, order=order).u - u)
        for lam in res.lam * np.logspace(-3, 3, 13)
    }
    best = min(errs, key=errs.__getitem__)
    assert 1 / 30 <= res.lam / best <= 30


def test_tikhonov_band_and_gcv_warning() -> None:
    u = smooth(16000, 36, f_hz=20.0)
    y = lfilter(B_LP, A_LP, u)
    fs = 150.0
    res = tikhonov_deconvolve(B_LP, A_LP, y, lam=1e-9, ts=1 / fs, band_hz=(2.0, 10.0))
    spec = np.abs(np.fft.rfft(res.u[2000:14000] * np.hanning(12000)))
    f = np.fft.rfftfreq(12000, 1 / fs)
    assert spec[(f > 0.1) & (f < 1.5)].max() < 1e-2 * spec[(f > 3) & (f < 9)].max()
    # a response that is pure noise: GCV suppresses the whole band, and says so
    with pytest.warns(AxleboxWarning, match="GCV chose"):
        tikhonov_deconvolve(B_LP, A_LP, white(16000, 37))


def test_tikhonov_simo_uses_every_channel() -> None:
    u = smooth(16000, 23, f_hz=15.0)
    y = _responses(u, 24, 0.1)
    one = tikhonov_deconvolve(*CHANNELS[0], y[:, 0], order=1).u
    three = tikhonov_deconvolve(CHANNELS, None, y, order=1).u
    assert _rho(u, three) > _rho(u, one) and _rho(u, three) > 0.97


def test_tikhonov_is_linear_in_n() -> None:
    u = smooth(4096 * 8, 25)
    y = lfilter(B_LP, A_LP, u)
    full = tikhonov_deconvolve(B_LP, A_LP, y, lam=1e-3, block=1024).u
    half = tikhonov_deconvolve(B_LP, A_LP, y[: y.size // 2], lam=1e-3, block=1024).u
    # block-local: the first half of the record does not depend on the second (beyond a block)
    np.testing.assert_allclose(half[: half.size - 2048], full[: half.size - 2048], atol=1e-9)


def test_gdm_recovers_the_input_of_a_small_system() -> None:
    u = white(3000, 26)
    y = lfilter(B_MIN, A, u)
    est = gdm_estimate([(B_MIN, A)], y)
    assert est.method == "gdm"
    np.testing.assert_allclose(est.u[:-1], u[:-1], atol=1e-10)  # one channel: the exact inverse
    # two minimum-phase channels with noise: the minimum-variance weighting of both
    ch = [(B_MIN, A), (np.array([0.0, 0.0, 0.5, 0.3]), np.array([1.0, -0.9]))]
    us = smooth(6000, 27, f_hz=10.0)
    ys = np.column_stack([lfilter(b, a, us) for b, a in ch])
    clean = gdm_estimate(ch, ys)
    np.testing.assert_allclose(clean.u[:-2], us[:-2], atol=1e-10)
    # x is the realisation's state: it reproduces the advanced first channel
    ss = realise(ch)
    assert ss.nk == (1, 2) and ss.A.shape == (3, 3)
    y1 = (clean.x @ ss.C.T + clean.u[:, None] @ ss.D.T)[:-2, 0]
    np.testing.assert_allclose(y1, ys[1:-1, 0], atol=1e-10)


def test_gdm_refuses_non_minimum_phase() -> None:
    with pytest.raises(InputError, match="Gillijns–De Moor estimator is unstable"):
        gdm_estimate([(B_NMP, A)], lfilter(B_NMP, A, white(200, 28)))


def test_akf_filter_and_smoother() -> None:
    u = smooth(8000, 29)
    y0 = lfilter(B_NMP, A, u)
    sd = 0.02 * np.std(y0)
    y = y0 + sd * np.random.default_rng(30).standard_normal(y0.size)
    filt = akf_estimate([(B_NMP, A)], y, q_input=1e-3, r=sd**2, smooth=False)
    smoothed = akf_estimate([(B_NMP, A)], y, q_input=1e-3, r=sd**2)
    assert filt.method == "akf" and smoothed.method == "akf-rts"
    assert _rho(u, smoothed.u) > 0.995 > _rho(u, filt.u)


@pytest.mark.parametrize(
    ("call", "exc", "match"),
    [
        (lambda: tikhonov_deconvolve(B_MIN, A, np.zeros((10, 2))), InputError, "2 channel"),
        (lambda: tikhonov_deconvolve(B_MIN, A, np.zeros(10), order=3), InputError, "order"),
        (lambda: tikhonov_deconvolve(B_MIN, A, np.zeros(10), block=65), InputError, "even"),
        (lambda: tikhonov_deconvolve(B_MIN, A, np.zeros(10), lam="lc"), InputError, "'gcv'"),
        (lambda: tikhonov_deconvolve(B_MIN, A, np.zeros(10), lam=-1.0), InputError, "> 0"),
        (lambda: tikhonov_deconvolve([], None, np.zeros(10)), InputError, "at least one"),
        (
            lambda: tikhonov_deconvolve(B_MIN, A, np.zeros(10), ts=0.01, band_hz=(60.0, 10.0)),
            InputError,
            "band_hz must satisfy",
        ),
        (lambda: gdm_estimate([(B_MIN, A)], np.zeros((10, 2))), InputError, "2 channel"),
        (lambda: gdm_estimate([(B_MIN, A)], np.zeros(10), r=-1.0), InputError, "r must be > 0"),
        (
            lambda: akf_estimate([(B_MIN, A)], np.zeros(10), q_input=0.0, r=1.0),
            InputError,
            "q_input",
        ),
    ],
)
def test_bad_estimator_inputs(call, exc, match: str) -> None:
    with pytest.raises(exc, match=match):
        call()
