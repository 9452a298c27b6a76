"""Direct models ``b/a`` in q⁻¹ as the inversion modules take them: normalised, delay apart."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from axlebox.errors import InputError, OrderError
from axlebox.process.arrays import FloatArray

__all__ = ["as_model"]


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
