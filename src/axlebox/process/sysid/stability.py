"""Stability projection of monic polynomials in q⁻¹ (roots reflected into the unit circle)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["MAX_RADIUS", "is_stable", "stabilize"]

FloatArray = NDArray[np.float64]

#: Largest root radius kept after projection (a root on the circle is pulled just inside).
MAX_RADIUS = 0.9995


def is_stable(p: FloatArray, radius: float = 1.0) -> bool:
    """Whether every root (in z) of the monic polynomial ``p`` lies strictly inside ``radius``."""
    if p.size <= 1:
        return True
    return bool(np.all(np.abs(np.roots(p)) < radius))


def stabilize(p: FloatArray, radius: float = MAX_RADIUS) -> FloatArray:
    """Reflect roots outside the unit circle to ``1/conj(r)`` and cap radii at ``radius``.

    Reflection keeps ``|P(e^{iω})|`` up to a constant, so a noise-model spectrum is unchanged in
    shape (Ljung §10.5). Returns ``p`` itself when already inside.
    """
    if p.size <= 1:
        return p
    r = np.roots(p)
    mag = np.abs(r)
    if np.all(mag < radius):
        return p
    r = np.where(mag > 1.0, r / (mag**2), r)
    mag = np.abs(r)
    r = np.where(mag > radius, r * (radius / mag), r)
    out = np.real(np.poly(r))
    return out.astype(np.float64)
