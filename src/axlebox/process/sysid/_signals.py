"""Input checking and lag matrices shared by the estimators.

Strict shapes (STYLE.md habit 6): ``y`` is ``(n_samples,)``; ``u`` is ``(n_samples,)`` or
``(n_samples, n_inputs)``. Nothing is transposed or truncated silently; inputs are never mutated.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from axlebox.errors import InputError, OrderError

__all__ = [
    "as_inputs",
    "as_output",
    "check_excitation",
    "check_order",
    "lagged",
    "per_input",
    "shifted",
]

FloatArray = NDArray[np.float64]


def _finite(x: FloatArray, name: str) -> None:
    bad = ~np.isfinite(x)
    if bad.any():
        idx = np.argwhere(bad)[0]
        raise InputError(
            f"{name} contains {int(bad.sum())} non-finite value(s) (NaN or inf), first at index "
            f"{tuple(int(i) for i in idx) if idx.size > 1 else int(idx[0])}; "
            "remove or interpolate them before identification"
        )


def as_output(y: ArrayLike, name: str = "y") -> FloatArray:
    """Return ``y`` as a finite float64 ``(n_samples,)`` array (a copy), or raise InputError."""
    arr = np.array(y, dtype=np.float64, copy=True)
    if arr.ndim != 1:
        raise InputError(
            f"{name} must be 1-D with shape (n_samples,), got shape {arr.shape}; "
            "only single-output models are supported"
        )
    if arr.size == 0:
        raise InputError(f"{name} is empty; expected (n_samples,) with n_samples > 0")
    _finite(arr, name)
    return arr


def as_inputs(u: ArrayLike, n_samples: int, name: str = "u") -> FloatArray:
    """Return ``u`` as a finite float64 ``(n_samples, n_inputs)`` array (a copy).

    A 1-D ``u`` is one input. The sample count must equal ``n_samples`` exactly.
    """
    arr = np.array(u, dtype=np.float64, copy=True)
    if arr.ndim == 1:
        arr = arr[:, None]
    elif arr.ndim != 2:
        raise InputError(
            f"{name} must have shape (n_samples,) or (n_samples, n_inputs), got shape {arr.shape}"
        )
    if arr.shape[0] != n_samples:
        raise InputError(
            f"{name} must have {n_samples} samples (the length of y), got shape {arr.shape}; "
            "inputs are never truncated or transposed silently"
        )
    if arr.shape[1] == 0:
        raise InputError(f"{name} has no input columns, got shape {arr.shape}")
    _finite(arr, name)
    return arr


def check_order(value: object, name: str, *, minimum: int = 0) -> int:
    """Return ``value`` as an int >= ``minimum`` or raise OrderError."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise OrderError(f"{name} must be an integer >= {minimum}, got {value!r}")
    if int(value) < minimum:
        raise OrderError(f"{name} must be an integer >= {minimum}, got {int(value)}")
    return int(value)


def per_input(value: object, n_inputs: int, name: str, *, minimum: int = 0) -> tuple[int, ...]:
    """Broadcast a per-input order (int or sequence of ints) to a tuple of length ``n_inputs``."""
    if isinstance(value, Sequence | np.ndarray) and not isinstance(value, str):
        vals = list(value)
        if len(vals) != n_inputs:
            raise OrderError(
                f"{name} must have one entry per input ({n_inputs}), got {len(vals)}: {vals!r}"
            )
        return tuple(check_order(v, f"{name}[{i}]", minimum=minimum) for i, v in enumerate(vals))
    one = check_order(value, name, minimum=minimum)
    return (one,) * n_inputs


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
