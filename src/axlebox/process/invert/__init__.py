"""Model inversion and input estimation: from the response (accelerations) back to the input.

* :mod:`~axlebox.process.invert.inverse` — ``invert(b, a, method=...)``: G* = G_r/G with the
  paper's reference filter, zero reflection, ZPETC, non-causal stable inversion, high-pass
  handling of zeros at DC;
* :mod:`~axlebox.process.invert.apply` — streaming causal filter and batch reconstruction;
* :mod:`~axlebox.process.invert.band` — the wavelength band a ride makes observable;
* :mod:`~axlebox.process.invert.metrics` — Pearson, fit, spectra, coherence, band-passed scores.
"""

from axlebox.process.invert.apply import apply_inverse, initial_state, reconstruct
from axlebox.process.invert.band import (
    EN13848_BANDS,
    ObservableBand,
    highpass_cutoff,
    observable_band,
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
    "METHODS",
    "Inverse",
    "ObservableBand",
    "Score",
    "Spectra",
    "ZeroSplit",
    "apply_inverse",
    "bandpass",
    "fit_percent",
    "highpass_cutoff",
    "initial_state",
    "invert",
    "observable_band",
    "pearson",
    "reconstruct",
    "score",
    "spectra",
    "split_zeros",
    "standardize",
    "wavelength_band",
]
