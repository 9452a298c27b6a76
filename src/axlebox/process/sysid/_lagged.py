"""Lag matrices of the estimators and their excitation check."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from axlebox.errors import InputError
from axlebox.process.arrays import FloatArray

__all__ = ["check_excitation", "lagged", "shifted"]


def check_excitation(u: FloatArray, nb: Sequence[int], name: str = "u") -> None:
    """Raise InputError if an input that has B coefficients is constant."""
    for i, n in enumerate(nb):
        if n > 0:
            col = u[:, i]
            if np.ptp(col) == 0.0:
                which = name if u.shape[1] == 1 else f"{name}[:, {i}]"
                raise InputError(
                    f"input {which} is constant ({col[0]!r}); a constant input cannot identify "
                    f"B (nb={n}); use an exciting input, or detrend and set nb=0 for this input"
                )


def lagged(x: FloatArray, lags: Sequence[int] | range, start: int) -> FloatArray:
    """Matrix whose column j is ``x[t - lags[j]]`` for ``t = start .. len(x)-1``."""
    n = x.shape[0]
    out = np.empty((n - start, len(lags)))
    for j, lag in enumerate(lags):
        out[:, j] = x[start - lag : n - lag]
    return out


def shifted(x: FloatArray, lags: Sequence[int] | range, out: FloatArray, col0: int) -> None:
    """Write ``x[t - lag]`` (zero before the start) into columns ``col0..`` of ``out``."""
    n = x.shape[0]
    for j, lag in enumerate(lags):
        c = col0 + j
        if lag >= n:
            out[:, c] = 0.0
            continue
        out[:lag, c] = 0.0
        out[lag:, c] = x[: n - lag]
