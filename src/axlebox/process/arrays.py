"""Array arguments of the numerical functions, checked one way everywhere.

Strict shapes (no silent transposing or truncating), finite values, copies (inputs are never
mutated); errors name the argument and give the expected and the actual shape.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from axlebox.errors import InputError, OrderError

__all__ = [
    "ComplexArray",
    "FloatArray",
    "as_channels",
    "as_inputs",
    "as_output",
    "as_signal",
    "check_order",
    "per_input",
    "positive",
]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]


def _finite(x: FloatArray, name: str) -> None:
    bad = ~np.isfinite(x)
    if bad.any():
        idx = np.argwhere(bad)[0]
        raise InputError(
            f"{name} contains {int(bad.sum())} non-finite value(s) (NaN or inf), first at index "
            f"{tuple(int(i) for i in idx) if idx.size > 1 else int(idx[0])}; "
            "remove or interpolate them before identification"
        )


def as_signal(x: ArrayLike, name: str, *, min_len: int = 1) -> FloatArray:
    """A finite 1-D float64 copy of ``x`` with at least ``min_len`` samples."""
    arr = np.array(x, dtype=np.float64, copy=True)
    if arr.ndim != 1:
        raise InputError(f"{name} must have shape (n_samples,), got shape {arr.shape}")
    if arr.shape[0] < min_len:
        raise InputError(f"{name} needs at least {min_len} samples, got {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} has non-finite values (NaN or inf)")
    return arr


def as_channels(x: ArrayLike, name: str, *, min_len: int = 1) -> FloatArray:
    """A finite 2-D float64 copy ``(n_samples, n_channels)``; 1-D means one channel."""
    arr = np.array(x, dtype=np.float64, copy=True)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2:
        raise InputError(f"{name} must have shape (n_samples, n_channels), got shape {arr.shape}")
    if arr.shape[0] < min_len:
        raise InputError(f"{name} needs at least {min_len} samples, got {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} has non-finite values (NaN or inf)")
    return arr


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


def positive(value: float, name: str) -> float:
    """``value`` as a float, checked finite and > 0."""
    v = float(value)
    if not np.isfinite(v) or v <= 0.0:
        raise InputError(f"{name} must be a finite number > 0, got {value!r}")
    return v
