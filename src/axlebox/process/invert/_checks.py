"""Argument checks shared by the inversion modules (shapes, finiteness, model polynomials)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from axlebox.errors import InputError, OrderError

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]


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


def as_model(b: ArrayLike, a: ArrayLike) -> tuple[FloatArray, FloatArray, int]:
    """Normalise a direct model ``b/a`` in q⁻¹: returns ``(b, a, nk)`` with ``a[0] == 1``.

    Leading zeros of ``b`` are the delay ``nk``; trailing zeros of either polynomial are dropped
    (they do not change a polynomial in q⁻¹).
    """
    bb = np.array(b, dtype=np.float64, copy=True).reshape(-1)
    aa = np.array(a, dtype=np.float64, copy=True).reshape(-1)
    for name, p in (("b", bb), ("a", aa)):
        if p.size == 0:
            raise OrderError(f"polynomial {name} is empty")
        if not np.all(np.isfinite(p)):
            raise InputError(f"polynomial {name} has non-finite coefficients: {p!r}")
    if aa[0] == 0.0:
        raise OrderError(f"a[0] must be non-zero (a is normalised to monic), got a = {aa!r}")
    nz = np.flatnonzero(bb)
    if nz.size == 0:
        raise OrderError("b is all zeros: the model has no input path to invert")
    nk = int(nz[0])
    bb = bb[: nz[-1] + 1]
    aa = aa[: np.flatnonzero(aa)[-1] + 1]
    return bb / aa[0], aa / aa[0], nk


def positive(value: float, name: str) -> float:
    """``value`` as a float, checked finite and > 0."""
    v = float(value)
    if not np.isfinite(v) or v <= 0.0:
        raise InputError(f"{name} must be a finite number > 0, got {value!r}")
    return v
