"""Input estimators beyond the paper's inverse filter, in one place.

* :func:`tikhonov_deconvolve` — Tikhonov deconvolution, λ by GCV, block FFT (linear in N);
  with several ``(b, a)`` models it is the SIMO direct model's regularised least-squares
  inverse (every accelerometer at once);
* :func:`gdm_estimate` — Gillijns–De Moor joint input–state estimation;
* :func:`akf_estimate` — augmented Kalman filter with a random-walk input (+ RTS smoother);
* :func:`fir_miso_fit` / :func:`fir_miso_apply` — directly identified two-sided FIR inverse
  from many channels (the "floor" to beat).

Each takes plain arrays: models as ``(b, a)`` pairs in q⁻¹, signals ``(n_samples,)`` or
``(n_samples, n_ch)``.
"""

from axlebox.process.invert.fir import FirInverse, fir_miso_apply, fir_miso_fit
from axlebox.process.invert.statespace import (
    StateSpace,
    StateSpaceEstimate,
    akf_estimate,
    gdm_estimate,
    realise,
)
from axlebox.process.invert.tikhonov import TikhonovResult, tikhonov_deconvolve

__all__ = [
    "FirInverse",
    "StateSpace",
    "StateSpaceEstimate",
    "TikhonovResult",
    "akf_estimate",
    "fir_miso_apply",
    "fir_miso_fit",
    "gdm_estimate",
    "realise",
    "tikhonov_deconvolve",
]
