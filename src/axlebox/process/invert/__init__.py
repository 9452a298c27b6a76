"""Model inversion and input estimation: from the response (accelerations) back to the input.

* :mod:`~axlebox.process.invert.inverse` — ``invert(b, a, method=...)``: G* = G_r/G with the
  paper's reference filter, zero reflection, ZPETC, non-causal stable inversion, high-pass
  handling of zeros at DC;
* :mod:`~axlebox.process.invert.apply` — streaming causal filter and batch reconstruction;
* :mod:`~axlebox.process.invert.fixed_point` — SOS in Q15/Q31 with exact integer emulation and
  the measured quantisation error against a stated bound;
* :mod:`~axlebox.process.invert.band` — the wavelength band a ride makes observable;
* :mod:`~axlebox.process.invert.estimators` — Tikhonov/GCV deconvolution (SISO and SIMO),
  Gillijns–De Moor, augmented Kalman filter + RTS, two-sided FIR MISO inverse;
* :mod:`~axlebox.process.invert.metrics` — Pearson, fit, spectra, coherence, band-passed scores.
"""

from axlebox.process.invert.apply import (
    apply_inverse,
    filter_like,
    initial_state,
    reconstruct,
    state_size,
)
from axlebox.process.invert.band import (
    EN13848_BANDS,
    ObservableBand,
    highpass_cutoff,
    observable_band,
)
from axlebox.process.invert.estimators import (
    StateSpace,
    StateSpaceEstimate,
    TikhonovResult,
    akf_estimate,
    gdm_estimate,
    realise,
    tikhonov_deconvolve,
)
from axlebox.process.invert.filters import butter_sos, zero_phase
from axlebox.process.invert.fixed_point import (
    FORMATS,
    FixedPointSOS,
    QuantizationReport,
    fixed_point_filter,
    quantization_error,
    quantize_sos,
)
from axlebox.process.invert.inverse import (
    DEFAULT_TD,
    METHODS,
    Inverse,
    ZeroSplit,
    invert,
    split_zeros,
)
from axlebox.process.invert.metrics import (
    Score,
    Spectra,
    bandpass,
    fit_percent,
    pearson,
    score,
    spectra,
    standardize,
    wavelength_band,
)

__all__ = [
    "DEFAULT_TD",
    "EN13848_BANDS",
    "FORMATS",
    "METHODS",
    "FixedPointSOS",
    "Inverse",
    "ObservableBand",
    "QuantizationReport",
    "Score",
    "Spectra",
    "StateSpace",
    "StateSpaceEstimate",
    "TikhonovResult",
    "ZeroSplit",
    "akf_estimate",
    "apply_inverse",
    "bandpass",
    "butter_sos",
    "filter_like",
    "fit_percent",
    "fixed_point_filter",
    "gdm_estimate",
    "highpass_cutoff",
    "initial_state",
    "invert",
    "observable_band",
    "pearson",
    "quantization_error",
    "quantize_sos",
    "realise",
    "reconstruct",
    "score",
    "spectra",
    "split_zeros",
    "standardize",
    "state_size",
    "tikhonov_deconvolve",
    "wavelength_band",
    "zero_phase",
]
