"""Input estimators beyond the paper's inverse filter, in one place.

* :func:`tikhonov_deconvolve` — Tikhonov deconvolution, λ by GCV, block FFT (linear in N);
  with several ``(b, a)`` models it is the SIMO direct model's regularised least-squares
  inverse (every accelerometer at once);
* :func:`gdm_estimate` — Gillijns–De Moor joint input–state estimation;
* :func:`akf_estimate` — augmented Kalman filter with a random-walk input (+ RTS smoother);

The directly identified multi-channel inverses (the naive two-sided FIR floor and the default
with integrated features) live in :mod:`axlebox.process.miso`.

Each takes plain arrays: models as ``(b, a)`` pairs in q⁻¹, signals ``(n_samples,)`` or
``(n_samples, n_ch)``.
"""

from axlebox.process.invert.statespace import (
    StateSpace,
    StateSpaceEstimate,
    akf_estimate,
    gdm_estimate,
    realise,
)
from axlebox.process.invert.tikhonov import TikhonovResult, tikhonov_deconvolve

__all__ = [
    "StateSpace",
    "StateSpaceEstimate",
    "TikhonovResult",
    "akf_estimate",
    "gdm_estimate",
    "realise",
    "tikhonov_deconvolve",
]
