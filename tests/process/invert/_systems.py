"""Known direct models and inputs for the inversion tests."""

from __future__ import annotations

import numpy as np
from scipy.signal import butter, lfilter, sosfiltfilt

FS = 150.0
A = np.array([1.0, -1.5, 0.7])  # poles 0.75 ± 0.37j
#: minimum phase, nk = 1: zero at −0.5
B_MIN = np.array([0.0, 1.0, 0.5])
#: non-minimum phase, nk = 1: zeros 1.358 (outside) and 0.442
B_NMP = np.array([0.0, 1.0, -1.8, 0.6])
#: non-minimum phase, nk = 2: complex pair 1.25·e^{±0.6j} outside and a zero at 0.3 inside
B_NMP_CPLX = np.convolve([0.0, 0.0, 1.0, -2.0 * 1.25 * np.cos(0.6), 1.25**2], [1.0, -0.3])
#: displacement → acceleration: a double zero at z = 1 times a min-phase part
B_DC = np.convolve(np.convolve([0.0, 1.0], [1.0, -2.0, 1.0]), [1.0, 0.5])

MODELS = {"min": B_MIN, "nmp": B_NMP, "nmp_cplx": B_NMP_CPLX}


def white(n: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).standard_normal(n)


def smooth(n: int, seed: int, *, f_hz: float = 5.0) -> np.ndarray:
    """A low-pass random input (band-limited to ``f_hz`` at :data:`FS`)."""
    sos = butter(6, f_hz, fs=FS, output="sos")
    return sosfiltfilt(sos, white(n, seed))


def simulate(b: np.ndarray, u: np.ndarray, a: np.ndarray = A) -> np.ndarray:
    return lfilter(b, a, u)
