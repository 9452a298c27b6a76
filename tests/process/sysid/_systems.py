"""Known simulated systems for the sysid tests (deterministic seeds)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import lfilter

from tests.shared_data import SHARED_DATA

DATA = SHARED_DATA

#: True second-order system used throughout: B = q⁻¹(1 + 0.5q⁻¹), F = A = 1 − 1.5q⁻¹ + 0.7q⁻²
B_TRUE = np.array([0.0, 1.0, 0.5])
F_TRUE = np.array([1.0, -1.5, 0.7])


@dataclass(frozen=True)
class Record:
    y: np.ndarray
    u: np.ndarray
    y0: np.ndarray  # noise-free output


def simulate_arx(n: int, seed: int, sigma: float = 0.3) -> Record:
    """A·y = B·u + e with white e (ARX is the true structure)."""
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    e = sigma * rng.standard_normal(n)
    y0 = lfilter(B_TRUE, F_TRUE, u)
    return Record(y=y0 + lfilter([1.0], F_TRUE, e), u=u, y0=y0)


def simulate_oe_coloured(n: int, seed: int, sigma: float = 1.0) -> Record:
    """y = B/F·u + H·e with coloured H = (1 + 0.8q⁻¹)/(1 − 0.9q⁻¹) (ARX is biased here)."""
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    e = sigma * rng.standard_normal(n)
    y0 = lfilter(B_TRUE, F_TRUE, u)
    return Record(y=y0 + lfilter([1.0, 0.8], [1.0, -0.9], e), u=u, y0=y0)
