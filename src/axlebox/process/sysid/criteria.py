"""Fit and information criteria, with MATLAB System Identification Toolbox definitions.

For a single output, with ``V`` the loss (mean squared prediction error, ``V = e'e/N``), ``d`` the
number of estimated parameters and ``N`` the number of samples used:

* fit %  = 100·(1 − ‖y − ŷ‖ / ‖y − ȳ‖)
* FPE    = V·(1 + d/N) / (1 − d/N)
* AIC    = N·log V + 2d + N·(log 2π + 1)
* AICc   = AIC + 2d(d + 1) / (N − d − 1)
* BIC    = N·log V + d·log N + N·(log 2π + 1)

Candidates must be compared on one common ``N`` (see :mod:`axlebox.process.sysid.search`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from axlebox.errors import InputError
from axlebox.process.arrays import as_signal

__all__ = ["CRITERIA", "aic", "aicc", "bic", "fit_percent", "fpe"]

_LOG2PI_1 = float(np.log(2.0 * np.pi) + 1.0)


def fit_percent(y: ArrayLike, yhat: ArrayLike) -> float:
    """Normalised root-mean-square fit in percent, ``100·(1 − ‖y − ŷ‖/‖y − ȳ‖)``.

    Parameters
    ----------
    y, yhat : array_like, shape (n_samples,)
        Measured and modelled output.

    Returns
    -------
    float
        100 for a perfect match, 0 for the mean, negative when worse than the mean.
    """
    y_arr = as_signal(y, "y", min_len=2)
    yh = as_signal(yhat, "yhat", min_len=2)
    if y_arr.shape != yh.shape:
        raise InputError(f"y and yhat must have the same shape, got {y_arr.shape} and {yh.shape}")
    den = float(np.linalg.norm(y_arr - y_arr.mean()))
    if den == 0.0:
        raise InputError("y is constant; the fit percentage is undefined")
    return 100.0 * (1.0 - float(np.linalg.norm(y_arr - yh)) / den)


def _check(loss: float, d: int, n: int) -> None:
    if n <= 0:
        raise InputError(f"sample count N must be positive, got {n}")
    if d < 0:
        raise InputError(f"parameter count d must be >= 0, got {d}")
    if not loss > 0.0:
        raise InputError(f"loss V must be positive, got {loss!r}")


def fpe(loss: float, d: int, n: int) -> float:
    """Akaike's final prediction error, ``V·(1 + d/N)/(1 − d/N)`` (inf if ``d >= N``)."""
    _check(loss, d, n)
    if d >= n:
        return float("inf")
    return float(loss * (1.0 + d / n) / (1.0 - d / n))


def aic(loss: float, d: int, n: int) -> float:
    """Akaike's information criterion, ``N·log V + 2d + N·(log 2π + 1)`` (MATLAB ``aic``)."""
    _check(loss, d, n)
    return float(n * np.log(loss) + 2.0 * d + n * _LOG2PI_1)


def aicc(loss: float, d: int, n: int) -> float:
    """Small-sample corrected AIC, ``AIC + 2d(d + 1)/(N − d − 1)`` (inf if ``N <= d + 1``)."""
    _check(loss, d, n)
    if n - d - 1 <= 0:
        return float("inf")
    return aic(loss, d, n) + 2.0 * d * (d + 1) / (n - d - 1)


def bic(loss: float, d: int, n: int) -> float:
    """Bayesian information criterion, ``N·log V + d·log N + N·(log 2π + 1)``."""
    _check(loss, d, n)
    return float(n * np.log(loss) + d * np.log(n) + n * _LOG2PI_1)


#: Information criteria by name, each ``f(V, d, N) -> float`` (lower is better).
CRITERIA: dict[str, Callable[[float, int, int], float]] = {
    "fpe": fpe,
    "aic": aic,
    "aicc": aicc,
    "bic": bic,
}
