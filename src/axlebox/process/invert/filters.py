"""Butterworth designs and the zero-phase filter, each computed once per filter.

A 10 s ride is filtered a few dozen times with a handful of designs. ``scipy.signal.butter`` and
``scipy.signal.sosfilt_zi`` (which ``sosfiltfilt`` calls on every call: one linear solve per
section) cost more than filtering its 1500 samples, so both are kept per filter here; the
filtering itself is ``scipy.signal.sosfilt``'s.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike
from scipy.signal import butter, sosfilt, sosfilt_zi

from axlebox.process.arrays import FloatArray

__all__ = ["butter_sos", "zero_phase"]


@lru_cache(maxsize=256)
def _butter_sos(
    order: int, cutoff: float | tuple[float, float], btype: str, fs: float
) -> FloatArray:
    return np.asarray(butter(order, cutoff, btype=btype, fs=fs, output="sos"))


def butter_sos(
    order: int, cutoff: float | tuple[float, float], btype: str, fs: float
) -> FloatArray:
    """``scipy.signal.butter(..., output="sos")``, designed once per set of arguments (a design
    costs more than filtering a 10 s ride; the rides of a night share a handful); a fresh copy
    each call."""
    return _butter_sos(order, cutoff, btype, fs).copy()


@lru_cache(maxsize=256)
def _initial_conditions(key: bytes) -> FloatArray:
    zi = np.asarray(sosfilt_zi(np.frombuffer(key).reshape(-1, 6)))
    zi.flags.writeable = False
    return zi


def zero_phase(
    sos: ArrayLike, x: ArrayLike, *, axis: int = -1, padlen: int | None = None
) -> FloatArray:
    """``scipy.signal.sosfiltfilt(sos, x, axis=axis, padlen=padlen)`` (odd padding), the same
    numbers bit for bit, with the filter's steady-state initial conditions
    (``sosfilt_zi``) computed once per filter instead of on every call.

    Raises
    ------
    ValueError
        As ``sosfiltfilt``: ``sos`` not of shape (n_sections, 6), or ``x`` not longer than the
        padding along ``axis``.
    """
    s = np.asarray(sos, dtype=np.float64)
    if s.ndim != 2 or s.shape[1] != 6 or s.shape[0] == 0:
        raise ValueError(f"sos array must have shape (n_sections, 6), got {s.shape}")
    a = np.asarray(x)
    if a.ndim == 0:
        raise ValueError("x must be at least 1-D")
    n_sections = s.shape[0]
    ntaps = 2 * n_sections + 1 - min(int((s[:, 2] == 0).sum()), int((s[:, 5] == 0).sum()))
    edge = 3 * ntaps if padlen is None else int(padlen)
    rows = np.moveaxis(a, axis, 0)  # filter down the first axis of a view
    if rows.shape[0] <= edge:
        raise ValueError(
            f"The length of the input vector x must be greater than padlen, which is {edge}."
        )
    if edge > 0:  # odd extension, as scipy.signal's odd_ext
        ext = np.concatenate(
            (2 * rows[:1] - rows[edge:0:-1], rows, 2 * rows[-1:] - rows[-2 : -edge - 2 : -1])
        )
    else:
        ext = rows
    zi = _initial_conditions(s.tobytes()).reshape(n_sections, 2, *([1] * (a.ndim - 1)))
    y, _ = sosfilt(s, ext, axis=0, zi=zi * ext[:1])
    y, _ = sosfilt(s, y[::-1], axis=0, zi=zi * y[-1:])
    y = y[::-1]
    if edge > 0:
        y = y[edge:-edge]
    out: FloatArray = np.moveaxis(y, 0, axis)
    return out
