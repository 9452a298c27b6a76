"""Initial conditions: the free response of a filter, estimated by least squares.

A filter ``N(q)/M(q)`` started from an unknown state (and unknown past inputs) adds to its
zero-state output a free response in the span of ``q⁻ᵏ·δ(t)/M(q)``, ``k = 0 .. L − 1`` with
``L = max(len(N), len(M)) − 1``. With several filters summed, the free response is the sum of
such spans, and it enters the output linearly. ``initial="estimate"`` therefore means: project
that span out of the error (variable projection, the state is the least-squares one for the
current parameters), which is what MATLAB's ``InitialCondition="estimate"`` achieves.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.linalg
from numpy.typing import NDArray
from scipy.signal import lfilter

__all__ = ["INITIAL", "FreeResponse", "free_basis"]

#: Accepted ``initial`` options.
INITIAL = ("zero", "estimate")

FloatArray = NDArray[np.float64]

#: Relative |R_ii| below which a free-response direction is dropped as collinear.
_RTOL = 1e-8


def free_basis(specs: Sequence[tuple[FloatArray, FloatArray, int]], n: int) -> FloatArray:
    """Columns ``q⁻ᵏ·(P/M)·δ`` for every ``(P, M, L)`` in ``specs`` and ``k < L``."""
    cols = sum(max(0, length) for _, _, length in specs)
    out = np.zeros((n, cols))
    delta = np.zeros(n)
    delta[0] = 1.0
    c = 0
    for num, den, length in specs:
        if length <= 0:
            continue
        h = lfilter(num, den, delta)
        for k in range(min(length, n)):
            out[k:, c] = h[: n - k]
            c += 1
    return out[:, :c]


class FreeResponse:
    """Orthonormal basis of a free-response span, to project it out or fit it."""

    def __init__(self, basis: FloatArray) -> None:
        if basis.shape[1] == 0:
            self.q = np.zeros((basis.shape[0], 0))
            return
        q, r, _ = scipy.linalg.qr(basis, mode="economic", pivoting=True, check_finite=False)
        diag = np.abs(np.diag(r))
        keep = diag > _RTOL * diag[0] if diag.size and diag[0] > 0 else np.zeros(0, bool)
        self.q = q[:, : int(np.count_nonzero(keep))]

    @property
    def rank(self) -> int:
        """Number of independent free-response directions."""
        return int(self.q.shape[1])

    def fit(self, x: FloatArray) -> FloatArray:
        """Least-squares free response in the span that best explains ``x``."""
        if self.rank == 0:
            return np.zeros_like(x)
        out: FloatArray = self.q @ (self.q.T @ x)
        return out

    def remove(self, x: FloatArray) -> FloatArray:
        """``x`` minus its projection on the span (works column-wise for 2-D ``x``)."""
        return x - self.fit(x)
