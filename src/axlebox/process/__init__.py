"""axlebox.process stage: forces, system identification, inversion, metrics.

Subpackages and modules: :mod:`.sysid` (polynomial models and estimators), :mod:`.invert`
(inversion, stabilisation, input estimators, scores), :mod:`.miso` (the multi-channel inverse),
:mod:`.forces` (strain gauges → contact forces), :mod:`.fit` / :mod:`.reconstruct` /
:mod:`.modelfile` / :mod:`.pipeline` (what ``axlebox fit`` and ``axlebox reconstruct`` do).
Names equal to a submodule (``invert``, ``reconstruct``) are not re-exported here: they would
hide the submodule (``from axlebox.process.invert import invert``).
"""

from axlebox.process.forces import WheelForces, bending_moment, wheel_forces
from axlebox.process.invert import (
    Inverse,
    akf_estimate,
    apply_inverse,
    filter_like,
    gdm_estimate,
    observable_band,
    pearson,
    quantization_error,
    quantize_sos,
    score,
    spectra,
    tikhonov_deconvolve,
)
from axlebox.process.miso import FeatureSpec, MisoInverse, fit_miso
from axlebox.process.sysid import (
    CRITERIA,
    FitReport,
    PolyModel,
    SearchResult,
    ararx,
    armax,
    arx,
    arx_search,
    bj,
    compare,
    delay_estimate,
    iv4,
    oe,
    pem,
    pem_search,
    resid,
    residual_spectrum,
    stability_diagram,
)

__all__ = [
    "CRITERIA",
    "FeatureSpec",
    "FitReport",
    "Inverse",
    "MisoInverse",
    "PolyModel",
    "SearchResult",
    "WheelForces",
    "akf_estimate",
    "apply_inverse",
    "ararx",
    "armax",
    "arx",
    "arx_search",
    "bending_moment",
    "bj",
    "compare",
    "delay_estimate",
    "filter_like",
    "fit_miso",
    "gdm_estimate",
    "iv4",
    "observable_band",
    "oe",
    "pearson",
    "pem",
    "pem_search",
    "quantization_error",
    "quantize_sos",
    "resid",
    "residual_spectrum",
    "score",
    "spectra",
    "stability_diagram",
    "tikhonov_deconvolve",
    "wheel_forces",
]
